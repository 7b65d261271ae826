"""Seeded benchmark maps: uniform noise and random rectangles, with connected endpoints.

Every map is a pure function of its kind and size (the seed is fixed per pair),
so two runs of the suite plan on identical grids. The start and goal sit near
opposite corners (``margin`` cells in from each), a small clearing is carved
around each, and the goal is moved, when it has to be, to the cell of the
start's connected component nearest to the opposite corner. Connectivity is
checked on the passable cells of the CPGM with 4-connectivity, which is exactly
the reachability of the 8-connected search without corner cutting (a diagonal
step needs both orthogonal cells passable, so it can always be replaced by two
straight steps).
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass
from functools import cache

import numpy as np
import numpy.typing as npt
from scipy import ndimage

import cpgm

__all__ = [
    "KINDS",
    "RESOLUTION_M",
    "SIZES",
    "BenchMap",
    "bench_map",
    "make_grid",
    "robot_for",
    "ros_map",
]

RESOLUTION_M = 0.05
"""Cell edge of every benchmark map [m]."""

SIZES: tuple[int, ...] = (100, 500, 1000, 2000, 4000)
"""Edge lengths of the square maps [cells]."""

KINDS: tuple[str, ...] = ("noise10", "noise20", "rects20")
"""``noise10``/``noise20``: each cell occupied with probability 0.10/0.20;
``rects20``: random axis-aligned rectangles (sides 0.5..3 m) until 20 % of the cells
are occupied."""

_KIND_INDEX = {kind: i for i, kind in enumerate(KINDS)}

# Sub-cell robot for noise (Ri = 0.02 m, Rw = 0.04 m = 0.8 cells: only the
# obstacle cells are fatal, so every free cell stays passable); a 0.25 m-wide
# robot (Rw = 0.15 m = 3 cells) for the rectangles, whose corridors are wide.
_ROBOTS = {
    "noise10": (0.02, 0.04),
    "noise20": (0.02, 0.04),
    "rects20": (0.10, 0.15),
}


def robot_for(kind: str) -> cpgm.Robot:
    """The robot used on maps of ``kind``: ``Robot(Ri, Rw)`` [m]."""
    inscribed, circumscribed = _ROBOTS[kind]
    return cpgm.Robot(inscribed, circumscribed)


def seed_for(kind: str, size: int) -> int:
    """The fixed seed of map ``kind`` at ``size``: ``1000 * kind index + size``."""
    return 1000 * _KIND_INDEX[kind] + size


@dataclass(frozen=True)
class BenchMap:
    """A benchmark map with its robot, endpoints and a ready CPGM."""

    kind: str
    size: int
    seed: int
    occupancy: cpgm.OccupancyMap
    robot: cpgm.Robot
    cpgm_map: cpgm.Cpgm
    start: tuple[int, int]
    goal: tuple[int, int]
    goal_moved: bool
    """Whether the goal had to be moved off its nominal corner cell to stay connected."""

    @property
    def name(self) -> str:
        return f"{self.kind}-{self.size}"

    @property
    def fill(self) -> float:
        """Fraction of occupied cells."""
        return float(np.count_nonzero(self.occupancy.cells == 1)) / self.size**2


def _noise(size: int, density: float, rng: np.random.Generator) -> npt.NDArray[np.int8]:
    return (rng.random((size, size)) < density).astype(np.int8)


def _rectangles(size: int, fill: float, rng: np.random.Generator) -> npt.NDArray[np.int8]:
    """Axis-aligned rectangles of sides 10..60 cells (0.5..3 m; at most ``size // 4``)."""
    grid = np.zeros((size, size), np.int8)
    high = min(60, max(3, size // 4))
    low = min(10, high)
    target = fill * size * size
    occupied = 0
    while occupied < target:
        h, w = (int(v) for v in rng.integers(low, high + 1, size=2))
        r, c = (int(v) for v in rng.integers(0, size, size=2))
        region = grid[r : r + h, c : c + w]
        occupied += region.size - int(np.count_nonzero(region))
        region[...] = 1
    return grid


def _clear(grid: npt.NDArray[np.int8], cell: tuple[int, int], radius: int) -> None:
    r, c = cell
    grid[max(0, r - radius) : r + radius + 1, max(0, c - radius) : c + radius + 1] = 0


def _connected_goal(
    passable: npt.NDArray[np.bool_], start: tuple[int, int], goal: tuple[int, int]
) -> tuple[tuple[int, int], bool]:
    """``goal``, or the cell of ``start``'s component nearest to it, and whether it moved."""
    labels, _ = ndimage.label(passable)  # default structure: 4-connectivity
    component = labels[start]
    if component == 0:
        raise RuntimeError(f"start {start} is not passable")
    if labels[goal] == component:
        return goal, False
    rows, cols = np.nonzero(labels == component)
    best = int(np.argmin((rows - goal[0]) ** 2 + (cols - goal[1]) ** 2))
    return (int(rows[best]), int(cols[best])), True


def make_grid(
    kind: str, size: int
) -> tuple[npt.NDArray[np.int8], tuple[int, int], tuple[int, int]]:
    """The grid of map ``kind`` at ``size`` (clearings carved), its start and its nominal goal."""
    rng = np.random.default_rng(seed_for(kind, size))
    if kind == "noise10":
        grid = _noise(size, 0.10, rng)
    elif kind == "noise20":
        grid = _noise(size, 0.20, rng)
    elif kind == "rects20":
        grid = _rectangles(size, 0.20, rng)
    else:
        raise ValueError(f"unknown map kind {kind!r}")
    margin = max(2, size // 100)
    start = (margin, margin)
    goal = (size - 1 - margin, size - 1 - margin)
    # A clearing a little wider than the look radius keeps both endpoints safe.
    clearing = math.ceil(2.0 * robot_for(kind).circumscribed_radius / RESOLUTION_M) + 1
    _clear(grid, start, clearing)
    _clear(grid, goal, clearing)
    return grid, start, goal


@cache
def bench_map(kind: str, size: int) -> BenchMap:
    """The benchmark map ``kind`` of ``size`` x ``size`` cells (cached per process)."""
    grid, start, goal = make_grid(kind, size)
    robot = robot_for(kind)
    occupancy = cpgm.OccupancyMap.from_grid(grid, resolution=RESOLUTION_M)
    cpgm_map = cpgm.build_cpgm(occupancy, robot)
    goal, moved = _connected_goal(cpgm_map.zone < cpgm.ZONE_CODES["fatal"], start, goal)
    return BenchMap(
        kind, size, seed_for(kind, size), occupancy, robot, cpgm_map, start, goal, moved
    )


def pyastar2d_weights(
    cpgm_map: cpgm.Cpgm, mu1: float = 0.3, mu2: float = 0.7
) -> npt.NDArray[np.float32]:
    """``1 + (mu2 / mu1) * P``, inf where not passable (pyastar2d needs weights >= 1)."""
    weights = (1.0 + (mu2 / mu1) * cpgm_map.probability.astype(np.float64)).astype(np.float32)
    weights[cpgm_map.zone >= cpgm.ZONE_CODES["fatal"]] = np.inf
    return weights


def ros_map(occupancy: cpgm.OccupancyMap) -> dict[str, object]:
    """``occupancy`` as a request's ``map`` in the ROS ``data`` form (base64 of int8 values:
    occupied 100, free 0, unknown -1, as map_server writes them)."""
    values = np.where(occupancy.cells == 1, 100, occupancy.cells).astype(np.int8)
    height, width = occupancy.shape
    return {
        "data": base64.b64encode(values.tobytes()).decode("ascii"),
        "width": width,
        "height": height,
        "resolution": occupancy.resolution,
        "origin": {"x": occupancy.origin.x, "y": occupancy.origin.y, "yaw": occupancy.origin.yaw},
    }
