"""The CPGM's layers: distance to the nearest blocked cell, zone, probability, search cost.

The distance computation looks only as far as the look radius (the caution
zone's outer limit): a column sweep capped at that radius, then a row pass that
combines the columns, either over the window (vectorised) or, for wide windows,
by the lower envelope of parabolas.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit

from cpgm._kernels import readonly
from cpgm._kernels.clock import monotonic_ns
from cpgm.model import Zone

__all__ = [
    "MINIMA_BLOCK",
    "Layers",
    "Lut",
    "ZoneRule",
    "build_layers",
    "make_lut",
    "passable_minima",
    "update_layers",
]

_SAFE = int(Zone.SAFE)
_CAUTION = int(Zone.CAUTION)
_DANGER = int(Zone.DANGER)
_FATAL = int(Zone.FATAL)
_OBSTACLE = int(Zone.OBSTACLE)

# The squared distance [cells^2] standing for "no blocked cell within reach":
# larger than any real one (maps are far below 2^20 cells across).
_NONE_NEAR = 1 << 40
# Squared distances below this are classified through a lookup table.
_LUT_SIZE_MAX = 1 << 16
FATAL_COST = 2.0
"""The search cost of a fatal cell: above every probability, so never passable
unless the search is leaving the fatal zone; the search kernel reads it too."""
MEASURED = -1
"""``envelope_from`` for the row pass chosen by measured cost (the default)."""
MEASURED_WINDOWS = (24, 256)
"""Windows [cells] between which the pass is measured: below, the window pass is
always faster, above, the lower envelope."""
_TRIAL_ROWS = 8
"""Rows each pass runs on while being measured (alternately, from the bottom row)."""
_UNMEASURED_FROM = 96
"""Maps too short to measure on (fewer than ``8 * _TRIAL_ROWS`` rows) take the envelope
for windows wider than this."""


class ZoneRule(NamedTuple):
    """How a squared distance to the nearest blocked cell [cells^2] becomes a cell's values."""

    thresholds: npt.NDArray[np.float64]
    """Squared upper limits of zones fatal, danger, caution [cells^2], tolerance included;
    the caution limit is also the look radius."""
    exponential: bool
    decay_per_cell: float
    ri_cells: float
    zone_values: npt.NDArray[np.float64]
    """Zoned-mode probabilities of danger, caution, safe."""
    resolution: float


class Layers(NamedTuple):
    """The arrays a build fills: ``(H, W)`` layers and the ``(H + 2, W + 2)`` search costs."""

    zone: npt.NDArray[np.uint8]
    probability: npt.NDArray[np.float32]
    distance: npt.NDArray[np.float32]
    search: npt.NDArray[np.float32]


class Lut(NamedTuple):
    """The values of the cells at squared distances ``0 .. size - 1`` [cells^2]."""

    zone: npt.NDArray[np.uint8]
    probability: npt.NDArray[np.float32]
    distance: npt.NDArray[np.float32]
    search: npt.NDArray[np.float32]


@njit(cache=True, nogil=True, inline="always")
def _classify(d2: int, rule: ZoneRule) -> tuple[int, float, float]:
    """Zone, probability and distance [m] of a cell at squared distance ``d2`` [cells^2]."""
    thresholds, zone_values = rule.thresholds, rule.zone_values
    if d2 == 0:
        return _OBSTACLE, 1.0, 0.0
    if d2 >= _NONE_NEAR or d2 > thresholds[2]:
        return _SAFE, 0.0 if rule.exponential else zone_values[2], np.inf
    distance_cells = math.sqrt(d2)
    if d2 <= thresholds[0]:
        return _FATAL, 1.0, distance_cells * rule.resolution
    zone = _DANGER if d2 <= thresholds[1] else _CAUTION
    if rule.exponential:
        probability = math.exp(-rule.decay_per_cell * (distance_cells - rule.ri_cells))
    else:
        probability = zone_values[0] if zone == _DANGER else zone_values[1]
    return zone, probability, distance_cells * rule.resolution


@njit(cache=True, nogil=True, inline="always")
def _search_cost(zone: int, probability: float) -> float:
    """What the search pays to enter a cell: ``P``, the fatal cost, or ``inf`` (obstacle)."""
    if zone == _OBSTACLE:
        return np.inf
    if zone == _FATAL:
        return FATAL_COST
    return probability


@njit(cache=True, nogil=True)
def _row_window(f: npt.NDArray[np.int64], window: int, out: npt.NDArray[np.int64]) -> None:
    """``out[c] = min_{|k| <= window} f[window + c + k] + k^2`` (``f`` padded by ``window``)."""
    width = out.shape[0]
    out[:] = f[window : window + width]
    for k in range(1, window + 1):
        kk = k * k
        # Slices keep every index non-negative, so numba emits no wraparound
        # check and LLVM vectorises the loop.
        left = f[window - k : window - k + width]
        right = f[window + k : window + k + width]
        for c in range(width):
            out[c] = min(min(left[c], right[c]) + kk, out[c])


@njit(cache=True, nogil=True)
def _row_envelope(
    f: npt.NDArray[np.int64],
    window: int,
    out: npt.NDArray[np.int64],
    sites: npt.NDArray[np.int64],
    bounds: npt.NDArray[np.float64],
) -> None:
    """Exact ``out[c] = min_q (c - q)^2 + f[window + q]`` by the lower envelope of parabolas.

    Felzenszwalb & Huttenlocher's 1-D pass: O(width) however wide the window.
    """
    width = out.shape[0]
    k = 0
    sites[0] = 0
    bounds[0] = -np.inf
    bounds[1] = np.inf
    for q in range(1, width):
        fq = float(f[window + q]) + q * q
        while True:
            v = sites[k]
            s = (fq - (float(f[window + v]) + v * v)) / (2.0 * (q - v))
            if s > bounds[k]:
                break
            k -= 1  # bounds[0] is -inf, so this stops at k = 0
        k += 1
        sites[k] = q
        bounds[k] = s
        bounds[k + 1] = np.inf
    k = 0
    for c in range(width):
        while bounds[k + 1] < c:
            k += 1
        v = sites[k]
        out[c] = (c - v) * (c - v) + f[window + v]


@njit(cache=True, nogil=True)
def _make_lut(window: int, rule: ZoneRule) -> Lut:
    """The classification of every squared distance below ``(window + 1)^2`` (at most
    ``_LUT_SIZE_MAX`` of them): a build looks the common ones up instead of calling exp."""
    lut_size = min((window + 1) * (window + 1), _LUT_SIZE_MAX)
    lut = Lut(
        np.empty(lut_size, np.uint8),
        np.empty(lut_size, np.float32),
        np.empty(lut_size, np.float32),
        np.empty(lut_size, np.float32),
    )
    for d2 in range(lut_size):
        z, p, d = _classify(d2, rule)
        lut.zone[d2] = z
        lut.probability[d2] = p
        lut.distance[d2] = d
        lut.search[d2] = _search_cost(z, p)
    return lut


@njit(cache=True, nogil=True)
def _build_layers(
    blocked: npt.NDArray[np.uint8],
    window: int,
    rule: ZoneRule,
    lut: Lut,
    out: Layers,
    envelope_from: int,
) -> None:
    """Fill the CPGM layers and the padded search costs (``inf`` where not passable).

    ``blocked`` is 1 for a blocked cell, 0 otherwise. Squared distances
    [cells^2] are exact up to ``window`` cells, the look radius, and larger than
    ``window^2`` beyond it, which is all the zones need: a column sweep caps
    vertical distances at ``window + 1`` and a row pass combines the columns
    within the window (or takes the lower envelope; both are exact, row by row).
    With ``envelope_from`` >= 0 the envelope serves windows wider than it; with
    :data:`MEASURED`, windows inside :data:`MEASURED_WINDOWS` run each pass on
    alternate rows for the first ``2 * _TRIAL_ROWS`` rows, then keep the one whose
    fastest row was faster (a row's minimum shrugs off a preempted one).
    """
    height, width = blocked.shape
    zone, probability, distance, search = out.zone, out.probability, out.distance, out.search
    vertical_cap = min(window, height - 1) + 1  # "no blocked cell within reach"
    none_near = np.int64(_NONE_NEAR)

    lut_size = lut.zone.shape[0]
    lut_zone, lut_probability = lut.zone, lut.probability
    lut_distance, lut_search = lut.distance, lut.search

    # Column sweep, downwards: distance to the nearest blocked cell at or above.
    # The distance layer's memory holds it until the row pass overwrites it.
    down = distance.view(np.int32)
    for c in range(width):
        down[0, c] = vertical_cap * (1 - blocked[0, c])
    for r in range(1, height):
        above, row, blocked_row = down[r - 1], down[r], blocked[r]
        for c in range(width):
            # Arithmetic on the uint8 mask, not a branch on a bool: this vectorises.
            row[c] = min(above[c] + 1, vertical_cap) * (1 - blocked_row[c])

    low, high = MEASURED_WINDOWS
    trial_rows = 0
    if envelope_from >= 0:
        use_envelope = window > envelope_from
    else:
        use_envelope = window > _UNMEASURED_FROM
        if low <= window <= high and height >= 8 * _TRIAL_ROWS:
            trial_rows = 2 * _TRIAL_ROWS
        elif window > high:
            use_envelope = True
    pad = 0 if use_envelope and trial_rows == 0 else window
    fastest_window = fastest_envelope = np.int64(1) << 62
    up = np.full(width, vertical_cap, np.int32)
    f = np.full(width + 2 * pad, none_near, np.int64)
    d2_row = np.empty(width, np.int64)
    sites = np.empty(width, np.int64)
    bounds = np.empty(width + 1, np.float64)

    for c in range(width + 2):
        search[0, c] = np.inf
        search[height + 1, c] = np.inf
    # Column sweep upwards, fused with the row pass and the classification.
    for r in range(height - 1, -1, -1):
        down_row, blocked_row, f_row = down[r], blocked[r], f[pad : pad + width]
        for c in range(width):
            u = min(up[c] + 1, vertical_cap) * (1 - blocked_row[c])
            up[c] = u
            g = np.int64(min(down_row[c], u))
            f_row[c] = none_near if g == vertical_cap else g * g
        trial = height - 1 - r
        if trial < trial_rows:
            started: int = monotonic_ns()  # type: ignore[call-arg]
            if trial % 2 == 0:
                _row_window(f, pad, d2_row)
                fastest_window = min(fastest_window, monotonic_ns() - started)
            else:
                _row_envelope(f, pad, d2_row, sites, bounds)
                fastest_envelope = min(fastest_envelope, monotonic_ns() - started)
            use_envelope = fastest_envelope < fastest_window
        elif use_envelope:
            _row_envelope(f, pad, d2_row, sites, bounds)
        else:
            _row_window(f, pad, d2_row)
        search[r + 1, 0] = np.inf
        search[r + 1, width + 1] = np.inf
        zone_row, probability_row = zone[r], probability[r]
        distance_row, search_row = distance[r], search[r + 1, 1 : width + 1]
        for c in range(width):
            d2 = d2_row[c]
            if d2 < lut_size:
                zone_row[c] = lut_zone[d2]
                probability_row[c] = lut_probability[d2]
                distance_row[c] = lut_distance[d2]
                search_row[c] = lut_search[d2]
            else:
                z, p, d = _classify(d2, rule)
                zone_row[c] = z
                probability_row[c] = p
                distance_row[c] = d
                search_row[c] = _search_cost(z, p)


MINIMA_BLOCK = 64
"""Edge [cells] of the blocks of :func:`passable_minima`."""


@njit(cache=True, nogil=True)
def _passable_minima(
    search: npt.NDArray[np.float32],
    out: npt.NDArray[np.float32],
    block_row0: int,
    block_row1: int,
    block_col0: int,
    block_col1: int,
) -> None:
    """``out[i, j]``: the least search cost ``<= 1`` (a passable cell's probability) in
    block ``(i, j)`` of the padded ``search`` costs' interior, ``inf`` when none is."""
    height, width = search.shape[0] - 2, search.shape[1] - 2
    for i in range(block_row0, block_row1):
        for j in range(block_col0, block_col1):
            least = np.float32(np.inf)
            c0, c1 = j * MINIMA_BLOCK + 1, min((j + 1) * MINIMA_BLOCK, width) + 1
            for r in range(i * MINIMA_BLOCK + 1, min((i + 1) * MINIMA_BLOCK, height) + 1):
                row = search[r]
                for c in range(c0, c1):
                    v = row[c]
                    if v <= 1.0 and v < least:
                        least = v
            out[i, j] = least


# ----------------------------------------------------------------- entry points
def _typed(rule: ZoneRule) -> ZoneRule:
    """``rule`` in the types of the kernels' one specialisation, whatever the caller passed."""
    return ZoneRule(
        np.ascontiguousarray(rule.thresholds, dtype=np.float64),
        bool(rule.exponential),
        float(rule.decay_per_cell),
        float(rule.ri_cells),
        np.ascontiguousarray(rule.zone_values, dtype=np.float64),
        float(rule.resolution),
    )


def make_lut(window: int, rule: ZoneRule) -> Lut:
    """The lookup table of a build exact to ``window`` cells (read-only arrays)."""
    lut = _make_lut(int(window), _typed(rule))
    return Lut(*(readonly(array) for array in lut))


def build_layers(
    blocked: npt.NDArray[np.bool_],
    window: int,
    rule: ZoneRule,
    out: Layers,
    envelope_from: int = MEASURED,
    lut: Lut | None = None,
) -> None:
    """Fill ``out`` from the ``blocked`` mask, exact to ``window`` cells [cells].

    The row pass is chosen by measured cost (:data:`MEASURED`), or is the lower
    envelope for windows wider than ``envelope_from`` cells and the window pass
    otherwise (the benchmarks force each to compare them). ``lut`` is
    :func:`make_lut` of the same ``window`` and ``rule``, made here when not given.
    """
    typed_rule = _typed(rule)
    if lut is None:
        lut = make_lut(window, typed_rule)
    mask = readonly(np.ascontiguousarray(blocked, dtype=np.bool_).view(np.uint8))
    _build_layers(mask, int(window), typed_rule, lut, out, int(envelope_from))


def update_layers(
    blocked: npt.NDArray[np.bool_],
    window: int,
    rule: ZoneRule,
    lut: Lut,
    out: Layers,
    box: tuple[int, int, int, int],
    envelope_from: int = MEASURED,
) -> tuple[int, int, int, int]:
    """Recompute in ``out`` every cell whose values may depend on the cells of ``box``.

    ``box = (row0, row1, col0, col1)`` (half-open) holds every cell whose blocked
    state differs from the one ``out`` was built on. A cell's values depend only
    on the blocked cells within ``window`` cells of it in both axes (beyond, a
    squared distance exceeds the look radius and the cell is safe whatever lies
    there), so the cells to recompute are ``box`` grown by ``window``, and what they
    need to read is ``box`` grown by ``2 * window``: the build runs on that band
    alone, exactly as on the whole map, and its middle is copied into ``out``.
    Returns the recomputed rectangle ``(row0, row1, col0, col1)`` of ``out``'s
    ``(H, W)`` layers (the search costs' is shifted by one row and column).
    """
    height, width = blocked.shape
    row0, row1, col0, col1 = box
    grow = min(int(window), height + width)  # a window past the map reaches the whole map
    inner = (
        max(row0 - grow, 0),
        min(row1 + grow, height),
        max(col0 - grow, 0),
        min(col1 + grow, width),
    )
    band = (
        max(row0 - 2 * grow, 0),
        min(row1 + 2 * grow, height),
        max(col0 - 2 * grow, 0),
        min(col1 + 2 * grow, width),
    )
    rows, cols = band[1] - band[0], band[3] - band[2]
    scratch = Layers(
        np.empty((rows, cols), np.uint8),
        np.empty((rows, cols), np.float32),
        np.empty((rows, cols), np.float32),
        np.empty((rows + 2, cols + 2), np.float32),
    )
    mask = readonly(
        np.ascontiguousarray(blocked[band[0] : band[1], band[2] : band[3]]).view(np.uint8)
    )
    _build_layers(mask, int(window), _typed(rule), lut, scratch, int(envelope_from))
    r0, r1, c0, c1 = inner
    sr0, sr1, sc0, sc1 = r0 - band[0], r1 - band[0], c0 - band[2], c1 - band[2]
    out.zone[r0:r1, c0:c1] = scratch.zone[sr0:sr1, sc0:sc1]
    out.probability[r0:r1, c0:c1] = scratch.probability[sr0:sr1, sc0:sc1]
    out.distance[r0:r1, c0:c1] = scratch.distance[sr0:sr1, sc0:sc1]
    out.search[r0 + 1 : r1 + 1, c0 + 1 : c1 + 1] = scratch.search[
        sr0 + 1 : sr1 + 1, sc0 + 1 : sc1 + 1
    ]
    return inner


def passable_minima(
    search: npt.NDArray[np.float32],
    out: npt.NDArray[np.float32] | None = None,
    box: tuple[int, int, int, int] | None = None,
) -> npt.NDArray[np.float32]:
    """Per :data:`MINIMA_BLOCK` block of the ``(H, W)`` map, the least probability of a
    passable cell (``inf`` where none is), read from the padded search costs.

    Their minimum is the CPGM's ``p_min``; an update recomputes the blocks meeting
    ``box = (row0, row1, col0, col1)`` in ``out`` (a copy of the parent's) only.
    """
    height, width = search.shape[0] - 2, search.shape[1] - 2
    blocks = (
        (height + MINIMA_BLOCK - 1) // MINIMA_BLOCK,
        (width + MINIMA_BLOCK - 1) // MINIMA_BLOCK,
    )
    if out is None:
        out = np.empty(blocks, np.float32)
        box = (0, height, 0, width)
    elif box is None:
        box = (0, height, 0, width)
    row0, row1, col0, col1 = box
    _passable_minima(
        readonly(search),
        out,
        row0 // MINIMA_BLOCK,
        (row1 + MINIMA_BLOCK - 1) // MINIMA_BLOCK,
        col0 // MINIMA_BLOCK,
        (col1 + MINIMA_BLOCK - 1) // MINIMA_BLOCK,
    )
    return out
