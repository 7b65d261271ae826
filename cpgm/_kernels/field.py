"""Goal fields: exact costs to go to one goal over a whole CPGM, and paths that follow them.

:func:`build_field` is a reverse Dijkstra from the goal (or from several cells that
end a path: a blocked goal's nearest passable ring). It settles every cell from which
the forward search could reach the goal, with the forward search's own rules: the
same moves, corner rule and fatal-zone rule, and the same step cost. That cost
charges the cell *entered* (``mu1 * k + mu2 * P(b)`` for a step ``a -> b``), so a
cell ``v`` that steps into a settled cell ``u`` costs ``cost(u)`` plus the step's
cost *into u*: the reverse search charges ``P`` of the cell the forward path enters,
never of the cell it leaves.

Each settled cell keeps the move a forward path takes from it (toward the cell it was
settled from), so :func:`follow` walks a path in a time proportional to its length,
and sums its cost again along it, in the forward order, with the search's own step
function: the same cost a search finds for that path, to the last bit.

Ties: among ways of equal cost to the goal (within 1e-12 relative) a cell keeps the
one that turns least from it to the goal, the mirror of the forward search's
straight-on tie-break (which counts turns from the start): both are greedy, so the
two may return different paths of equal cost and turns within a few of each other.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from cpgm._kernels import readonly
from cpgm._kernels.layers import FATAL_COST
from cpgm._kernels.search import (
    _DCOL,
    _DROW,
    _KEY_DROPPED_BITS,
    _LOW32,
    _SEARCH_HEAP_FULL,
    _TIE,
    NO_DIRECTION,
    _pop,
    _sift_up,
    _step_cost,
)
from cpgm.model import STRAIGHT_MOTIONS, turned

__all__ = ["FieldArrays", "build_field", "follow"]

_UNSEEN, _OPEN, _CLOSED = 0, 1, 2


class FieldArrays:
    """What a field keeps (``costs``, ``moves``) and the work arrays of its build."""

    def __init__(self, cells: int, heap: int = 4096) -> None:
        self.costs = np.full(cells, np.inf)
        self.moves = np.full(cells, NO_DIRECTION, np.uint8)
        self.turns = np.zeros(cells, np.uint8)
        self.phase = np.zeros(cells, np.uint8)
        self.position = np.empty(cells, np.int32)
        self.heap_key = np.empty(heap, np.int64)
        self.heap_value = np.empty(heap, np.int64)
        self.heap_g = np.empty(heap, np.float64)


@njit(cache=True, nogil=True)
def _reverse_dijkstra(  # the arrays of FieldArrays, and the forward search's rules
    costs: npt.NDArray[np.float32],
    padded_width: int,
    sources: npt.NDArray[np.int64],
    mu1: float,
    mu2: float,
    motions: int,
    corner_cutting: bool,
    escape: bool,
    fatal_step_cost: float,
    field: npt.NDArray[np.float64],
    moves: npt.NDArray[np.uint8],
    turns: npt.NDArray[np.uint8],
    phase: npt.NDArray[np.uint8],
    position: npt.NDArray[np.int32],
    heap_key: npt.NDArray[np.int64],
    heap_value: npt.NDArray[np.int64],
    heap_g: npt.NDArray[np.float64],
    run: npt.NDArray[np.int64],
) -> int:
    """Settle every cell that reaches ``sources``; ``run`` carries ``(size, settled)``
    across calls (the caller grows the heap on ``_SEARCH_HEAP_FULL`` and calls again)."""
    u = np.uint64
    w = padded_width
    offsets = _DROW * w + _DCOL
    capacity = heap_key.shape[0]
    size, settled = run[0], run[1]
    if size == 0 and settled == 0:
        for source in sources:
            if phase[u(source)] != _UNSEEN:
                continue
            phase[u(source)] = _OPEN
            moves[u(source)] = NO_DIRECTION
            turns[u(source)] = 0
            _sift_up(heap_key, heap_value, heap_g, position, size, 0, int(source), 0.0)
            size += 1
    status = 0
    while size > 0:
        if size + 8 > capacity:
            status = _SEARCH_HEAP_FULL
            break
        node = heap_value[0] & _LOW32
        d_node = heap_g[0]
        size -= 1
        if size > 0:
            _pop(heap_key, heap_value, heap_g, position, size)
        phase[u(node)] = _CLOSED
        field[u(node)] = d_node
        settled += 1
        p_node = costs[u(node)]
        onward = moves[u(node)]
        for k in range(motions):
            # A forward step along move k from v enters node.
            v = node - offsets[k]
            p_v = costs[u(v)]
            if p_v == np.inf or phase[u(v)] == _CLOSED:
                continue
            leaving = p_v > 1.0  # v is fatal: only a start leaving the zone steps from it
            if leaving and not escape:
                continue
            if p_node > 1.0 and not leaving:
                continue  # from a passable cell the search never enters a fatal one
            if k >= STRAIGHT_MOTIONS and not corner_cutting:
                limit = FATAL_COST if leaving else 1.0
                if costs[u(v + _DROW[k] * w)] > limit or costs[u(v + _DCOL[k])] > limit:
                    continue  # the forward corner rule, from v
            d_new = _step_cost(d_node, k, p_node, mu1, mu2, fatal_step_cost)
            turns_new = int(turns[u(node)])
            if onward != NO_DIRECTION and turned(_DROW[k], _DCOL[k], _DROW[onward], _DCOL[onward]):
                turns_new = min(turns_new + 1, 255)
            if phase[u(v)] == _OPEN:
                i = int(position[u(v)])
                d_old = heap_g[u(i)]
                if d_new >= d_old * (1.0 - _TIE):
                    # Equal cost: keep the way that turns less on its way to the goal.
                    if d_new <= d_old * (1.0 + _TIE) and turns_new < turns[u(v)]:
                        moves[u(v)] = k
                        turns[u(v)] = turns_new
                    continue
            else:
                phase[u(v)] = _OPEN
                i = size
                size += 1
            moves[u(v)] = k
            turns[u(v)] = turns_new
            key = np.float64(d_new).view(np.int64) >> _KEY_DROPPED_BITS
            value = (np.int64(np.float32(d_new).view(np.int32)) << 32) | v
            _sift_up(heap_key, heap_value, heap_g, position, i, key, value, d_new)
    run[0], run[1] = size, settled
    return status


def build_field(
    costs: npt.NDArray[np.float32],
    padded_width: int,
    sources: npt.NDArray[np.int64],
    *,
    mu1: float,
    mu2: float,
    motions: int,
    corner_cutting: bool,
    escape: bool,
    fatal_step_cost: float,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.uint8], int]:
    """``(costs to go, moves, cells settled)`` over the flat padded ``costs``, to any of the
    padded cells ``sources``: see the module docstring. ``escape``: fatal cells get their
    costs too, as starts leaving the fatal zone (each step into one at
    ``fatal_step_cost`` extra)."""
    arrays = FieldArrays(costs.size)
    run = np.zeros(2, np.int64)
    costs = readonly(np.ascontiguousarray(costs, np.float32))
    sources = np.ascontiguousarray(sources, np.int64)
    while True:
        status = _reverse_dijkstra(
            costs, int(padded_width), sources, float(mu1), float(mu2), int(motions),
            bool(corner_cutting), bool(escape), float(fatal_step_cost), arrays.costs,
            arrays.moves, arrays.turns, arrays.phase, arrays.position, arrays.heap_key,
            arrays.heap_value, arrays.heap_g, run,
        )  # fmt: skip
        if status != _SEARCH_HEAP_FULL:
            break
        for name in ("heap_key", "heap_value", "heap_g"):
            old = getattr(arrays, name)
            setattr(arrays, name, np.concatenate([old, np.empty_like(old)]))
    return arrays.costs, arrays.moves, int(run[1])


@njit(cache=True, nogil=True)
def _follow(
    moves: npt.NDArray[np.uint8],
    costs: npt.NDArray[np.float32],
    padded_width: int,
    start: int,
    mu1: float,
    mu2: float,
    fatal_step_cost: float,
) -> tuple[npt.NDArray[np.int64], float]:
    offsets = _DROW * padded_width + _DCOL
    count = 1
    node = start
    while moves[node] != NO_DIRECTION and count <= moves.shape[0]:
        node += offsets[moves[node]]
        count += 1
    path = np.empty(count, np.int64)
    path[0] = node = start
    g = 0.0
    for i in range(1, count):
        k = moves[node]
        node += offsets[k]
        path[i] = node
        g = _step_cost(g, k, costs[node], mu1, mu2, fatal_step_cost)
    return path, g


def follow(
    moves: npt.NDArray[np.uint8],
    costs: npt.NDArray[np.float32],
    padded_width: int,
    start: int,
    *,
    mu1: float,
    mu2: float,
    fatal_step_cost: float,
) -> tuple[npt.NDArray[np.int64], float]:
    """The padded cells of the field's path from ``start`` to where it ends, and its cost
    (summed forward along it with the search's step function)."""
    path, cost = _follow(
        moves, costs, int(padded_width), int(start), float(mu1), float(mu2),
        float(fatal_step_cost),
    )  # fmt: skip
    return path, float(cost)
