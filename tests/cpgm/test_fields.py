"""Goal fields (cpgm/fields.py, cpgm/_kernels/field.py) against csgraph and the search.

The oracle of a field's costs is csgraph's Dijkstra on the reversed search graph of
tests/cpgm/reference.py (costs *to* the goal); the oracle of a plan answered from a
field is the same plan searched, and csgraph's optimum.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from cpgm import (
    Cpgm,
    GoalBlocked,
    GoalField,
    GoalOutOfBounds,
    Heuristic,
    NoPath,
    OccupancyMap,
    PlannerParams,
    Robot,
    build_cpgm,
    build_goal_field,
    plan,
)
from cpgm.costmap import CpgmParams
from cpgm.model import Zone
from tests.cpgm import reference
from tests.cpgm.reference import cpgm_choices, occupancy_grids, robot_radii
from tests.cpgm.scenes import WORKSPACE, checked_scene, pick, weights

SEARCHED_WITHOUT_TABLES = [h for h in Heuristic if h is not Heuristic.LANDMARKS]


def costs_to(
    passable: npt.NDArray[np.bool_],
    probability: npt.ArrayLike,
    goal: tuple[int, int],
    params: PlannerParams,
) -> npt.NDArray[np.float64]:
    """``(H, W)`` least costs of paths *to* ``goal`` (csgraph on the reversed graph)."""
    graph = reference.grid_graph(
        passable, probability, params.mu1, params.mu2, diagonal=params.diagonal,
        corner_cutting=params.corner_cutting,
    )  # fmt: skip
    height, width = passable.shape
    costs = dijkstra(graph.T, directed=True, indices=goal[0] * width + goal[1])
    return np.asarray(costs).reshape(height, width)


def unpadded(field: GoalField, shape: tuple[int, int]) -> npt.NDArray[np.float64]:
    return field.costs.reshape(shape[0] + 2, shape[1] + 2)[1:-1, 1:-1]


@settings(max_examples=300, deadline=None)
@given(data=st.data(), grid=occupancy_grids(), resolution=st.sampled_from([0.05, 0.1, 1.0]))
def test_a_field_holds_the_least_cost_to_the_goal_and_answers_as_a_search_does(
    data: st.DataObject, grid: npt.NDArray[np.int8], resolution: float
) -> None:
    radii = data.draw(robot_radii(resolution), label="radii")
    choice = data.draw(cpgm_choices(resolution), label="cpgm")
    scene = checked_scene(grid, resolution, radii, choice, "obstacle")
    mu1, mu2 = data.draw(weights(), label="weights")
    diagonal = data.draw(st.booleans(), label="diagonal")
    params = PlannerParams(
        mu1=mu1,
        mu2=mu2,
        diagonal=diagonal,
        corner_cutting=diagonal and data.draw(st.booleans(), label="corner cutting"),
        heuristic=data.draw(
            st.sampled_from([h for h in Heuristic if h is not Heuristic.LANDMARKS])
        ),
        timeout_ms=None,
    )
    free = scene.cells(scene.passable)
    goal = pick(data, free, "goal")
    field = build_goal_field(scene.cpgm, goal, params)
    expected = costs_to(scene.passable, scene.probability, goal, params)
    got = unpadded(field, scene.cpgm.shape)
    reachable = np.isfinite(expected)
    np.testing.assert_array_equal(np.isfinite(got), reachable)
    np.testing.assert_allclose(got[reachable], expected[reachable], rtol=1e-9, atol=1e-12)
    assert field.reached == int(np.count_nonzero(reachable))
    assert field.serves(scene.cpgm, goal, params)
    assert field.nbytes == 9 * scene.cpgm.search_costs.size

    start = pick(data, free, "start")
    if not reachable[start]:
        event("start: cannot reach the goal")
        with pytest.raises(NoPath):  # the field does not hide the search's own error
            plan(scene.cpgm, start, goal, params, goal_fields=[field])
        return
    event("start: reaches the goal")
    searched = plan(scene.cpgm, start, goal, params, workspace=WORKSPACE)
    followed = plan(scene.cpgm, start, goal, params, goal_fields=[field])
    m = followed.metrics
    assert m.goal_field
    assert m.optimal
    assert m.expanded == 0
    assert m.legs[0].goal_field
    assert math.isclose(m.cost, searched.metrics.cost, rel_tol=1e-9, abs_tol=1e-12)
    assert math.isclose(m.cost, float(expected[start]), rel_tol=1e-9, abs_tol=1e-12)
    cells = followed.cells
    assert tuple(cells[0]) == start
    assert tuple(cells[-1]) == goal
    violations = reference.path_violations(
        cells, scene.passable, diagonal=diagonal, corner_cutting=params.corner_cutting
    )
    assert violations == []
    recomputed = reference.path_cost(cells, scene.probability, params.mu1, params.mu2)
    assert math.isclose(m.cost, recomputed, rel_tol=1e-9, abs_tol=1e-12)


def corridor() -> tuple[Cpgm, PlannerParams]:
    grid = np.zeros((12, 20), np.int8)
    grid[4, 2:18] = 1
    grid[8, 3:19] = 1
    c = build_cpgm(OccupancyMap.from_grid(grid, 0.1), Robot(0.05, 0.1), CpgmParams(mode="zoned"))
    return c, PlannerParams(timeout_ms=None)


def test_a_field_serves_only_the_parameters_it_was_built_for() -> None:
    c, params = corridor()
    field = build_goal_field(c, (11, 19), params)
    assert field.serves(c, (11, 19), params)
    # The heuristic, gamma and the limits do not change the costs.
    for same in (
        PlannerParams(heuristic=Heuristic.EUCLIDEAN, gamma=2.0, max_expansions=3, timeout_ms=1.0),
        PlannerParams(prefer_straight=False, smooth=False),
    ):
        assert field.serves(c, (11, 19), same)
    for other in (
        PlannerParams(mu1=0.5, mu2=0.5),
        PlannerParams(diagonal=False),
        PlannerParams(corner_cutting=True),
        PlannerParams(allow_start_in_fatal=True),
    ):
        assert not field.serves(c, (11, 19), other)
    assert not field.serves(c, (11, 18), params)
    # A plan that the field does not serve is searched.
    result = plan(c, (0, 0), (11, 19), PlannerParams(mu1=0.5, mu2=0.5), goal_fields=[field])
    assert not result.metrics.goal_field
    assert result.metrics.expanded > 0


@pytest.mark.parametrize("goal", [(12, 0), (0, 20), (-1, 0), (0, -1), (2**40, 2**40)])
def test_a_goal_outside_the_grid_is_refused_as_a_plan_refuses_it(goal: tuple[int, int]) -> None:
    c, params = corridor()
    height, width = c.shape
    assert not (0 <= goal[0] < height and 0 <= goal[1] < width)
    with pytest.raises(GoalOutOfBounds):
        plan(c, (0, 0), goal, params)
    with pytest.raises(GoalOutOfBounds):
        GoalField.key(c, goal, params)
    with pytest.raises(GoalOutOfBounds):
        build_goal_field(c, goal, params)


def test_via_points_search_their_legs_and_follow_the_field_to_the_goal() -> None:
    c, params = corridor()
    field = build_goal_field(c, (11, 19), params)
    result = plan(c, (0, 0), (11, 19), params, via=[(6, 1)], goal_fields=[field])
    searched = plan(c, (0, 0), (11, 19), params, via=[(6, 1)])
    first, last = result.metrics.legs
    assert not first.goal_field
    assert first.expanded > 0
    assert last.goal_field
    assert last.expanded == 0
    assert not result.metrics.goal_field  # one leg searched
    assert result.metrics.optimal
    assert math.isclose(result.metrics.cost, searched.metrics.cost, rel_tol=1e-9)


def test_a_start_leaving_the_fatal_zone_follows_the_field_at_the_search_cost() -> None:
    grid = np.zeros((15, 15), np.int8)
    grid[7, 7] = 1
    grid[2, 3:12] = 1
    c = build_cpgm(OccupancyMap.from_grid(grid, 0.1), Robot(0.1, 0.25), CpgmParams(mode="zoned"))
    start, goal = (7, 9), (14, 14)
    assert int(c.zone[start]) == Zone.FATAL
    for fatal_step_cost in (0.0, 1.0, 5.0):
        params = PlannerParams(allow_start_in_fatal=True, fatal_step_cost=fatal_step_cost)
        field = build_goal_field(c, goal, params)
        graph = reference.escape_graph(
            c.zone, c.probability, params.mu1, params.mu2, fatal_step_cost
        )
        width = c.shape[1]
        best = dijkstra(graph, directed=True, indices=start[0] * width + start[1])[
            goal[0] * width + goal[1]
        ]
        followed = plan(c, start, goal, params, goal_fields=[field])
        searched = plan(c, start, goal, params)
        assert followed.metrics.goal_field
        assert followed.metrics.fatal_steps == searched.metrics.fatal_steps >= 1
        assert math.isclose(followed.metrics.cost, best, rel_tol=1e-9)
        assert math.isclose(searched.metrics.cost, best, rel_tol=1e-9)
        assert math.isclose(field.cost_to_go(start), best, rel_tol=1e-9)


def test_a_blocked_goal_ends_at_its_nearest_passable_cells_as_a_search_does() -> None:
    grid = np.zeros((20, 20), np.int8)
    grid[10, 10] = 1
    c = build_cpgm(OccupancyMap.from_grid(grid, 0.1), Robot(0.1, 0.15), CpgmParams(mode="zoned"))
    params = PlannerParams(goal_tolerance_m=0.5)
    with pytest.raises(GoalBlocked):
        build_goal_field(c, (10, 10), PlannerParams())  # no tolerance: no plan could end
    field = build_goal_field(c, (10, 10), params)
    assert len(field.ends) > 1
    assert all(int(c.zone[cell]) < Zone.FATAL for cell in field.ends)
    for start in ((0, 0), (19, 3), (2, 18)):
        searched = plan(c, start, (10, 10), params)
        followed = plan(c, start, (10, 10), params, goal_fields=[field])
        assert followed.metrics.goal_field
        assert followed.reached in field.ends
        assert math.isclose(followed.metrics.cost, searched.metrics.cost, rel_tol=1e-9)
        assert followed.metrics.goal_offset_m == pytest.approx(searched.metrics.goal_offset_m)
