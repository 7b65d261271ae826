"""The search kernels (cpgm/_kernels/search.py): dispatch, the query's intent, exhaustive runs.

Paths and costs of whole plans are checked against csgraph in test_planner.py; here
the kernel's own contract: every heuristic code has a kernel and an unknown one fails
loudly, a search that never ends closes exactly the reachable cells with their least
costs, and the per-heuristic admissibility bound holds on a map where it is tight.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cpgm import Heuristic, OccupancyMap, PlannerParams, Robot, SearchWorkspace, build_cpgm, plan
from cpgm._kernels import search as search_kernel
from cpgm.costmap import CpgmParams
from tests.cpgm import reference


def _grid_and_query(
    heuristic: int, **fields: Any
) -> tuple[search_kernel.SearchGrid, search_kernel.SearchQuery]:
    c = build_cpgm(OccupancyMap.from_grid(np.zeros((4, 5), np.int8)), Robot.circle(0.0))
    width = c.shape[1] + 2
    query = search_kernel.SearchQuery(
        padded_width=width,
        start=width + 1,
        goal=4 * width + 5,
        ends=search_kernel.END_AT_GOAL,
        goal_d2=0,
        h_offset=0.0,
        mu1=0.3,
        mu2=0.7,
        gamma=0.3,
        heuristic=heuristic,
        p_min=c.p_min,
        motions=8,
        corner_cutting=False,
        escape=False,
        fatal_step_cost=1.0,
        prefer_straight=True,
        keep_costs=False,
        reopen=False,
        track_nearest=False,
        max_expansions=0,
    )._replace(**fields)
    grid = search_kernel.SearchGrid(c.search_costs.reshape(-1), np.empty((1, 0), np.float32))
    return grid, query


def test_every_heuristic_has_a_kernel_and_an_admissibility_rule() -> None:
    workspace = SearchWorkspace()
    for heuristic in [*Heuristic, search_kernel.DIJKSTRA]:
        if heuristic is Heuristic.LANDMARKS:
            continue  # needs tables: planned through cpgm.plan in test_planner.py
        grid, query = _grid_and_query(int(heuristic))
        found = workspace.search(grid, query, None)
        assert found.status == search_kernel.SEARCH_FOUND, heuristic
    for heuristic in Heuristic:
        assert heuristic.largest_admissible_gamma(0.3, 0.7, 0.2, diagonal=True) >= 0.3


@pytest.mark.parametrize("code", [4, 99, -2])
def test_an_unknown_heuristic_code_fails_loudly(code: int) -> None:
    grid, query = _grid_and_query(code)
    workspace = SearchWorkspace()
    with pytest.raises(ValueError, match=f"no search kernel for heuristic code {code}"):
        workspace.search(grid, query, None)
    with pytest.raises(ValueError, match="no search kernel"):
        search_kernel.heuristic_at(grid, query, 10)
    with pytest.raises(ValueError, match="no search kernel"):
        search_kernel.kernel_for(code, True, False)


def test_a_query_says_what_it_means_or_is_refused() -> None:
    workspace = SearchWorkspace()
    grid, query = _grid_and_query(int(Heuristic.OCTILE), reopen=True, keep_costs=False)
    with pytest.raises(ValueError, match="keep_costs"):
        workspace.search(grid, query, None)
    grid, query = _grid_and_query(int(Heuristic.OCTILE), ends=7)
    with pytest.raises(ValueError, match="ends"):
        workspace.search(grid, query, None)
    grid, query = _grid_and_query(int(Heuristic.OCTILE), motions=6)
    with pytest.raises(ValueError, match="motions"):
        workspace.search(grid, query, None)
    # Costs are kept only when asked.
    grid, query = _grid_and_query(int(Heuristic.OCTILE))
    found = workspace.search(grid, query, None)
    with pytest.raises(ValueError, match="kept no per-cell costs"):
        found.costs()


@pytest.mark.parametrize(
    ("diagonal", "corner_cutting"), [(True, False), (False, False), (True, True)]
)
def test_a_search_that_never_ends_closes_the_reachable_cells_with_their_least_costs(
    diagonal: bool, corner_cutting: bool
) -> None:
    rng = np.random.default_rng(5)
    grid = (rng.random((23, 31)) < 0.3).astype(np.int8)
    grid[3, 4] = 0
    c = build_cpgm(OccupancyMap.from_grid(grid, 0.1), Robot(0.0, 0.08), CpgmParams(mode="zoned"))
    width = c.shape[1] + 2
    params = PlannerParams(diagonal=diagonal, corner_cutting=corner_cutting)
    query = search_kernel.SearchQuery(
        padded_width=width,
        start=4 * width + 5,
        goal=4 * width + 5,
        ends=search_kernel.END_NEVER,
        goal_d2=0,
        h_offset=0.0,
        mu1=params.mu1,
        mu2=params.mu2,
        gamma=0.0,
        heuristic=search_kernel.DIJKSTRA,
        p_min=0.0,
        motions=params.motions,
        corner_cutting=corner_cutting,
        escape=False,
        fatal_step_cost=0.0,
        prefer_straight=False,
        keep_costs=True,
        reopen=False,
        track_nearest=False,
        max_expansions=0,
    )
    grid_ = search_kernel.SearchGrid(c.search_costs.reshape(-1), np.empty((1, 0), np.float32))
    found = SearchWorkspace().search(grid_, query, None)
    assert found.status == search_kernel.SEARCH_NO_PATH  # ran out of open cells
    expected = reference.costs_from(
        ~c.blocked, c.probability, (3, 4), params.mu1, params.mu2, diagonal=diagonal,
        corner_cutting=corner_cutting,
    )  # fmt: skip
    closed = found.closed().reshape(c.shape[0] + 2, width)[1:-1, 1:-1]
    np.testing.assert_array_equal(closed, np.isfinite(expected))
    costs = found.costs().reshape(c.shape[0] + 2, width)[1:-1, 1:-1]
    np.testing.assert_allclose(costs[closed], expected[closed], rtol=1e-12)
    # The cost of a traced way, summed again, is the cost the search kept.
    for cell in np.argwhere(closed)[::17]:
        padded = (cell[0] + 1) * width + cell[1] + 1
        path, cost = found.path_to(int(padded))
        assert path[0] == query.start
        assert path[-1] == padded
        assert cost == float(found.costs()[padded])


def test_length_heuristics_stay_optimal_up_to_their_bound_above_mu1() -> None:
    # Zoned CPGM: every passable cell has P >= 0.3, so a step pays at least 0.21.
    rng = np.random.default_rng(11)
    grid = (rng.random((40, 50)) < 0.15).astype(np.int8)
    grid[0, 0] = grid[-1, -1] = 0
    c = build_cpgm(OccupancyMap.from_grid(grid, 0.1), Robot(0.0, 0.05), CpgmParams(mode="zoned"))
    assert c.p_min == pytest.approx(0.3)
    best = reference.optimal_cost(~c.blocked, c.probability, (0, 0), (39, 49), 0.3, 0.7)
    assert math.isfinite(best)
    for heuristic in (Heuristic.EUCLIDEAN, Heuristic.OCTILE):
        bound = 0.3 + 0.7 * c.p_min / math.sqrt(2.0)  # worked out by hand, docs/method.md
        at_bound = PlannerParams(heuristic=heuristic, gamma=bound)
        assert at_bound.admissible_on(c.p_min)
        assert not at_bound.admissible  # not on every CPGM
        result = plan(c, (0, 0), (39, 49), at_bound)
        assert result.metrics.optimal
        assert math.isclose(result.metrics.cost, best, rel_tol=1e-9)
        above = PlannerParams(heuristic=heuristic, gamma=bound * 1.5)
        assert not plan(c, (0, 0), (39, 49), above).metrics.optimal
    # The model heuristic counts the collision floor itself: nothing above mu1.
    model = PlannerParams(gamma=0.31)
    assert not model.admissible_on(c.p_min)
    assert not plan(c, (0, 0), (39, 49), model).metrics.optimal
