"""Which cells a polygon or a circle covers, and whether a polygon crosses itself.

Coordinates are in cells of the map frame: ``u`` along the columns, ``v`` along the
rows, so the centre of cell ``[r, c]`` is ``(c + 0.5, r + 0.5)``. The rules are
those of docs/method.md (section "Patches"): a cell is covered when its centre is.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

from cpgm._kernels import readonly

__all__ = ["circle_mask", "polygon_crossing", "polygon_mask"]


@njit(cache=True, nogil=True)
def _polygon_mask(
    u: npt.NDArray[np.float64],
    v: npt.NDArray[np.float64],
    row0: int,
    col0: int,
    out: npt.NDArray[np.bool_],
    crossings: npt.NDArray[np.float64],
) -> None:
    """``out[i, j]``: the centre of cell ``[row0 + i, col0 + j]`` lies inside the polygon.

    Even-odd rule, half-open: along the centre line ``v = r + 0.5`` an edge ``a -> b``
    crosses when ``(v_a > v) != (v_b > v)``, at ``u_a + (v - v_a) * (u_b - u_a) /
    (v_b - v_a)``; a centre is inside when an odd number of crossings lie strictly
    to its right. A centre on a left or bottom edge is therefore inside, one on a
    right or top edge is not, as a point on a cell edge belongs to the cell above
    or to the right.
    """
    n = u.shape[0]
    rows, cols = out.shape
    for i in range(rows):
        centre_v = row0 + i + 0.5
        count = 0
        for k in range(n):
            ua, va = u[k], v[k]
            ub, vb = u[(k + 1) % n], v[(k + 1) % n]
            if (va > centre_v) != (vb > centre_v):
                crossings[count] = ua + (centre_v - va) * (ub - ua) / (vb - va)
                count += 1
        found = np.sort(crossings[:count])
        row = out[i]
        row[:] = False
        for k in range(0, count - 1, 2):
            # Centres c + 0.5 with found[k] <= c + 0.5 < found[k + 1].
            first = max(math.ceil(found[k] - 0.5), col0)
            end = min(math.ceil(found[k + 1] - 0.5), col0 + cols)
            for c in range(first, end):
                row[c - col0] = True


@njit(cache=True, nogil=True)
def _circle_mask(
    centre_u: float,
    centre_v: float,
    radius2: float,
    row0: int,
    col0: int,
    out: npt.NDArray[np.bool_],
) -> None:
    """``out[i, j]``: ``(c + 0.5 - u)^2 + (r + 0.5 - v)^2 <= radius2`` for the cell's centre."""
    rows, cols = out.shape
    for i in range(rows):
        dv = row0 + i + 0.5 - centre_v
        dv2 = dv * dv
        for j in range(cols):
            du = col0 + j + 0.5 - centre_u
            out[i, j] = du * du + dv2 <= radius2


@njit(cache=True, nogil=True, inline="always")
def _orientation(ax: float, ay: float, bx: float, by: float, cx: float, cy: float) -> int:
    cross = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    if cross > 0.0:
        return 1
    if cross < 0.0:
        return -1
    return 0


@njit(cache=True, nogil=True, inline="always")
def _on_segment(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> bool:
    """``p``, collinear with ``a b``, lies within the segment's bounding box."""
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


@njit(cache=True, nogil=True)
def _segments_meet(
    ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float, dy: float
) -> bool:
    """Whether the closed segments ``a b`` and ``c d`` share a point."""
    o1 = _orientation(ax, ay, bx, by, cx, cy)
    o2 = _orientation(ax, ay, bx, by, dx, dy)
    o3 = _orientation(cx, cy, dx, dy, ax, ay)
    o4 = _orientation(cx, cy, dx, dy, bx, by)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True  # each segment's ends lie strictly on both sides of the other
    if o1 == 0 and _on_segment(ax, ay, bx, by, cx, cy):
        return True
    if o2 == 0 and _on_segment(ax, ay, bx, by, dx, dy):
        return True
    if o3 == 0 and _on_segment(cx, cy, dx, dy, ax, ay):
        return True
    return o4 == 0 and _on_segment(cx, cy, dx, dy, bx, by)


@njit(cache=True, nogil=True)
def _polygon_crossing(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> int:
    """The first edge ``i`` (from vertex ``i`` to ``i + 1``) that meets a later edge it
    should not, or -1 for a simple polygon.

    Edges that are not neighbours must not share any point; neighbours share
    their common vertex only (an edge folding back onto the previous one overlaps it).
    """
    n = x.shape[0]
    for i in range(n):
        ax, ay, bx, by = x[i], y[i], x[(i + 1) % n], y[(i + 1) % n]
        # The next edge turns back onto this one when the two are collinear and
        # point in opposite directions.
        cx, cy = x[(i + 2) % n], y[(i + 2) % n]
        folds = (bx - ax) * (cx - bx) + (by - ay) * (cy - by) < 0.0
        if folds and _orientation(ax, ay, bx, by, cx, cy) == 0:
            return i
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue  # neighbours through vertex 0
            if _segments_meet(ax, ay, bx, by, x[j], y[j], x[(j + 1) % n], y[(j + 1) % n]):
                return i
    return -1


def polygon_mask(
    u: npt.NDArray[np.float64], v: npt.NDArray[np.float64], box: tuple[int, int, int, int]
) -> npt.NDArray[np.bool_]:
    """The covered cells of rows ``[row0, row1)`` and columns ``[col0, col1)`` (``box``)."""
    row0, row1, col0, col1 = box
    out = np.empty((row1 - row0, col1 - col0), np.bool_)
    u = readonly(np.ascontiguousarray(u, np.float64))
    v = readonly(np.ascontiguousarray(v, np.float64))
    _polygon_mask(u, v, int(row0), int(col0), out, np.empty(u.shape[0], np.float64))
    return out


def circle_mask(
    centre: tuple[float, float], radius2: float, box: tuple[int, int, int, int]
) -> npt.NDArray[np.bool_]:
    """The covered cells of ``box`` for the disc of squared radius ``radius2`` [cells^2]."""
    row0, row1, col0, col1 = box
    out = np.empty((row1 - row0, col1 - col0), np.bool_)
    _circle_mask(float(centre[0]), float(centre[1]), float(radius2), int(row0), int(col0), out)
    return out


def polygon_crossing(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> int:
    """The first edge of the polygon that crosses or touches another, or -1 when it is simple."""
    return int(
        _polygon_crossing(
            readonly(np.ascontiguousarray(x, np.float64)),
            readonly(np.ascontiguousarray(y, np.float64)),
        )
    )
