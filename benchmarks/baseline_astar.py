"""The "traditional" Python baseline: a plain heapq A* of exactly the CPGM cost model.

Moving from cell ``a`` to its neighbour ``b`` costs ``mu1 * k + mu2 * P(b)``
(``k`` = 1 straight, sqrt(2) diagonal), 8-connected, a diagonal step only when
both orthogonal cells it passes are passable (no corner cutting); heuristic
``gamma * dist`` in cells, euclidean or octile. This is what one writes in
plain Python with the standard library: dicts for ``g`` and the parents, a
closed set, lazy deletion of stale heap entries. It reads the probabilities as
a list of Python floats, prepared once per map outside the timed call.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["PythonGrid", "astar"]

SQRT2 = math.sqrt(2.0)
_MOVES = (
    (-1, 0, 1.0),
    (1, 0, 1.0),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (-1, -1, SQRT2),
    (-1, 1, SQRT2),
    (1, -1, SQRT2),
    (1, 1, SQRT2),
)


@dataclass(frozen=True)
class PythonGrid:
    """A CPGM as plain Python data: probability per cell, ``None`` where not passable."""

    height: int
    width: int
    cost: Sequence[float | None]
    """Row-major ``P(cell)``, or ``None`` for zones fatal and obstacle."""

    @classmethod
    def from_layers(
        cls, probability: npt.NDArray[np.float32], passable: npt.NDArray[np.bool_]
    ) -> PythonGrid:
        height, width = probability.shape
        values = probability.astype(np.float64).reshape(-1).tolist()
        flags = passable.reshape(-1).tolist()
        cost = [v if ok else None for v, ok in zip(values, flags, strict=True)]
        return cls(height, width, cost)


def astar(
    grid: PythonGrid,
    start: tuple[int, int],
    goal: tuple[int, int],
    mu1: float,
    mu2: float,
    gamma: float,
    heuristic: str = "euclidean",
) -> tuple[float, list[tuple[int, int]], int]:
    """Return ``(cost, cells from start to goal, expansions)``; raise ``ValueError`` if no path."""
    height, width, cost = grid.height, grid.width, grid.cost
    goal_r, goal_c = goal
    octile = heuristic == "octile"

    def h(r: int, c: int) -> float:
        dr, dc = abs(r - goal_r), abs(c - goal_c)
        if octile:
            return gamma * (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc))
        return gamma * math.sqrt(dr * dr + dc * dc)

    def passable(r: int, c: int) -> bool:
        return 0 <= r < height and 0 <= c < width and cost[r * width + c] is not None

    g: dict[tuple[int, int], float] = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    closed: set[tuple[int, int]] = set()
    # (f, -g, cell): on equal f the deeper node first, as the compiled search does.
    heap: list[tuple[float, float, tuple[int, int]]] = [(h(*start), 0.0, start)]
    expanded = 0
    while heap:
        _, _, node = heapq.heappop(heap)
        if node in closed:
            continue
        closed.add(node)
        expanded += 1
        if node == goal:
            path = []
            cell: tuple[int, int] | None = node
            while cell is not None:
                path.append(cell)
                cell = parent[cell]
            path.reverse()
            return g[node], path, expanded
        r, c = node
        g_node = g[node]
        for dr, dc, length in _MOVES:
            nr, nc = r + dr, c + dc
            if not passable(nr, nc):
                continue
            if dr and dc and not (passable(r + dr, c) and passable(r, c + dc)):
                continue  # no corner cutting
            neighbour = (nr, nc)
            if neighbour in closed:
                continue
            p = cost[nr * width + nc]
            assert p is not None
            g_new = g_node + mu1 * length + mu2 * p
            if g_new < g.get(neighbour, math.inf):
                g[neighbour] = g_new
                parent[neighbour] = node
                heapq.heappush(heap, (g_new + h(nr, nc), -g_new, neighbour))
    raise ValueError(f"no path from {start} to {goal}")
