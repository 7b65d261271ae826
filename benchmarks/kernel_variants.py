"""The round-1 search kernel, kept to time today's against it in the same process.

:func:`round1_search` runs ``_astar`` exactly as commit 09246e2 had it
(``cpgm/_kernels.py`` there): the indexed heap with decrease-key and Floyd's pop,
the euclidean or octile heuristic weighted by ``gamma``, no corner cutting, the
goal as one cell, a parent array of int32 and int32 stamps. Round 2 added turn
counting, corner cutting, leaving the fatal zone, the model and landmark
heuristics and cancel checks to that loop, paid on every expansion, and the
search became 1.45-1.6x slower with the same expansions; a benchmark that timed
this copy beside the core would have caught it, so the suite now does
(:mod:`benchmarks.speed`).

Two changes, neither in the loop: round 1 marked fatal cells ``inf`` in its
search costs, today's layers give them :data:`FATAL_COST` (a start may leave
them), so :func:`round1_costs` turns them back into ``inf``; and this copy takes
no deadline (its test of ``deadline[0]`` stays, as round 1 had it, but it never
reads the clock).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from numba import njit

import cpgm

__all__ = ["Round1Workspace", "round1_costs", "round1_search"]

SEARCH_FOUND = 0
SEARCH_NO_PATH = 1
SEARCH_TIMEOUT = 2
SEARCH_EXPANSION_LIMIT = 3
SEARCH_HEAP_FULL = 4
SEARCH_CANCELLED = 5
_KEY_DROPPED_BITS = 16
_CLOCK_EVERY = 4096


@njit(cache=True, nogil=True, inline="always")
def _sift_up(
    heap_key: npt.NDArray[np.int64],
    heap_value: npt.NDArray[np.int64],
    position: npt.NDArray[np.int32],
    i: int,
    key: int | np.int64,
    value: int | np.int64,
) -> None:
    u = np.uint64
    low32 = np.int64(0xFFFFFFFF)
    while i > 0:
        up = (i - 1) >> 1
        if heap_key[u(up)] < key or (heap_key[u(up)] == key and heap_value[u(up)] >= value):
            break
        heap_key[u(i)] = heap_key[u(up)]
        moved = heap_value[u(up)]
        heap_value[u(i)] = moved
        position[u(moved & low32)] = i
        i = up
    heap_key[u(i)] = key
    heap_value[u(i)] = value
    position[u(value & low32)] = i


@njit(cache=True, nogil=True)
def _astar(
    search: npt.NDArray[np.float32],
    padded_width: int,
    start: int,
    goal: int,
    mu1: float,
    mu2: float,
    gamma: float,
    octile: bool,
    diagonal: bool,
    max_expansions: int,
    deadline: npt.NDArray[np.int64],
    g: npt.NDArray[np.float64],
    parent: npt.NDArray[np.int32],
    stamp: npt.NDArray[np.int32],
    position: npt.NDArray[np.int32],
    generation: int,
    heap_key: npt.NDArray[np.int64],
    heap_value: npt.NDArray[np.int64],
    size: int,
    expanded: int,
) -> tuple[int, int, int]:
    u = np.uint64
    sqrt2 = math.sqrt(2.0)
    w = padded_width
    delta_r = np.array([-1, 1, 0, 0, -1, -1, 1, 1], np.int64)
    delta_c = np.array([0, 0, -1, 1, -1, 1, -1, 1], np.int64)
    offsets = delta_r * w + delta_c
    moves = 8 if diagonal else 4
    straight_cost = mu1
    diagonal_cost = mu1 * sqrt2
    low32 = np.int64(0xFFFFFFFF)
    opened = generation
    closed = generation + 1
    goal_r = goal // w
    goal_c = goal - goal_r * w
    capacity = heap_key.shape[0]

    if size == 0 and expanded == 0:
        g[u(start)] = 0.0
        parent[u(start)] = -1
        stamp[u(start)] = opened
        heap_key[0] = 0
        heap_value[0] = start
        position[u(start)] = 0
        size = 1

    while size > 0:
        if size + 8 > capacity:
            return SEARCH_HEAP_FULL, expanded, size
        node = heap_value[0] & low32
        size -= 1
        if size > 0:
            i = 0
            child = 1
            while child < size:
                right = child + 1
                if right < size:
                    kc = heap_key[u(child)]
                    kr = heap_key[u(right)]
                    child += int(
                        (kr < kc) | ((kr == kc) & (heap_value[u(right)] > heap_value[u(child)]))
                    )
                heap_key[u(i)] = heap_key[u(child)]
                moved = heap_value[u(child)]
                heap_value[u(i)] = moved
                position[u(moved & low32)] = i
                i = child
                child = 2 * i + 1
            _sift_up(heap_key, heap_value, position, i, heap_key[u(size)], heap_value[u(size)])

        stamp[u(node)] = closed
        expanded += 1
        if node == goal:
            return SEARCH_FOUND, expanded, size
        if max_expansions > 0 and expanded >= max_expansions:
            return SEARCH_EXPANSION_LIMIT, expanded, size
        if (expanded & (_CLOCK_EVERY - 1)) == 0 and deadline[0] != 0:
            if deadline[0] < 0:
                return SEARCH_CANCELLED, expanded, size
            return SEARCH_TIMEOUT, expanded, size  # (round 1 read the clock here)

        g_node = g[u(node)]
        node_r = node // w
        node_c = node - node_r * w
        for k in range(moves):
            nb = node + offsets[k]
            p = search[u(nb)]
            if p == np.inf:
                continue
            is_diagonal = k >= 4
            if is_diagonal and (
                search[u(node + delta_r[k] * w)] == np.inf or search[u(node + delta_c[k])] == np.inf
            ):
                continue  # no corner cutting
            s = stamp[u(nb)]
            if s == closed:
                continue
            g_new = g_node + (diagonal_cost if is_diagonal else straight_cost) + mu2 * p
            if s == opened:
                if g_new >= g[u(nb)]:
                    continue
                i = int(position[u(nb)])  # decrease-key: sift up from where it is
            else:
                i = size
                size += 1
            g[u(nb)] = g_new
            parent[u(nb)] = node
            stamp[u(nb)] = opened
            dr = abs(node_r + delta_r[k] - goal_r)
            dc = abs(node_c + delta_c[k] - goal_c)
            if octile:
                h = gamma * (max(dr, dc) + (sqrt2 - 1.0) * min(dr, dc))
            else:
                h = gamma * math.sqrt(dr * dr + dc * dc)
            key = np.float64(g_new + h).view(np.int64) >> _KEY_DROPPED_BITS
            value = (np.int64(np.float32(g_new).view(np.int32)) << 32) | nb
            _sift_up(heap_key, heap_value, position, i, key, value)
    return SEARCH_NO_PATH, expanded, size


@njit(cache=True, nogil=True)
def _trace_path(parent: npt.NDArray[np.int32], goal: int) -> npt.NDArray[np.int64]:
    count = 0
    node = goal
    while node != -1:
        count += 1
        node = parent[node]
    path = np.empty(count, np.int64)
    node = goal
    for i in range(count - 1, -1, -1):
        path[i] = node
        node = parent[node]
    return path


def round1_costs(cpgm_map: cpgm.Cpgm) -> npt.NDArray[np.float32]:
    """``cpgm_map``'s flat padded search costs as round 1 had them: ``inf`` where not passable."""
    costs = cpgm_map.search_costs.reshape(-1)
    out = np.where(costs > 1.0, np.float32(np.inf), costs).astype(np.float32)
    out.setflags(write=False)
    return out


@dataclass
class Round1Workspace:
    """Round 1's per-cell arrays, reused between calls (generation stamps)."""

    cells: int
    g: npt.NDArray[np.float64] = field(init=False)
    parent: npt.NDArray[np.int32] = field(init=False)
    stamp: npt.NDArray[np.int32] = field(init=False)
    position: npt.NDArray[np.int32] = field(init=False)
    heap_key: npt.NDArray[np.int64] = field(init=False)
    heap_value: npt.NDArray[np.int64] = field(init=False)
    generation: int = 1

    def __post_init__(self) -> None:
        self.g = np.empty(self.cells, np.float64)
        self.parent = np.empty(self.cells, np.int32)
        self.stamp = np.zeros(self.cells, np.int32)
        self.position = np.empty(self.cells, np.int32)
        self.heap_key = np.empty(4096, np.int64)
        self.heap_value = np.empty(4096, np.int64)


def round1_search(
    costs: npt.NDArray[np.float32],
    padded_width: int,
    start: tuple[int, int],
    goal: tuple[int, int],
    workspace: Round1Workspace,
    *,
    mu1: float = 0.3,
    mu2: float = 0.7,
    gamma: float | None = None,
    octile: bool = True,
) -> tuple[float, int, npt.NDArray[np.int64]]:
    """``(cost, expanded, padded path)`` of round 1's search from cell ``start`` to ``goal``.

    ``costs`` from :func:`round1_costs`; cells are ``(row, col)`` of the unpadded map.
    """
    w = int(padded_width)
    begin = (start[0] + 1) * w + start[1] + 1
    end = (goal[0] + 1) * w + goal[1] + 1
    generation = workspace.generation
    workspace.generation += 2
    deadline = np.zeros(1, np.int64)
    size = expanded = 0
    while True:
        status, expanded, size = _astar(
            costs, w, begin, end, float(mu1), float(mu2), float(mu1 if gamma is None else gamma),
            bool(octile), True, 0, deadline, workspace.g, workspace.parent, workspace.stamp,
            workspace.position, generation, workspace.heap_key, workspace.heap_value, size,
            expanded,
        )  # fmt: skip
        if status != SEARCH_HEAP_FULL:
            break
        workspace.heap_key = np.concatenate([workspace.heap_key, workspace.heap_key])
        workspace.heap_value = np.concatenate([workspace.heap_value, workspace.heap_value])
    if status != SEARCH_FOUND:
        raise RuntimeError(f"round 1's search found no path (status {status})")
    return float(workspace.g[end]), int(expanded), _trace_path(workspace.parent, end)
