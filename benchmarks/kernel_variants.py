"""Profiling aid: the open list the core had before, with counters.

``astar_lazy`` is the search of ``cpgm._kernels._astar`` as it was before the
indexed heap (commit "A*: indexed heap with decrease-key and Floyd's pop"):
the same cost model, move order and tie-break (keys are the bits of f with the
low ``KEY_DROPPED_BITS`` mantissa bits dropped, equal keys go deeper g first),
but a lazy-deletion heap, where a node whose g improves is pushed again and its
stale entries are skipped when popped. It counts heap pushes, pops and stale
pops, so that the suite can show what the indexed heap saves, measured against
it in the same run.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = ["Workspace", "astar_lazy"]

_HEAP_FULL = 4
KEY_DROPPED_BITS = 16
"""As ``cpgm._kernels._KEY_DROPPED_BITS``: the suite checks expansions match the core's."""


@njit(cache=True, nogil=True)
def _lazy(
    search: npt.NDArray[np.float32],
    w: int,
    start: int,
    goal: int,
    mu1: float,
    mu2: float,
    gamma: float,
    octile: bool,
    g: npt.NDArray[np.float64],
    parent: npt.NDArray[np.int32],
    stamp: npt.NDArray[np.int32],
    generation: int,
    heap_key: npt.NDArray[np.int64],
    heap_value: npt.NDArray[np.int64],
    size: int,
    counters: npt.NDArray[np.int64],
) -> tuple[int, int]:
    """Counters: ``[expanded, pushes, pops, stale pops]``. Returns ``(status, size)``."""
    u = np.uint64
    sqrt2 = math.sqrt(2.0)
    delta_r = np.array([-1, 1, 0, 0, -1, -1, 1, 1], np.int64)
    delta_c = np.array([0, 0, -1, 1, -1, 1, -1, 1], np.int64)
    offsets = delta_r * w + delta_c
    low32 = np.int64(0xFFFFFFFF)
    opened = generation
    closed = generation + 1
    goal_r = goal // w
    goal_c = goal - goal_r * w
    capacity = heap_key.shape[0]
    if size == 0 and counters[0] == 0 and counters[2] == 0:
        g[u(start)] = 0.0
        parent[u(start)] = -1
        stamp[u(start)] = opened
        heap_key[0] = 0
        heap_value[0] = start
        size = 1
        counters[1] += 1
    while size > 0:
        if size + 8 > capacity:
            return _HEAP_FULL, size
        node = heap_value[0] & low32
        counters[2] += 1
        size -= 1
        if size > 0:
            key = heap_key[u(size)]
            value = heap_value[u(size)]
            i = 0
            while True:
                child = 2 * i + 1
                if child >= size:
                    break
                right = child + 1
                if right < size and (
                    heap_key[u(right)] < heap_key[u(child)]
                    or (
                        heap_key[u(right)] == heap_key[u(child)]
                        and heap_value[u(right)] > heap_value[u(child)]
                    )
                ):
                    child = right
                if heap_key[u(child)] < key or (
                    heap_key[u(child)] == key and heap_value[u(child)] > value
                ):
                    heap_key[u(i)] = heap_key[u(child)]
                    heap_value[u(i)] = heap_value[u(child)]
                    i = child
                else:
                    break
            heap_key[u(i)] = key
            heap_value[u(i)] = value
        if stamp[u(node)] == closed:
            counters[3] += 1
            continue
        stamp[u(node)] = closed
        counters[0] += 1
        if node == goal:
            return 0, size
        g_node = g[u(node)]
        node_r = node // w
        node_c = node - node_r * w
        for k in range(8):
            nb = node + offsets[k]
            p = search[u(nb)]
            if p == np.inf:
                continue
            is_diagonal = k >= 4
            if is_diagonal and (
                search[u(node + delta_r[k] * w)] == np.inf or search[u(node + delta_c[k])] == np.inf
            ):
                continue
            s = stamp[u(nb)]
            if s == closed:
                continue
            g_new = g_node + (mu1 * sqrt2 if is_diagonal else mu1) + mu2 * p
            if s == opened and g_new >= g[u(nb)]:
                continue
            g[u(nb)] = g_new
            parent[u(nb)] = node
            stamp[u(nb)] = opened
            dr = abs(node_r + delta_r[k] - goal_r)
            dc = abs(node_c + delta_c[k] - goal_c)
            if octile:
                h = gamma * (max(dr, dc) + (sqrt2 - 1.0) * min(dr, dc))
            else:
                h = gamma * math.sqrt(dr * dr + dc * dc)
            key = np.float64(g_new + h).view(np.int64) >> KEY_DROPPED_BITS
            value = (np.int64(np.float32(g_new).view(np.int32)) << 32) | nb
            i = size
            size += 1
            counters[1] += 1
            while i > 0:
                up = (i - 1) >> 1
                if heap_key[u(up)] < key or (heap_key[u(up)] == key and heap_value[u(up)] >= value):
                    break
                heap_key[u(i)] = heap_key[u(up)]
                heap_value[u(i)] = heap_value[u(up)]
                i = up
            heap_key[u(i)] = key
            heap_value[u(i)] = value
    return 1, size


class Workspace:
    """Per-cell arrays of the counting copy, reused between calls (generation stamps)."""

    def __init__(self, cells: int) -> None:
        self.g = np.empty(cells, np.float64)
        self.parent = np.empty(cells, np.int32)
        self.stamp = np.zeros(cells, np.int32)
        self.heap_key = np.empty(cells + 8, np.int64)
        self.heap_value = np.empty(cells + 8, np.int64)
        self.generation = 1

    def next_generation(self) -> int:
        generation = self.generation
        self.generation += 2
        return generation


def astar_lazy(
    search: npt.NDArray[np.float32],
    padded_width: int,
    start: int,
    goal: int,
    gamma: float,
    octile: bool,
    ws: Workspace,
    mu1: float = 0.3,
    mu2: float = 0.7,
) -> tuple[float, npt.NDArray[np.int64]]:
    """``(cost, [expanded, pushes, pops, stale pops])`` of the core's algorithm."""
    counters = np.zeros(4, np.int64)
    generation = ws.next_generation()
    size = 0
    while True:
        status, size = _lazy(
            search, padded_width, start, goal, mu1, mu2, gamma, octile, ws.g, ws.parent,
            ws.stamp, generation, ws.heap_key, ws.heap_value, size, counters,
        )  # fmt: skip
        if status != _HEAP_FULL:
            break
        ws.heap_key = np.concatenate([ws.heap_key, np.empty_like(ws.heap_key)])
        ws.heap_value = np.concatenate([ws.heap_value, np.empty_like(ws.heap_value)])
    if status != 0:
        raise RuntimeError("no path")
    return float(ws.g[goal]), counters
