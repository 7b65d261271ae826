"""Measures the core does not report, computed here apart from its search.

- :func:`must_expand`: how many cells any A* with a given heuristic has to expand
  on a map, whatever its tie-breaking: those whose ``g* + h`` is below the least
  cost ``C*`` (with a consistent heuristic A* expands each of them before the goal).
- :func:`fewest_danger`: the fewest danger cells any path from start to goal has.
- :func:`next_to_obstacle` and :func:`corner_cuts`: per-path counts of cells beside
  an obstacle and of diagonal steps past an obstacle's corner.

The searches are a plain Dijkstra over the same graph as the core's (8 moves,
a diagonal past a blocked cell only with corner cutting, a step costing
``mu1 * length + mu2 * P(entered cell)``), written apart from the core so that
they check it rather than repeat it; ``tests/paper/test_analysis.py`` checks
them against scipy's.

>>> import numpy as np, cpgm
>>> grid = np.zeros((3, 3), np.int8); grid[1, 1] = 1
>>> cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(grid, resolution=1.0),
...     cpgm.Robot(0.5, 0.5 * 2 ** 0.5), cpgm.CpgmParams(mode="zoned"))
>>> fewest_danger(cpgm_map, (0, 0), (2, 2), corner_cutting=False)  # past two of its sides
2
"""

from __future__ import annotations

import functools
import heapq
import itertools
import math

import numpy as np
import numpy.typing as npt

import cpgm
from cpgm.model import Zone

__all__ = ["corner_cuts", "cost_to_come", "fewest_danger", "must_expand", "next_to_obstacle"]

Cell = tuple[int, int]
_SQRT2 = math.sqrt(2.0)
_MOVES: tuple[tuple[int, int, float], ...] = (
    (-1, 0, 1.0),
    (1, 0, 1.0),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (-1, -1, _SQRT2),
    (-1, 1, _SQRT2),
    (1, -1, _SQRT2),
    (1, 1, _SQRT2),
)
_TOLERANCE = 1e-9
"""Relative: two costs this close are equal (sums of the same steps in other orders)."""


@functools.lru_cache(maxsize=64)
def _graph_of(
    cells: bytes, shape: tuple[int, int], corner_cutting: bool
) -> tuple[tuple[tuple[int, float], ...], ...]:
    blocked = np.frombuffer(cells, np.bool_).reshape(shape)
    height, width = shape
    free = np.pad(~blocked, 1)  # a frame of blocked cells: no move leaves the map
    inner = free[1:-1, 1:-1]
    out: list[list[tuple[int, float]]] = [[] for _ in range(height * width)]
    for dr, dc, length in _MOVES:
        ok = inner & free[1 + dr : 1 + dr + height, 1 + dc : 1 + dc + width]
        if dr and dc and not corner_cutting:
            ok &= free[1 + dr : 1 + dr + height, 1 : 1 + width]
            ok &= free[1 : 1 + height, 1 + dc : 1 + dc + width]
        step = dr * width + dc
        for node in np.flatnonzero(ok).tolist():
            out[node].append((node + step, length))
    return tuple(tuple(edges) for edges in out)


def _graph(
    blocked: npt.NDArray[np.bool_], corner_cutting: bool
) -> tuple[tuple[tuple[int, float], ...], ...]:
    """Per flat cell index ``r * W + c``: the cells one step away and the step's length."""
    flat = np.ascontiguousarray(blocked, np.bool_)
    return _graph_of(flat.tobytes(), (int(flat.shape[0]), int(flat.shape[1])), corner_cutting)


def _dijkstra(
    blocked: npt.NDArray[np.bool_],
    enter: npt.NDArray[np.float64],
    start: Cell,
    mu1: float,
    corner_cutting: bool,
    first: float = 0.0,
) -> npt.NDArray[np.float64]:
    """Least cost from ``start`` to every cell; a step costs ``mu1 * length + enter[cell]``."""
    width = blocked.shape[1]
    graph = _graph(blocked, corner_cutting)
    entering = enter.reshape(-1).tolist()
    best = [math.inf] * len(graph)
    origin = start[0] * width + start[1]
    best[origin] = first
    heap: list[tuple[float, int]] = [(first, origin)]
    while heap:
        cost, node = heapq.heappop(heap)
        if cost > best[node]:
            continue
        for nb, length in graph[node]:
            new = cost + mu1 * length + entering[nb]
            if new < best[nb]:
                best[nb] = new
                heapq.heappush(heap, (new, nb))
    return np.array(best, np.float64).reshape(blocked.shape)


def cost_to_come(
    cpgm_map: cpgm.Cpgm, start: Cell, mu1: float, mu2: float, corner_cutting: bool
) -> npt.NDArray[np.float64]:
    """``g*``: the least cost of formula 6 from ``start`` to every cell (inf: unreachable)."""
    enter = mu2 * cpgm_map.probability.astype(np.float64)
    return _dijkstra(cpgm_map.blocked, enter, start, mu1, corner_cutting)


def must_expand(
    cpgm_map: cpgm.Cpgm,
    start: Cell,
    goal: Cell,
    mu1: float,
    mu2: float,
    gamma: float,
    corner_cutting: bool,
) -> tuple[int, int]:
    """Cells with ``g* + h < C*`` and with ``g* + h <= C*``, for the Euclidean heuristic
    ``h = gamma * (straight-line distance to the goal) [cells]``.

    With a consistent heuristic (``gamma <= mu1`` here) A* expands every cell of the
    first count before it stops, in any order of ties, and none outside the second.
    """
    g = cost_to_come(cpgm_map, start, mu1, mu2, corner_cutting)
    rows, cols = np.indices(g.shape)
    h = gamma * np.hypot(rows - goal[0], cols - goal[1])
    f = g + h
    best = g[goal]
    if not math.isfinite(best):
        return 0, 0
    slack = _TOLERANCE * max(best, 1.0)
    return int(np.sum(f < best - slack)), int(np.sum(f <= best + slack))


def fewest_danger(cpgm_map: cpgm.Cpgm, start: Cell, goal: Cell, corner_cutting: bool) -> int:
    """The fewest cells in zone danger any path from ``start`` to ``goal`` has, both
    ends included; -1 when the goal cannot be reached."""
    danger = (cpgm_map.zone == Zone.DANGER).astype(np.float64)
    best = _dijkstra(cpgm_map.blocked, danger, start, 0.0, corner_cutting, float(danger[start]))
    return -1 if not math.isfinite(best[goal]) else round(float(best[goal]))


def next_to_obstacle(
    obstacles: npt.NDArray[np.bool_], cells: npt.NDArray[np.int64], corners: bool = True
) -> int:
    """Path cells with an obstacle among their 8 neighbours (``corners``) or among the 4
    that share a side with them."""
    height, width = obstacles.shape
    padded = np.zeros((height + 2, width + 2), bool)
    padded[1:-1, 1:-1] = obstacles
    count = 0
    for r, c in cells.tolist():
        window = padded[r : r + 3, c : c + 3]
        near = window.any() if corners else bool(window[1, :].any() or window[:, 1].any())
        count += bool(near)
    return count


def corner_cuts(obstacles: npt.NDArray[np.bool_], cells: npt.NDArray[np.int64]) -> int:
    """Diagonal steps of a path with an obstacle in one of the two cells they pass between."""
    steps = cells.tolist()
    count = 0
    for (r0, c0), (r1, c1) in itertools.pairwise(steps):
        if r0 != r1 and c0 != c1 and (obstacles[r0, c1] or obstacles[r1, c0]):
            count += 1
    return count
