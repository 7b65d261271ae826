"""What a found path becomes, in compiled code: cells, world poses, metrics, a smoothed path.

Everything a plan computes after the search runs here with the GIL released,
so that plans on several threads scale (Python only packs the results).

Coordinates: a path cell ``[r, c]`` has its centre at ``(r, c)`` in continuous
cell coordinates (cell ``[r, c]`` spans ``r - 0.5 .. r + 0.5``), and at
``origin + R(yaw) @ ((c + 0.5) * res, (r + 0.5) * res)`` in the world.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from cpgm._kernels import readonly
from cpgm.model import Zone, turned

__all__ = [
    "BLOCK",
    "Assembled",
    "PathFacts",
    "PathGrid",
    "assemble",
    "block_counts",
    "clearance_cells",
    "count_turns",
    "describe_path",
    "path_grid",
    "poses_of",
    "smooth_path",
]

BLOCK = 16
"""Edge of the blocks [cells] in which blocked cells are counted for clearance queries."""

_FATAL = int(Zone.FATAL)
_ZONES = len(Zone)
_NOWHERE = 1 << 62
_SLACK = 1e-9
_NO_BLOCK = 1 << 30
_NEAR_RINGS = 4  # cell rings a clearance query scans before it scans blocks


class PathGrid(NamedTuple):
    """What a path is measured against."""

    costs: npt.NDArray[np.float32]
    """Padded search costs: ``P``, the fatal cost, or ``inf`` (flat)."""
    padded_width: int
    zone: npt.NDArray[np.uint8]
    """``(H, W)`` zone codes."""
    blocked: npt.NDArray[np.uint8]
    """``(H, W)``, 1 where a cell is an obstacle (occupied, or unknown as obstacle)."""
    counts: npt.NDArray[np.int32]
    """Blocked cells per :data:`BLOCK` x :data:`BLOCK` block."""
    empty_rings: npt.NDArray[np.int32]
    """Per block, the Chebyshev distance [blocks] to the nearest block holding a blocked
    cell (:data:`_NO_BLOCK` everywhere on a map without one): the rings of blocks a
    clearance query can skip."""
    resolution: float
    origin_x: float
    origin_y: float
    origin_yaw: float


class PathFacts(NamedTuple):
    """Sums and extremes over a path's cells (or a smoothed path's swept cells)."""

    length_cells: float
    turns: int
    zone_counts: npt.NDArray[np.int64]
    """Cells per zone code."""
    max_probability: float
    mean_probability: float
    clearance_cells: float
    """Least distance of a cell's centre to a blocked cell's [cells]; to the map's
    edge on a map with no blocked cell."""
    collision_integral: float
    """``integral of P ds`` along the path [cells]."""


@njit(cache=True, nogil=True)
def _block_counts(blocked: npt.NDArray[np.uint8], block: int) -> npt.NDArray[np.int32]:
    height, width = blocked.shape
    counts = np.zeros(((height + block - 1) // block, (width + block - 1) // block), np.int32)
    for r in range(height):
        for c in range(width):
            counts[r // block, c // block] += blocked[r, c]
    return counts


def block_counts(blocked: npt.NDArray[np.bool_]) -> npt.NDArray[np.int32]:
    """Blocked cells per :data:`BLOCK` x :data:`BLOCK` block of a ``(H, W)`` mask."""
    counts = _block_counts(readonly(np.ascontiguousarray(blocked).view(np.uint8)), BLOCK)
    counts.setflags(write=False)
    return counts


@njit(cache=True, nogil=True, inline="always")
def _probability(grid: PathGrid, r: int, c: int) -> float:
    return min(float(grid.costs[(r + 1) * grid.padded_width + c + 1]), 1.0)


@njit(cache=True, nogil=True)
def _empty_rings(counts: npt.NDArray[np.int32]) -> npt.NDArray[np.int32]:
    """Chebyshev distance [blocks] of each block to the nearest non-empty one (two passes)."""
    rows, cols = counts.shape
    rings = np.full((rows, cols), _NO_BLOCK, np.int32)
    for r in range(rows):
        for c in range(cols):
            if counts[r, c] > 0:
                rings[r, c] = 0
                continue
            best = rings[r, c]
            for dr, dc in ((-1, -1), (-1, 0), (-1, 1), (0, -1)):
                rr, cc = r + dr, c + dc
                if rr >= 0 and 0 <= cc < cols and rings[rr, cc] < _NO_BLOCK:
                    best = min(best, rings[rr, cc] + 1)
            rings[r, c] = best
    for r in range(rows - 1, -1, -1):
        for c in range(cols - 1, -1, -1):
            best = rings[r, c]
            for dr, dc in ((1, 1), (1, 0), (1, -1), (0, 1)):
                rr, cc = r + dr, c + dc
                if rr < rows and 0 <= cc < cols and rings[rr, cc] < _NO_BLOCK:
                    best = min(best, rings[rr, cc] + 1)
            rings[r, c] = best
    return rings


@njit(cache=True, nogil=True, inline="always")
def _scan_block(grid: PathGrid, r: int, c: int, rb: int, cb: int, best: int) -> int:
    """``best`` lowered to the squared distance from ``[r, c]`` to a blocked cell of a block."""
    if grid.counts[rb, cb] == 0:
        return best
    height, width = grid.blocked.shape
    r0, c0 = rb * BLOCK, cb * BLOCK
    r1, c1 = min(r0 + BLOCK, height), min(c0 + BLOCK, width)
    near_r = max(r0 - r, 0, r - (r1 - 1))
    near_c = max(c0 - c, 0, c - (c1 - 1))
    if near_r * near_r + near_c * near_c >= best:
        return best
    for rr in range(r0, r1):
        for cc in range(c0, c1):
            if grid.blocked[rr, cc]:
                best = min(best, (rr - r) * (rr - r) + (cc - c) * (cc - c))
    return best


@njit(cache=True, nogil=True, inline="always")
def _near_clearance2(grid: PathGrid, r: int, c: int) -> int:
    """The squared distance from ``[r, c]`` to the nearest blocked cell when it is within
    :data:`_NEAR_RINGS` cells, else -1: the rings of cells around it, nearest first,
    until no farther ring can hold a nearer cell."""
    height, width = grid.blocked.shape
    best = _NOWHERE
    for k in range(1, _NEAR_RINGS + 1):
        for rr in range(max(r - k, 0), min(r + k, height - 1) + 1):
            edge = rr == r - k or rr == r + k
            step = 1 if edge else 2 * k
            for cc in range(c - k, c + k + 1, step):
                if 0 <= cc < width and grid.blocked[rr, cc]:
                    best = min(best, (rr - r) * (rr - r) + (cc - c) * (cc - c))
        if best <= (k + 1) * (k + 1):
            return int(best)
    return -1


@njit(cache=True, nogil=True)
def _clearance2(grid: PathGrid, r: int, c: int) -> int:
    """Squared distance [cells^2] from cell ``[r, c]`` to the nearest blocked cell, or -1.

    Searches the perimeters of rings of blocks outwards, from the first ring
    that holds a blocked cell, until no block further out can hold a nearer
    one: exact, and its cost grows with the clearance only through the few
    rings past the first non-empty one.
    """
    rows_b, cols_b = grid.counts.shape
    br, bc = r // BLOCK, c // BLOCK
    first = int(grid.empty_rings[br, bc])
    if first >= _NO_BLOCK:
        return -1
    if first == 0:
        # An obstacle in the cell's own block: most paths pass a few cells from one, so
        # look at the rings of cells around it first (ring k is k cells away in the
        # larger axis, so every cell past ring k is more than k away).
        best = _near_clearance2(grid, r, c)
        if best >= 0:
            return best
    best = _NOWHERE
    for ring in range(first, max(rows_b, cols_b) + 1):
        nearest = 0 if ring == 0 else (ring - 1) * BLOCK + 1
        if nearest * nearest >= best:
            break
        if ring == 0:
            best = _scan_block(grid, r, c, br, bc, best)
            continue
        c_lo, c_hi = max(bc - ring, 0), min(bc + ring, cols_b - 1)
        for rb in (br - ring, br + ring):  # the top and bottom rows of the ring
            if 0 <= rb < rows_b:
                for cb in range(c_lo, c_hi + 1):
                    best = _scan_block(grid, r, c, rb, cb, best)
        r_lo, r_hi = max(br - ring + 1, 0), min(br + ring - 1, rows_b - 1)
        for cb in (bc - ring, bc + ring):  # its left and right columns, corners excluded
            if 0 <= cb < cols_b:
                for rb in range(r_lo, r_hi + 1):
                    best = _scan_block(grid, r, c, rb, cb, best)
    return -1 if best == _NOWHERE else int(best)


@njit(cache=True, nogil=True, inline="always")
def _clearance(grid: PathGrid, r: int, c: int) -> float:
    d2 = _clearance2(grid, r, c)
    if d2 >= 0:
        return math.sqrt(d2)
    height, width = grid.blocked.shape
    return float(min(r + 1, c + 1, height - r, width - c))


_LEAST, _AT_R, _AT_C, _AT_CLEARANCE = 0, 1, 2, 3
"""Slots of a running minimum of clearance: the least so far, and the last cell
measured exactly with its clearance."""


@njit(cache=True, nogil=True, inline="always")
def _new_least() -> npt.NDArray[np.float64]:
    return np.array([np.inf, 0.0, 0.0, -np.inf])


@njit(cache=True, nogil=True, inline="always")
def _lower_least(grid: PathGrid, least: npt.NDArray[np.float64], r: int, c: int) -> None:
    """Lower the running minimum ``least`` to the clearance of ``[r, c]``.

    Clearance is 1-Lipschitz (a distance to a set), so a cell at distance ``d``
    from the last cell measured, whose clearance was ``m``, has at least
    ``m - d``: when that is not below the least so far, the cell cannot lower it
    and is not measured. Along a path, one exact query serves the next cells
    until they may come nearer an obstacle than the least so far.
    """
    if least[_LEAST] <= 1.0 and grid.blocked[r, c] == 0:
        # A free cell is at least one cell from any blocked one (and from the map's
        # edge): once a path has come that near, only a blocked cell can lower it.
        return
    dr, dc = r - least[_AT_R], c - least[_AT_C]
    margin = least[_AT_CLEARANCE] - least[_LEAST] - _SLACK
    if margin >= 0.0 and margin * margin >= dr * dr + dc * dc:
        return
    clearance = _clearance(grid, r, c)
    least[_LEAST] = min(least[_LEAST], clearance)
    least[_AT_R], least[_AT_C], least[_AT_CLEARANCE] = r, c, clearance


@njit(cache=True, nogil=True, inline="always")
def _heading(grid: PathGrid, dr: float, dc: float) -> float:
    """Yaw [rad] of a step ``(dr, dc)`` in the world, in (-pi, pi]."""
    yaw = math.atan2(dr, dc) + grid.origin_yaw
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    return yaw + 2.0 * math.pi if yaw <= -math.pi else yaw


@njit(cache=True, nogil=True)
def _poses(
    grid: PathGrid, points: npt.NDArray[np.float64], first_yaw: float, last_yaw: float
) -> npt.NDArray[np.float64]:
    """``(N, 3)`` of world ``x, y, yaw``: each pose faces the next point.

    The last pose takes ``last_yaw`` when it is given (not NaN), else the last
    step's heading; a path of one point takes ``last_yaw``, else ``first_yaw``,
    else 0.
    """
    count = points.shape[0]
    poses = np.empty((count, 3), np.float64)
    cos, sin = math.cos(grid.origin_yaw), math.sin(grid.origin_yaw)
    step_r = step_c = math.nan  # the last step's heading is reused while the step repeats
    yaw = 0.0
    for i in range(count):
        local_x = (points[i, 1] + 0.5) * grid.resolution
        local_y = (points[i, 0] + 0.5) * grid.resolution
        poses[i, 0] = grid.origin_x + cos * local_x - sin * local_y
        poses[i, 1] = grid.origin_y + sin * local_x + cos * local_y
        if i + 1 < count:
            dr, dc = points[i + 1, 0] - points[i, 0], points[i + 1, 1] - points[i, 1]
            if dr != step_r or dc != step_c:
                step_r, step_c = dr, dc
                yaw = _heading(grid, dr, dc)
            poses[i, 2] = yaw
        elif not math.isnan(last_yaw):
            poses[i, 2] = last_yaw
        elif i > 0:
            poses[i, 2] = poses[i - 1, 2]
        elif not math.isnan(first_yaw):
            poses[i, 2] = first_yaw
        else:
            poses[i, 2] = 0.0
    return poses


@njit(cache=True, nogil=True, inline="always")
def _count_turns(points: npt.NDArray[Any]) -> int:
    """Points of ``(N, 2)`` ``points`` (cells, or waypoints) where the heading turns."""
    turns = 0
    for i in range(2, points.shape[0]):
        if turned(
            points[i - 1, 0] - points[i - 2, 0],
            points[i - 1, 1] - points[i - 2, 1],
            points[i, 0] - points[i - 1, 0],
            points[i, 1] - points[i - 1, 1],
        ):
            turns += 1
    return turns


@njit(cache=True, nogil=True)
def _count_cell_turns(cells: npt.NDArray[np.int64]) -> int:
    return _count_turns(cells)


@njit(cache=True, nogil=True)
def _count_point_turns(points: npt.NDArray[np.float64]) -> int:
    return _count_turns(points)


def count_turns(points: npt.NDArray[np.int64] | npt.NDArray[np.float64]) -> int:
    """Turns of a path given as ``(N, 2)`` cells or waypoints (see :func:`cpgm.model.turned`)."""
    if points.dtype == np.int64:
        return int(_count_cell_turns(np.ascontiguousarray(points)))
    return int(_count_point_turns(np.ascontiguousarray(points, np.float64)))


@njit(cache=True, nogil=True)
def _describe(
    grid: PathGrid, padded: npt.NDArray[np.int64], first_yaw: float, last_yaw: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], PathFacts]:
    """Cells, poses and facts of a path given as padded cells."""
    w = grid.padded_width
    count = padded.shape[0]
    cells = np.empty((count, 2), np.int64)
    points = np.empty((count, 2), np.float64)
    zones = np.zeros(_ZONES, np.int64)
    length = 0.0
    integral = 0.0
    p_max = 0.0
    p_sum = 0.0
    least = _new_least()
    for i in range(count):
        r = padded[i] // w - 1
        c = padded[i] % w - 1
        cells[i, 0], cells[i, 1] = r, c
        points[i, 0], points[i, 1] = r, c
        zones[grid.zone[r, c]] += 1
        p = _probability(grid, r, c)
        p_max = max(p_max, p)
        p_sum += p
        _lower_least(grid, least, r, c)
        if i > 0:
            dr, dc = r - cells[i - 1, 0], c - cells[i - 1, 1]
            step = math.sqrt(2.0) if dr != 0 and dc != 0 else 1.0
            length += step
            integral += step * (p + _probability(grid, cells[i - 1, 0], cells[i - 1, 1])) / 2.0
    turns = _count_turns(cells)
    facts = PathFacts(length, turns, zones, p_max, p_sum / count, least[_LEAST], integral)
    return cells, _poses(grid, points, first_yaw, last_yaw), facts


@njit(cache=True, nogil=True)
def _clearance_cells(grid: PathGrid, r: int, c: int) -> float:
    return _clearance(grid, r, c)


def clearance_cells(grid: PathGrid, cell: tuple[int, int]) -> float:
    """Distance from the centre of ``cell`` to the nearest blocked cell's [cells]."""
    return float(_clearance_cells(grid, int(cell[0]), int(cell[1])))


def describe_path(
    grid: PathGrid, padded: npt.NDArray[np.int64], first_yaw: float, last_yaw: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], PathFacts]:
    """``(cells (N, 2), poses (N, 3) of x, y, yaw, facts)`` of a path of padded cells.

    ``first_yaw`` / ``last_yaw`` [rad] are the start's and the goal's given yaw, NaN if none.
    """
    return _describe(grid, padded, float(first_yaw), float(last_yaw))


# ---------------------------------------------------------------------- smoothing
@njit(cache=True, nogil=True)
def _segment(
    grid: PathGrid,
    r0: int,
    c0: int,
    r1: int,
    c1: int,
    facts: npt.NDArray[np.float64],
    least: npt.NDArray[np.float64],
    measure: bool,
) -> bool:
    """Walk the cells the straight segment between two cell centres sweeps.

    Every cell whose closed square the segment touches counts as swept (a
    segment through a cell corner sweeps all four cells there), and each must be
    passable. Returns whether they all are; ``facts`` accumulates
    ``[integral of P ds, max P]`` over them and, when ``measure``, ``least`` their
    least clearance (a trial segment needs only the integral). Crossings are
    ordered with integer arithmetic, so corners are found exactly.
    """
    w = grid.padded_width
    costs = grid.costs
    a, b = abs(r1 - r0), abs(c1 - c0)
    sr = 1 if r1 > r0 else -1
    sc = 1 if c1 > c0 else -1
    length = math.sqrt(a * a + b * b)
    r, c = r0, c0
    i = j = 0
    t_prev = 0.0
    while i < a or j < b:
        # Next boundary crossings at t = (2i + 1) / 2a (rows) and (2j + 1) / 2b (columns).
        if j >= b or (i < a and (2 * i + 1) * b < (2 * j + 1) * a):
            t = (2 * i + 1) / (2.0 * a)
            step_r, step_c = sr, 0
            i += 1
        elif i >= a or (2 * j + 1) * a < (2 * i + 1) * b:
            t = (2 * j + 1) / (2.0 * b)
            step_r, step_c = 0, sc
            j += 1
        else:  # through a corner: the two cells beside it are touched too
            t = (2 * i + 1) / (2.0 * a)
            step_r, step_c = sr, sc
            i += 1
            j += 1
            for rr, cc in ((r + sr, c), (r, c + sc)):
                if costs[(rr + 1) * w + cc + 1] > 1.0:
                    return False
                if measure:
                    facts[1] = max(facts[1], _probability(grid, rr, cc))
                    _lower_least(grid, least, rr, cc)
        facts[0] += _probability(grid, r, c) * (t - t_prev) * length
        t_prev = t
        r += step_r
        c += step_c
        if costs[(r + 1) * w + c + 1] > 1.0:
            return False
        if measure:
            facts[1] = max(facts[1], _probability(grid, r, c))
            _lower_least(grid, least, r, c)
    facts[0] += _probability(grid, r, c) * (1.0 - t_prev) * length
    return True


@njit(cache=True, nogil=True, inline="always")
def _shortcut(
    grid: PathGrid,
    cells: npt.NDArray[np.int64],
    prefix: npt.NDArray[np.float64],
    anchor: int,
    j: int,
    facts: npt.NDArray[np.float64],
    least: npt.NDArray[np.float64],
) -> bool:
    """Whether the segment from ``cells[anchor]`` to ``cells[j]`` may replace the path between."""
    facts[0] = 0.0
    ok = _segment(
        grid, cells[anchor, 0], cells[anchor, 1], cells[j, 0], cells[j, 1], facts, least, False
    )
    budget = prefix[j] - prefix[anchor]
    return ok and facts[0] <= budget + _SLACK * (1.0 + budget)


@njit(cache=True, nogil=True)
def _smooth(grid: PathGrid, cells: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Indices into ``cells`` of the smoothed path's waypoints.

    From each waypoint, the next is a later cell of the path to which the
    straight segment sweeps only passable cells and integrates no more ``P``
    than the stretch of path it replaces. It is found by galloping (cells 2, 4,
    8, ... further on) to the first shortcut refused, then bisecting between the
    last accepted and that one: each segment tried is walked once, so a path of
    ``n`` cells costs ``O(n log n)`` cell steps, not the ``O(n^2)`` of trying
    every cell in turn, and the waypoint found is never nearer than the first
    refusal in path order would give. A leading stretch in zone fatal (a start
    allowed to leave it) is kept as it is.
    """
    count = cells.shape[0]
    prefix = np.zeros(count, np.float64)  # integral of P ds along the path, to each cell
    for i in range(1, count):
        r, c = cells[i, 0], cells[i, 1]
        pr, pc = cells[i - 1, 0], cells[i - 1, 1]
        step = math.sqrt(2.0) if r != pr and c != pc else 1.0
        prefix[i] = (
            prefix[i - 1] + step * (_probability(grid, r, c) + _probability(grid, pr, pc)) / 2.0
        )
    keep = np.empty(count, np.int64)
    kept = 0
    anchor = 0
    while anchor < count - 1 and grid.zone[cells[anchor, 0], cells[anchor, 1]] >= _FATAL:
        keep[kept] = anchor
        kept += 1
        anchor += 1
    facts = np.zeros(2, np.float64)
    least = _new_least()  # not measured by trial segments
    while anchor < count - 1:
        keep[kept] = anchor
        kept += 1
        good = anchor + 1  # the path's own step is always kept
        bad = count  # the first cell known refused (count: none)
        stride = 2
        while True:
            j = min(anchor + stride, count - 1)
            if j <= good:
                break
            if _shortcut(grid, cells, prefix, anchor, j, facts, least):
                good = j
                if j == count - 1:
                    break
                stride *= 2
            else:
                bad = j
                break
        while bad - good > 1 and bad < count:
            j = (good + bad) // 2
            if _shortcut(grid, cells, prefix, anchor, j, facts, least):
                good = j
            else:
                bad = j
        anchor = good
    keep[kept] = count - 1
    return keep[: kept + 1]


@njit(cache=True, nogil=True)
def _smoothed(
    grid: PathGrid, cells: npt.NDArray[np.int64], first_yaw: float, last_yaw: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], PathFacts]:
    keep = _smooth(grid, cells)
    count = keep.shape[0]
    points = np.empty((count, 2), np.float64)
    for i in range(count):
        points[i, 0] = cells[keep[i], 0]
        points[i, 1] = cells[keep[i], 1]
    first = cells[keep[0]]
    zones = np.zeros(_ZONES, np.int64)  # not used for a smoothed path
    facts = np.zeros(2, np.float64)
    facts[1] = _probability(grid, first[0], first[1])
    least = _new_least()
    _lower_least(grid, least, first[0], first[1])
    length = 0.0
    for i in range(1, count):
        a, b = cells[keep[i - 1]], cells[keep[i]]
        dr, dc = b[0] - a[0], b[1] - a[1]
        length += math.sqrt(dr * dr + dc * dc)
        cut = (  # a diagonal step of the path past a blocked corner (corner cutting)
            keep[i] - keep[i - 1] == 1
            and dr != 0
            and dc != 0
            and (grid.zone[a[0], b[1]] >= _FATAL or grid.zone[b[0], a[1]] >= _FATAL)
        )
        if grid.zone[a[0], a[1]] >= _FATAL or cut:
            # A step of the kept fatal stretch, or past a corner: the path's own, measured
            # as such (the swept-cell walk would stop at the blocked corner).
            step = math.sqrt(dr * dr + dc * dc)
            pa, pb = _probability(grid, a[0], a[1]), _probability(grid, b[0], b[1])
            facts[0] += step * (pa + pb) / 2.0
            facts[1] = max(facts[1], pb)
            _lower_least(grid, least, b[0], b[1])
        else:
            _segment(grid, a[0], a[1], b[0], b[1], facts, least, True)
    turns = _count_turns(points)
    result = PathFacts(length, turns, zones, facts[1], np.nan, least[_LEAST], facts[0])
    return points, _poses(grid, points, first_yaw, last_yaw), result


def smooth_path(
    grid: PathGrid, cells: npt.NDArray[np.int64], first_yaw: float, last_yaw: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], PathFacts]:
    """The any-angle shortcut of a path: ``(points (M, 2), poses (M, 3), facts)``.

    ``points`` are waypoints in continuous cell coordinates (a subset of the
    path's cells); ``facts`` are over the cells the segments sweep (its
    ``zone_counts`` and ``mean_probability`` are not measured).
    """
    cells = np.ascontiguousarray(cells, dtype=np.int64)
    return _smoothed(grid, cells, float(first_yaw), float(last_yaw))


def poses_of(
    grid: PathGrid, points: npt.NDArray[np.float64], first_yaw: float, last_yaw: float
) -> npt.NDArray[np.float64]:
    """``(N, 3)`` world poses of points in cell coordinates: see :func:`_poses`."""
    return _poses(grid, np.ascontiguousarray(points, np.float64), float(first_yaw), float(last_yaw))


# -------------------------------------------------------------- a whole plan
class Assembled(NamedTuple):
    """What :func:`assemble` makes of a path of one or more legs."""

    cells: npt.NDArray[np.int64]
    """``(N, 2)`` cells ``[row, col]``."""
    poses: npt.NDArray[np.float64]
    """``(N, 3)`` world ``x, y, yaw``."""
    facts: PathFacts
    legs: npt.NDArray[np.float64]
    """``(L, 3)``: per leg, its length [cells], turns and cells."""
    smoothed: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], PathFacts] | None
    """The smoothed path's points, poses and facts, when asked."""


@njit(cache=True, nogil=True)
def _assemble(
    costs: npt.NDArray[np.float32],
    padded_width: int,
    zone: npt.NDArray[np.uint8],
    blocked: npt.NDArray[np.uint8],
    counts: npt.NDArray[np.int32],
    empty_rings: npt.NDArray[np.int32],
    resolution: float,
    origin_x: float,
    origin_y: float,
    origin_yaw: float,
    padded: npt.NDArray[np.int64],
    ends: npt.NDArray[np.int64],
    start_yaw: float,
    yaws: npt.NDArray[np.float64],
    complete: bool,
    smooth: bool,
) -> tuple[Any, ...]:
    grid = PathGrid(
        costs, padded_width, zone, blocked, counts, empty_rings, resolution, origin_x,
        origin_y, origin_yaw,
    )  # fmt: skip
    legs = ends.shape[0]
    last_yaw = yaws[legs - 1] if complete else math.nan
    cells, poses, facts = _describe(grid, padded, start_yaw, last_yaw)
    for leg in range(legs - 1):  # the via points' yaws
        if not math.isnan(yaws[leg]):
            poses[ends[leg], 2] = yaws[leg]
    leg_facts = np.empty((legs, 3), np.float64)
    first = 0
    for leg in range(legs):
        straight = diagonal = 0
        for i in range(first + 1, ends[leg] + 1):
            if cells[i, 0] != cells[i - 1, 0] and cells[i, 1] != cells[i - 1, 1]:
                diagonal += 1
            else:
                straight += 1
        leg_facts[leg, 0] = straight + math.sqrt(2.0) * diagonal
        leg_facts[leg, 1] = _count_turns(cells[first : ends[leg] + 1])  # (inlined)
        leg_facts[leg, 2] = ends[leg] + 1 - first
        first = ends[leg]
    points = np.empty((0, 2), np.float64)
    smooth_poses = np.empty((0, 3), np.float64)
    smooth_facts = facts
    if smooth:
        points, smooth_poses, smooth_facts = _smooth_legs(
            grid, cells, ends, start_yaw, yaws, complete
        )
    return (
        cells, poses, _plain(facts), leg_facts, points, smooth_poses, _plain(smooth_facts)
    )  # fmt: skip


@njit(cache=True, nogil=True, inline="always")
def _plain(facts: PathFacts) -> tuple[Any, ...]:
    """``facts`` as a plain tuple: Python builds it back without looking its class up."""
    return (
        facts.length_cells, facts.turns, facts.zone_counts, facts.max_probability,
        facts.mean_probability, facts.clearance_cells, facts.collision_integral,
    )  # fmt: skip


@njit(cache=True, nogil=True)
def _smooth_legs(
    grid: PathGrid,
    cells: npt.NDArray[np.int64],
    ends: npt.NDArray[np.int64],
    start_yaw: float,
    yaws: npt.NDArray[np.float64],
    complete: bool,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], PathFacts]:
    """Smooth each leg on its own, so that the smoothed path passes every via point."""
    legs = ends.shape[0]
    if legs == 1:
        return _smoothed(grid, cells, start_yaw, yaws[0] if complete else math.nan)
    parts = []
    first = 0
    for leg in range(legs):
        yaw = yaws[leg] if (complete or leg < legs - 1) else math.nan
        leg_cells = np.ascontiguousarray(cells[first : ends[leg] + 1])
        parts.append(_smoothed(grid, leg_cells, start_yaw, yaw))
        first = ends[leg]
    count = 1
    for leg in range(legs):
        count += parts[leg][0].shape[0] - 1
    points = np.empty((count, 2), np.float64)
    joints = np.empty(legs, np.int64)  # where each leg ends in points
    points[0] = parts[0][0][0]
    at = 0
    for leg in range(legs):
        leg_points = parts[leg][0]
        points[at + 1 : at + leg_points.shape[0]] = leg_points[1:]
        at += leg_points.shape[0] - 1
        joints[leg] = at
    poses = _poses(grid, points, start_yaw, yaws[legs - 1] if complete else math.nan)
    for leg in range(legs - 1):
        if not math.isnan(yaws[leg]):
            poses[joints[leg], 2] = yaws[leg]
    length = integral = 0.0
    p_max = -np.inf
    clearance = np.inf
    for part in parts:
        facts = part[2]
        length += facts.length_cells
        p_max = max(p_max, facts.max_probability)
        clearance = min(clearance, facts.clearance_cells)
        integral += facts.collision_integral
    joined = PathFacts(
        length, _count_turns(points), parts[0][2].zone_counts, p_max, math.nan, clearance,
        integral,
    )  # fmt: skip
    return points, poses, joined


def assemble(
    grid: PathGrid,
    padded: npt.NDArray[np.int64],
    ends: npt.NDArray[np.int64],
    start_yaw: float,
    yaws: npt.NDArray[np.float64],
    *,
    complete: bool,
    smooth: bool,
) -> Assembled:
    """A path of legs joined end to end (``padded`` cells, leg ``i`` ending at index
    ``ends[i]``): its cells, poses and facts, each leg's, and the smoothed path (each leg
    smoothed on its own, so that it passes every via point), in one compiled call.

    ``yaws[i]`` [rad] is the yaw asked at the end of leg ``i`` (NaN: none); with
    ``complete`` false (a partial path) the last leg's is not used.
    """
    cells, poses, facts, legs, points, smooth_poses, smooth_facts = _assemble(
        *grid, padded, ends, float(start_yaw), yaws, bool(complete), bool(smooth)
    )
    smoothed = (points, smooth_poses, PathFacts(*smooth_facts)) if smooth else None
    return Assembled(cells, poses, PathFacts(*facts), legs, smoothed)


def path_grid(
    costs: npt.NDArray[np.float32],
    zone: npt.NDArray[np.uint8],
    blocked: npt.NDArray[np.bool_],
    counts: npt.NDArray[np.int32],
    resolution: float,
    origin: tuple[float, float, float],
) -> PathGrid:
    """A :class:`PathGrid` in the kernels' types."""
    return PathGrid(
        readonly(np.ascontiguousarray(costs).reshape(-1)),
        int(costs.shape[1]),
        readonly(zone),
        readonly(np.ascontiguousarray(blocked).view(np.uint8)),
        readonly(counts),
        readonly(_empty_rings(np.ascontiguousarray(counts, np.int32))),
        float(resolution),
        float(origin[0]),
        float(origin[1]),
        float(origin[2]),
    )
