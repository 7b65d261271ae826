"""The planners the paper compares, run on the protocol's maps: the tables as plain data.

:func:`compute` returns :class:`Tables`, a JSON-ready dict that
:mod:`paper.report` renders and ``docs/paper/tables.json`` stores. Apart from
the keys whose names start with ``time`` (and the ``run`` section that
``python -m paper`` adds), every value is a function of the protocol and the
core alone: :func:`deterministic` is what the drift test compares.

Means are over the maps of a block; a time is the median of
``protocol.repeats`` runs of one search, and a block's time the mean of its
maps' medians.
"""

from __future__ import annotations

import functools
import itertools
import math
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np

import cpgm
from paper import analysis, published
from paper.protocol import Protocol, State, costmap

__all__ = [
    "FigurePlan",
    "Planner",
    "Tables",
    "compute",
    "deterministic",
    "figure_plans",
    "planners",
    "search_floor_us",
]

DIGITS = 6
"""Decimals kept in the tables: far below what any table shows, far above float noise."""
LENGTH_TOLERANCE_CM = 1e-7
"""Two lengths closer than this are the same: equal step counts summed in other orders."""


@dataclass(frozen=True, slots=True)
class Planner:
    """One planner of the comparison: the core's search with fixed parameters.

    ``corner_cutting`` None follows the block's setting; ``without_cutting_only``
    planners run only in the blocks without corner cutting, where every map is
    solvable for them too. ``baseline`` names the planner it is compared with.
    """

    key: str
    label: str
    mu1: float
    mu2: float
    heuristic: str = "euclidean"
    gamma: float | None = None
    diagonal: bool = True
    corner_cutting: bool | None = None
    without_cutting_only: bool = False
    baseline: str = "traditional"

    def params(self, corner_cutting: bool) -> cpgm.PlannerParams:
        cutting = corner_cutting if self.corner_cutting is None else self.corner_cutting
        return cpgm.PlannerParams(
            mu1=self.mu1,
            mu2=self.mu2,
            gamma=self.gamma,
            heuristic=cpgm.Heuristic.parse(self.heuristic),
            diagonal=self.diagonal,
            corner_cutting=cutting,
            timeout_ms=None,
            smooth=False,
        )

    def as_dict(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "label": self.label,
            "mu1": self.mu1,
            "mu2": self.mu2,
            "heuristic": self.heuristic,
            "gamma": self.gamma,
            "diagonal": self.diagonal,
            "corner_cutting": self.corner_cutting,
            "baseline": self.baseline,
        }


WEIGHTED_GAMMA = 1.5
"""Heuristic weight of the weighted length-only A*: the usual epsilon of weighted A*."""


def mu_key(mu1: float) -> str:
    return f"mu-{mu1:g}"


@functools.lru_cache(maxsize=8)
def planners(protocol: Protocol) -> tuple[Planner, ...]:
    """Every planner the tables use, baselines first."""
    mu1, mu2 = protocol.method_mu
    chosen = [
        Planner("traditional", "traditional A*", 1.0, 0.0, baseline=""),
        Planner(
            "traditional-model", "traditional A*, model heuristic", 1.0, 0.0, "model", baseline=""
        ),
        Planner("method", "this method", mu1, mu2),
        Planner(
            "method-model",
            "this method, model heuristic",
            mu1,
            mu2,
            "model",
            baseline="traditional-model",
        ),
    ]
    for pair in protocol.mu_pairs:
        if pair != protocol.method_mu:
            chosen.append(Planner(mu_key(pair[0]), f"mu1/mu2 = {pair[0]:g}/{pair[1]:g}", *pair))
            chosen.append(
                Planner(
                    mu_key(pair[0]) + "-model",
                    f"mu1/mu2 = {pair[0]:g}/{pair[1]:g}, model heuristic",
                    *pair,
                    heuristic="model",
                    baseline="traditional-model",
                )
            )
    chosen += [
        Planner(
            "weighted-length",
            f"stand-in A: weighted A*, length only, gamma {WEIGHTED_GAMMA:g}",
            1.0,
            0.0,
            gamma=WEIGHTED_GAMMA,
        ),
        Planner("weighted-method", "stand-in B: this method, gamma 1", mu1, mu2, gamma=1.0),
        Planner(
            "traditional-4",
            "traditional A*, 4-connected",
            1.0,
            0.0,
            diagonal=False,
            without_cutting_only=True,
            baseline="",
        ),
        Planner(
            "method-cut",
            "this method, with corner cutting",
            mu1,
            mu2,
            corner_cutting=True,
            without_cutting_only=True,
        ),
    ]
    return tuple(chosen)


def mu_pair_keys(protocol: Protocol, heuristic: str) -> list[tuple[tuple[float, float], str]]:
    """Table 1's rows: each mu pair with the key of its planner."""
    suffix = "" if heuristic == "euclidean" else "-model"
    return [
        (pair, ("method" if pair == protocol.method_mu else mu_key(pair[0])) + suffix)
        for pair in protocol.mu_pairs
    ]


# ------------------------------------------------------------------------- data
class Solvable(TypedDict):
    ratio_percent: int
    pool: int
    solvable_in_pool: int
    maps: list[int]
    tried: int


class Row(TypedDict):
    planner: str
    maps: int
    length_cm: float
    dangerous_pct: float
    grey_pct: float
    dangerous_nodes: float
    grey_nodes: float
    nodes: float
    turns: float
    expanded: float
    optimal: int
    clearance_cm: float
    """Mean over the maps of the path's least clearance (``min_clearance_m``)."""
    touching: int
    """Maps on which the path comes within one cell of an obstacle (beside it)."""
    next_pct: float
    """Mean share of the path's cells with an obstacle among their 8 neighbours [%]."""
    side_pct: float
    """Mean share of the path's cells beside an obstacle's side (4 neighbours) [%]."""
    corner_cuts: float
    """Mean diagonal steps past an obstacle's corner per path."""
    time_us: float


class Versus(TypedDict):
    planner: str
    baseline: str
    shorter: int
    same_length: int
    longer: int
    fewer_dangerous: int
    more_dangerous: int
    fewer_grey: int
    more_grey: int
    fewer_turns: int
    more_turns: int
    fewer_expanded: int
    more_expanded: int
    time_faster: int
    time_ratio: float


class Bounds(TypedDict):
    """What any planner faces on a block's maps, computed apart from the core's search."""

    free_cells: float
    """Mean free cells of a map."""
    danger_cells_pct: float
    """Mean share of the free cells in zone danger [%]."""
    fewest_danger: float
    """Mean over the maps of the fewest danger cells any path has."""
    fewest_danger_range: list[int]
    """Least and largest of those per-map minima."""
    must_expand: dict[str, list[float]]
    """Per planner (Euclidean heuristic): mean cells with ``g* + h < C*``, and ``<= C*``."""


class Block(TypedDict):
    ratio_percent: int
    state: State
    maps: list[int]
    rows: list[Row]
    versus: list[Versus]
    trends: list[Versus]
    """Table 1's weight pairs against each other, per map (the larger mu1 against the smaller)."""
    bounds: Bounds


class Setting(TypedDict):
    corner_cutting: bool
    solvable: list[Solvable]
    blocks: list[Block]
    states: list[Block]


class FigurePath(TypedDict):
    name: str
    planner: str
    corner_cutting: bool
    state: State
    robot_rw_cells: float
    layer: str
    length_cm: float | None
    dangerous_nodes: int | None
    grey_nodes: int | None
    nodes: int | None
    turns: int | None
    cost: float | None
    corner_cuts: int | None
    same_as: str | None
    """An earlier figure of the same map whose path has the very same cells, if any."""
    zone_cells: dict[str, int]


class Figures(TypedDict):
    ratio_percent: int
    map_index: int
    distinct_paths: list[int]
    """Per map of Table 1 (without corner cutting): distinct paths of the weight pairs."""
    paths: list[FigurePath]


class Tables(TypedDict, total=False):
    published: dict[str, Any]
    """The paper's own numbers (:mod:`paper.published`)."""
    protocol: dict[str, Any]
    planners: list[dict[str, Any]]
    settings: list[Setting]
    figures: Figures
    run: dict[str, Any]


# ------------------------------------------------------------------ measuring
@dataclass(frozen=True, slots=True)
class Measure:
    """One planner's path on one map."""

    length_cm: float
    dangerous: int
    grey: int
    nodes: int
    turns: int
    expanded: int
    optimal: bool
    clearance_cells: float
    clearance_cm: float
    next_cells: int
    side_cells: int
    corner_cuts: int
    time_us: float

    @property
    def dangerous_pct(self) -> float:
        return 100.0 * self.dangerous / self.nodes

    @property
    def grey_pct(self) -> float:
        return 100.0 * self.grey / self.nodes

    @property
    def next_pct(self) -> float:
        return 100.0 * self.next_cells / self.nodes

    @property
    def side_pct(self) -> float:
        return 100.0 * self.side_cells / self.nodes


@functools.lru_cache(maxsize=4096)
def _costmap(protocol: Protocol, ratio: int, index: int, state: State) -> cpgm.Cpgm:
    # Solvability and the tables build the same maps; building each once halves the run.
    return costmap(protocol, ratio, index, state)


def _solvable(protocol: Protocol, ratio: int, index: int, state: State, cutting: bool) -> bool:
    traditional = planners(protocol)[0].params(cutting)
    try:
        cpgm.plan(
            _costmap(protocol, ratio, index, state), protocol.start, protocol.goal, traditional
        )
    except cpgm.PlanningError:
        return False
    return True


def select_maps(protocol: Protocol, ratio: int, state: State, cutting: bool) -> Solvable:
    """The first ``maps_per_ratio`` solvable maps of the stream, and the pool's count.

    The stream goes on past the pool when the pool holds too few solvable maps.
    """
    solvable = [i for i in range(protocol.pool) if _solvable(protocol, ratio, i, state, cutting)]
    chosen = solvable[: protocol.maps_per_ratio]
    index = protocol.pool
    limit = 100 * max(protocol.pool, protocol.maps_per_ratio)
    while len(chosen) < protocol.maps_per_ratio:
        if index >= limit:
            raise RuntimeError(f"fewer than {protocol.maps_per_ratio} solvable maps at {ratio} %")
        if _solvable(protocol, ratio, index, state, cutting):
            chosen.append(index)
        index += 1
    return Solvable(
        ratio_percent=ratio,
        pool=protocol.pool,
        solvable_in_pool=len(solvable),
        maps=chosen,
        tried=chosen[-1] + 1,
    )


def _measure(
    result: cpgm.PlanResult,
    times_ms: Sequence[float],
    obstacles: np.ndarray[Any, np.dtype[np.bool_]],
    resolution_m: float,
) -> Measure:
    m = result.metrics
    return Measure(
        length_cm=m.length_m * 100.0,
        dangerous=m.dangerous_nodes,
        grey=m.danger_or_caution_nodes,
        nodes=m.nodes,
        turns=m.turns,
        expanded=m.expanded,
        optimal=m.optimal,
        clearance_cells=m.min_clearance_m / resolution_m,
        clearance_cm=m.min_clearance_m * 100.0,
        next_cells=analysis.next_to_obstacle(obstacles, result.cells),
        side_cells=analysis.next_to_obstacle(obstacles, result.cells, corners=False),
        corner_cuts=analysis.corner_cuts(obstacles, result.cells),
        time_us=statistics.median(times_ms) * 1e3,
    )


def run_maps(
    protocol: Protocol,
    ratio: int,
    state: State,
    maps: Iterable[int],
    chosen: Sequence[Planner],
    cutting: bool,
) -> dict[str, list[Measure]]:
    """Each planner's measures on each map, the timed runs interleaved across planners
    so that a drift of the machine's speed hits every planner alike."""
    workspace = cpgm.SearchWorkspace()
    measures: dict[str, list[Measure]] = {p.key: [] for p in chosen}
    for index in maps:
        grid = _costmap(protocol, ratio, index, state)
        params = [p.params(cutting) for p in chosen]
        results: list[cpgm.PlanResult] = []
        times: list[list[float]] = [[] for _ in chosen]
        for round_ in range(max(1, protocol.repeats)):
            for i, planner_params in enumerate(params):
                result = cpgm.plan(
                    grid, protocol.start, protocol.goal, planner_params, workspace=workspace
                )
                times[i].append(result.metrics.search_ms)
                if round_ == 0:
                    results.append(result)
        obstacles = grid.map.blocked
        for planner, result, planner_times in zip(chosen, results, times, strict=True):
            measures[planner.key].append(
                _measure(result, planner_times, obstacles, protocol.resolution_m)
            )
    return measures


def _mean(values: Iterable[float]) -> float:
    return round(statistics.fmean(values), DIGITS)


def _row(key: str, measures: Sequence[Measure]) -> Row:
    return Row(
        planner=key,
        maps=len(measures),
        length_cm=_mean(m.length_cm for m in measures),
        dangerous_pct=_mean(m.dangerous_pct for m in measures),
        grey_pct=_mean(m.grey_pct for m in measures),
        dangerous_nodes=_mean(m.dangerous for m in measures),
        grey_nodes=_mean(m.grey for m in measures),
        nodes=_mean(m.nodes for m in measures),
        turns=_mean(m.turns for m in measures),
        expanded=_mean(m.expanded for m in measures),
        optimal=sum(m.optimal for m in measures),
        clearance_cm=_mean(m.clearance_cm for m in measures),
        touching=sum(m.clearance_cells <= 1.0 + 1e-9 for m in measures),
        next_pct=_mean(m.next_pct for m in measures),
        side_pct=_mean(m.side_pct for m in measures),
        corner_cuts=_mean(m.corner_cuts for m in measures),
        time_us=_mean(m.time_us for m in measures),
    )


def _count(pairs: Iterable[tuple[float, float]], sign: int, tolerance: float = 0.0) -> int:
    """Pairs ``(value, baseline)`` where value is below (sign -1) or above (+1) baseline."""
    return sum(1 for a, b in pairs if (a - b) * sign > tolerance)


def _versus(
    planner: Planner | tuple[str, str], mine: Sequence[Measure], base: Sequence[Measure]
) -> Versus:
    key, baseline = planner if isinstance(planner, tuple) else (planner.key, planner.baseline)

    def pairs(field: str) -> list[tuple[float, float]]:
        return [(getattr(a, field), getattr(b, field)) for a, b in zip(mine, base, strict=True)]

    lengths = pairs("length_cm")
    shorter = _count(lengths, -1, LENGTH_TOLERANCE_CM)
    longer = _count(lengths, +1, LENGTH_TOLERANCE_CM)
    return Versus(
        planner=key,
        baseline=baseline,
        shorter=shorter,
        same_length=len(lengths) - shorter - longer,
        longer=longer,
        fewer_dangerous=_count(pairs("dangerous_pct"), -1),
        more_dangerous=_count(pairs("dangerous_pct"), +1),
        fewer_grey=_count(pairs("grey_pct"), -1),
        more_grey=_count(pairs("grey_pct"), +1),
        fewer_turns=_count(pairs("turns"), -1),
        more_turns=_count(pairs("turns"), +1),
        fewer_expanded=_count(pairs("expanded"), -1),
        more_expanded=_count(pairs("expanded"), +1),
        time_faster=_count(pairs("time_us"), -1),
        time_ratio=round(statistics.median(a / b for a, b in pairs("time_us")), DIGITS),
    )


def trend_keys(protocol: Protocol) -> list[tuple[str, str]]:
    """Table 1's weight pairs as (larger mu1, smaller mu1) planner keys, Euclidean heuristic."""
    keys = [key for _, key in mu_pair_keys(protocol, "euclidean")]
    return [(b, a) for a, b in itertools.combinations(keys, 2)]


def bounds(
    protocol: Protocol,
    ratio: int,
    state: State,
    maps: Sequence[int],
    chosen: Sequence[Planner],
    cutting: bool,
) -> Bounds:
    """The block's maps as any planner meets them (:mod:`paper.analysis`)."""
    free, danger, fewest = [], [], []
    expand: dict[str, list[tuple[int, int]]] = {}
    by_key = {p.key: p for p in chosen}
    compared = [k for k in ("traditional", "method") if k in by_key]
    for index in maps:
        grid = _costmap(protocol, ratio, index, state)
        counts = grid.zone_counts()
        passable = counts["safe"] + counts["caution"] + counts["danger"]
        free.append(float(protocol.size**2 - counts["obstacle"]))
        danger.append(100.0 * counts["danger"] / max(passable, 1))
        fewest.append(analysis.fewest_danger(grid, protocol.start, protocol.goal, cutting))
        for key in compared:
            params = by_key[key].params(cutting)
            expand.setdefault(key, []).append(
                analysis.must_expand(
                    grid,
                    protocol.start,
                    protocol.goal,
                    params.mu1,
                    params.mu2,
                    params.effective_gamma,
                    params.corner_cutting,
                )
            )
    return Bounds(
        free_cells=_mean(free),
        danger_cells_pct=_mean(danger),
        fewest_danger=_mean(fewest),
        fewest_danger_range=[min(fewest), max(fewest)],
        must_expand={
            key: [_mean(a for a, _ in pairs), _mean(b for _, b in pairs)]
            for key, pairs in expand.items()
        },
    )


def block(
    protocol: Protocol,
    ratio: int,
    state: State,
    maps: list[int],
    chosen: Sequence[Planner],
    cutting: bool,
) -> Block:
    measures = run_maps(protocol, ratio, state, maps, chosen, cutting)
    by_key = {p.key: p for p in chosen}
    versus = [
        _versus(p, measures[p.key], measures[p.baseline])
        for p in chosen
        if p.baseline and p.baseline in by_key
    ]
    trends = [
        _versus((a, b), measures[a], measures[b])
        for a, b in trend_keys(protocol)
        if a in by_key and b in by_key
    ]
    return Block(
        ratio_percent=ratio,
        state=state,
        maps=maps,
        rows=[_row(p.key, measures[p.key]) for p in chosen],
        versus=versus,
        trends=trends,
        bounds=bounds(protocol, ratio, state, maps, chosen, cutting),
    )


STATES: tuple[State, ...] = (1, 2, 3, "1-written", "3-written", "2-worded")
"""The blocks of the collision-state comparison: the core's presets and the variants
of :data:`paper.protocol.VARIANTS`."""


def setting(protocol: Protocol, cutting: bool) -> Setting:
    """Every block of one corner-cutting setting."""
    state = protocol.collision_state
    chosen = [p for p in planners(protocol) if cutting is False or not p.without_cutting_only]
    solvable = [select_maps(protocol, r, state, cutting) for r in protocol.ratios_percent]
    blocks = [
        block(protocol, s["ratio_percent"], state, s["maps"], chosen, cutting) for s in solvable
    ]
    compared = [
        p for p in chosen if p.key in ("traditional", "method", "method-model", "traditional-model")
    ]
    states = []
    for other in STATES:
        maps = select_maps(protocol, protocol.figure_ratio, other, cutting)["maps"]
        states.append(block(protocol, protocol.figure_ratio, other, maps, compared, cutting))
    return Setting(corner_cutting=cutting, solvable=solvable, blocks=blocks, states=states)


# ---------------------------------------------------------------------- figures
@dataclass(frozen=True, slots=True)
class FigurePlan:
    """One picture: a CPGM and, unless it shows the map alone, a planner's path on it.

    ``layer`` is ``"zone"`` (the CPGM's zones) or ``"occupancy"`` (the obstacles alone).
    """

    name: str
    cpgm_map: cpgm.Cpgm
    result: cpgm.PlanResult | None
    planner: str
    corner_cutting: bool
    state: State
    layer: str = "zone"


FIGURE9_PLANNERS: tuple[str, ...] = ("traditional", "method", "weighted-length", "weighted-method")
"""Figure 9's panels: traditional A*, this method, and the stand-ins in the place of the
paper's references [37] and [38]."""

FIGURE9_NAMES: dict[str, str] = {
    "traditional": "traditional",
    "method": "method",
    "weighted-length": "standin-a",
    "weighted-method": "standin-b",
}

ONE_CELL_ROBOT_M = 0.01
"""Radius of the round robot of Figure 7's last panel [m]: one cell, so that fatal cells show."""


def _distinct_paths(protocol: Protocol, index: int) -> int:
    """How many different paths the weight pairs of Table 1 take on map ``index`` of the
    figure ratio, without corner cutting."""
    by_key = {p.key: p for p in planners(protocol)}
    grid = _costmap(protocol, protocol.figure_ratio, index, protocol.collision_state)
    paths = {
        cpgm.plan(grid, protocol.start, protocol.goal, by_key[key].params(False)).cells.tobytes()
        for _, key in mu_pair_keys(protocol, "euclidean")
    }
    return len(paths)


def figure_map(protocol: Protocol) -> tuple[int, list[int]]:
    """The map of Figures 7 to 9, and the number of distinct weight-pair paths on each map.

    Of Table 1's maps without corner cutting (solvable with it too, as its moves are a
    subset), the first on which the weight pairs take the most distinct paths: on
    many maps all pairs take one path, and Figure 8 would show nothing.
    """
    maps = select_maps(protocol, protocol.figure_ratio, protocol.collision_state, False)["maps"]
    distinct = [_distinct_paths(protocol, index) for index in maps]
    return maps[distinct.index(max(distinct))], distinct


def figure8_name(mu1: float, cutting: bool) -> str:
    return f"fig8-mu{mu1:g}-{'cut' if cutting else 'nocut'}".replace(".", "")


def figure9_name(key: str, cutting: bool) -> str:
    return f"fig9-{FIGURE9_NAMES[key]}-{'cut' if cutting else 'nocut'}"


def figure_plans(protocol: Protocol) -> list[FigurePlan]:
    """Figure 7a (the obstacles), 7 (the three collision states, and state 2 for a robot
    of one cell's radius), 8 (the mu pairs) and 9 (traditional A*, this method and the
    two stand-ins), each of 8 and 9 with corner cutting off and on."""
    ratio, index = protocol.figure_ratio, figure_map(protocol)[0]
    by_key = {p.key: p for p in planners(protocol)}
    grid = _costmap(protocol, ratio, index, protocol.collision_state)
    plans = [FigurePlan("fig7a-obstacles", grid, None, "", False, "", "occupancy")]
    plans += [
        FigurePlan(
            f"fig7-state{state}", _costmap(protocol, ratio, index, state), None, "", False, state
        )
        for state in (1, 2, 3)
    ]
    round_robot = cpgm.Robot(ONE_CELL_ROBOT_M, ONE_CELL_ROBOT_M)
    one_cell = cpgm.build_cpgm(
        occupancy_of(protocol, ratio, index), round_robot, protocol.cpgm_params()
    )
    plans.append(FigurePlan("fig7-robot1", one_cell, None, "", False, protocol.collision_state))
    for cutting in (False, True):
        for pair, key in mu_pair_keys(protocol, "euclidean"):
            result = cpgm.plan(grid, protocol.start, protocol.goal, by_key[key].params(cutting))
            plans.append(
                FigurePlan(
                    figure8_name(pair[0], cutting),
                    grid,
                    result,
                    key,
                    cutting,
                    protocol.collision_state,
                )
            )
        for key in FIGURE9_PLANNERS:
            result = cpgm.plan(grid, protocol.start, protocol.goal, by_key[key].params(cutting))
            plans.append(
                FigurePlan(
                    figure9_name(key, cutting), grid, result, key, cutting, protocol.collision_state
                )
            )
    return plans


def occupancy_of(protocol: Protocol, ratio: int, index: int) -> cpgm.OccupancyMap:
    return _costmap(protocol, ratio, index, protocol.collision_state).map


def _figure_path(plan: FigurePlan, earlier: Sequence[FigurePlan]) -> FigurePath:
    counts = plan.cpgm_map.zone_counts()
    zone_cells = {name: counts[name] for name in ("obstacle", "fatal", "danger", "caution", "safe")}
    result = plan.result
    metrics = result.metrics if result is not None else None
    same_as = None
    if result is not None:
        same_as = next(
            (
                other.name
                for other in earlier
                if other.result is not None
                and other.cpgm_map is plan.cpgm_map
                and np.array_equal(other.result.cells, result.cells)
            ),
            None,
        )
    obstacles = plan.cpgm_map.map.blocked
    resolution = plan.cpgm_map.map.resolution
    return FigurePath(
        name=plan.name,
        planner=plan.planner,
        corner_cutting=plan.corner_cutting,
        state=plan.state,
        robot_rw_cells=round(plan.cpgm_map.robot.circumscribed_radius / resolution, DIGITS),
        layer=plan.layer,
        length_cm=None if metrics is None else round(metrics.length_m * 100.0, DIGITS),
        dangerous_nodes=None if metrics is None else metrics.dangerous_nodes,
        grey_nodes=None if metrics is None else metrics.danger_or_caution_nodes,
        nodes=None if metrics is None else metrics.nodes,
        turns=None if metrics is None else metrics.turns,
        cost=None if metrics is None else round(metrics.cost, DIGITS),
        corner_cuts=None if result is None else analysis.corner_cuts(obstacles, result.cells),
        same_as=same_as,
        zone_cells=zone_cells,
    )


# ---------------------------------------------------------------------- the lot
def compute(protocol: Protocol) -> Tables:
    """Every table of docs/paper.md, and the facts the figures' captions state."""
    cpgm.warmup()
    index, distinct = figure_map(protocol)
    plans = figure_plans(protocol)
    return Tables(
        published=published.as_dict(),
        protocol=protocol.as_dict(),
        planners=[p.as_dict() for p in planners(protocol)],
        settings=[setting(protocol, False), setting(protocol, True)],
        figures=Figures(
            ratio_percent=protocol.figure_ratio,
            map_index=index,
            distinct_paths=distinct,
            paths=[_figure_path(plan, plans[:i]) for i, plan in enumerate(plans)],
        ),
    )


def search_floor_us(protocol: Protocol, runs: int = 201) -> float:
    """Median time of a search that expands one cell (start = goal) [us]: the part of
    every time in the tables that is the call itself, not the search."""
    grid = _costmap(
        protocol, protocol.figure_ratio, figure_map(protocol)[0], protocol.collision_state
    )
    params = planners(protocol)[0].params(False)
    workspace = cpgm.SearchWorkspace()
    times = [
        cpgm.plan(
            grid, protocol.start, protocol.start, params, workspace=workspace
        ).metrics.search_ms
        for _ in range(runs)
    ]
    return round(statistics.median(times) * 1e3, 3)


def deterministic(value: Any) -> Any:
    """``value`` without the run's facts and timings: what a recomputation must give again."""
    if isinstance(value, dict):
        return {
            k: deterministic(v)
            for k, v in value.items()
            if k != "run" and not str(k).startswith("time")
        }
    if isinstance(value, list | tuple):
        return [deterministic(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value
