"""cpgm.errors: the hierarchy, and every error raised where it should be, with details."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import assume, event, given, settings
from hypothesis import strategies as st
from scipy.ndimage import label

import cpgm
from cpgm import (
    Cancelled,
    CellBlocked,
    Cpgm,
    CpgmError,
    CpgmParams,
    ExpansionLimit,
    GoalBlocked,
    GoalOutOfBounds,
    InvalidInput,
    NoPath,
    OccupancyMap,
    OutOfBounds,
    PlannerParams,
    PlanningError,
    Robot,
    SearchLimit,
    StartBlocked,
    StartOutOfBounds,
    Timeout,
    build_cpgm,
    plan,
    plan_world,
)
from tests.cpgm.reference import occupancy_grids, squared_cell_distances


def cpgm_of(grid: npt.ArrayLike, radius: float = 0.0, resolution: float = 1.0) -> Cpgm:
    return build_cpgm(OccupancyMap.from_grid(grid, resolution), Robot.circle(radius))


# -------------------------------------------------------------------- hierarchy
@pytest.mark.parametrize(
    ("error", "bases"),
    [
        (InvalidInput, (CpgmError, ValueError)),
        (PlanningError, (CpgmError,)),
        (OutOfBounds, (PlanningError, CpgmError)),
        (StartOutOfBounds, (OutOfBounds, PlanningError, CpgmError)),
        (GoalOutOfBounds, (OutOfBounds, PlanningError, CpgmError)),
        (CellBlocked, (PlanningError, CpgmError)),
        (StartBlocked, (CellBlocked, PlanningError, CpgmError)),
        (GoalBlocked, (CellBlocked, PlanningError, CpgmError)),
        (NoPath, (PlanningError, CpgmError)),
        (SearchLimit, (PlanningError, CpgmError)),
        (Timeout, (SearchLimit, PlanningError, CpgmError)),
        (ExpansionLimit, (SearchLimit, PlanningError, CpgmError)),
        (Cancelled, (PlanningError, CpgmError)),
    ],
)
def test_hierarchy(error: type[CpgmError], bases: tuple[type[Exception], ...]) -> None:
    for base in bases:
        assert issubclass(error, base), base
    assert issubclass(error, Exception)


def test_planning_errors_are_not_value_errors_and_siblings_are_apart() -> None:
    assert not issubclass(PlanningError, ValueError)
    assert not issubclass(StartBlocked, GoalBlocked)
    assert not issubclass(Timeout, ExpansionLimit)
    assert not issubclass(NoPath, SearchLimit)
    assert not issubclass(InvalidInput, PlanningError)


def test_the_hierarchy_is_drawn_in_the_module_docstring() -> None:
    doc = cpgm.errors.__doc__ or ""
    for name in cpgm.errors.__all__:
        assert name in doc, name


def test_errors_keep_message_and_details() -> None:
    error = StartBlocked("start cell [0, 0] is in zone fatal", zone="fatal", cell=[0, 0])
    assert str(error) == error.message == "start cell [0, 0] is in zone fatal"
    assert error.zone == "fatal"
    assert error.details == {"zone": "fatal", "cell": [0, 0]}
    limit = Timeout("stopped", expanded=12, timeout_ms=5.0)
    assert limit.expanded == 12
    assert limit.details == {"expanded": 12, "timeout_ms": 5.0}


# ---------------------------------------------------------------- out of bounds
@pytest.mark.parametrize("cell", [(-1, 0), (0, -1), (3, 0), (0, 4), (10, 10)])
def test_start_and_goal_outside_the_grid(cell: tuple[int, int]) -> None:
    c = cpgm_of(np.zeros((3, 4), np.int8))
    # The map's bounds come with the error, in cells and in metres (1 m cells at 0, 0).
    bounds = {"shape": [3, 4], "x_range_m": [0.0, 4.0], "y_range_m": [0.0, 3.0]}
    with pytest.raises(StartOutOfBounds) as start_error:
        plan(c, cell, (0, 0))
    assert start_error.value.details == {"cell": list(cell), **bounds}
    assert "rows 0..2, columns 0..3" in start_error.value.message
    with pytest.raises(GoalOutOfBounds) as goal_error:
        plan(c, (0, 0), cell)
    assert goal_error.value.details == {"cell": list(cell), **bounds}


def test_world_points_outside_the_map() -> None:
    c = cpgm_of(np.zeros((2, 3), np.int8), resolution=0.05)
    with pytest.raises(StartOutOfBounds) as start_error:
        plan_world(c, (-0.01, 0.02), (0.125, 0.075))
    assert start_error.value.details["cell"] == [0, -1]
    assert start_error.value.details["point"] == [-0.01, 0.02]
    # The message says where the map is: 3 x 2 cells of 5 cm from the origin.
    assert "spans x 0..0.15 m and y 0..0.1 m (2x3 cells)" in start_error.value.message
    with pytest.raises(GoalOutOfBounds) as goal_error:
        plan_world(c, (0.01, 0.01), (0.125, 0.1))
    assert goal_error.value.details["cell"] == [2, 2]
    with pytest.raises(InvalidInput):
        plan_world(c, (math.nan, 0.0), (0.0, 0.0))


def test_start_is_checked_before_goal() -> None:
    c = cpgm_of(np.zeros((2, 2), np.int8))
    with pytest.raises(StartOutOfBounds):
        plan(c, (5, 5), (6, 6))


# ---------------------------------------------------------------------- blocked
def test_blocked_start_and_goal_name_their_zone() -> None:
    # Robot radius 1 cell: (0, 0) occupied, (0, 1) at D = 1 fatal, (0, 3) free.
    c = cpgm_of([[1, 0, 0, 0]], radius=1.0)
    cases = [
        (StartBlocked, (0, 0), (0, 3), "obstacle"),
        (StartBlocked, (0, 1), (0, 3), "fatal"),
        (GoalBlocked, (0, 3), (0, 0), "obstacle"),
        (GoalBlocked, (0, 3), (0, 1), "fatal"),
    ]
    for error, start, goal, zone in cases:
        with pytest.raises(error) as caught:
            plan(c, start, goal)
        assert caught.value.zone == zone
        assert caught.value.details["zone"] == zone
        blocked_cell = start if error is StartBlocked else goal
        assert caught.value.details["cell"] == list(blocked_cell)
        assert isinstance(caught.value, CellBlocked)


def test_unknown_start_is_blocked_only_when_unknown_is_an_obstacle() -> None:
    grid = [[-1, 0, 0]]
    as_obstacle = build_cpgm(OccupancyMap.from_grid(grid), Robot.circle(0.0))
    with pytest.raises(StartBlocked) as caught:
        plan(as_obstacle, (0, 0), (0, 2))
    assert caught.value.zone == "obstacle"
    as_free = build_cpgm(OccupancyMap.from_grid(grid, unknown="free"), Robot.circle(0.0))
    assert plan(as_free, (0, 0), (0, 2)).cells.tolist() == [[0, 0], [0, 1], [0, 2]]


# ---------------------------------------------------------------------- no path
def test_no_path_expands_every_reachable_cell() -> None:
    # The goal is walled in; the 6 cells left of the wall are all expanded.
    c = cpgm_of([[0, 0, 1, 0], [0, 0, 1, 0], [0, 0, 1, 0]])
    with pytest.raises(NoPath) as caught:
        plan(c, (0, 0), (2, 3))
    assert caught.value.details == {"expanded": 6, "reason": "separate_regions"}
    assert caught.value.expanded == 6


def test_no_path_through_a_fatal_zone() -> None:
    # A one-cell gap in a wall is fatal for a robot of radius 1 cell.
    grid = np.zeros((5, 7), np.int8)
    grid[:, 3] = 1
    grid[2, 3] = 0
    with pytest.raises(NoPath):
        plan(cpgm_of(grid, radius=1.0), (2, 0), (2, 6))
    assert plan(cpgm_of(grid, radius=0.0), (2, 0), (2, 6)).metrics.cost > 0


def _point_robot_connected(
    grid: npt.NDArray[np.int8], a: tuple[int, int], b: tuple[int, int]
) -> bool:
    """Whether ``a`` and ``b`` join for a point robot (scipy's 8-connected labelling)."""
    labels, _ = label(grid != 1, structure=np.ones((3, 3)))
    return bool(labels[a] != 0 and labels[a] == labels[b])


def test_no_path_through_a_gap_names_the_gap() -> None:
    # A wall down column 4 with a 3-cell gap: its middle cell is 2 cells from the wall.
    grid = np.zeros((7, 9), np.int8)
    grid[:, 4] = 1
    grid[2:5, 4] = 0
    occupancy = OccupancyMap.from_grid(grid, 0.1)
    with pytest.raises(NoPath) as caught:
        plan(build_cpgm(occupancy, Robot.circle(0.25)), (3, 0), (3, 8))
    assert caught.value.details["reason"] == "too_wide"
    assert caught.value.details["narrowest_gap_m"] == pytest.approx(0.2)
    assert "needs Rw below 0.2 m (it has Rw = 0.25 m)" in str(caught.value)


@settings(max_examples=400, deadline=None)
@given(
    grid=occupancy_grids(max_side=24),
    radius=st.sampled_from([1.0, 1.5, 2.0, 3.0]) | st.floats(0.0, 4.0),
    corner_cutting=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_no_path_says_why_and_how_small_the_robot_must_be(
    grid: npt.NDArray[np.int8], radius: float, corner_cutting: bool, seed: int
) -> None:
    # Start and goal clear of the fatal zone, so that the search itself decides.
    clear = np.argwhere(squared_cell_distances(grid == 1) > (radius * (1 + 1e-6)) ** 2)
    assume(len(clear) >= 2)
    rng = np.random.default_rng(seed)
    first, second = rng.choice(len(clear), 2, replace=False)
    start = (int(clear[first, 0]), int(clear[first, 1]))
    goal = (int(clear[second, 0]), int(clear[second, 1]))
    occupancy = OccupancyMap.from_grid(grid, 0.1, unknown="free")
    params = PlannerParams(mu2=0.0, mu1=1.0, corner_cutting=corner_cutting)
    try:
        plan(build_cpgm(occupancy, Robot.circle(radius * 0.1)), start, goal, params)
    except NoPath as error:
        caught = error
    except CellBlocked:
        return
    else:
        return
    if corner_cutting:
        # Only with corner cutting is 8-connectivity of free cells the point robot's.
        assert (caught.details["reason"] == "separate_regions") == (
            not _point_robot_connected(grid, start, goal)
        )
    if caught.details["reason"] == "separate_regions":
        event("separate_regions")
        assert "separate regions" in str(caught)
        plan_point = build_cpgm(occupancy, Robot.circle(0.0))
        with pytest.raises(NoPath):
            plan(plan_point, start, goal, params)
        return
    event("too_wide")
    gap = caught.details["narrowest_gap_m"]
    assert caught.details["largest_radius_m"] == gap
    assert 0 < gap <= radius * 0.1 * (1 + 1e-9)
    assert f"{gap:.3g} m" in str(caught)
    # Just below the gap the robot gets through; at the gap it does not.
    slimmer = build_cpgm(occupancy, Robot.circle(gap * (1 - 1e-6)))
    assert plan(slimmer, start, goal, params).metrics.cost > 0
    with pytest.raises(NoPath):
        plan(build_cpgm(occupancy, Robot.circle(gap)), start, goal, params)


# --------------------------------------------------------------- search limits
def test_max_expansions_is_honoured_exactly() -> None:
    c = cpgm_of(np.zeros((30, 30), np.int8))
    needed = plan(c, (0, 0), (29, 17), PlannerParams(timeout_ms=None)).metrics.expanded
    assert needed > 2
    # Enough expansions to pop the goal: the same path.
    exact = plan(c, (0, 0), (29, 17), PlannerParams(max_expansions=needed))
    assert exact.metrics.expanded == needed
    for limit in (1, 2, needed // 2, needed - 1):
        with pytest.raises(ExpansionLimit) as caught:
            plan(c, (0, 0), (29, 17), PlannerParams(max_expansions=limit))
        assert caught.value.expanded == limit
        assert caught.value.details == {"expanded": limit, "max_expansions": limit}


def test_max_expansions_beats_no_path() -> None:
    c = cpgm_of([[0, 0, 1, 0], [0, 0, 1, 0], [0, 0, 1, 0]])
    with pytest.raises(ExpansionLimit) as caught:
        plan(c, (0, 0), (2, 3), PlannerParams(max_expansions=3))
    assert caught.value.expanded == 3
    with pytest.raises(NoPath):
        plan(c, (0, 0), (2, 3), PlannerParams(max_expansions=100))


@pytest.mark.slow
def test_timeout_stops_a_large_search_near_its_deadline() -> None:
    # 2000 x 2000 with the goal walled into its corner: without a limit the search
    # expands all 4 000 000 - 5 (wall) - 4 (walled in) reachable cells.
    n = 2000
    grid = np.zeros((n, n), np.int8)
    grid[n - 3, n - 3 :] = 1
    grid[n - 3 :, n - 3] = 1
    c = cpgm_of(grid)
    workspace = cpgm.SearchWorkspace()
    goal = (n - 1, n - 1)
    with pytest.raises(NoPath) as unlimited:
        plan(c, (0, 0), goal, PlannerParams(timeout_ms=None), workspace=workspace)
    assert unlimited.value.details["expanded"] == n * n - 9

    # What as many expansions take on this machine: a search with no heuristic to the far
    # corner outside the wall expands nearly every cell too. A quarter of that cannot do.
    dijkstra = PlannerParams(heuristic=cpgm.Heuristic.EUCLIDEAN, gamma=0.0, timeout_ms=None)
    whole = plan(c, (0, 0), (n - 4, n - 4), dijkstra, workspace=workspace).metrics
    assert whole.expanded > 0.9 * n * n
    timeout_ms = whole.search_ms / 4
    with pytest.raises(Timeout) as caught:
        plan(c, (0, 0), goal, PlannerParams(timeout_ms=timeout_ms), workspace=workspace)
    assert 0 < caught.value.expanded < n * n - 9
    assert caught.value.details["timeout_ms"] == timeout_ms


# --------------------------------------------------------------- invalid input
@pytest.mark.parametrize(
    "kwargs",
    [
        {"mu1": 0.3, "mu2": 0.6},
        {"mu1": 0.5, "mu2": 0.5 + 1e-8},
        {"mu1": 1.2, "mu2": -0.2},
        {"mu1": math.nan, "mu2": 0.7},
        {"mu1": 0.3, "mu2": math.inf},
        {"gamma": -0.1},
        {"gamma": math.nan},
        {"heuristic": "manhattan"},
        {"max_expansions": 0},
        {"max_expansions": -5},
        {"timeout_ms": 0.0},
        {"timeout_ms": -1.0},
        {"timeout_ms": math.nan},
        {"max_expansions": 2.5},
        {"max_expansions": True},
        {"mu1": "0.3", "mu2": 0.7},
        {"gamma": "fast"},
        {"timeout_ms": [1]},
    ],
)
def test_planner_params_reject_inconsistent_values(kwargs: dict[str, object]) -> None:
    with pytest.raises(InvalidInput):
        PlannerParams(**kwargs)  # type: ignore[arg-type]


def test_non_numbers_are_invalid_input_everywhere() -> None:
    for make in (
        lambda: Robot("0.1", 0.2),  # type: ignore[arg-type]
        lambda: CpgmParams(danger_factor=None),  # type: ignore[arg-type]
        lambda: CpgmParams(decay="fast"),  # type: ignore[arg-type]
        lambda: OccupancyMap.from_grid([[0]], resolution="1"),  # type: ignore[arg-type]
        lambda: OccupancyMap.from_ros([0], 1.0, 1, 1.0),  # type: ignore[arg-type]
    ):
        with pytest.raises(InvalidInput):
            make()


def test_planner_params_are_stored_as_floats() -> None:
    params = PlannerParams(mu1=1, mu2=0, gamma=2, timeout_ms=100)
    assert [type(v) for v in (params.mu1, params.mu2, params.gamma, params.timeout_ms)] == [
        float
    ] * 4


def test_mu_error_carries_the_weights() -> None:
    with pytest.raises(InvalidInput) as caught:
        PlannerParams(mu1=0.3, mu2=0.6)
    assert caught.value.details == {"mu1": 0.3, "mu2": 0.6}


@pytest.mark.parametrize(
    ("ri", "rw"), [(0.3, 0.2), (-0.1, 0.1), (0.0, -0.1), (math.nan, 0.1), (0.1, math.inf)]
)
def test_robot_radii(ri: float, rw: float) -> None:
    with pytest.raises(InvalidInput):
        Robot(ri, rw)


@pytest.mark.parametrize(
    "points",
    [
        [(0.0, 0.0), (1.0, 0.0)],
        [(1.0, 1.0), (2.0, 1.0), (2.0, 2.0)],
    ],
    ids=["two points", "origin outside"],
)
def test_footprints(points: list[tuple[float, float]]) -> None:
    with pytest.raises(InvalidInput):
        Robot.from_footprint(points)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"danger_factor": 2.5, "safe_factor": 2.0},
        {"zone_values": (0.8, 0.5)},
        {"zone_values": (0.8, 1.5, 0.3)},
        {"decay": math.nan},
        {"mode": "linear"},
    ],
)
def test_cpgm_params(kwargs: dict[str, object]) -> None:
    with pytest.raises(InvalidInput):
        CpgmParams(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "grid",
    [
        [[0, 0], [0]],
        [[0, 2]],
        [[0, -2]],
        [[0, 0.5]],
        [[0, math.nan]],
        [0, 1, 0],
        [[[0]]],
        [],
        [[]],
        [["a", "b"]],
    ],
    ids=["ragged", "2", "-2", "0.5", "NaN", "1-D", "3-D", "empty", "no columns", "strings"],
)
def test_bad_grids(grid: object) -> None:
    with pytest.raises(InvalidInput):
        OccupancyMap.from_grid(grid)  # type: ignore[arg-type]


def test_bad_grid_value_reports_where() -> None:
    with pytest.raises(InvalidInput) as caught:
        OccupancyMap.from_grid([[0, 0], [0, 2]])
    assert caught.value.details == {"cell": [1, 1], "value": 2}


@pytest.mark.parametrize("resolution", [0.0, -0.05, math.nan, math.inf])
def test_bad_resolution(resolution: float) -> None:
    with pytest.raises(InvalidInput):
        OccupancyMap.from_grid([[0]], resolution)
    with pytest.raises(InvalidInput):
        OccupancyMap.from_ros([0], 1, 1, resolution)


def test_bad_origin_and_unknown_policy() -> None:
    with pytest.raises(InvalidInput):
        OccupancyMap.from_grid([[0]], 1.0, (0.0, math.nan, 0.0))
    with pytest.raises(InvalidInput):
        OccupancyMap.from_grid([[0]], 1.0, (0.0,))
    with pytest.raises(InvalidInput):
        OccupancyMap.from_grid([[0]], unknown="maybe")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("data", "width", "height"),
    [
        ([0, 0, 0], 2, 2),
        ([0] * 5, 2, 2),
        (b"\x00\x00\x00", 2, 2),
        (np.zeros((3, 3), np.int8), 2, 2),
        ([0, 0, 0, 0], 0, 4),
        ([0, 0, 0, 0], 4, -1),
    ],
    ids=["short list", "long list", "short bytes", "array", "zero width", "negative height"],
)
def test_ros_data_length_must_match(data: object, width: int, height: int) -> None:
    with pytest.raises(InvalidInput) as caught:
        OccupancyMap.from_ros(data, width, height, 0.05)  # type: ignore[arg-type]
    if width > 0 and height > 0:
        assert caught.value.details["width"] == width
        assert caught.value.details["height"] == height


def test_ros_data_must_be_integers_and_threshold_a_percentage() -> None:
    with pytest.raises(InvalidInput):
        OccupancyMap.from_ros([0.0, 0.5], 2, 1, 1.0)
    for threshold in (-1, 101):
        with pytest.raises(InvalidInput):
            OccupancyMap.from_ros([0, 0], 2, 1, 1.0, occupied_threshold=threshold)


@pytest.mark.parametrize("cell", [(0.0, 1.0), (0, 1, 2), (0,), (True, 0), ("0", "1")], ids=str)
def test_cells_must_be_pairs_of_integers(cell: tuple[object, ...]) -> None:
    c = cpgm_of(np.zeros((2, 2), np.int8))
    with pytest.raises(InvalidInput):
        plan(c, cell, (0, 0))  # type: ignore[arg-type]
    with pytest.raises(InvalidInput):
        plan(c, (0, 0), cell)  # type: ignore[arg-type]


def test_numpy_integers_are_cells_too() -> None:
    c = cpgm_of(np.zeros((2, 2), np.int8))
    result = plan(c, np.array([0, 0]), (np.int32(1), np.int64(1)))  # type: ignore[arg-type]
    assert result.cells.tolist() == [[0, 0], [1, 1]]


def test_fully_blocked_map_blocks_the_start() -> None:
    c = cpgm_of(np.ones((2, 3), np.int8))
    with pytest.raises(StartBlocked) as caught:
        plan(c, (0, 0), (1, 2))
    assert caught.value.zone == "obstacle"


def test_cell_at_point_names_the_endpoint_it_resolves() -> None:
    occupancy = OccupancyMap.from_grid(np.zeros((2, 3), np.int8), resolution=0.05)
    assert cpgm.cell_at_point(occupancy, (0.125, 0.075), "goal") == (1, 2)
    assert cpgm.cell_at_point(occupancy, (0.0, 0.0), "start") == (0, 0)
    with pytest.raises(StartOutOfBounds) as start_error:
        cpgm.cell_at_point(occupancy, (0.15, 0.0), "start")  # x = W * resolution
    assert start_error.value.details == {
        "point": [0.15, 0.0],
        "cell": [0, 3],
        "shape": [2, 3],
        "x_range_m": [0.0, pytest.approx(0.15)],
        "y_range_m": [0.0, pytest.approx(0.1)],
    }
    with pytest.raises(GoalOutOfBounds):
        cpgm.cell_at_point(occupancy, (0.0, -1e-6), "goal")


# ------------------------------------------------------------- extreme numbers
# pytest turns warnings into errors: none of these may make numpy warn either.
def test_a_huge_footprint_is_invalid_input() -> None:
    huge = 1e200
    with pytest.raises(InvalidInput):
        Robot.from_footprint([(huge, huge), (-huge, huge), (-huge, -huge), (huge, -huge)])


def test_an_absurd_resolution_still_gives_the_right_zones() -> None:
    # Rw / resolution overflows to inf: every cell near an obstacle is fatal, and
    # a map without obstacles stays safe everywhere.
    empty = build_cpgm(OccupancyMap.from_grid([[0, 0], [0, 0]], 5e-324), Robot.circle(0.1))
    assert empty.zone.tolist() == [[0, 0], [0, 0]]
    one = build_cpgm(OccupancyMap.from_grid([[0, 1], [0, 0]], 1e-300), Robot.circle(1e300))
    assert one.zone.tolist() == [[3, 4], [3, 3]]


def test_a_far_away_point_is_out_of_bounds_with_integer_cells() -> None:
    occupancy = OccupancyMap.from_grid([[0, 0], [0, 0]], 0.05)
    with pytest.raises(GoalOutOfBounds) as caught:
        cpgm.cell_at_point(occupancy, (1e308, -1e308), "goal")
    assert all(isinstance(v, int) for v in caught.value.details["cell"])
