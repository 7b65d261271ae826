"""The A* search over a CPGM's padded search costs, one compiled kernel per feature set.

The kernel's interface is three named tuples, each written once here:
:class:`SearchGrid` (the costs and, optionally, landmark tables),
:class:`SearchQuery` (what is asked, in the kernel's types) and
:class:`SearchArrays` (the per-cell state, the open list, and the control
words another thread may write). :func:`run_search` is the one entry point.

Search costs hold, per padded cell, the collision probability ``P`` of a
passable cell (``0 <= P <= 1``), :data:`~cpgm._kernels.layers.FATAL_COST` for
a cell of zone fatal, and ``inf`` for an obstacle or the border.

A request pays only for what it uses: the heuristic, the straight-on
tie-break and the per-cell costs (for cost tables and reopening) are
compile-time constants of the kernel (:func:`kernel_for`), so a kernel holds
no branch, load or store of a feature it was not compiled with; the cheap
options (corner cutting, leaving the fatal zone, the goal's kind, tracking
the cell nearest the goal) are runtime flags whose test is one predictable
branch. The clock, the cancel flag and the expansion limit are looked at on
one counter compare per expansion.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from cpgm._kernels import readonly
from cpgm._kernels.clock import monotonic_ns
from cpgm._kernels.layers import FATAL_COST
from cpgm.model import MOTIONS, STRAIGHT_MOTIONS, Heuristic, turned

__all__ = [
    "CONTROL_CANCELLED",
    "CONTROL_DEADLINE",
    "DIJKSTRA",
    "END_AT_GOAL",
    "END_NEAR_GOAL",
    "END_NEVER",
    "NO_DIRECTION",
    "SEARCH_CANCELLED",
    "SEARCH_EXPANSION_LIMIT",
    "SEARCH_FOUND",
    "SEARCH_NO_PATH",
    "SEARCH_TIMEOUT",
    "STAMP_LIMIT",
    "STAMP_SHIFT",
    "SearchArrays",
    "SearchGrid",
    "SearchQuery",
    "heuristic_at",
    "kernel_for",
    "kernel_keys",
    "nearest_reached",
    "path_cost",
    "run_search",
    "trace",
    "trace_cost",
]

SEARCH_FOUND = 0
SEARCH_NO_PATH = 1
SEARCH_TIMEOUT = 2
SEARCH_EXPANSION_LIMIT = 3
SEARCH_CANCELLED = 4
_SEARCH_HEAP_FULL = 5

CONTROL_DEADLINE = 0
"""``control[CONTROL_DEADLINE]``: a ``monotonic_ns`` deadline, or 0 for none."""
CONTROL_CANCELLED = 1
"""``control[CONTROL_CANCELLED]``: non-zero once another thread cancelled the search."""

END_AT_GOAL = 0
""":attr:`SearchQuery.ends`: the search ends when it expands ``goal``."""
END_NEAR_GOAL = 1
"""The search ends at the first passable cell it expands within ``sqrt(goal_d2)`` cells
of ``goal`` (a blocked goal: its nearest passable cells)."""
END_NEVER = 2
"""The search runs until no open cell is left: every reachable cell is closed."""
_ENDS = (END_AT_GOAL, END_NEAR_GOAL, END_NEVER)

DIJKSTRA = -1
""":attr:`SearchQuery.heuristic` of a search without heuristic (every bound is 0)."""

NO_DIRECTION = 8
"""``direction`` of the start: it has no parent."""

_EUCLIDEAN = int(Heuristic.EUCLIDEAN)
_OCTILE = int(Heuristic.OCTILE)
_MODEL = int(Heuristic.MODEL)
_LANDMARKS = int(Heuristic.LANDMARKS)
_HEURISTICS: dict[int, str] = {DIJKSTRA: "dijkstra", **{int(h): h.label for h in Heuristic}}
"""Every heuristic code a kernel is compiled for (see :func:`_estimate`)."""

_DROW = np.array([motion[0] for motion in MOTIONS], np.int64)
_DCOL = np.array([motion[1] for motion in MOTIONS], np.int64)
_LENGTH = np.array([motion[2] for motion in MOTIONS], np.float64)
_SQRT2_MINUS_1 = math.sqrt(2.0) - 1.0
_TURN = np.array(
    [
        [0 if before == NO_DIRECTION else int(turned.py_func(*MOTIONS[before][:2], *MOTIONS[k][:2]))
         for k in range(len(MOTIONS))]
        for before in range(NO_DIRECTION + 1)
    ],
    np.int64,
).reshape(-1)  # fmt: skip
"""``_TURN[before * 8 + k]``: 1 when move ``k`` after move ``before`` is a turn."""
_SIDES = np.array(
    [0] * STRAIGHT_MOTIONS
    + [
        (1 << MOTIONS.index((dr, 0, 1.0))) | (1 << MOTIONS.index((0, dc, 1.0)))
        for dr, dc, _length in MOTIONS[STRAIGHT_MOTIONS:]
    ],
    np.int64,
)
"""``_SIDES[k]``: bits of the two straight moves beside diagonal move ``k``."""

# Per-cell state, one int32 a cell: the stamp of the search that saw it last
# (bits 16-30: ``generation`` open, ``generation + 1`` closed, older: unseen),
# the turns of its way (bits 8-15, saturating at 255) and the row of MOTIONS of
# the step that reached it (bits 0-7).
STAMP_SHIFT = 16
_LOW16 = 0xFFFF
STAMP_LIMIT = (1 << 15) - 1
"""Stamps are below this: a workspace clears its state before a generation reaches it."""

# Heap keys are the bits of f >= 0 (ordered like f) with this many low mantissa
# bits dropped: f values within ~1.5e-11 relative share a key, so rounding noise
# in g (sums of sqrt(2) steps in different orders) does not defeat the
# tie-break; the ordering error it allows is far below any tolerance on costs.
_KEY_DROPPED_BITS = 16
# Two costs this close (relative) are equal: sums of the same steps in another order.
_TIE = 1e-12
# The clock and the cancel flag are read once per this many expansions (a power of two).
_CONTROL_EVERY = 4096
# float32 landmark tables round each distance by half an ulp (2^-24 relative);
# a bound subtracts twice that of both values it compares, so it never overestimates.
_TABLE_MARGIN = 2.0**-23
_LOW32 = 0xFFFFFFFF
_NO_KEY = np.iinfo(np.int64).max  # above every heap key (keys are f's bits >> 16)


class SearchGrid(NamedTuple):
    """What the search runs on, as flat padded arrays."""

    costs: npt.NDArray[np.float32]
    landmarks: npt.NDArray[np.float32]
    """``(cells, L)`` cost-to-go tables (``inf`` where unreachable); ``(1, 0)`` for none.

    Cell-major, so that the ``L`` values a node's bound reads share a cache line."""


class SearchQuery(NamedTuple):
    """One search, in the kernel's types. Cells are flat indices into the padded grid."""

    padded_width: int
    start: int
    goal: int
    """The cell the heuristic aims at (and, with :data:`END_AT_GOAL`, where the search ends)."""
    ends: int
    """:data:`END_AT_GOAL`, :data:`END_NEAR_GOAL` or :data:`END_NEVER`."""
    goal_d2: int
    """With :data:`END_NEAR_GOAL`: the squared radius [cells^2] of the cells that end it."""
    h_offset: float
    """Subtracted from the heuristic (never below 0), so that it bounds the cost to any
    cell ending the search, not only to ``goal``."""
    mu1: float
    mu2: float
    gamma: float
    heuristic: int
    """A :class:`~cpgm.model.Heuristic` code, or :data:`DIJKSTRA`."""
    p_min: float
    """The least probability of a passable cell, for the model heuristic."""
    motions: int
    """Use the first ``motions`` rows of :data:`~cpgm.model.MOTIONS` (4 or 8)."""
    corner_cutting: bool
    """A diagonal step may pass between two blocked orthogonal cells."""
    escape: bool
    """The start may step through fatal cells (never obstacles) until it leaves them."""
    fatal_step_cost: float
    """Extra cost of each step into a fatal cell (with ``escape``)."""
    prefer_straight: bool
    """Among ways to a cell of equal cost, keep the one that has turned less."""
    keep_costs: bool
    """Keep every closed cell's cost in :attr:`SearchArrays.g` (cost tables, reopening)."""
    reopen: bool
    """Expand a closed cell again when a cheaper way to it turns up (inconsistent
    heuristics); needs ``keep_costs``."""
    track_nearest: bool
    """Track the expanded cell nearest ``goal``: where a partial path ends."""
    max_expansions: int
    """0: no limit."""


class SearchArrays(NamedTuple):
    """The search's work arrays; per-cell ones have one entry per padded cell.

    ``state[i]`` packs a stamp, the turns and the direction of cell ``i``: see
    ``STAMP_SHIFT``. A stamp equal to the search's ``generation`` marks the cell
    open (its heap ``position`` valid) and ``generation + 1`` closed; older stamps
    mean unseen, so the per-cell arrays are never cleared between searches. The
    direction is the row of :data:`~cpgm.model.MOTIONS` of the step that reached the
    cell (:data:`NO_DIRECTION` for the start); the turns of that way break ties
    between ways of equal cost. An open cell's cost lives in its heap entry
    (``heap_g``); ``g`` holds every cell's cost only for searches that keep them
    (``SearchQuery.keep_costs``), and is empty until one runs.
    """

    state: npt.NDArray[np.int32]
    position: npt.NDArray[np.int32]
    g: npt.NDArray[np.float64]
    heap_key: npt.NDArray[np.int64]
    heap_value: npt.NDArray[np.int64]
    heap_g: npt.NDArray[np.float64]
    control: npt.NDArray[np.int64]
    """See :data:`CONTROL_DEADLINE` and :data:`CONTROL_CANCELLED`."""

    @classmethod
    def allocate(cls, cells: int, heap: int, control: npt.NDArray[np.int64]) -> SearchArrays:
        """Arrays for ``cells`` padded cells, every one unseen, and a ``heap``-entry open list.

        Pages are touched only where a search goes (``zeros`` maps them lazily)."""
        return cls(
            state=np.zeros(cells, np.int32),
            position=np.empty(cells, np.int32),
            g=np.empty(0, np.float64),
            heap_key=np.empty(heap, np.int64),
            heap_value=np.empty(heap, np.int64),
            heap_g=np.empty(heap, np.float64),
            control=control,
        )

    @property
    def cells(self) -> int:
        return int(self.state.shape[0])

    @property
    def nbytes(self) -> int:
        return sum(int(array.nbytes) for array in self)


# ------------------------------------------------------------------- heap
# The open list is a 4-ary heap: entry i's children are 4i + 1 .. 4i + 4.
@njit(cache=True, nogil=True, inline="always")
def _sift_up(
    heap_key: npt.NDArray[np.int64],
    heap_value: npt.NDArray[np.int64],
    heap_g: npt.NDArray[np.float64],
    position: npt.NDArray[np.int32],
    i: int,
    key: int | np.int64,
    value: int | np.int64,
    g: float,
) -> None:
    """Put ``(key, value, g)`` at slot ``i`` or above, keeping ``position`` up to date."""
    u = np.uint64
    while i > 0:
        up = (i - 1) >> 2
        if heap_key[u(up)] < key or (heap_key[u(up)] == key and heap_value[u(up)] >= value):
            break
        heap_key[u(i)] = heap_key[u(up)]
        moved = heap_value[u(up)]
        heap_value[u(i)] = moved
        heap_g[u(i)] = heap_g[u(up)]
        position[u(moved & _LOW32)] = i
        i = up
    heap_key[u(i)] = key
    heap_value[u(i)] = value
    heap_g[u(i)] = g
    position[u(value & _LOW32)] = i


@njit(cache=True, nogil=True, inline="always")
def _pop(
    heap_key: npt.NDArray[np.int64],
    heap_value: npt.NDArray[np.int64],
    heap_g: npt.NDArray[np.float64],
    position: npt.NDArray[np.int32],
    size: int,
) -> None:
    """Remove the root of a heap of ``size + 1`` entries (Floyd: walk the hole down to a
    leaf along the smallest child, chosen without a branch, then sift the last entry up).

    The last entry is lifted out first and the four slots from its own hold a key above
    every real one, so that every entry has four children to compare (the slots are
    within the heap's capacity: the kernel keeps 8 entries spare)."""
    u = np.uint64
    last_key, last_value, last_g = heap_key[u(size)], heap_value[u(size)], heap_g[u(size)]
    for spare in range(size, size + 4):
        heap_key[u(spare)] = _NO_KEY
    i = 0
    child = 1
    while child < size:
        a = child + _before(heap_key, heap_value, child + 1, child)
        b = child + 2 + _before(heap_key, heap_value, child + 3, child + 2)
        best = b if _before(heap_key, heap_value, b, a) else a
        heap_key[u(i)] = heap_key[u(best)]
        moved = heap_value[u(best)]
        heap_value[u(i)] = moved
        heap_g[u(i)] = heap_g[u(best)]
        position[u(moved & _LOW32)] = i
        i = best
        child = 4 * i + 1
    _sift_up(heap_key, heap_value, heap_g, position, i, last_key, last_value, last_g)


@njit(cache=True, nogil=True, inline="always")
def _before(
    heap_key: npt.NDArray[np.int64], heap_value: npt.NDArray[np.int64], a: int, b: int
) -> int:
    """1 when heap entry ``a`` comes out before entry ``b`` (lower key; on equal keys the
    larger value: the deeper ``g``), else 0; without a branch."""
    u = np.uint64
    ka, kb = heap_key[u(a)], heap_key[u(b)]
    return int((ka < kb) | ((ka == kb) & (heap_value[u(a)] > heap_value[u(b)])))


# -------------------------------------------------------------- heuristics
@njit(cache=True, nogil=True, inline="always")
def _estimate(
    heuristic: int, grid: SearchGrid, query: SearchQuery, dr: int, dc: int, node: int
) -> float:
    """The heuristic ``heuristic`` of padded cell ``node``, ``dr``, ``dc`` [cells] from the
    goal (absolute), before ``h_offset``: a bound on its cost to the goal.

    The dispatch is exhaustive: a code with no branch raises (and :func:`kernel_for`
    compiles no kernel for it)."""
    if heuristic == DIJKSTRA:
        return 0.0
    if heuristic == _EUCLIDEAN:
        return float(query.gamma * math.sqrt(dr * dr + dc * dc))
    if heuristic == _OCTILE:
        return float(query.gamma * (max(dr, dc) + _SQRT2_MINUS_1 * min(dr, dc)))
    if heuristic == _MODEL or heuristic == _LANDMARKS:  # noqa: SIM109 (folded by the compiler)
        # The least length, plus the least collision cost of the least number of
        # steps, each into a cell of probability >= p_min.
        if query.motions > STRAIGHT_MOTIONS:
            length = max(dr, dc) + _SQRT2_MINUS_1 * min(dr, dc)
            steps = max(dr, dc)
        else:
            length = dr + dc
            steps = dr + dc
        h = query.gamma * length + query.mu2 * query.p_min * steps
        if heuristic == _LANDMARKS:
            h = max(h, _landmark_bound(grid, query, node))
        return float(h)
    raise ValueError("no kernel branch for this heuristic code")


@njit(cache=True, nogil=True, inline="always")
def _landmark_bound(grid: SearchGrid, query: SearchQuery, node: int) -> float:
    """ALT bound on the symmetric cost, shifted back to the step cost by the potential term.

    With ``w(a, b) = mu1 * k + mu2 * (P(a) + P(b)) / 2`` the step cost is
    ``w(a, b) + mu2 * (P(b) - P(a)) / 2``, whose second part sums to
    ``mu2 * (P(goal) - P(node)) / 2`` along any path: see docs/method.md.
    """
    tables = grid.landmarks
    goal = query.goal
    p_node = grid.costs[node]
    p_goal = grid.costs[goal]
    if p_node > 1.0 or p_goal > 1.0:
        return 0.0  # fatal cells (escape) are not in the tables
    best = 0.0
    for landmark in range(tables.shape[1]):
        to_goal = tables[goal, landmark]
        to_node = tables[node, landmark]
        if to_goal == np.inf or to_node == np.inf:
            continue
        bound = abs(to_goal - to_node) - _TABLE_MARGIN * (to_goal + to_node)
        best = max(best, bound)
    return float(best + query.mu2 * (p_goal - p_node) / 2.0)


@njit(cache=True, nogil=True, inline="always")
def _row_col(node: int, w: int, inv_w: float) -> tuple[int, int]:
    """``divmod(node, w)`` without an integer division (tens of cycles on some cores):
    the float quotient is within 1 of the true one, and one step corrects it."""
    r = np.int64(node * inv_w)
    c = node - r * w
    if c < 0:
        r -= 1
        c += w
    elif c >= w:
        r += 1
        c -= w
    return int(r), int(c)


@njit(cache=True, nogil=True, inline="always")
def _step_cost(g: float, k: int, p: float, mu1: float, mu2: float, fatal_step_cost: float) -> float:
    """The cost of a way of cost ``g`` after a step along row ``k`` of MOTIONS into a cell of
    search cost ``p``: ``mu1 * length + mu2 * P`` (a fatal cell: ``P = 1``, plus the extra).

    Written once, so that a path's cost summed again along it equals the search's."""
    if p > 1.0:
        return float(g + mu1 * _LENGTH[k] + mu2 * 1.0 + fatal_step_cost)
    return float(g + mu1 * _LENGTH[k] + mu2 * p)


# ------------------------------------------------------------------ kernel
def _compile(heuristic: int, straight: bool, keep_costs: bool) -> Callable[..., int]:
    """The A* kernel for one feature set: ``heuristic``, ``straight`` and ``keep_costs`` are
    compile-time constants of it (numba caches one machine-code copy per set)."""

    @njit(cache=True, nogil=True)
    def astar(
        costs: npt.NDArray[np.float32],
        landmarks: npt.NDArray[np.float32],
        padded_width: int,
        start: int,
        goal: int,
        ends: int,
        goal_d2: int,
        h_offset: float,
        mu1: float,
        mu2: float,
        gamma: float,
        heuristic_code: int,
        p_min: float,
        motions: int,
        corner_cutting: bool,
        escape: bool,
        fatal_step_cost: float,
        prefer_straight: bool,
        keep_costs_flag: bool,
        reopen: bool,
        track_nearest: bool,
        max_expansions: int,
        state: npt.NDArray[np.int32],
        position: npt.NDArray[np.int32],
        cell_g: npt.NDArray[np.float64],
        heap_key: npt.NDArray[np.int64],
        heap_value: npt.NDArray[np.int64],
        heap_g: npt.NDArray[np.float64],
        control: npt.NDArray[np.int64],
        generation: int,
        run: npt.NDArray[np.int64],
    ) -> int:
        """A* over the flat padded ``grid.costs``; returns the status.

        It takes the fields of :class:`SearchGrid`, :class:`SearchQuery` and
        :class:`SearchArrays` one by one (``kernel(*grid, *query, *arrays, ...)``):
        numba types a flat list of arrays and numbers in compiled code, a named tuple
        in Python, which costs more than a short search.

        ``run`` carries ``(size, expanded, end, best, best_d2)`` across calls: the
        heap size, the expansions so far, the cell that ended the search, and the
        expanded cell nearest the goal (for a partial path).

        The open list is an indexed 4-ary heap: a node whose cost improves moves
        up in place (decrease-key), so no pop is wasted on a stale duplicate; a pop
        walks half as many levels as in a binary heap. Keys are ``f`` quantised to
        ~1.5e-11 relative (see ``_KEY_DROPPED_BITS``); each value packs the float32
        bits of ``g`` above the 32-bit cell index, so on equal keys the deeper node
        comes first (the order is total, so any heap pops in the same order);
        ``heap_g`` holds the exact ``g``. The straight moves come first, so that a
        diagonal's corner test reads the passability of the two straight
        neighbours already loaded.

        When the heap might overflow the kernel returns ``_SEARCH_HEAP_FULL`` before
        expanding: the caller grows the heap and calls again to resume. (Growing
        inside the kernel would reassign arrays in the loop, which makes numba
        reload them on every access: 60 % slower.)
        """
        u = np.uint64  # unsigned indices: numba emits no negative-index wraparound
        grid = SearchGrid(costs, landmarks)
        query = SearchQuery(
            padded_width, start, goal, ends, goal_d2, h_offset, mu1, mu2, gamma,
            heuristic_code, p_min, motions, corner_cutting, escape, fatal_step_cost,
            prefer_straight, keep_costs_flag, reopen, track_nearest, max_expansions,
        )  # fmt: skip
        w = padded_width
        inv_w = 1.0 / w
        goal_r, goal_c = _row_col(goal, w, inv_w)
        target = goal if ends == END_AT_GOAL else -1
        near = ends == END_NEAR_GOAL
        track = track_nearest
        offsets = _DROW * w + _DCOL
        opened = np.int64(generation)
        closed = opened + 1
        open_tag, closed_tag = opened << STAMP_SHIFT, closed << STAMP_SHIFT
        step_costs = mu1 * _LENGTH
        capacity = heap_key.shape[0]
        size, expanded, best, best_d2 = run[0], run[1], run[3], run[4]

        if size == 0 and expanded == 0:
            state[u(start)] = open_tag | NO_DIRECTION
            if keep_costs:
                cell_g[u(start)] = 0.0
            heap_key[0] = 0
            heap_value[0] = start
            heap_g[0] = 0.0
            position[u(start)] = 0
            size = 1
            best, best_d2 = start, np.int64(1) << 62

        # The next expansion count at which to look at the limit and the control words.
        checkpoint = (expanded | (_CONTROL_EVERY - 1)) + 1
        if 0 < max_expansions < checkpoint:
            checkpoint = max(max_expansions, expanded + 1)

        status = SEARCH_NO_PATH
        while size > 0:
            if size + 8 > capacity:
                status = _SEARCH_HEAP_FULL
                break
            node = heap_value[0] & _LOW32
            g_node = heap_g[0]
            size -= 1
            if size > 0:
                _pop(heap_key, heap_value, heap_g, position, size)
            x = np.int64(state[u(node)])
            state[u(node)] = (closed << STAMP_SHIFT) | (x & _LOW16)
            came_by = x & 0xFF
            turns_node = (x >> 8) & 0xFF
            expanded += 1
            p_node = costs[u(node)]
            dr0 = dc0 = 0
            if heuristic != DIJKSTRA or near or track:
                node_r, node_c = _row_col(node, w, inv_w)
                dr0, dc0 = node_r - goal_r, node_c - goal_c
                if near or track:
                    d2 = dr0 * dr0 + dc0 * dc0
                    if track and d2 < best_d2:
                        best, best_d2 = node, d2
                    if near and d2 <= goal_d2 and p_node <= 1.0:
                        run[2] = node
                        status = SEARCH_FOUND
                        break
            if node == target:
                run[2] = node
                status = SEARCH_FOUND
                break
            if expanded == checkpoint:
                if 0 < max_expansions <= expanded:
                    status = SEARCH_EXPANSION_LIMIT
                    break
                if (expanded & (_CONTROL_EVERY - 1)) == 0:
                    if control[CONTROL_CANCELLED] != 0:
                        status = SEARCH_CANCELLED
                        break
                    deadline = control[CONTROL_DEADLINE]
                    if deadline != 0 and monotonic_ns() >= deadline:  # type: ignore[call-arg]
                        status = SEARCH_TIMEOUT
                        break
                checkpoint = expanded + _CONTROL_EVERY
                if 0 < max_expansions < checkpoint:
                    checkpoint = max_expansions

            # A cell leaving the fatal zone may step into fatal cells, and only an
            # obstacle's corner stops its diagonals: its passable limit is the fatal cost.
            leaving = escape and p_node > 1.0
            limit = np.float32(FATAL_COST if leaving else 1.0)
            turn_row = came_by * 8
            passable = 0  # bit k: the straight neighbour k is passable
            for k in range(motions):
                nb = node + offsets[k]
                p = costs[u(nb)]
                if p > limit:
                    continue
                if k < STRAIGHT_MOTIONS:
                    passable |= 1 << k
                elif not corner_cutting and (passable & _SIDES[k]) != _SIDES[k]:
                    continue  # no corner cutting: both cells beside the diagonal are passable
                # Stamps only grow, so the cell is closed at or above the closed tag, open
                # at or above the open tag, and unseen below it.
                x = np.int64(state[u(nb)])
                if x >= closed_tag and not keep_costs:
                    continue  # a consistent heuristic: the closed cell's cost is final
                if leaving:
                    g_new = _step_cost(g_node, k, p, mu1, mu2, fatal_step_cost)
                else:  # p <= 1: the same sum as _step_cost's
                    g_new = g_node + step_costs[k] + mu2 * p
                if x >= closed_tag:
                    if not reopen or g_new >= cell_g[u(nb)] * (1.0 - _TIE):
                        continue
                    i = size  # a cheaper way to a closed cell: open it again
                    size += 1
                elif x >= open_tag:
                    i = np.int64(position[u(nb)])
                    g_old = heap_g[u(i)]
                    if g_new >= g_old * (1.0 - _TIE):
                        # Equal cost: keep the way that has turned less.
                        if straight and g_new <= g_old * (1.0 + _TIE):
                            turns_new = min(turns_node + _TURN[u(turn_row + k)], 255)
                            if turns_new < ((x >> 8) & 0xFF):
                                state[u(nb)] = open_tag | (turns_new << 8) | k
                        continue
                else:
                    i = size
                    size += 1
                turns_new = 0
                if straight:
                    turns_new = min(turns_node + _TURN[u(turn_row + k)], 255)
                state[u(nb)] = open_tag | (turns_new << 8) | k
                if keep_costs:
                    cell_g[u(nb)] = g_new
                dr = abs(dr0 + _DROW[k])
                dc = abs(dc0 + _DCOL[k])
                h = _estimate(heuristic, grid, query, dr, dc, nb)
                if near:
                    h = max(h - h_offset, 0.0)
                key = np.float64(g_new + h).view(np.int64) >> _KEY_DROPPED_BITS
                value = (np.int64(np.float32(g_new).view(np.int32)) << 32) | nb
                _sift_up(heap_key, heap_value, heap_g, position, i, key, value, g_new)

        run[0], run[1], run[3], run[4] = size, expanded, best, best_d2
        return status

    return astar


_KERNELS: dict[tuple[int, bool, bool], Callable[..., int]] = {}


def kernel_for(heuristic: int, straight: bool, keep_costs: bool) -> Callable[..., int]:
    """The kernel compiled for this feature set (compiled, or loaded from numba's cache,
    on first use); :class:`ValueError` for a heuristic code no kernel handles."""
    key = (int(heuristic), bool(straight), bool(keep_costs))
    kernel = _KERNELS.get(key)
    if kernel is None:
        if key[0] not in _HEURISTICS:
            known = ", ".join(f"{code} ({name})" for code, name in _HEURISTICS.items())
            raise ValueError(f"no search kernel for heuristic code {heuristic}; known: {known}")
        kernel = _KERNELS[key] = _compile(*key)
    return kernel


def kernel_keys(query: SearchQuery) -> tuple[int, bool, bool]:
    """The feature set of the kernel that runs ``query``."""
    return (int(query.heuristic), bool(query.prefer_straight), bool(query.keep_costs))


# ------------------------------------------------------- after the search
@njit(cache=True, nogil=True)
def _trace(state: npt.NDArray[np.int32], padded_width: int, end: int) -> npt.NDArray[np.int64]:
    """Padded cells from the start (no direction) to ``end``, following the directions back."""
    offsets = _DROW * padded_width + _DCOL
    count = 1
    node = end
    while (state[node] & 0xFF) != NO_DIRECTION:
        node -= offsets[state[node] & 0xFF]
        count += 1
    path = np.empty(count, np.int64)
    node = end
    for i in range(count - 1, -1, -1):
        path[i] = node
        if i > 0:
            node -= offsets[state[node] & 0xFF]
    return path


@njit(cache=True, nogil=True)
def _path_cost(
    costs: npt.NDArray[np.float32],
    state: npt.NDArray[np.int32],
    path: npt.NDArray[np.int64],
    mu1: float,
    mu2: float,
    fatal_step_cost: float,
) -> float:
    """The cost of ``path`` (padded cells, each reached by its cell's direction), summed in
    the order and with the operations the search used."""
    g = 0.0
    for i in range(1, path.shape[0]):
        node = path[i]
        g = _step_cost(g, state[node] & 0xFF, costs[node], mu1, mu2, fatal_step_cost)
    return g


@njit(cache=True, nogil=True)
def _nearest_reached(
    costs: npt.NDArray[np.float32],
    state: npt.NDArray[np.int32],
    closed: int,
    padded_width: int,
    goal: int,
    radius2: int,
    mu1: float,
    mu2: float,
    fatal_step_cost: float,
) -> int:
    """The closed passable cell nearest ``goal`` within ``sqrt(radius2)`` cells, or -1.

    Ties go to the lowest cost (then the first in row-major order). After a search
    that ran out of open cells, every cell it could reach is closed, with its least cost.
    """
    w = padded_width
    height = costs.shape[0] // w
    goal_r, goal_c = goal // w, goal % w
    reach = int(math.sqrt(radius2))  # numba has no isqrt: correct the float's rounding
    while reach * reach > radius2:
        reach -= 1
    while (reach + 1) * (reach + 1) <= radius2:
        reach += 1
    rows = range(max(goal_r - reach, 1), min(goal_r + reach, height - 2) + 1)
    cols = range(max(goal_c - reach, 1), min(goal_c + reach, w - 2) + 1)
    least = radius2 + 1
    for r in rows:
        for c in cols:
            d2 = (r - goal_r) * (r - goal_r) + (c - goal_c) * (c - goal_c)
            node = r * w + c
            if d2 < least and state[node] >> STAMP_SHIFT == closed and costs[node] <= 1.0:
                least = d2
    found, found_g = -1, np.inf
    for r in rows:
        for c in cols:
            d2 = (r - goal_r) * (r - goal_r) + (c - goal_c) * (c - goal_c)
            node = r * w + c
            if d2 != least or state[node] >> STAMP_SHIFT != closed or costs[node] > 1.0:
                continue
            g = _path_cost(costs, state, _trace(state, w, node), mu1, mu2, fatal_step_cost)
            if g < found_g:
                found, found_g = node, g
    return found


@njit(cache=True, nogil=True)
def _heuristic_at(heuristic: int, grid: SearchGrid, query: SearchQuery, node: int) -> float:
    w = query.padded_width
    dr = abs(node // w - query.goal // w)
    dc = abs(node % w - query.goal % w)
    return _estimate(heuristic, grid, query, dr, dc, node)


def _check(query: SearchQuery) -> None:
    """Refuse a query no kernel can run as asked (a mistake in the caller, not in input)."""
    if int(query.heuristic) not in _HEURISTICS:
        known = ", ".join(f"{code} ({name})" for code, name in _HEURISTICS.items())
        raise ValueError(f"no search kernel for heuristic code {query.heuristic}; known: {known}")
    if query.ends not in _ENDS:
        raise ValueError(f"SearchQuery.ends must be one of {_ENDS}, not {query.ends}")
    if query.motions not in (STRAIGHT_MOTIONS, len(MOTIONS)):
        raise ValueError(f"SearchQuery.motions must be {STRAIGHT_MOTIONS} or {len(MOTIONS)}")
    if query.reopen and not query.keep_costs:
        raise ValueError("reopening closed cells needs their costs: set keep_costs")


def heuristic_at(grid: SearchGrid, query: SearchQuery, node: int) -> float:
    """The kernel's heuristic of padded cell ``node`` for ``query`` (before ``h_offset``)."""
    _check(query)
    return float(_heuristic_at(int(query.heuristic), _typed(grid), query, int(node)))


def nearest_reached(
    grid: SearchGrid, arrays: SearchArrays, generation: int, query: SearchQuery, radius2: int
) -> int:
    """:func:`_nearest_reached` around ``query.goal``: a padded cell, or -1."""
    return int(
        _nearest_reached(
            readonly(grid.costs), arrays.state, int(generation) + 1, query.padded_width,
            query.goal, int(radius2), query.mu1, query.mu2, query.fatal_step_cost,
        )
    )  # fmt: skip


def trace(arrays: SearchArrays, padded_width: int, end: int) -> npt.NDArray[np.int64]:
    """Padded cells of the way the last search found from its start to ``end``."""
    return _trace(arrays.state, int(padded_width), int(end))


def path_cost(
    grid: SearchGrid, arrays: SearchArrays, query: SearchQuery, path: npt.NDArray[np.int64]
) -> float:
    """The cost of ``path`` (from :func:`trace`) as the search summed it."""
    return float(
        _path_cost(
            readonly(grid.costs), arrays.state, path, query.mu1, query.mu2, query.fatal_step_cost
        )
    )


@njit(cache=True, nogil=True)
def _trace_cost(
    state: npt.NDArray[np.int32],
    costs: npt.NDArray[np.float32],
    padded_width: int,
    end: int,
    mu1: float,
    mu2: float,
    fatal_step_cost: float,
) -> tuple[npt.NDArray[np.int64], float]:
    path = _trace(state, padded_width, end)
    return path, _path_cost(costs, state, path, mu1, mu2, fatal_step_cost)


def trace_cost(
    grid: SearchGrid, arrays: SearchArrays, query: SearchQuery, end: int
) -> tuple[npt.NDArray[np.int64], float]:
    """:func:`trace` to ``end`` and :func:`path_cost` of that path, in one compiled call."""
    path, cost = _trace_cost(
        arrays.state, readonly(grid.costs), query.padded_width, int(end), query.mu1, query.mu2,
        query.fatal_step_cost,
    )  # fmt: skip
    return path, float(cost)


def _typed(grid: SearchGrid) -> SearchGrid:
    return SearchGrid(readonly(grid.costs), readonly(grid.landmarks))


def run_search(
    grid: SearchGrid, query: SearchQuery, arrays: SearchArrays, generation: int
) -> tuple[int, int, int, int, SearchArrays]:
    """Run one search to its end, growing the open list as needed.

    Returns ``(status, expanded, end, best, arrays)``: ``end`` is the cell that
    ended the search when it was found (else -1), ``best`` the expanded cell
    nearest the goal (with ``track_nearest``), and ``arrays`` the ones to keep for
    the next search (the heap may have grown; ``g`` is allocated for a search that
    keeps costs).
    """
    _check(query)
    kernel = _KERNELS.get((query.heuristic, query.prefer_straight, query.keep_costs))
    if kernel is None:
        kernel = kernel_for(*kernel_keys(query))
    if query.keep_costs and arrays.g.shape[0] < arrays.cells:
        arrays = arrays._replace(g=np.empty(arrays.cells, np.float64))
    if grid.costs.flags.writeable or grid.landmarks.flags.writeable:
        grid = _typed(grid)
    run = np.zeros(5, np.int64)
    run[2] = -1
    while True:
        status = kernel(*grid, *query, *arrays, generation, run)
        if status != _SEARCH_HEAP_FULL:
            break
        arrays = arrays._replace(
            heap_key=_doubled(arrays.heap_key),
            heap_value=_doubled(arrays.heap_value),
            heap_g=_doubled(arrays.heap_g),
        )
    _size, expanded, end, best, _best_d2 = run.tolist()
    return int(status), expanded, end, best, arrays


def _doubled(array: npt.NDArray[Any]) -> npt.NDArray[Any]:
    return np.concatenate([array, np.empty_like(array)])
