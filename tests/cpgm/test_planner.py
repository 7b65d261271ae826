"""cpgm.planner: the improved A* (formulas 6 and 7), its paths and its metrics.

Oracles: hand-drawn maps with unique optimal paths, the MovingAI benchmark's
optimal lengths, and Dijkstra (``scipy.sparse.csgraph``) on the same graph.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from cpgm import (
    MOTIONS,
    Cancelled,
    Cpgm,
    CpgmParams,
    GoalBlocked,
    Heuristic,
    NoPath,
    OccupancyMap,
    PathMetrics,
    PathZoneCounts,
    PlannerParams,
    PlanResult,
    Robot,
    SearchWorkspace,
    StartBlocked,
    build_cpgm,
    build_landmarks,
    plan,
    plan_world,
    read_movingai,
    read_movingai_scenarios,
)
from cpgm._kernels import search as search_kernel
from tests.cpgm import reference
from tests.cpgm.reference import (
    RESOLUTIONS,
    UNKNOWN_POLICIES,
    Layers,
    cpgm_choices,
    occupancy_grids,
    reference_layers,
    robot_radii,
)

SQRT2 = math.sqrt(2.0)
S, C, D, F, X = 0, 1, 2, 3, 4


def cpgm_of(
    grid: npt.ArrayLike,
    robot: Robot | None = None,
    params: CpgmParams | None = None,
    resolution: float = 1.0,
) -> Cpgm:
    occupancy = OccupancyMap.from_grid(grid, resolution)
    return build_cpgm(occupancy, robot or Robot.circle(0.0), params)


def plan_any(
    c: Cpgm, start: tuple[int, int], goal: tuple[int, int], params: PlannerParams, **options: Any
) -> PlanResult:
    """:func:`plan`, building the landmark tables first when the heuristic needs them."""
    if params.heuristic is Heuristic.LANDMARKS and "landmarks" not in options:
        options["landmarks"] = build_landmarks(c, params)
    return plan(c, start, goal, params, **options)


def assert_valid_path(
    result: PlanResult,
    c: Cpgm,
    start: tuple[int, int],
    goal: tuple[int, int],
    diagonal: bool = True,
) -> None:
    cells = result.cells
    assert cells.shape == (cells.shape[0], 2)
    assert tuple(cells[0]) == start
    assert tuple(cells[-1]) == goal
    assert reference.path_violations(cells, ~c.blocked, diagonal=diagonal) == []


# ------------------------------------------------------------------ motion model
def test_motion_model_is_the_spec_table() -> None:
    assert MOTIONS[:4] == ((-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0))
    assert {(dr, dc) for dr, dc, _ in MOTIONS[4:]} == {(-1, -1), (-1, 1), (1, -1), (1, 1)}
    assert all(length == SQRT2 for _, _, length in MOTIONS[4:])


# ------------------------------------------------------------- hand-drawn paths
def test_open_diagonal(traditional: PlannerParams) -> None:
    c = cpgm_of(np.zeros((3, 3), np.int8))
    result = plan(c, (0, 0), (2, 2), traditional)
    assert result.cells.tolist() == [[0, 0], [1, 1], [2, 2]]
    assert result.metrics.cost == pytest.approx(2 * SQRT2, rel=1e-12)


def test_no_corner_cutting_past_a_single_cell(traditional: PlannerParams) -> None:
    # The diagonal (0, 0) -> (1, 1) would brush the occupied cell (0, 1).
    c = cpgm_of([[0, 1], [0, 0]])
    result = plan(c, (0, 0), (1, 1), traditional)
    assert result.cells.tolist() == [[0, 0], [1, 0], [1, 1]]
    assert result.metrics.cost == 2.0
    # Between two diagonal obstacles there is no way through at all.
    with pytest.raises(NoPath):
        plan(cpgm_of([[0, 1], [1, 0]]), (0, 0), (1, 1), traditional)


def test_u_turn_around_a_wall_does_not_cut_its_end(traditional: PlannerParams) -> None:
    #   S . . .
    #   # # # .
    #   G . . .
    # Cutting the corner at (1, 2) would give 2 + 2 sqrt(2) + 2; the only legal
    # shortest path goes round the wall's end, 8 straight steps.
    c = cpgm_of([[0, 0, 0, 0], [1, 1, 1, 0], [0, 0, 0, 0]])
    expected = [[0, 0], [0, 1], [0, 2], [0, 3], [1, 3], [2, 3], [2, 2], [2, 1], [2, 0]]
    for heuristic in Heuristic:
        params = dataclasses.replace(traditional, heuristic=heuristic)
        result = plan_any(c, (0, 0), (2, 0), params)
        assert result.cells.tolist() == expected
        assert result.metrics.cost == 8.0
        assert result.metrics.turns == 2
    assert reference.count_optimal_paths(~c.blocked, c.probability, (0, 0), (2, 0), 1.0, 0.0) == 1


def test_four_connected_search_takes_no_diagonal() -> None:
    c = cpgm_of(np.zeros((3, 4), np.int8))
    params = PlannerParams(mu1=1.0, mu2=0.0, diagonal=False)
    result = plan(c, (0, 0), (2, 3), params)
    steps = np.abs(np.diff(result.cells, axis=0)).sum(axis=1)
    assert steps.tolist() == [1] * 5
    assert result.metrics.cost == 5.0
    assert result.metrics.length_cells == 5.0
    # 4-connected, the blocked diagonal neighbour does not matter either.
    c = cpgm_of([[0, 1], [0, 0]])
    assert plan(c, (0, 0), (1, 1), params).cells.tolist() == [[0, 0], [1, 0], [1, 1]]


def test_start_equal_to_goal_is_a_one_cell_path() -> None:
    c = cpgm_of(np.zeros((3, 3), np.int8), Robot.circle(0.0), CpgmParams(mode="zoned"))
    result = plan(c, (1, 2), (1, 2))
    assert result.cells.tolist() == [[1, 2]]
    m = result.metrics
    assert (m.cost, m.length_cells, m.length_m, m.turns, m.nodes) == (0.0, 0.0, 0.0, 0, 1)
    assert m.expanded == 1
    assert m.zone_counts == PathZoneCounts(safe=1, caution=0, danger=0)
    assert m.max_probability == m.mean_probability == pytest.approx(0.3)
    # No obstacle anywhere: the clearance is to the map's edge, one cell right of [1, 2].
    assert m.min_clearance_m == 1.0


# A 5 x 7 map, resolution 0.5 m, obstacles at (3, 2), (4, 2) and (3, 4); the robot
# has Rw = 0.25 m (half a cell) and the factors are 2 and 3, so orthogonal
# neighbours of an obstacle (D = 1 cell) are danger, diagonal ones (D = sqrt 2)
# caution, and everything 2 cells away or more safe. Zoned mode: 0.8 / 0.5 / 0.3.
CLEAR = [
    [0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0],
    [0, 0, 1, 0, 1, 0, 0],
    [0, 0, 1, 0, 0, 0, 0],
]
CLEAR_ZONES = [
    [S, S, S, S, S, S, S],
    [S, S, S, S, S, S, S],
    [S, C, D, C, D, C, S],
    [S, D, X, D, X, D, S],
    [S, D, X, D, D, C, S],
]
CLEAR_START, CLEAR_GOAL = (3, 0), (2, 5)


def clear_map() -> Cpgm:
    c = cpgm_of(CLEAR, Robot(0.0, 0.25), CpgmParams("zoned", 2.0, 3.0), resolution=0.5)
    assert c.zone.tolist() == CLEAR_ZONES
    return c


def test_traditional_a_star_hugs_the_obstacles(traditional: PlannerParams) -> None:
    # Row 3 is closed at column 2 and rising later would cut that obstacle's
    # corner, so the unique shortest path rises at once and runs along row 2.
    c = clear_map()
    result = plan(c, CLEAR_START, CLEAR_GOAL, traditional)
    assert result.cells.tolist() == [[3, 0], [2, 1], [2, 2], [2, 3], [2, 4], [2, 5]]
    m = result.metrics
    assert m.cost == pytest.approx(4 + SQRT2, rel=1e-12)
    assert m.length_cells == pytest.approx(4 + SQRT2, rel=1e-12)
    assert m.length_m == pytest.approx((4 + SQRT2) * 0.5, rel=1e-12)
    assert m.turns == 1
    assert m.nodes == 6
    assert m.zone_counts == PathZoneCounts(safe=1, caution=3, danger=2)
    assert m.danger_or_caution_nodes == 5
    assert m.danger_or_caution_ratio == pytest.approx(5 / 6)
    assert m.dangerous_nodes == 2
    assert m.dangerous_node_ratio == pytest.approx(2 / 6)
    assert m.min_clearance_m == pytest.approx(0.5)  # one cell
    assert m.max_probability == pytest.approx(0.8)
    assert m.mean_probability == pytest.approx((0.3 + 0.5 + 0.8 + 0.5 + 0.8 + 0.5) / 6)
    assert m.optimal
    counted = reference.count_optimal_paths(
        ~c.blocked, c.probability, CLEAR_START, CLEAR_GOAL, 1.0, 0.0
    )
    assert counted == 1


@pytest.mark.parametrize("heuristic", list(Heuristic))
def test_improved_a_star_keeps_clear(heuristic: Heuristic) -> None:
    # With the paper's mu1 = 0.3, mu2 = 0.7 the path climbs to the safe row 1:
    # cost 0.3 (2 + 3 sqrt 2) + 0.7 (0.5 + 0.3 + 0.3 + 0.3 + 0.5) = 3.2028
    # against 0.3 (4 + sqrt 2) + 0.7 (0.5 + 0.8 + 0.5 + 0.8 + 0.5) = 3.7943 along row 2.
    c = clear_map()
    params = PlannerParams(heuristic=heuristic)
    result = plan_any(c, CLEAR_START, CLEAR_GOAL, params)
    assert result.cells.tolist() == [[3, 0], [2, 1], [1, 2], [1, 3], [1, 4], [2, 5]]
    m = result.metrics
    assert m.cost == pytest.approx(0.3 * (2 + 3 * SQRT2) + 0.7 * 1.9, rel=1e-6)
    assert m.length_cells == pytest.approx(2 + 3 * SQRT2, rel=1e-12)
    assert m.turns == 2
    assert m.nodes == 6
    assert m.zone_counts == PathZoneCounts(safe=4, caution=2, danger=0)
    assert m.dangerous_nodes == 0
    assert m.dangerous_node_ratio == 0.0
    assert m.min_clearance_m == pytest.approx(SQRT2 * 0.5, rel=1e-6)
    assert m.max_probability == pytest.approx(0.5)
    assert m.mean_probability == pytest.approx(2.2 / 6)
    assert m.optimal
    counted = reference.count_optimal_paths(
        ~c.blocked, c.probability, CLEAR_START, CLEAR_GOAL, 0.3, 0.7
    )
    assert counted == 1


def test_poses_are_the_cell_centres() -> None:
    occupancy = OccupancyMap.from_grid(np.zeros((3, 4), np.int8), 0.25, (2.0, -1.0, 0.5))
    c = build_cpgm(occupancy, Robot.circle(0.0))
    result = plan(c, (0, 0), (2, 3))
    assert result.poses.shape == (result.cells.shape[0], 3)
    for (row, col), pose in zip(result.cells.tolist(), result.poses.tolist(), strict=True):
        assert pose[:2] == pytest.approx(reference.cell_centre(row, col, 0.25, (2.0, -1.0, 0.5)))


def test_equal_f_prefers_the_deeper_node(traditional: PlannerParams) -> None:
    # With the exact octile heuristic on an open map every cell of the
    # parallelogram between start and goal has f = optimum. Popping the larger g
    # first walks straight to the goal: only the path's cells are expanded.
    c = cpgm_of(np.zeros((20, 20), np.int8))
    params = dataclasses.replace(traditional, heuristic=Heuristic.OCTILE)
    result = plan(c, (0, 0), (5, 17), params)
    assert result.metrics.cost == pytest.approx(5 * SQRT2 + 12, rel=1e-12)
    assert result.metrics.expanded == result.metrics.nodes == 18


@pytest.mark.parametrize("goal", [(19, 12), (12, 19), (19, 19), (3, 17)])
def test_tie_break_survives_rounding_noise_in_g(goal: tuple[int, int]) -> None:
    # With mu1 = 0.3 the step costs 0.3 and 0.3 * sqrt(2) add up with rounding
    # noise that differs between equal-cost paths; the tie-break must still see
    # those f values as equal: one turn, and only the path's cells expanded.
    c = cpgm_of(np.zeros((20, 20), np.int8))
    result = plan(c, (0, 0), goal, PlannerParams(heuristic=Heuristic.OCTILE))
    assert result.metrics.expanded == result.metrics.nodes
    assert result.metrics.turns <= 1


def test_cancel_from_another_thread_stops_the_search() -> None:
    n = 1500
    grid = np.zeros((n, n), np.int8)
    grid[n // 2, :] = 1  # the goal is walled off: the search would visit every cell
    c = cpgm_of(grid)
    workspace = SearchWorkspace()
    canceller = threading.Timer(0.05, workspace.cancel)
    canceller.start()
    started = time.monotonic()
    with pytest.raises(Cancelled) as caught:
        plan(c, (0, 0), (n - 1, n - 1), PlannerParams(timeout_ms=None), workspace=workspace)
    canceller.join()
    assert 0 < caught.value.expanded < (n // 2) * n
    assert time.monotonic() - started < 5.0
    with pytest.raises(Cancelled):  # a cancelled workspace stays cancelled
        plan(c, (0, 0), (1, 1), PlannerParams(), workspace=workspace)


def test_plan_world_takes_the_cells_holding_the_points() -> None:
    occupancy = OccupancyMap.from_grid([[0, 0, 1], [0, 0, 0]], resolution=0.05)
    c = build_cpgm(occupancy, Robot.circle(0.0))
    result = plan_world(c, (0.01, 0.01), (0.125, 0.075))
    assert result.cells.tolist()[0] == [0, 0]
    assert result.cells.tolist()[-1] == [1, 2]
    assert result.poses[-1, :2].tolist() == pytest.approx([0.125, 0.075])


# ---------------------------------------------------------------------- metrics
def test_metrics_have_every_field_of_the_spec() -> None:
    fields = {f.name for f in dataclasses.fields(PathMetrics)}
    assert fields == {
        "cost",
        "length_cells",
        "length_m",
        "turns",
        "nodes",
        "dangerous_nodes",
        "dangerous_node_ratio",
        "danger_or_caution_nodes",
        "danger_or_caution_ratio",
        "zone_counts",
        "fatal_steps",
        "min_clearance_m",
        "max_probability",
        "mean_probability",
        "collision_integral_m",
        "expanded",
        "optimal",
        "build_ms",
        "search_ms",
        "goal_offset_m",
        "smoothed",
        "legs",
        "goal_field",
    }
    c = clear_map()
    metrics = plan(c, CLEAR_START, CLEAR_GOAL).metrics
    assert not metrics.goal_field
    assert metrics.build_ms == c.build_ms
    assert metrics.search_ms >= 0.0


def test_weighted_a_star_is_flagged_not_optimal() -> None:
    c = clear_map()
    assert plan(c, CLEAR_START, CLEAR_GOAL, PlannerParams(gamma=0.3)).metrics.optimal
    assert plan(c, CLEAR_START, CLEAR_GOAL, PlannerParams(gamma=0.2)).metrics.optimal
    result = plan(c, CLEAR_START, CLEAR_GOAL, PlannerParams(gamma=0.31))
    assert not result.metrics.optimal
    assert_valid_path(result, c, CLEAR_START, CLEAR_GOAL)


def test_planner_params_defaults() -> None:
    params = PlannerParams()
    assert (params.mu1, params.mu2, params.gamma) == (0.3, 0.7, None)
    assert params.heuristic is Heuristic.MODEL
    assert PlannerParams(heuristic="octile").heuristic is Heuristic.OCTILE  # type: ignore[arg-type]
    assert params.diagonal is True
    assert params.max_expansions is None
    assert params.timeout_ms == 5000.0
    assert params.effective_gamma == 0.3
    assert params.admissible
    assert PlannerParams(gamma=0.9).effective_gamma == 0.9
    assert not PlannerParams(gamma=0.9).admissible
    # mu1 + mu2 = 1 within 1e-9.
    PlannerParams(mu1=0.1, mu2=0.9 + 5e-10)


# --------------------------------------------------------------------- MovingAI
def test_the_reference_graph_reproduces_movingai(movingai_files: tuple[Path, Path]) -> None:
    # The oracle used below is itself checked against the benchmark's lengths.
    map_path, scen_path = movingai_files
    blocked = reference.parse_movingai_map(map_path)
    passable = ~blocked
    zeros = np.zeros(blocked.shape)
    for scenario in reference.parse_movingai_scen(scen_path):
        length = reference.optimal_cost(
            passable, zeros, scenario.start, scenario.goal, 1.0, 0.0, diagonal=True
        )
        assert length == pytest.approx(scenario.optimal_length, abs=1e-6)


@pytest.mark.parametrize("heuristic", list(Heuristic))
def test_every_movingai_scenario_is_reproduced(
    movingai_files: tuple[Path, Path], heuristic: Heuristic
) -> None:
    map_path, scen_path = movingai_files
    occupancy = read_movingai(map_path)
    np.testing.assert_array_equal(occupancy.blocked, reference.parse_movingai_map(map_path))
    c = build_cpgm(occupancy, Robot.circle(0.0))
    params = PlannerParams(mu1=1.0, mu2=0.0, heuristic=heuristic)
    scenarios = reference.parse_movingai_scen(scen_path)
    assert len(scenarios) == len(read_movingai_scenarios(scen_path)) > 0
    workspace = SearchWorkspace()
    tables = build_landmarks(c, params) if heuristic is Heuristic.LANDMARKS else None
    for scenario in scenarios:
        result = plan(
            c, scenario.start, scenario.goal, params, workspace=workspace, landmarks=tables
        )
        assert result.metrics.cost == pytest.approx(scenario.optimal_length, abs=1e-6), scenario
        assert result.metrics.length_cells == pytest.approx(scenario.optimal_length, abs=1e-6)
        assert_valid_path(result, c, scenario.start, scenario.goal)


# -------------------------------------------------------------- property: oracle
SHARED_WORKSPACE = SearchWorkspace()


def admissible_gamma(
    heuristic: Heuristic, mu1: float, mu2: float, p_min: float, diagonal: bool
) -> float:
    """The largest admissible gamma, worked out by hand (docs/method.md): the length
    heuristics may spend the least collision cost of a step, ``mu2 * p_min``, per unit of
    its longest step's length; the model and landmark heuristics count it already."""
    if heuristic in (Heuristic.EUCLIDEAN, Heuristic.OCTILE):
        return mu1 + mu2 * p_min / (math.sqrt(2.0) if diagonal else 1.0)
    return mu1


@st.composite
def planner_params(draw: st.DrawFn, p_min: float = 0.0) -> PlannerParams:
    mu1 = draw(st.sampled_from([0.0, 0.3, 0.5, 1.0]) | st.floats(0.0, 1.0), label="mu1")
    heuristic = draw(st.sampled_from(list(Heuristic)), label="heuristic")
    diagonal = draw(st.booleans(), label="diagonal")
    gamma_kind = draw(
        st.sampled_from(["default", "admissible", "up to the bound", "weighted"]), label="gamma"
    )
    gamma: float | None = None
    if gamma_kind == "admissible":
        gamma = mu1 * draw(st.floats(0.0, 1.0))
    elif gamma_kind == "up to the bound":  # above mu1 where p_min allows it
        bound = admissible_gamma(heuristic, mu1, 1.0 - mu1, p_min, diagonal)
        gamma = mu1 + (bound - mu1) * draw(st.floats(0.0, 1.0))
    elif gamma_kind == "weighted":
        gamma = mu1 + draw(st.floats(0.01, 3.0))
    return PlannerParams(
        mu1=mu1, mu2=1.0 - mu1, gamma=gamma, heuristic=heuristic, diagonal=diagonal
    )


def pick_cell(data: st.DataObject, c: Cpgm, label: str) -> tuple[int, int]:
    """Mostly a passable cell; sometimes any cell, to reach the blocked errors."""
    height, width = c.shape
    free = np.argwhere(~c.blocked)
    if free.size and data.draw(st.integers(0, 9), label=f"{label} kind") > 0:
        row, col = free[data.draw(st.integers(0, len(free) - 1), label=label)]
        return int(row), int(col)
    return (
        data.draw(st.integers(0, height - 1), label=f"{label} row"),
        data.draw(st.integers(0, width - 1), label=f"{label} col"),
    )


def assert_metrics_are_the_references(
    result: PlanResult,
    c: Cpgm,
    expected: Layers,
    blocked_cells: npt.NDArray[np.bool_],
    resolution: float,
    origin: tuple[float, float, float],
) -> None:
    """Every metric and pose of ``result``, recomputed from its path and the reference layers."""
    m = result.metrics
    cells = result.cells
    rows, cols = cells[:, 0], cells[:, 1]
    zones = expected.zone[rows, cols]
    length = float(reference.step_lengths(cells).sum())
    assert m.nodes == len(cells)
    assert m.length_cells == pytest.approx(length, rel=1e-12)
    assert m.length_m == pytest.approx(length * resolution, rel=1e-12)
    assert m.turns == reference.count_turns(cells)
    assert m.dangerous_nodes == int(np.count_nonzero(zones == D))
    assert m.dangerous_node_ratio == pytest.approx(m.dangerous_nodes / m.nodes)
    assert m.danger_or_caution_nodes == int(np.count_nonzero((zones == D) | (zones == C)))
    assert m.danger_or_caution_ratio == pytest.approx(m.danger_or_caution_nodes / m.nodes)
    assert m.zone_counts == PathZoneCounts(
        safe=int(np.count_nonzero(zones == S)),
        caution=int(np.count_nonzero(zones == C)),
        danger=int(np.count_nonzero(zones == D)),
    )
    assert m.fatal_steps == 0
    assert m.goal_offset_m == 0.0
    clearance = reference.exact_clearance(blocked_cells, cells) * resolution
    assert m.min_clearance_m == pytest.approx(clearance, rel=1e-6)
    p = c.probability[rows, cols].astype(np.float64)
    assert m.max_probability == pytest.approx(float(p.max()), rel=1e-12)
    assert m.mean_probability == pytest.approx(float(p.mean()), rel=1e-9)
    integral = reference.collision_integral(cells, c.probability) * resolution
    assert m.collision_integral_m == pytest.approx(integral, rel=1e-6, abs=1e-12)
    assert m.expanded >= m.nodes
    assert [(leg.cost, leg.nodes) for leg in m.legs] == [(m.cost, m.nodes)]
    for (row, col), pose in zip(cells.tolist(), result.poses.tolist(), strict=True):
        centre = reference.cell_centre(row, col, resolution, origin)
        assert pose[:2] == pytest.approx(centre, abs=1e-9)
    # Each pose faces the next one; the last keeps the last step's heading.
    xy = result.poses[:, :2]
    if len(cells) > 1:
        travel = np.arctan2(*(xy[1:] - xy[:-1])[:, ::-1].T)
        expected_yaw = np.append(travel, travel[-1])
        turn = np.angle(np.exp(1j * (result.poses[:, 2] - expected_yaw)))
        np.testing.assert_allclose(turn, 0.0, atol=1e-9)


def assert_cost_is_the_optimum_when_admissible(
    result: PlanResult, c: Cpgm, params: PlannerParams, expected: reference.Layers, best: float
) -> None:
    """The cost is the path's own, and csgraph's optimum whenever ``gamma`` is within the
    heuristic's bound (worked out here from the reference layers' least passable P)."""
    m = result.metrics
    recomputed = reference.path_cost(result.cells, c.probability, params.mu1, params.mu2)
    assert math.isclose(m.cost, recomputed, rel_tol=1e-9, abs_tol=1e-12)
    p_min = float(expected.probability[expected.passable].min())
    largest = admissible_gamma(params.heuristic, params.mu1, params.mu2, p_min, params.diagonal)
    if params.effective_gamma <= largest:
        event("gamma: admissible" + (" (above mu1)" if params.effective_gamma > params.mu1 else ""))
        assert m.optimal
        assert math.isclose(m.cost, best, rel_tol=1e-9, abs_tol=1e-12)
    else:
        assert not m.optimal
        assert m.cost >= best - 1e-9 * max(1.0, best)


@settings(max_examples=800, deadline=None)
@given(data=st.data(), grid=occupancy_grids(), resolution=st.sampled_from(RESOLUTIONS))
def test_paths_are_valid_and_optimal(
    data: st.DataObject, grid: npt.NDArray[np.int8], resolution: float
) -> None:
    ri, rw = data.draw(robot_radii(resolution), label="radii")
    choice = data.draw(cpgm_choices(resolution), label="cpgm")
    unknown = data.draw(st.sampled_from(UNKNOWN_POLICIES), label="unknown")
    origin = data.draw(
        st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi)), label="origin"
    )
    cpgm_params = choice.params()
    occupancy = OccupancyMap.from_grid(grid, resolution, origin, unknown)
    c = build_cpgm(occupancy, Robot(ri, rw), cpgm_params)
    expected = reference_layers(
        reference.blocked_mask(grid, unknown),
        resolution,
        ri,
        rw,
        mode=choice.mode,
        danger_factor=choice.danger_factor,
        safe_factor=choice.safe_factor,
        decay=choice.decay,
        zone_values=choice.zone_values,
        fatal_radius=choice.fatal_radius,
    )
    np.testing.assert_array_equal(c.zone, expected.zone)
    passable = expected.passable

    params = data.draw(planner_params(c.p_min), label="planner")
    start = pick_cell(data, c, "start")
    goal = pick_cell(data, c, "goal")
    zone_names = ("safe", "caution", "danger", "fatal", "obstacle")
    event(f"cells: {'<= 256' if grid.size <= 256 else '<= 1024' if grid.size <= 1024 else 'more'}")
    if not passable[start]:
        event("outcome: start blocked")
        with pytest.raises(StartBlocked) as blocked:
            plan_any(c, start, goal, params)
        assert blocked.value.zone == zone_names[expected.zone[start]]
        return
    if not passable[goal]:
        event("outcome: goal blocked")
        with pytest.raises(GoalBlocked) as goal_blocked:
            plan_any(c, start, goal, params)
        assert goal_blocked.value.zone == zone_names[expected.zone[goal]]
        return
    # The graph's weights come from the layer the planner searched.
    best = reference.optimal_cost(
        passable, c.probability, start, goal, params.mu1, params.mu2, diagonal=params.diagonal
    )
    if math.isinf(best):
        event("outcome: no path")
        with pytest.raises(NoPath) as no_path:
            plan_any(c, start, goal, params)
        assert no_path.value.details["expanded"] >= 1
        return

    event("outcome: path" + (" (start == goal)" if start == goal else ""))
    tables = build_landmarks(c, params) if params.heuristic is Heuristic.LANDMARKS else None
    result = plan(c, start, goal, params, workspace=SHARED_WORKSPACE, landmarks=tables)
    assert_valid_path(result, c, start, goal, diagonal=params.diagonal)
    m, cells = result.metrics, result.cells
    assert_cost_is_the_optimum_when_admissible(result, c, params, expected, best)

    assert_metrics_are_the_references(result, c, expected, reference.blocked_mask(grid, unknown),
                                      resolution, origin)  # fmt: skip

    # The shared workspace has served maps of every size before: same answer as a
    # fresh one, and as one whose open list starts tiny and keeps growing.
    for workspace in (SearchWorkspace(), SearchWorkspace(initial_heap=9)):
        again = plan(c, start, goal, params, workspace=workspace, landmarks=tables)
        assert (again.cells.tolist(), again.metrics.cost, again.metrics.expanded) == (
            cells.tolist(),
            m.cost,
            m.expanded,
        )


# -------------------------------------------------------------- workspace reuse
def random_cpgm(seed: int, shape: tuple[int, int]) -> Cpgm:
    rng = np.random.default_rng(seed)
    grid = (rng.random(shape) < 0.25).astype(np.int8)
    grid[0, 0] = grid[-1, -1] = 0
    return cpgm_of(
        grid, Robot(0.0, 0.5), CpgmParams(mode="zoned", danger_factor=2.0, safe_factor=3.0)
    )


def plan_or_error(c: Cpgm, workspace: SearchWorkspace | None) -> tuple[object, ...]:
    goal = (c.shape[0] - 1, c.shape[1] - 1)
    try:
        result = plan(c, (0, 0), goal, workspace=workspace)
    except NoPath as error:
        return ("no path", error.details["expanded"])
    return (result.cells.tolist(), result.metrics.cost, result.metrics.expanded)


def test_a_reused_workspace_gives_the_same_results_as_fresh_ones() -> None:
    maps = [random_cpgm(seed, shape) for seed, shape in enumerate([(30, 40)] * 4 + [(12, 9)])]
    maps += [random_cpgm(10 + seed, (30, 40)) for seed in range(3)]
    maps += [random_cpgm(20, (80, 90)), random_cpgm(21, (30, 40))]
    workspace = SearchWorkspace()
    outcomes = [plan_or_error(c, workspace) for c in maps]
    assert outcomes == [plan_or_error(c, None) for c in maps]
    assert any(o[0] != "no path" for o in outcomes)
    # And planning the same map again, after all of that, changes nothing.
    assert plan_or_error(maps[0], workspace) == outcomes[0]


def test_workspace_arrays_are_not_reallocated_for_the_same_size() -> None:
    # White box: the arrays are private, so identity is checked on them directly.
    workspace = SearchWorkspace()
    first = random_cpgm(1, (30, 40))
    plan_or_error(first, workspace)
    arrays = workspace._arrays
    assert workspace.cell_capacity >= 32 * 42
    for seed in range(2, 6):
        plan_or_error(random_cpgm(seed, (30, 40)), workspace)
        assert workspace._arrays is arrays
    # A larger map needs larger arrays.
    plan_or_error(random_cpgm(7, (60, 80)), workspace)
    assert workspace._arrays.state is not arrays.state
    assert workspace.cell_capacity >= 62 * 82
    assert workspace.nbytes > 0


def test_workspace_heap_grows_and_is_kept() -> None:
    # Start from a 9-entry open list: the search stops and resumes every time the
    # heap fills up, and must still find exactly what a roomy heap finds.
    c = random_cpgm(3, (60, 70))
    workspace = SearchWorkspace(initial_heap=9)
    assert workspace.heap_capacity == 9
    outcome = plan_or_error(c, workspace)
    assert outcome == plan_or_error(c, None)
    assert outcome[0] != "no path"
    grown = workspace.heap_capacity
    assert grown > 9
    assert plan_or_error(c, workspace) == outcome
    assert workspace.heap_capacity == grown


def test_generation_counter_wraps_without_stale_stamps() -> None:
    # Stamps are 15-bit generations; after about 16 000 searches the counter
    # starts again from 1 and the stamps are cleared. (White box: the counter is
    # private, so the test winds it forward by hand.)
    maps = [random_cpgm(seed, (30, 40)) for seed in range(30, 36)]
    expected = [plan_or_error(c, None) for c in maps]
    workspace = SearchWorkspace()
    plan_or_error(maps[0], workspace)
    workspace._generation = search_kernel.STAMP_LIMIT - 6
    assert [plan_or_error(c, workspace) for c in maps] == expected
    assert workspace._generation < 100
