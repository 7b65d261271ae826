"""Independent oracles for the tests of ``cpgm``: nothing here calls the code under test.

- :func:`reference_layers` builds the CPGM layers from the method's rules
  (docs/method.md) literally, with ``scipy.ndimage.distance_transform_edt`` for the
  distances and plain numpy for the zone rules and the probabilities.
- :func:`grid_graph` and :func:`optimal_cost` build the improved A*'s graph (8- or
  4-connected, with or without corner cutting, edge ``a -> b`` weighing
  ``mu1 * k + mu2 * P(b)``) and solve it with ``scipy.sparse.csgraph.dijkstra``;
  :func:`escape_graph` is the graph of a start allowed to leave the fatal zone.
- :func:`path_violations`, :func:`path_cost` and friends check and price a path.
- :func:`parse_movingai_map` and :func:`parse_movingai_scen` read the benchmark files.
- The hypothesis strategies at the bottom draw the random maps the property tests use.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
from hypothesis import strategies as st
from scipy.ndimage import distance_transform_edt
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from cpgm import CpgmParams

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

# Zone limits are compared on squared distances in cell units, with this relative
# tolerance (docs/method.md, section 4).
RELATIVE_TOLERANCE = 1e-9

SAFE, CAUTION, DANGER, FATAL, OBSTACLE = 0, 1, 2, 3, 4
"""Zone codes (docs/method.md, section 4)."""

# (drow, dcol, length [cells]); the first four are the 4-connected moves.
STRAIGHT_MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))
DIAGONAL_MOVES = ((-1, -1), (-1, 1), (1, -1), (1, 1))


# ----------------------------------------------------------------------- occupancy
def blocked_mask(cells: npt.ArrayLike, unknown: Literal["obstacle", "free"]) -> BoolArray:
    """Cells that count as obstacles: 1, and -1 when unknown cells are obstacles."""
    values = np.asarray(cells)
    blocked: BoolArray = values == 1
    if unknown == "obstacle":
        blocked = blocked | (values == -1)
    return blocked


def squared_cell_distances(blocked: BoolArray) -> FloatArray:
    """Exact squared distance [cells^2] from each cell centre to the nearest blocked centre.

    ``inf`` everywhere when nothing is blocked. The integers come from the feature
    indices of scipy's EDT, so no square root is ever squared back.
    """
    if not bool(blocked.any()):
        return np.full(blocked.shape, np.inf)
    # distance_transform_edt measures the distance to the nearest zero element.
    _, indices = distance_transform_edt(~blocked, return_indices=True)
    rows, cols = np.indices(blocked.shape)
    d2 = (rows - indices[0]) ** 2 + (cols - indices[1]) ** 2
    return np.asarray(d2, dtype=np.float64)


@dataclass(frozen=True)
class Layers:
    """The CPGM layers as docs/method.md defines them."""

    zone: npt.NDArray[np.uint8]
    probability: npt.NDArray[np.float32]
    distance_m: FloatArray
    """D [m] within the look radius ``safe_factor * Rw``, ``inf`` beyond (by design)."""

    @property
    def passable(self) -> BoolArray:
        return np.asarray(self.zone < FATAL)


def reference_layers(
    blocked: BoolArray,
    resolution: float,
    inscribed_radius: float,
    circumscribed_radius: float,
    *,
    mode: Literal["exponential", "zoned"] = "exponential",
    danger_factor: float = 1.5,
    safe_factor: float = 2.0,
    decay: float | None = None,
    zone_values: tuple[float, float, float] = (0.8, 0.5, 0.3),
    fatal_radius: Literal["circumscribed", "inscribed"] = "circumscribed",
) -> Layers:
    """Zones, probabilities and distances by the method's formulas, one rule at a time."""
    d2 = squared_cell_distances(blocked)

    def within(radius_m: float) -> BoolArray:
        limit = (radius_m / resolution) ** 2
        return np.asarray(d2 <= limit * (1.0 + RELATIVE_TOLERANCE))

    rw = circumscribed_radius
    fatal = inscribed_radius if fatal_radius == "inscribed" else rw
    zone = np.full(blocked.shape, SAFE, np.uint8)  # D > safe_factor * Rw
    zone[within(safe_factor * rw)] = CAUTION
    zone[within(danger_factor * rw)] = DANGER
    zone[within(fatal)] = FATAL
    zone[blocked] = OBSTACLE

    distance = np.sqrt(d2) * resolution  # D [m]; inf stays inf
    probability = np.zeros(blocked.shape, np.float64)
    middle = (zone == DANGER) | (zone == CAUTION)
    if mode == "exponential":
        rate = 1.0 / resolution if decay is None else decay  # [1/m]
        probability[middle] = np.exp(-rate * (distance[middle] - inscribed_radius))
        probability[zone == SAFE] = 0.0
    else:
        probability[zone == DANGER] = zone_values[0]
        probability[zone == CAUTION] = zone_values[1]
        probability[zone == SAFE] = zone_values[2]
    probability[zone >= FATAL] = 1.0

    distance_m = np.where(zone == SAFE, np.inf, distance)
    return Layers(zone, probability.astype(np.float32), distance_m)


# --------------------------------------------------------------------------- graph
def grid_graph(
    passable: BoolArray,
    probability: npt.ArrayLike,
    mu1: float,
    mu2: float,
    *,
    diagonal: bool,
    corner_cutting: bool = False,
) -> csr_array:
    """The search graph: node ``r * W + c``; edge ``a -> b`` weighs ``mu1 * k + mu2 * P(b)``.

    Both ends must be passable; a diagonal edge also needs both orthogonal cells it
    passes to be passable, unless ``corner_cutting``. Zero weights are kept as
    explicit entries, which csgraph treats as edges.
    """
    height, width = passable.shape
    p = np.asarray(probability, dtype=np.float64)
    moves = [(dr, dc, 1.0) for dr, dc in STRAIGHT_MOVES]
    if diagonal:
        moves += [(dr, dc, math.sqrt(2.0)) for dr, dc in DIAGONAL_MOVES]
    rows, cols = np.nonzero(passable)
    sources: list[IntArray] = []
    targets: list[IntArray] = []
    weights: list[FloatArray] = []
    for dr, dc, length in moves:
        r2, c2 = rows + dr, cols + dc
        ok = (r2 >= 0) & (r2 < height) & (c2 >= 0) & (c2 < width)
        a_r, a_c, b_r, b_c = rows[ok], cols[ok], r2[ok], c2[ok]
        ok = passable[b_r, b_c]
        if dr != 0 and dc != 0 and not corner_cutting:
            ok &= passable[a_r + dr, a_c] & passable[a_r, a_c + dc]
        a_r, a_c, b_r, b_c = a_r[ok], a_c[ok], b_r[ok], b_c[ok]
        sources.append(a_r * width + a_c)
        targets.append(b_r * width + b_c)
        weights.append(mu1 * length + mu2 * p[b_r, b_c])
    source = np.concatenate(sources)
    target = np.concatenate(targets)
    weight = np.concatenate(weights)
    # Build CSR by hand so that nothing sums or drops entries (each pair is unique).
    order = np.lexsort((target, source))
    source, target, weight = source[order], target[order], weight[order]
    indptr = np.zeros(height * width + 1, np.int64)
    np.add.at(indptr, source + 1, 1)
    return csr_array((weight, target, np.cumsum(indptr)), shape=(height * width, height * width))


def escape_graph(
    zone: npt.NDArray[np.uint8],
    probability: npt.ArrayLike,
    mu1: float,
    mu2: float,
    fatal_step_cost: float,
    *,
    corner_cutting: bool = False,
) -> csr_array:
    """The graph of a start allowed to leave the fatal zone, from the rule as stated.

    From a fatal cell a step may enter any cell but an obstacle, at ``fatal_step_cost``
    extra into a fatal one, and a diagonal may not pass an obstacle's corner; from a
    passable cell only passable cells, past passable corners. (A path that has left
    the fatal zone therefore never enters it again.) With ``corner_cutting`` a
    diagonal step may pass any corner, as in :func:`grid_graph`.
    """
    height, width = zone.shape
    p = np.asarray(probability, dtype=np.float64)
    rows, cols, weights = [], [], []
    moves = [(dr, dc, 1.0) for dr, dc in STRAIGHT_MOVES]
    moves += [(dr, dc, math.sqrt(2.0)) for dr, dc in DIAGONAL_MOVES]
    for r in range(height):
        for c in range(width):
            if zone[r, c] == OBSTACLE:
                continue
            leaving = zone[r, c] == FATAL
            limit = OBSTACLE if leaving else FATAL
            for dr, dc, length in moves:
                r2, c2 = r + dr, c + dc
                if not (0 <= r2 < height and 0 <= c2 < width) or zone[r2, c2] >= limit:
                    continue
                corner_blocked = zone[r2, c] >= limit or zone[r, c2] >= limit
                if dr and dc and not corner_cutting and corner_blocked:
                    continue
                extra = fatal_step_cost if zone[r2, c2] == FATAL else 0.0
                rows.append(r * width + c)
                cols.append(r2 * width + c2)
                weights.append(mu1 * length + mu2 * p[r2, c2] + extra)
    n = height * width
    return csr_array((weights, (rows, cols)), shape=(n, n))


def optimal_cost(
    passable: BoolArray,
    probability: npt.ArrayLike,
    start: tuple[int, int],
    goal: tuple[int, int],
    mu1: float,
    mu2: float,
    *,
    diagonal: bool = True,
    corner_cutting: bool = False,
) -> float:
    """Minimum path cost from ``start`` to ``goal`` (``inf`` when unreachable)."""
    costs = costs_from(
        passable, probability, start, mu1, mu2, diagonal=diagonal, corner_cutting=corner_cutting
    )
    return float(costs[goal])


def costs_from(
    passable: BoolArray,
    probability: npt.ArrayLike,
    start: tuple[int, int],
    mu1: float,
    mu2: float,
    *,
    diagonal: bool = True,
    corner_cutting: bool = False,
) -> FloatArray:
    """``(H, W)`` minimum path costs from ``start`` to every cell (``inf`` unreachable)."""
    height, width = passable.shape
    graph = grid_graph(
        passable, probability, mu1, mu2, diagonal=diagonal, corner_cutting=corner_cutting
    )
    costs = dijkstra(graph, directed=True, indices=start[0] * width + start[1])
    return np.asarray(costs).reshape(height, width)


def count_optimal_paths(
    passable: BoolArray,
    probability: npt.ArrayLike,
    start: tuple[int, int],
    goal: tuple[int, int],
    mu1: float,
    mu2: float,
    *,
    diagonal: bool = True,
) -> int:
    """How many distinct minimum-cost paths join ``start`` and ``goal`` (weights > 0)."""
    width = passable.shape[1]
    graph = grid_graph(passable, probability, mu1, mu2, diagonal=diagonal)
    s, g = start[0] * width + start[1], goal[0] * width + goal[1]
    from_start = dijkstra(graph, directed=True, indices=s)
    to_goal = dijkstra(graph.T.tocsr(), directed=True, indices=g)
    best = from_start[g]
    if not math.isfinite(best):
        return 0
    coo = graph.tocoo()
    tight = np.isclose(
        from_start[coo.row] + coo.data + to_goal[coo.col], best, rtol=1e-12, atol=1e-12
    )
    ways = np.zeros(graph.shape[0], dtype=object)
    ways[s] = 1
    edges = sorted(
        zip(coo.row[tight].tolist(), coo.col[tight].tolist(), strict=True),
        key=lambda edge: from_start[edge[0]],
    )
    for a, b in edges:
        ways[b] += ways[a]
    return int(ways[g])


# ---------------------------------------------------------------------------- paths
def path_violations(
    cells: npt.ArrayLike,
    passable: BoolArray,
    *,
    diagonal: bool = True,
    corner_cutting: bool = False,
) -> list[str]:
    """Everything wrong with ``cells`` as a path on ``passable`` (empty when valid).

    With ``corner_cutting`` a diagonal step may pass any corner, blocked or not.
    """
    path = np.asarray(cells)
    problems: list[str] = []
    if path.ndim != 2 or path.shape[1] != 2 or path.shape[0] == 0:
        return [f"path has shape {path.shape}"]
    height, width = passable.shape
    for r, c in path.tolist():
        if not (0 <= r < height and 0 <= c < width):
            problems.append(f"cell {[r, c]} is outside the grid")
        elif not passable[r, c]:
            problems.append(f"cell {[r, c]} is not passable")
    if problems:
        return problems
    for (r0, c0), (r1, c1) in zip(path[:-1].tolist(), path[1:].tolist(), strict=True):
        dr, dc = r1 - r0, c1 - c0
        if max(abs(dr), abs(dc)) != 1:
            problems.append(f"step {[r0, c0]} -> {[r1, c1]} is not to a neighbour")
        elif dr != 0 and dc != 0:
            if not diagonal:
                problems.append(f"diagonal step {[r0, c0]} -> {[r1, c1]} on a 4-connected grid")
            elif not corner_cutting and not (passable[r0 + dr, c0] and passable[r0, c0 + dc]):
                problems.append(f"step {[r0, c0]} -> {[r1, c1]} cuts a corner")
    return problems


def step_lengths(cells: npt.ArrayLike) -> FloatArray:
    """Length [cells] of each step: 1 straight, sqrt(2) diagonal."""
    steps = np.abs(np.diff(np.asarray(cells), axis=0))
    return np.where(steps.sum(axis=1) == 2, math.sqrt(2.0), 1.0)


def path_cost(cells: npt.ArrayLike, probability: npt.ArrayLike, mu1: float, mu2: float) -> float:
    """Sum over the steps ``a -> b`` of ``mu1 * k + mu2 * P(b)`` (formula 6)."""
    path = np.asarray(cells)
    p = np.asarray(probability, dtype=np.float64)
    total = 0.0
    for length, (r, c) in zip(step_lengths(path).tolist(), path[1:].tolist(), strict=True):
        total += mu1 * length + mu2 * float(p[r, c])
    return total


def exact_clearance(blocked: BoolArray, cells: npt.ArrayLike) -> float:
    """Least distance [cells] from a cell of ``cells`` to a blocked cell, by scipy's EDT.

    On a map with no blocked cell: to the nearest cell outside the map.
    """
    path = np.asarray(cells).reshape(-1, 2)
    rows, cols = path[:, 0], path[:, 1]
    if not blocked.any():
        height, width = blocked.shape
        edge = np.minimum.reduce([rows + 1, cols + 1, height - rows, width - cols])
        return float(edge.min())
    distance = distance_transform_edt(~blocked)
    return float(np.asarray(distance)[rows, cols].min())


def collision_integral(cells: npt.ArrayLike, probability: npt.ArrayLike) -> float:
    """Integral of P ds along the grid path [cells]: half of each step in each of its cells."""
    path = np.asarray(cells)
    p = np.asarray(probability, dtype=np.float64)[path[:, 0], path[:, 1]]
    return float((step_lengths(path) * (p[:-1] + p[1:]) / 2.0).sum())


def swept_cells(a: tuple[float, float], b: tuple[float, float]) -> set[tuple[int, int]]:
    """Cells whose closed square meets the segment ``a -> b`` (cell coordinates, centres whole).

    Exact: Liang-Barsky clipping of the segment against each candidate square in
    rational arithmetic, so a segment through a corner meets all four cells there.
    """
    (r0, c0), (r1, c1) = (Fraction(v) for v in a), (Fraction(v) for v in b)
    swept = set()
    for r in range(math.floor(min(r0, r1)) - 1, math.ceil(max(r0, r1)) + 2):
        for c in range(math.floor(min(c0, c1)) - 1, math.ceil(max(c0, c1)) + 2):
            low, high = Fraction(0), Fraction(1)
            ok = True
            for start, delta, centre in ((r0, r1 - r0, r), (c0, c1 - c0, c)):
                lo, hi = centre - Fraction(1, 2), centre + Fraction(1, 2)
                if delta == 0:
                    if not lo <= start <= hi:
                        ok = False
                    continue
                t0, t1 = (lo - start) / delta, (hi - start) / delta
                low, high = max(low, min(t0, t1)), min(high, max(t0, t1))
            if ok and low <= high:
                swept.add((r, c))
    return swept


def swept_integral(
    a: tuple[float, float], b: tuple[float, float], probability: npt.ArrayLike
) -> float:
    """Integral of P ds along the segment ``a -> b`` [cells], by fine sampling (a check)."""
    p = np.asarray(probability, dtype=np.float64)
    length = math.dist(a, b)
    samples = max(int(length * 400), 2)
    t = (np.arange(samples) + 0.5) / samples
    rows = np.floor(a[0] + t * (b[0] - a[0]) + 0.5).astype(int)
    cols = np.floor(a[1] + t * (b[1] - a[1]) + 0.5).astype(int)
    return float(p[rows, cols].sum() * length / samples)


def count_turns(cells: npt.ArrayLike) -> int:
    """Direction changes between consecutive steps."""
    path = np.asarray(cells).tolist()
    steps = [(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(path)]
    return sum(1 for s, t in itertools.pairwise(steps) if s != t)


def cell_centre(
    row: float, col: float, resolution: float, origin: tuple[float, float, float]
) -> tuple[float, float]:
    """World centre of a cell (docs/method.md, section 2; rotated by the origin's yaw)."""
    local_x, local_y = (col + 0.5) * resolution, (row + 0.5) * resolution
    x0, y0, yaw = origin
    return (
        x0 + math.cos(yaw) * local_x - math.sin(yaw) * local_y,
        y0 + math.sin(yaw) * local_x + math.cos(yaw) * local_y,
    )


# ------------------------------------------------------------------------ MovingAI
def parse_movingai_map(path: Path) -> BoolArray:
    """Blocked cells of a MovingAI ``.map``: every symbol but ``.`` and ``G``."""
    lines = path.read_text().splitlines()
    height = int(next(line.split()[1] for line in lines if line.startswith("height")))
    body = lines[lines.index("map") + 1 :][:height]
    return np.array([[ch not in ".G" for ch in row] for row in body], dtype=np.bool_)


@dataclass(frozen=True)
class ScenarioLine:
    """A ``.scen`` line, cells as ``(row, col)`` (the file's y is the row, x the column)."""

    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def parse_movingai_scen(path: Path) -> list[ScenarioLine]:
    lines = path.read_text().splitlines()
    assert lines[0].startswith("version")
    result = []
    for line in lines[1:]:
        if not line.strip():
            continue
        _bucket, _name, _w, _h, sx, sy, gx, gy, length = line.split("\t")
        result.append(ScenarioLine((int(sy), int(sx)), (int(gy), int(gx)), float(length)))
    return result


# ------------------------------------------------------------------------- patches
Point = tuple[Fraction, Fraction]


def polygon_cells(vertices: list[Point], shape: tuple[int, int]) -> BoolArray:
    """Cells whose centre ``(col + 1/2, row + 1/2)`` lies in the polygon (``(u, v)`` cell
    units of the map frame, exact): even-odd, a centre on a left or bottom edge inside,
    on a right or top edge outside (docs/method.md, "Patches"), checked cell by cell."""
    height, width = shape
    out = np.zeros(shape, np.bool_)
    n = len(vertices)
    for r in range(height):
        v = Fraction(2 * r + 1, 2)
        for c in range(width):
            u = Fraction(2 * c + 1, 2)
            inside = False
            for k in range(n):
                (ua, va), (ub, vb) = vertices[k], vertices[(k + 1) % n]
                if (va > v) != (vb > v) and u < ua + (v - va) * (ub - ua) / (vb - va):
                    inside = not inside
            out[r, c] = inside
    return out


def circle_cells(centre: Point, radius: Fraction, shape: tuple[int, int]) -> BoolArray:
    """Cells whose centre lies in the closed disc (cell units, exact)."""
    rows, cols = np.indices(shape)
    out = np.zeros(shape, np.bool_)
    for r, c in zip(rows.ravel().tolist(), cols.ravel().tolist(), strict=True):
        du = Fraction(2 * c + 1, 2) - centre[0]
        dv = Fraction(2 * r + 1, 2) - centre[1]
        out[r, c] = du * du + dv * dv <= radius * radius
    return out


def _orientation(a: Point, b: Point, c: Point) -> int:
    cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    return (cross > 0) - (cross < 0)


def _segment_points_meet(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Whether the closed segments ``a b`` and ``c d`` share a point (exact)."""

    def within(p: Point, q: Point, x: Point) -> bool:
        return min(p[0], q[0]) <= x[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= x[1] <= max(
            p[1], q[1]
        )

    o1, o2 = _orientation(a, b, c), _orientation(a, b, d)
    o3, o4 = _orientation(c, d, a), _orientation(c, d, b)
    if o1 * o2 < 0 and o3 * o4 < 0:
        return True
    return (
        (o1 == 0 and within(a, b, c))
        or (o2 == 0 and within(a, b, d))
        or (o3 == 0 and within(c, d, a))
        or (o4 == 0 and within(c, d, b))
    )


def is_simple_polygon(vertices: list[Point]) -> bool:
    """No two edges share a point, except neighbours their common vertex (exact)."""
    n = len(vertices)
    edges = [(vertices[k], vertices[(k + 1) % n]) for k in range(n)]
    for i, j in itertools.combinations(range(n), 2):
        (a, b), (c, d) = edges[i], edges[j]
        if j == i + 1 or (i == 0 and j == n - 1):
            shared = b if j == i + 1 else a
            other_i = a if j == i + 1 else b
            other_j = d if j == i + 1 else c
            # Neighbours overlap beyond the shared vertex only when collinear and folding back.
            if _orientation(other_i, shared, other_j) == 0:
                back = (shared[0] - other_i[0]) * (other_j[0] - shared[0]) + (
                    shared[1] - other_i[1]
                ) * (other_j[1] - shared[1])
                if back < 0:
                    return False
            continue
        if _segment_points_meet(a, b, c, d):
            return False
    return True


# ----------------------------------------------------------- property-test inputs
RESOLUTIONS = (1.0, 0.3, 0.1, 0.07, 0.05, 0.025)
UNKNOWN_POLICIES: list[Literal["obstacle", "free"]] = ["obstacle", "free"]


@st.composite
def occupancy_grids(draw: st.DrawFn, max_side: int = 64) -> npt.NDArray[np.int8]:
    """Grids of 0 free, 1 occupied, -1 unknown: noise, rectangles, empty, full, one dot."""
    height = draw(st.integers(1, max_side), label="height")
    width = draw(st.integers(1, max_side), label="width")
    kind = draw(st.sampled_from(["noise", "rectangles", "empty", "full", "dot"]), label="kind")
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1), label="seed"))
    grid = np.zeros((height, width), np.int8)
    if kind == "noise":
        density = draw(st.floats(0.0, 0.6), label="density")
        grid[rng.random((height, width)) < density] = 1
    elif kind == "rectangles":
        for _ in range(draw(st.integers(1, 8), label="rectangles")):
            r0, r1 = sorted(rng.integers(0, height + 1, size=2).tolist())
            c0, c1 = sorted(rng.integers(0, width + 1, size=2).tolist())
            grid[r0 : r1 + 1, c0 : c1 + 1] = 1
    elif kind == "full":
        grid[:] = 1
    elif kind == "dot":
        grid[int(rng.integers(height)), int(rng.integers(width))] = 1
    unknown_share = draw(st.sampled_from([0.0, 0.0, 0.05, 0.2]), label="unknown share")
    grid[(rng.random((height, width)) < unknown_share) & (grid == 0)] = -1
    return grid


@st.composite
def robot_radii(draw: st.DrawFn, resolution: float) -> tuple[float, float]:
    """``(Ri, Rw)`` [m]; Rw often sits exactly on a cell distance (sqrt of an integer)."""
    rw_cells = draw(
        st.one_of(
            st.just(0.0),
            st.integers(1, 40).map(math.sqrt),  # D = Rw exactly at d2 = n
            st.integers(1, 6).map(float),
            st.floats(0.0, 6.0),
            st.sampled_from([12.0, 25.0, 33.5]),  # look radii past the envelope switch
        ),
        label="Rw [cells]",
    )
    rw = rw_cells * resolution
    ri = rw * draw(st.sampled_from([0.0, 0.5, 1.0]) | st.floats(0.0, 1.0), label="Ri / Rw")
    return min(ri, rw), rw


@dataclass(frozen=True)
class CpgmChoice:
    mode: Literal["exponential", "zoned"]
    danger_factor: float
    safe_factor: float
    decay: float | None
    zone_values: tuple[float, float, float]
    fatal_radius: Literal["circumscribed", "inscribed"] = "circumscribed"

    def params(self) -> CpgmParams:
        return CpgmParams(
            self.mode,
            self.danger_factor,
            self.safe_factor,
            self.decay,
            self.zone_values,
            self.fatal_radius,
        )


@st.composite
def cpgm_choices(draw: st.DrawFn, resolution: float) -> CpgmChoice:
    mode: Literal["exponential", "zoned"] = draw(
        st.sampled_from(["exponential", "zoned"]), label="mode"
    )
    danger = draw(st.sampled_from([1.0, 1.5, 2.0]) | st.floats(1.0, 3.0), label="danger_factor")
    safe = danger + draw(st.sampled_from([0.0, 0.5, 1.0]) | st.floats(0.0, 2.0), label="extra")
    decay = draw(
        st.none() | st.floats(0.2, 5.0).map(lambda per_cell: per_cell / resolution), label="decay"
    )
    probability = st.floats(0.0, 1.0)
    values = draw(
        st.just((0.8, 0.5, 0.3)) | st.tuples(probability, probability, probability),
        label="zone_values",
    )
    fatal_radius: Literal["circumscribed", "inscribed"] = draw(
        st.sampled_from(["circumscribed", "circumscribed", "inscribed"]), label="fatal_radius"
    )
    return CpgmChoice(mode, danger, safe, decay, values, fatal_radius)
