"""paper.analysis: its Dijkstra, the fewest danger cells and the must-expand counts.

The oracle is scipy's Dijkstra on a graph built here from the obstacle grid alone;
the per-path counts are checked on hand-drawn grids with whole expected values.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pytest
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

import cpgm
from paper import analysis
from paper.experiments import planners
from paper.protocol import Protocol, costmap, obstacle_grid

EPSILON = 1e-7
"""A step's extra weight in the scipy graphs, so that no edge weighs 0 (which a sparse
graph would drop); far below any difference that matters here."""


def scipy_graph(
    blocked: npt.NDArray[np.bool_], enter: npt.NDArray[np.float64], mu1: float, cutting: bool
) -> csr_array:
    height, width = blocked.shape
    rows, cols, weights = [], [], []
    for r in range(height):
        for c in range(width):
            if blocked[r, c]:
                continue
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if (dr, dc) == (0, 0) or not (0 <= rr < height and 0 <= cc < width):
                        continue
                    if blocked[rr, cc]:
                        continue
                    if dr and dc and not cutting and (blocked[r, cc] or blocked[rr, c]):
                        continue
                    rows.append(r * width + c)
                    cols.append(rr * width + cc)
                    step = math.sqrt(2.0) if dr and dc else 1.0
                    weights.append(mu1 * step + enter[rr, cc] + EPSILON)
    return csr_array((weights, (rows, cols)), shape=(height * width,) * 2)


MAPS = [(20, 3), (30, 1), (40, 5)]


@pytest.mark.parametrize("cutting", [False, True])
@pytest.mark.parametrize(("ratio", "index"), MAPS)
def test_cost_to_come_is_scipys_dijkstra(ratio: int, index: int, cutting: bool) -> None:
    protocol = Protocol()
    grid = costmap(protocol, ratio, index)
    mine = analysis.cost_to_come(grid, protocol.start, 0.3, 0.7, cutting)
    enter = 0.7 * grid.probability.astype(np.float64)
    graph = scipy_graph(grid.blocked, enter, 0.3, cutting)
    theirs = dijkstra(graph, indices=0).reshape(grid.shape)
    reachable = np.isfinite(theirs)
    assert np.array_equal(np.isfinite(mine), reachable)
    # The epsilons add up along the path: at most one per cell.
    assert np.allclose(mine[reachable], theirs[reachable], atol=EPSILON * 400)


@pytest.mark.parametrize("cutting", [False, True])
@pytest.mark.parametrize(("ratio", "index"), MAPS)
def test_fewest_danger_is_scipys(ratio: int, index: int, cutting: bool) -> None:
    protocol = Protocol()
    grid = costmap(protocol, ratio, index)
    danger = (grid.zone == cpgm.Zone.DANGER).astype(np.float64)
    theirs = dijkstra(scipy_graph(grid.blocked, danger, 0.0, cutting), indices=0)
    goal = protocol.goal[0] * 20 + protocol.goal[1]
    expected = -1 if math.isinf(theirs[goal]) else round(theirs[goal]) + int(danger[0, 0])
    assert analysis.fewest_danger(grid, protocol.start, protocol.goal, cutting) == expected


@pytest.mark.parametrize("cutting", [False, True])
def test_the_core_expands_between_must_and_may(cutting: bool) -> None:
    """A* with a consistent heuristic expands every cell with f < C* and none above:
    the core's counts lie in between, for traditional A* and for this method."""
    protocol = Protocol()
    by_key = {p.key: p for p in planners(protocol)}
    checked = 0
    for index in range(8):
        grid = costmap(protocol, 20, index)
        for key in ("traditional", "method"):
            params = by_key[key].params(cutting)
            try:
                result = cpgm.plan(grid, protocol.start, protocol.goal, params)
            except cpgm.PlanningError:
                continue
            must, may = analysis.must_expand(
                grid, protocol.start, protocol.goal, params.mu1, params.mu2, params.mu1, cutting
            )
            assert must <= result.metrics.expanded <= may, (index, key)
            checked += 1
    assert checked >= 10


def test_must_expand_counts_the_cells_below_the_optimal_cost() -> None:
    # An open 3 x 5 strip, start and goal at the ends of the middle row: with h = 0
    # (gamma 0) every cell cheaper than the goal must be expanded.
    grid = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(np.zeros((3, 5), np.int8), resolution=1.0),
        cpgm.Robot(0.5, 0.5),
        cpgm.CpgmParams(mode="zoned"),
    )
    must, may = analysis.must_expand(grid, (1, 0), (1, 4), 1.0, 0.0, 0.0, False)
    # g* (octile): columns 0..3 of every row are below 4; (0, 4) and (2, 4) are sqrt(2) + 3.
    assert (must, may) == (12, 13)
    # With the exact heuristic of an open row only the straight row is at f = C*.
    must, may = analysis.must_expand(grid, (1, 0), (1, 4), 1.0, 0.0, 1.0, False)
    assert (must, may) == (0, 5)


def test_cells_beside_an_obstacle_and_steps_past_a_corner() -> None:
    obstacles = np.zeros((4, 4), bool)
    obstacles[1, 1] = True
    path = np.array([[0, 0], [0, 1], [0, 2], [1, 3], [2, 2], [3, 3]], np.int64)
    # Touching (8 neighbours): (0,0), (0,1), (0,2), (2,2); beside a side (4): (0,1) only.
    assert analysis.next_to_obstacle(obstacles, path) == 4
    assert analysis.next_to_obstacle(obstacles, path, corners=False) == 1
    assert analysis.corner_cuts(obstacles, path) == 0
    cutting = np.array([[0, 1], [1, 2], [2, 1], [3, 0]], np.int64)
    # (0,1)->(1,2) passes (1,1); (1,2)->(2,1) passes (1,1) too; (2,1)->(3,0) passes nothing.
    assert analysis.corner_cuts(obstacles, cutting) == 2


def test_an_unreachable_goal_is_said_so() -> None:
    walled = obstacle_grid(Protocol(), 20, 0).copy()
    walled[:, 10] = 1
    grid = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(walled, resolution=0.01),
        Protocol().robot,
        Protocol().cpgm_params(),
    )
    assert analysis.fewest_danger(grid, (0, 0), (19, 19), True) == -1
    assert analysis.must_expand(grid, (0, 0), (19, 19), 0.3, 0.7, 0.3, True) == (0, 0)
