"""Random scenes for the planner's property tests: a map, a robot, its CPGM, and the
reference layers of the same, checked to agree before any test uses them."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

import numpy as np
import numpy.typing as npt
from hypothesis import assume
from hypothesis import strategies as st

from cpgm import (
    CellPatch,
    CirclePatch,
    Cpgm,
    OccupancyMap,
    Patch,
    PatchValue,
    PolygonPatch,
    Robot,
    SearchWorkspace,
    build_cpgm,
)
from tests.cpgm import reference

Cell = tuple[int, int]
WORKSPACE = SearchWorkspace()
"""One workspace for a test module's plans (tests run in one thread)."""


@dataclass(frozen=True)
class Scene:
    """A random map, a robot, its CPGM and the reference layers of the same."""

    grid: npt.NDArray[np.int8]
    origin: tuple[float, float, float]
    cpgm: Cpgm
    layers: reference.Layers

    @property
    def passable(self) -> npt.NDArray[np.bool_]:
        return self.layers.passable

    @property
    def probability(self) -> npt.NDArray[np.float64]:
        return self.layers.probability.astype(np.float64)

    def cells(self, where: npt.NDArray[np.bool_]) -> list[Cell]:
        return [(int(r), int(c)) for r, c in np.argwhere(where)]


def checked_scene(
    grid: npt.NDArray[np.int8],
    resolution: float,
    radii: tuple[float, float],
    choice: reference.CpgmChoice,
    unknown: Literal["obstacle", "free"],
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Scene:
    """The scene of these inputs, once its zones equal the reference's."""
    ri, rw = radii
    occupancy = OccupancyMap.from_grid(grid, resolution, origin, unknown)
    built = build_cpgm(occupancy, Robot(ri, rw), choice.params())
    layers = reference.reference_layers(
        reference.blocked_mask(grid, unknown),
        resolution,
        ri,
        rw,
        mode=choice.mode,
        danger_factor=choice.danger_factor,
        safe_factor=choice.safe_factor,
        decay=choice.decay,
        zone_values=choice.zone_values,
        fatal_radius=choice.fatal_radius,
    )
    np.testing.assert_array_equal(built.zone, layers.zone)
    return Scene(grid, origin, built, layers)


@st.composite
def weights(draw: st.DrawFn) -> tuple[float, float]:
    """``(mu1, mu2)`` summing to 1, the paper's and the extremes more often."""
    mu1 = draw(st.sampled_from([0.3, 1.0, 0.0]) | st.floats(0.0, 1.0), label="mu1")
    return mu1, 1.0 - mu1


def pick(data: st.DataObject, cells: list[Cell], label: str) -> Cell:
    """One of ``cells`` (the example is dropped when there is none)."""
    assume(cells)
    return cells[data.draw(st.integers(0, len(cells) - 1), label=label)]


# ------------------------------------------------------------------------- patches
PATCH_VALUES: list[PatchValue] = ["occupied", "free", "unknown"]


@st.composite
def cell_patches(draw: st.DrawFn, shape: tuple[int, int]) -> CellPatch:
    """A rectangle of ROS values inside a map of ``shape``: at its edges often, the whole
    map sometimes, uniform or mixed values."""
    height, width = shape
    where = draw(st.sampled_from(["anywhere", "edge", "whole"]), label="rectangle")
    if where == "whole":
        x, y, w, h = 0, 0, width, height
    else:
        w = draw(st.integers(1, width), label="width")
        h = draw(st.integers(1, height), label="height")
        if where == "edge":
            x = draw(st.sampled_from([0, width - w]), label="x")
            y = draw(st.sampled_from([0, height - h]), label="y")
        else:
            x = draw(st.integers(0, width - w), label="x")
            y = draw(st.integers(0, height - h), label="y")
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1), label="seed"))
    fill = draw(st.sampled_from(["occupied", "free", "unknown", "mixed", "sparse"]), label="fill")
    if fill == "mixed":
        data = rng.integers(-1, 101, size=w * h)
    elif fill == "sparse":
        data = np.where(rng.random(w * h) < 0.1, 100, 0)
    else:
        data = np.full(w * h, {"occupied": 100, "free": 0, "unknown": -1}[fill])
    return CellPatch(x, y, w, h, data)


@st.composite
def shape_patches(
    draw: st.DrawFn, shape: tuple[int, int], resolution: float
) -> PolygonPatch | CirclePatch:
    """A polygon or circle in metres over a map of ``shape`` at the origin (yaw 0),
    reaching past its edges sometimes; vertices on eighths of a cell."""
    height, width = shape
    value = draw(st.sampled_from(PATCH_VALUES), label="value")
    coordinate = st.integers(-16, 8 * max(height, width) + 16)  # eighths of a cell
    if draw(st.booleans(), label="circle"):
        cu, cv = draw(coordinate, label="u"), draw(coordinate, label="v")
        radius = draw(st.integers(1, 8 * max(height, width)), label="radius [cells/8]")
        assume((cu + radius) > 0 and (cv + radius) > 0)
        assume((cu - radius) < 8 * width and (cv - radius) < 8 * height)
        return CirclePatch(cu / 8 * resolution, cv / 8 * resolution, radius / 8 * resolution, value)
    count = draw(st.integers(3, 7), label="vertices")
    points = draw(st.lists(st.tuples(coordinate, coordinate), min_size=count, max_size=count))
    exact = [(Fraction(u, 8), Fraction(v, 8)) for u, v in points]
    assume(len(set(points)) == len(points) and reference.is_simple_polygon(exact))
    us, vs = [u for u, _ in points], [v for _, v in points]
    assume(max(us) > 0 and max(vs) > 0 and min(us) < 8 * width and min(vs) < 8 * height)
    return PolygonPatch([(u / 8 * resolution, v / 8 * resolution) for u, v in points], value)


@st.composite
def map_patches(
    draw: st.DrawFn, shape: tuple[int, int], resolution: float, max_patches: int = 4
) -> list[Patch]:
    """1 to ``max_patches`` patches of any kind, overlapping at times."""
    kinds = st.one_of(cell_patches(shape), shape_patches(shape, resolution))
    return draw(st.lists(kinds, min_size=1, max_size=max_patches), label="patches")
