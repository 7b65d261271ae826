"""A compiled replica of pyastar2d's search, to count what its binding does not report.

pyastar2d (``src/cpp/astar.cpp``, the 1.1 series) runs A* on a grid of float32
weights: moving onto cell ``b`` costs ``weights[b]`` whatever the direction (no
sqrt(2) on diagonals), diagonal moves may cut corners, the heuristic is the
Chebyshev distance in cells, and the open list is a ``std::priority_queue`` of
``(index, f)`` with no closed set: a node popped again is expanded again. Its
binding returns only the path.

This module replays that algorithm step for step, libstdc++'s ``push_heap`` and
``pop_heap`` included, so that ties between equal float32 priorities break the
same way. When the replica returns exactly pyastar2d's path (the suite checks
it), its counts are pyastar2d's: ``pops`` (what A* literature calls
expansions, stale entries included, since pyastar2d expands those too),
``distinct`` nodes expanded, and ``pushes``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = ["pyastar2d_counts"]


@njit(cache=True, nogil=True)
def _sift_up(
    idx: npt.NDArray[np.int32], cost: npt.NDArray[np.float32], hole: int, top: int, vi: int, vc: Any
) -> None:
    # libstdc++ __push_heap with comp(a, b) = a.cost > b.cost (a min-heap on cost).
    parent = (hole - 1) // 2
    while hole > top and cost[parent] > vc:
        idx[hole] = idx[parent]
        cost[hole] = cost[parent]
        hole = parent
        parent = (hole - 1) // 2
    idx[hole] = vi
    cost[hole] = vc


@njit(cache=True, nogil=True)
def _astar_counts(
    weights: npt.NDArray[np.float32], h: int, w: int, start: int, goal: int
) -> tuple[int, int, int, npt.NDArray[np.int64]]:
    inf = np.float32(np.inf)
    n = h * w
    costs = np.full(n, inf, np.float32)
    paths = np.full(n, -1, np.int64)
    seen = np.zeros(n, np.uint8)
    capacity = 1024
    heap_idx = np.empty(capacity, np.int32)
    heap_cost = np.empty(capacity, np.float32)
    costs[start] = np.float32(0.0)
    heap_idx[0] = start
    heap_cost[0] = np.float32(0.0)
    size = 1
    pops = distinct = pushes = 0
    nbrs = np.empty(8, np.int64)
    found = False
    while size > 0:
        cur = heap_idx[0]
        if cur == goal:
            found = True
            break
        # pop_heap: move the last entry into the hole left at the top (__adjust_heap).
        size -= 1
        vi, vc = heap_idx[size], heap_cost[size]
        hole = 0
        child = 0
        while child < (size - 1) // 2:
            child = 2 * (child + 1)
            if heap_cost[child] > heap_cost[child - 1]:
                child -= 1
            heap_idx[hole] = heap_idx[child]
            heap_cost[hole] = heap_cost[child]
            hole = child
        if (size & 1) == 0 and child == (size - 2) // 2 and size >= 2:
            child = 2 * (child + 1)
            heap_idx[hole] = heap_idx[child - 1]
            heap_cost[hole] = heap_cost[child - 1]
            hole = child - 1
        if size > 0:
            _sift_up(heap_idx, heap_cost, hole, 0, vi, vc)
        pops += 1
        if seen[cur] == 0:
            seen[cur] = 1
            distinct += 1
        row = cur // w
        col = cur % w
        nbrs[0] = cur - w - 1 if (row > 0 and col > 0) else -1
        nbrs[1] = cur - w if row > 0 else -1
        nbrs[2] = cur - w + 1 if (row > 0 and col + 1 < w) else -1
        nbrs[3] = cur - 1 if col > 0 else -1
        nbrs[4] = cur + 1 if col + 1 < w else -1
        nbrs[5] = cur + w - 1 if (row + 1 < h and col > 0) else -1
        nbrs[6] = cur + w if row + 1 < h else -1
        nbrs[7] = cur + w + 1 if (row + 1 < h and col + 1 < w) else -1
        goal_r = goal // w
        goal_c = goal % w
        for i in range(8):
            nb = nbrs[i]
            if nb < 0:
                continue
            new_cost = np.float32(costs[cur] + weights[nb])
            if new_cost < costs[nb]:
                heuristic = np.float32(max(abs(nb // w - goal_r), abs(nb % w - goal_c)))
                priority = np.float32(new_cost + heuristic)
                if size == capacity:
                    capacity *= 2
                    grown_idx = np.empty(capacity, np.int32)
                    grown_cost = np.empty(capacity, np.float32)
                    grown_idx[:size] = heap_idx[:size]
                    grown_cost[:size] = heap_cost[:size]
                    heap_idx, heap_cost = grown_idx, grown_cost
                # push: push_back, then __push_heap from the new last slot.
                _sift_up(heap_idx, heap_cost, size, 0, nb, priority)
                size += 1
                pushes += 1
                costs[nb] = new_cost
                paths[nb] = cur
    if not found:
        return pops, distinct, pushes, np.empty(0, np.int64)
    count = 1
    node = goal
    while node != start:
        node = paths[node]
        count += 1
    path = np.empty(count, np.int64)
    node = goal
    for i in range(count - 1, -1, -1):
        path[i] = node
        node = paths[node]
    return pops, distinct, pushes, path


def pyastar2d_counts(
    weights: npt.NDArray[np.float32], start: tuple[int, int], goal: tuple[int, int]
) -> tuple[int, int, int, npt.NDArray[np.int64]]:
    """``(pops, distinct, pushes, path)`` of pyastar2d's 8-connected search; path as ``(N, 2)``."""
    h, w = weights.shape
    pops, distinct, pushes, flat = _astar_counts(
        np.ascontiguousarray(weights, dtype=np.float32).reshape(-1),
        int(h),
        int(w),
        int(start[0] * w + start[1]),
        int(goal[0] * w + goal[1]),
    )
    path = np.stack(np.divmod(flat, w), axis=1).astype(np.int64)
    return int(pops), int(distinct), int(pushes), path
