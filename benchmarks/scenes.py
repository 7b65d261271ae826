"""The maps of the second round: warehouse-like, maze-like and a MovingAI city map, scaled.

Each is a pure function of its size (and seed), with endpoints in one connected
region of the passable cells, near opposite corners.

- ``warehouse``: rows of shelves 2 cells deep with 20-cell aisles between them,
  broken every 200 cells by a 20-cell cross aisle; a robot of ``Rw`` 8 cells
  (0.4 m at 0.05 m cells), so 4 cells of each aisle stay passable.
- ``maze``: a perfect maze (randomised depth-first search) of 10-cell corridors
  and 2-cell walls; the sub-cell robot of the noise maps.
- ``city``: MovingAI's ``Boston_0_256.map`` (street set), each cell blown up to
  ``scale x scale`` cells; the sub-cell robot.

:func:`nav2_warehouse` is a real map: Nav2's ``warehouse`` (1006 x 1674 cells at
0.03 m, ``benchmarks/data``), a robot of radius 0.3 m, and a fixed set of long plans
between random cells of its largest passable region.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy import ndimage

import cpgm
from benchmarks.maps import RESOLUTION_M

__all__ = [
    "CITY_FILE",
    "NAV2_WAREHOUSE_FILE",
    "PlanSet",
    "Scene",
    "city",
    "maze",
    "nav2_warehouse",
    "scene",
    "warehouse",
]

CITY_FILE = Path(__file__).parent / "data" / "Boston_0_256.map"
NAV2_WAREHOUSE_FILE = Path(__file__).parent / "data" / "nav2_warehouse.yaml"
NAV2_ROBOT = cpgm.Robot.circle(0.3)
_SMALL_ROBOT = cpgm.Robot(0.02, 0.04)
_WAREHOUSE_ROBOT = cpgm.Robot(0.25, 0.40)  # Rw 8 cells


@dataclass(frozen=True)
class Scene:
    """A map, its robot and two far-apart endpoints in one passable region."""

    name: str
    occupancy: cpgm.OccupancyMap
    robot: cpgm.Robot
    start: tuple[int, int]
    goal: tuple[int, int]

    @property
    def size(self) -> int:
        return max(self.occupancy.shape)

    def build(self, params: cpgm.CpgmParams | None = None) -> cpgm.Cpgm:
        return cpgm.build_cpgm(self.occupancy, self.robot, params)


def _endpoints(passable: npt.NDArray[np.bool_]) -> tuple[tuple[int, int], tuple[int, int]]:
    """The cells of the largest 4-connected passable region nearest two opposite corners."""
    labels, count = ndimage.label(passable)
    if count == 0:
        raise RuntimeError("no passable cell")
    sizes = np.bincount(labels.reshape(-1))[1:]
    rows, cols = np.nonzero(labels == 1 + int(np.argmax(sizes)))
    height, width = passable.shape
    first = int(np.argmin(rows**2 + cols**2))
    last = int(np.argmin((rows - height + 1) ** 2 + (cols - width + 1) ** 2))
    return (int(rows[first]), int(cols[first])), (int(rows[last]), int(cols[last]))


def _scene(name: str, grid: npt.NDArray[np.int8], robot: cpgm.Robot) -> Scene:
    occupancy = cpgm.OccupancyMap.from_grid(grid, resolution=RESOLUTION_M)
    passable = cpgm.build_cpgm(occupancy, robot).zone < cpgm.ZONE_CODES["fatal"]
    start, goal = _endpoints(passable)
    return Scene(name, occupancy, robot, start, goal)


@cache
def warehouse(size: int) -> Scene:
    grid = np.zeros((size, size), np.int8)
    rows = np.arange(size)
    cols = np.arange(size)
    shelf_rows = (rows % 22) >= 20  # 20 free, 2 shelf
    shelf_cols = (cols % 220) < 200  # 200-cell shelves, 20-cell cross aisles
    grid[np.ix_(shelf_rows, shelf_cols)] = 1
    return _scene(f"warehouse-{size}", grid, _WAREHOUSE_ROBOT)


@cache
def maze(size: int, seed: int = 7) -> Scene:
    corridor, wall = 10, 2
    pitch = corridor + wall
    n = (size - wall) // pitch
    grid = np.ones((size, size), np.int8)
    rng = np.random.default_rng(seed)
    seen = np.zeros((n, n), bool)
    stack = [(0, 0)]
    seen[0, 0] = True

    def carve(r: int, c: int) -> None:
        grid[wall + r * pitch : wall + r * pitch + corridor,
             wall + c * pitch : wall + c * pitch + corridor] = 0  # fmt: skip

    carve(0, 0)
    while stack:
        r, c = stack[-1]
        steps = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                 if 0 <= r + dr < n and 0 <= c + dc < n and not seen[r + dr, c + dc]]  # fmt: skip
        if not steps:
            stack.pop()
            continue
        nr, nc = steps[int(rng.integers(len(steps)))]
        seen[nr, nc] = True
        carve(nr, nc)
        # The wall between the two cells goes too.
        r0, r1 = sorted((r, nr))
        c0, c1 = sorted((c, nc))
        grid[wall + r0 * pitch : wall + r1 * pitch + corridor,
             wall + c0 * pitch : wall + c1 * pitch + corridor] = 0  # fmt: skip
        stack.append((nr, nc))
    return _scene(f"maze-{size}", grid, _SMALL_ROBOT)


@cache
def city(scale: int) -> Scene:
    occupancy = cpgm.read_movingai(CITY_FILE)
    blocked = occupancy.cells != 0
    grid = np.kron(blocked, np.ones((scale, scale), bool)).astype(np.int8)
    return _scene(f"boston-x{scale} ({grid.shape[0]}²)", grid, _SMALL_ROBOT)


def scene(kind: str, size: int) -> Scene:
    """``kind`` of ``warehouse``, ``maze``, ``city`` at about ``size`` cells across."""
    if kind == "warehouse":
        return warehouse(size)
    if kind == "maze":
        return maze(size)
    if kind == "city":
        return city(max(1, round(size / 256)))
    raise ValueError(f"unknown scene {kind!r}")


@dataclass(frozen=True)
class PlanSet:
    """A real map, its robot, its CPGM and a fixed list of plans ``(start, goal)`` on it."""

    name: str
    occupancy: cpgm.OccupancyMap
    robot: cpgm.Robot
    cpgm_map: cpgm.Cpgm
    plans: tuple[tuple[tuple[int, int], tuple[int, int]], ...]


@cache
def nav2_warehouse(count: int = 12, seed: int = 22) -> PlanSet:
    """Nav2's warehouse map with ``count`` long plans: endpoints drawn at random (seeded)
    among the cells of the largest 4-connected passable region, kept when they are at
    least half the map's diagonal apart."""
    occupancy = cpgm.read_ros_map(NAV2_WAREHOUSE_FILE)
    cpgm_map = cpgm.build_cpgm(occupancy, NAV2_ROBOT)
    labels, _count = ndimage.label(cpgm_map.zone < cpgm.ZONE_CODES["fatal"])
    sizes = np.bincount(labels.reshape(-1))[1:]
    rows, cols = np.nonzero(labels == 1 + int(np.argmax(sizes)))
    height, width = occupancy.shape
    least = 0.5 * float(np.hypot(height, width))
    rng = np.random.default_rng(seed)
    plans: list[tuple[tuple[int, int], tuple[int, int]]] = []
    while len(plans) < count:
        a, b = (int(i) for i in rng.integers(rows.size, size=2))
        if np.hypot(rows[a] - rows[b], cols[a] - cols[b]) >= least:
            plans.append(((int(rows[a]), int(cols[a])), (int(rows[b]), int(cols[b]))))
    return PlanSet("nav2-warehouse", occupancy, NAV2_ROBOT, cpgm_map, tuple(plans))
