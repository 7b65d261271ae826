"""Goal fields: exact costs to go to one goal, built once, that answer plans without a search.

Robots of a fleet go to the same few stations. For such a goal,
:func:`build_goal_field` runs one reverse Dijkstra over the whole CPGM (as long as a
few searches) and keeps, for every cell, its least cost to the goal and the move a
cheapest path takes from it. :func:`cpgm.plan` given the field answers a plan to that
goal by walking those moves (``metrics.goal_field`` true): no search, the same least
cost as a search's (``metrics.optimal`` true), in time proportional to the path's
length. The rules are the forward search's (cpgm/_kernels/field.py says how the
reverse search charges each step), so a field serves exactly the plans whose
parameters it was built with (:meth:`GoalField.key`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cpgm._kernels import field as field_kernel
from cpgm.costmap import Cpgm
from cpgm.model import Zone
from cpgm.params import PlannerParams
from cpgm.planner import blocked_error, check_cell

__all__ = ["FieldKey", "GoalField", "build_goal_field"]

FieldKey = tuple[str, tuple[int, int], float, float, int, bool, bool, float, int]
"""What a field is built for: see :meth:`GoalField.key`."""


@dataclass(frozen=True, eq=False)
class GoalField:
    """Least costs to one goal over a CPGM, for one set of planner parameters.

    Attributes
    ----------
    costs : ndarray of float64, shape ((H + 2) * (W + 2),)
        Per padded cell, the least cost of a path from it to the goal (``inf`` where
        none exists; fatal cells only with ``allow_start_in_fatal``).
    moves : ndarray of uint8, same shape
        The row of :data:`~cpgm.model.MOTIONS` a cheapest path takes from the cell
        (8 at the cells that end a path, and where none exists).
    ends : tuple of (row, col)
        The cells a path ends at: the goal, or for a blocked goal (with a goal
        tolerance) its nearest passable cells, as a search ends there.
    build_ms : float
        Time the build took [ms].
    """

    built_for: FieldKey
    """:meth:`key` of the plans it answers."""
    goal: tuple[int, int]
    ends: tuple[tuple[int, int], ...]
    costs: npt.NDArray[np.float64]
    moves: npt.NDArray[np.uint8]
    padded_width: int
    reached: int
    """Cells from which the goal can be reached (the cells the build settled)."""
    build_ms: float

    @property
    def nbytes(self) -> int:
        """Bytes held by the field's arrays."""
        return int(self.costs.nbytes + self.moves.nbytes)

    @staticmethod
    def key(cpgm_map: Cpgm, goal: Sequence[int], params: PlannerParams) -> FieldKey:
        """What a field must be built for to answer a plan to ``goal`` with ``params``: the
        CPGM, the goal, the weights, the moves, corner cutting, the fatal-zone exit and
        (a blocked goal) the squared radius of the passable cells a path ends at. The
        heuristic, ``gamma`` and the limits do not matter: a field's paths are cheapest.

        Raises :class:`~cpgm.errors.GoalOutOfBounds` for a goal outside the grid."""
        row, col = check_cell(cpgm_map, goal, "goal")
        escape = bool(params.allow_start_in_fatal)
        return (
            cpgm_map.cpgm_id,
            (row, col),
            params.mu1,
            params.mu2,
            params.motions,
            params.corner_cutting,
            escape,
            params.fatal_step_cost if escape else 0.0,
            _ring_d2(cpgm_map, (row, col), params),
        )

    def serves(self, cpgm_map: Cpgm, goal: Sequence[int], params: PlannerParams) -> bool:
        """Whether this field answers a plan to ``goal`` on ``cpgm_map`` with ``params``."""
        if (int(goal[0]), int(goal[1])) != self.goal or cpgm_map.cpgm_id != self.built_for[0]:
            return False
        return self.built_for == self.key(cpgm_map, goal, params)

    def cost_to_go(self, cell: Sequence[int]) -> float:
        """The least cost from ``cell`` ``(row, col)`` to the goal (``inf``: no path)."""
        return float(self.costs[(int(cell[0]) + 1) * self.padded_width + int(cell[1]) + 1])

    def path_from(
        self, cpgm_map: Cpgm, start: Sequence[int], params: PlannerParams
    ) -> tuple[npt.NDArray[np.int64], float] | None:
        """Padded cells of the field's path from ``start`` and its cost, or ``None`` when no
        path leads from there (the caller searches instead: its error says why)."""
        w = self.padded_width
        padded = (int(start[0]) + 1) * w + int(start[1]) + 1
        if not math.isfinite(self.costs[padded]):
            return None
        return field_kernel.follow(
            self.moves, cpgm_map.search_costs.reshape(-1), w, padded, mu1=params.mu1,
            mu2=params.mu2, fatal_step_cost=params.fatal_step_cost,
        )  # fmt: skip


def _ring_d2(cpgm_map: Cpgm, goal: tuple[int, int], params: PlannerParams) -> int:
    """0 for a passable goal; for a blocked one, the squared distance [cells^2] of its
    nearest passable cells within the goal tolerance (where a search ends), or -1."""
    if int(cpgm_map.zone[goal]) < Zone.FATAL:
        return 0
    group = cpgm_map.nearest_passable_ring(goal, _radius2(cpgm_map, params))
    if not group:
        return -1
    return (group[0][0] - goal[0]) ** 2 + (group[0][1] - goal[1]) ** 2


def _radius2(cpgm_map: Cpgm, params: PlannerParams) -> int:
    radius_cells = params.goal_tolerance_m / cpgm_map.map.resolution
    return math.floor(radius_cells * radius_cells * (1.0 + 1e-9))


def build_goal_field(
    cpgm_map: Cpgm, goal: Sequence[int], params: PlannerParams | None = None
) -> GoalField:
    """The goal field of cell ``goal`` ``(row, col)`` on ``cpgm_map`` for plans with
    ``params`` (their weights, moves, corner cutting and fatal-zone exit).

    Raises :class:`~cpgm.errors.GoalOutOfBounds` for a goal outside the grid and
    :class:`~cpgm.errors.GoalBlocked` for a goal no plan could end at (blocked, with no
    passable cell within the goal tolerance), as :func:`cpgm.plan` would.

    Examples
    --------
    >>> from cpgm import OccupancyMap, Robot, build_cpgm, plan
    >>> c = build_cpgm(OccupancyMap.from_grid([[0, 0, 0], [1, 1, 0], [0, 0, 0]]),
    ...                Robot.circle(0.0))
    >>> params = PlannerParams(mu1=1.0, mu2=0.0)
    >>> field = build_goal_field(c, (2, 0), params)
    >>> field.cost_to_go((0, 0))
    6.0
    >>> result = plan(c, (0, 0), (2, 0), params, goal_fields=[field])
    >>> result.metrics.goal_field, result.metrics.cost, result.metrics.expanded
    (True, 6.0, 0)
    """
    params = params or PlannerParams()
    started = time.perf_counter()
    row, col = check_cell(cpgm_map, goal, "goal")
    key = GoalField.key(cpgm_map, (row, col), params)
    ring_d2 = key[-1]
    if ring_d2 < 0:
        raise blocked_error(cpgm_map, (row, col), "goal")
    if ring_d2 == 0:
        ends: tuple[tuple[int, int], ...] = ((row, col),)
    else:
        ends = tuple(cpgm_map.nearest_passable_ring((row, col), _radius2(cpgm_map, params)))
    width = cpgm_map.shape[1] + 2
    sources = np.array([(r + 1) * width + c + 1 for r, c in ends], np.int64)
    costs, moves, reached = field_kernel.build_field(
        cpgm_map.search_costs.reshape(-1), width, sources, mu1=params.mu1, mu2=params.mu2,
        motions=params.motions, corner_cutting=params.corner_cutting,
        escape=params.allow_start_in_fatal, fatal_step_cost=params.fatal_step_cost,
    )  # fmt: skip
    costs.setflags(write=False)
    moves.setflags(write=False)
    return GoalField(
        built_for=key,
        goal=(row, col),
        ends=ends,
        costs=costs,
        moves=moves,
        padded_width=width,
        reached=reached,
        build_ms=(time.perf_counter() - started) * 1e3,
    )
