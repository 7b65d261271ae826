"""The improved A* of the paper (formulas 6 and 7) on a CPGM, and what robots need around it.

Moving from cell ``a`` to its neighbour ``b`` costs ``mu1 * k + mu2 * P(b)``
(``k`` = 1 straight, sqrt(2) diagonal). Diagonal moves do not cut corners
unless asked to: both orthogonal cells they pass must be passable. Around the
search: a goal tolerance, leaving the fatal zone, partial paths, via points,
poses with headings, a smoothed any-angle path, and the metrics of each.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from cpgm import errors
from cpgm._kernels import path as path_kernel
from cpgm._kernels import search as search_kernel
from cpgm.costmap import Cpgm
from cpgm.grid import OccupancyMap
from cpgm.landmarks import Landmarks
from cpgm.model import ZONE_NAMES, Heuristic, Zone
from cpgm.params import PlannerParams
from cpgm.results import (
    LegMetrics,
    PathMetrics,
    PathZoneCounts,
    PlanResult,
    SmoothedMetrics,
    SmoothedPath,
)
from cpgm.workspace import Search, SearchWorkspace

if TYPE_CHECKING:
    from cpgm.fields import GoalField

__all__ = ["cell_at_point", "plan", "plan_world"]

Cell: TypeAlias = tuple[int, int]
Which: TypeAlias = Literal["start", "goal", "via"]

_NO_LANDMARKS = np.empty((1, 0), np.float32)
_NO_LANDMARKS.setflags(write=False)


_THREAD = threading.local()


def _thread_workspace() -> SearchWorkspace:
    """The calling thread's workspace for plans that bring none (never cancelled: nobody
    else holds it)."""
    workspace: SearchWorkspace | None = getattr(_THREAD, "workspace", None)
    if workspace is None:
        workspace = _THREAD.workspace = SearchWorkspace()
    return workspace


# ------------------------------------------------------------------------ points
def cell_at_point(occupancy: OccupancyMap, point: tuple[float, float], which: str) -> Cell:
    """The ``(row, col)`` of the cell holding world point ``(x, y)`` [m].

    Raises :class:`StartOutOfBounds` (``which == "start"``) or
    :class:`GoalOutOfBounds` (otherwise) when the point lies outside the map.
    """
    cell = occupancy.world_to_cell(*point)
    if not occupancy.contains(*cell):
        error = errors.StartOutOfBounds if which == "start" else errors.GoalOutOfBounds
        bounds = _bounds(occupancy)
        (x_min, x_max), (y_min, y_max) = bounds["x_range_m"], bounds["y_range_m"]
        raise error(
            f"{which} point ({point[0]}, {point[1]}) is outside the map, which spans "
            f"x {x_min:.6g}..{x_max:.6g} m and y {y_min:.6g}..{y_max:.6g} m "
            f"({occupancy.height}x{occupancy.width} cells)",
            point=list(point),
            cell=list(cell),
            **bounds,
        )
    return cell


def _bounds(occupancy: OccupancyMap) -> dict[str, Any]:
    """The map's extent, for out-of-bounds errors: cells, and world corners [m]."""
    corners = occupancy.cells_to_world(
        [[-0.5, -0.5], [-0.5, occupancy.width - 0.5], [occupancy.height - 0.5, -0.5],
         [occupancy.height - 0.5, occupancy.width - 0.5]]
    )  # fmt: skip
    return {
        "shape": list(occupancy.shape),
        "x_range_m": [float(corners[:, 0].min()), float(corners[:, 0].max())],
        "y_range_m": [float(corners[:, 1].min()), float(corners[:, 1].max())],
    }


def check_cell(
    cpgm_map: Cpgm, cell: Sequence[int] | npt.NDArray[np.integer[Any]], which: str
) -> Cell:
    """``cell`` as a ``(row, col)`` of ints, or the error of a cell outside the grid."""
    if (  # the common case, checked cheaply
        (type(cell) is tuple or type(cell) is list)
        and len(cell) == 2
        and type(cell[0]) is int
        and type(cell[1]) is int
    ):
        row, col = cell
        height, width = cpgm_map.zone.shape
        if 0 <= row < height and 0 <= col < width:
            return row, col
    values = list(cell)
    if len(values) != 2 or not all(
        isinstance(v, int | np.integer) and not isinstance(v, bool) for v in values
    ):
        raise errors.InvalidInput(
            f"{which} must be a (row, col) pair of integers", **{which: repr(values)}
        )
    row, col = int(values[0]), int(values[1])
    if not cpgm_map.map.contains(row, col):
        error = errors.StartOutOfBounds if which == "start" else errors.GoalOutOfBounds
        height, width = cpgm_map.shape
        raise error(
            f"{which} cell [{row}, {col}] is outside the {height}x{width} grid "
            f"(rows 0..{height - 1}, columns 0..{width - 1})",
            cell=[row, col],
            **_bounds(cpgm_map.map),
        )
    return row, col


def blocked_error(cpgm_map: Cpgm, cell: Cell, which: str) -> errors.CellBlocked:
    """The error of a start or goal in zone obstacle or fatal, with a way out in its details."""
    zone = ZONE_NAMES[int(cpgm_map.zone[cell])]
    kind = errors.StartBlocked if which == "start" else errors.GoalBlocked
    details: dict[str, Any] = {"cell": list(cell)}
    message = f"{which} cell [{cell[0]}, {cell[1]}] is in zone {zone}"
    resolution = cpgm_map.map.resolution
    if zone == "fatal":
        clearance = cpgm_map.clearance_m(cell)
        details["clearance_m"] = clearance
        message += (
            f": {clearance:.3g} m from an obstacle, within the robot's circumscribed radius "
            f"{cpgm_map.robot.circumscribed_radius:.3g} m"
        )
    nearest = cpgm_map.nearest_passable(cell)
    if nearest is not None:
        x, y = cpgm_map.map.cell_center(*nearest)
        distance = math.dist(cell, nearest) * resolution
        details["nearest_passable"] = {
            "cell": list(nearest),
            "x": x,
            "y": y,
            "distance_m": distance,
        }
        message += (
            f"; the nearest passable cell is [{nearest[0]}, {nearest[1]}], {distance:.3g} m away"
        )
        if which == "start":
            message += " (or set planner.allow_start_in_fatal)" if zone == "fatal" else ""
        else:
            message += " (or set planner.goal_tolerance_m)"
    else:
        message += "; no cell of this map is passable for this robot"
    return kind(message, zone=zone, **details)


# -------------------------------------------------------------------------- plan
def plan(
    cpgm_map: Cpgm,
    start: Sequence[int],
    goal: Sequence[int],
    params: PlannerParams | None = None,
    *,
    via: Sequence[Sequence[int]] = (),
    start_yaw: float | None = None,
    goal_yaw: float | None = None,
    via_yaws: Sequence[float | None] = (),
    workspace: SearchWorkspace | None = None,
    landmarks: Landmarks | None = None,
    goal_fields: Sequence[GoalField] = (),
) -> PlanResult:
    """Plan from cell ``start`` to cell ``goal`` (each ``(row, col)``) on ``cpgm_map``.

    Parameters
    ----------
    via : sequence of (row, col)
        Cells to pass through, in order: the path is one leg per point.
    start_yaw, goal_yaw, via_yaws : float or None
        Headings [rad] the robot has at the start or must have at the goal (and
        at the via points), wrapped into (-pi, pi]: the goal's is the last pose's
        yaw; the start's is used only by a path of one cell.
    workspace : SearchWorkspace
        Reused work arrays (one per thread); when not given, the calling thread's own,
        kept from one call to the next (so a call allocates no per-cell array).
    landmarks : Landmarks
        The tables of the ``"landmarks"`` heuristic, from :func:`~cpgm.build_landmarks`
        for this CPGM and these parameters.
    goal_fields : sequence of GoalField
        Fields from :func:`~cpgm.build_goal_field`: a leg to the goal of one that serves
        these parameters (:meth:`~cpgm.GoalField.serves`) follows it instead of
        searching (its ``expanded`` is 0, ``search_ms`` the time spent following, and
        ``goal_field`` true): the least cost, found without a search; the timeout and
        the expansion limit then do not apply. A leg from a cell the field does not
        reach is searched, and fails or ends as a search does.

    Raises
    ------
    StartOutOfBounds, GoalOutOfBounds, StartBlocked, GoalBlocked
        The endpoints are outside the grid or not passable.
    NoPath, Timeout, ExpansionLimit, Cancelled
        A search ended without reaching its goal (and no partial path was asked).

    Examples
    --------
    >>> from cpgm import OccupancyMap, Robot, build_cpgm
    >>> grid = [[0, 0, 0],
    ...         [1, 1, 0],
    ...         [0, 0, 0]]
    >>> c = build_cpgm(OccupancyMap.from_grid(grid), Robot.circle(0.0))
    >>> result = plan(c, (0, 0), (2, 0), PlannerParams(mu1=1.0, mu2=0.0))
    >>> result.cells.tolist()  # no corner cutting past the wall's end
    [[0, 0], [0, 1], [0, 2], [1, 2], [2, 2], [2, 1], [2, 0]]
    >>> result.metrics.cost, result.metrics.turns
    (6.0, 2)
    """
    params = params or PlannerParams()
    workspace = workspace or _thread_workspace()
    if workspace.cancelled:
        raise errors.Cancelled("the workspace was cancelled", expanded=0)
    start_rc = check_cell(cpgm_map, start, "start")
    targets = [check_cell(cpgm_map, point, "via") for point in via]
    targets.append(check_cell(cpgm_map, goal, "goal"))
    if len(via_yaws) not in (0, len(via)):
        raise errors.InvalidInput("via_yaws needs one yaw (or None) per via point")
    yaws = [_wrap(yaw) for yaw in [*(via_yaws or [None] * len(via)), goal_yaw]]
    start_yaw = _wrap(start_yaw)
    start_zone = int(cpgm_map.zone[start_rc])
    if start_zone == Zone.OBSTACLE or (
        start_zone == Zone.FATAL and not params.allow_start_in_fatal
    ):
        raise blocked_error(cpgm_map, start_rc, "start")
    grid = _grid(cpgm_map, params, landmarks)

    legs: list[_Leg] = []
    current = start_rc
    for index, target in enumerate(targets):
        which: Which = "goal" if index == len(targets) - 1 else "via"
        escape = index == 0
        leg = _field_leg(cpgm_map, goal_fields, current, target, params, escape)
        if leg is None:
            leg = _leg(cpgm_map, grid, current, target, which, params, workspace, escape=escape)
        legs.append(leg)
        current = leg.reached
        if leg.stopped_by is not None:
            break
    return _result(cpgm_map, params, legs, targets, start_yaw, yaws)


@dataclass(slots=True)
class _Leg:
    padded: npt.NDArray[np.int64]
    cost: float
    reached: Cell
    target: Cell
    expanded: int
    search_ms: float
    stopped_by: errors.SearchLimit | None
    goal_field: bool = False


def _field_leg(
    cpgm_map: Cpgm,
    fields: Sequence[GoalField],
    start: Cell,
    target: Cell,
    params: PlannerParams,
    escape: bool,
) -> _Leg | None:
    """The leg to ``target`` along the first of ``fields`` that serves it, or ``None``."""
    if not fields:
        return None
    field = next((f for f in fields if f.serves(cpgm_map, target, params)), None)
    if field is None:
        return None
    if int(cpgm_map.zone[start]) >= Zone.FATAL and not escape:
        return None  # only the first leg may leave the fatal zone: the search says so
    started = time.perf_counter()
    found = field.path_from(cpgm_map, start, params)
    follow_ms = (time.perf_counter() - started) * 1e3
    if found is None:
        return None
    padded, cost = found
    width = field.padded_width
    end = int(padded[-1])
    reached = (end // width - 1, end % width - 1)
    return _Leg(padded, cost, reached, target, 0, follow_ms, None, goal_field=True)


def _grid(
    cpgm_map: Cpgm, params: PlannerParams, landmarks: Landmarks | None
) -> search_kernel.SearchGrid:
    tables = _NO_LANDMARKS
    if params.heuristic is Heuristic.LANDMARKS:
        if landmarks is None:
            raise errors.InvalidInput(
                'the "landmarks" heuristic needs the landmark tables (cpgm.build_landmarks)'
            )
        landmarks.check(cpgm_map, params)
        tables = landmarks.tables
    return search_kernel.SearchGrid(cpgm_map.search_costs.reshape(-1), tables)


def _leg(
    cpgm_map: Cpgm,
    grid: search_kernel.SearchGrid,
    start: Cell,
    target: Cell,
    which: Which,
    params: PlannerParams,
    workspace: SearchWorkspace,
    *,
    escape: bool,
) -> _Leg:
    """Search one leg, ending at ``target`` or, with a tolerance, near it."""
    width = cpgm_map.zone.shape[1] + 2
    radius_cells = params.goal_tolerance_m / cpgm_map.map.resolution
    radius2 = math.floor(radius_cells * radius_cells * (1.0 + 1e-9))
    target_blocked = int(cpgm_map.zone[target]) >= Zone.FATAL
    landmarks = params.heuristic is Heuristic.LANDMARKS
    # The landmark bounds' float32 margin varies by cell: reopen, and so keep costs.
    query = search_kernel.SearchQuery(
        width,  # padded_width
        (start[0] + 1) * width + start[1] + 1,  # start
        (target[0] + 1) * width + target[1] + 1,  # goal
        search_kernel.END_AT_GOAL,  # ends
        0,  # goal_d2
        0.0,  # h_offset
        params.mu1,
        params.mu2,
        params.effective_gamma,
        int(params.heuristic),
        cpgm_map.p_min,
        params.motions,
        params.corner_cutting,
        escape and params.allow_start_in_fatal,  # escape
        params.fatal_step_cost,
        params.prefer_straight,
        landmarks,  # keep_costs
        landmarks,  # reopen
        params.allow_partial,  # track_nearest
        params.max_expansions or 0,
    )
    if target_blocked:
        # End at the passable cells nearest the target; the heuristic, lowered
        # by its largest value there, still bounds the cost to each of them.
        group = cpgm_map.nearest_passable_ring(target, radius2)
        if not group:
            raise blocked_error(cpgm_map, target, which)
        goal_d2 = (group[0][0] - target[0]) ** 2 + (group[0][1] - target[1]) ** 2
        offset = max(
            search_kernel.heuristic_at(grid, query, (r + 1) * width + c + 1) for r, c in group
        )
        query = query._replace(ends=search_kernel.END_NEAR_GOAL, goal_d2=goal_d2, h_offset=offset)

    found = workspace.search(grid, query, params.timeout_ms)
    status = found.status
    if status == search_kernel.SEARCH_FOUND:
        return _finish(found, found.end, target, width)
    if status == search_kernel.SEARCH_NO_PATH:
        end = found.nearest_reached(radius2) if radius2 > 0 else -1
        if end >= 0:
            return _finish(found, end, target, width)
        if target_blocked:  # no reachable cell near it either: the goal's own error
            raise blocked_error(cpgm_map, target, which)
        raise cpgm_map.no_path_error(
            start, target, found.expanded, params.motions, params.corner_cutting
        )
    limit = _limit_error(status, found.expanded, params)
    if limit is None or not params.allow_partial:
        raise limit or errors.Cancelled("search cancelled", expanded=found.expanded)
    return _finish(found, found.best, target, width, stopped_by=limit)


def _finish(
    found: Search,
    end: int,
    target: Cell,
    width: int,
    stopped_by: errors.SearchLimit | None = None,
) -> _Leg:
    padded, cost = found.path_to(end)
    reached = (end // width - 1, end % width - 1)
    return _Leg(padded, cost, reached, target, found.expanded, found.search_ms, stopped_by)


def _limit_error(status: int, expanded: int, params: PlannerParams) -> errors.SearchLimit | None:
    if status == search_kernel.SEARCH_TIMEOUT:
        return errors.Timeout(
            f"search stopped after {params.timeout_ms} ms",
            expanded=expanded,
            timeout_ms=params.timeout_ms,
        )
    if status == search_kernel.SEARCH_EXPANSION_LIMIT:
        return errors.ExpansionLimit(
            f"search stopped after {expanded} expansions",
            expanded=expanded,
            max_expansions=params.max_expansions,
        )
    return None


def _result(
    cpgm_map: Cpgm,
    params: PlannerParams,
    legs: list[_Leg],
    targets: list[Cell],
    start_yaw: float | None,
    yaws: list[float | None],
) -> PlanResult:
    """Join the legs, then describe (and smooth) the whole path in one compiled call."""
    ends: tuple[int, ...]
    if len(legs) == 1:
        padded = legs[0].padded
        ends = (int(padded.size) - 1,)
    else:
        pieces = [legs[0].padded] + [leg.padded[1:] for leg in legs[1:]]
        padded = np.concatenate(pieces)
        ends = tuple(int(i) for i in np.cumsum([piece.size for piece in pieces]) - 1)
    stopped_by = legs[-1].stopped_by
    asked = targets[len(legs) - 1]
    out = path_kernel.assemble(
        cpgm_map.path_grid,
        padded,
        np.array(ends, np.int64),
        _angle(start_yaw),
        np.array([_angle(yaw) for yaw in yaws[: len(legs)]], np.float64),
        complete=stopped_by is None,
        smooth=params.smooth,
    )
    cells, facts = out.cells, out.facts
    resolution = cpgm_map.map.resolution
    smoothed = smoothed_metrics = None
    if out.smoothed is not None:
        points, smooth_poses, smooth_facts = out.smoothed
        smoothed = SmoothedPath(points, smooth_poses)
        smoothed_metrics = SmoothedMetrics(
            length_cells=smooth_facts.length_cells,
            length_m=smooth_facts.length_cells * resolution,
            waypoints=int(points.shape[0]),
            turns=smooth_facts.turns,
            min_clearance_m=smooth_facts.clearance_cells * resolution,
            max_probability=smooth_facts.max_probability,
            collision_integral_m=smooth_facts.collision_integral * resolution,
        )
    safe, caution, danger, fatal = facts.zone_counts[: Zone.OBSTACLE].tolist()
    nodes = int(cells.shape[0])
    reached = legs[-1].reached
    metrics = PathMetrics(
        cost=float(sum(leg.cost for leg in legs)),
        length_cells=facts.length_cells,
        length_m=facts.length_cells * resolution,
        turns=facts.turns,
        nodes=nodes,
        dangerous_nodes=danger,
        dangerous_node_ratio=danger / nodes,
        danger_or_caution_nodes=danger + caution,
        danger_or_caution_ratio=(danger + caution) / nodes,
        zone_counts=PathZoneCounts(safe=safe, caution=caution, danger=danger),
        fatal_steps=fatal,
        min_clearance_m=facts.clearance_cells * resolution,
        max_probability=facts.max_probability,
        mean_probability=facts.mean_probability,
        collision_integral_m=facts.collision_integral * resolution,
        expanded=sum(leg.expanded for leg in legs),
        optimal=stopped_by is None
        and (all(leg.goal_field for leg in legs) or params.admissible_on(cpgm_map.p_min)),
        goal_field=all(leg.goal_field for leg in legs),
        build_ms=cpgm_map.build_ms,
        search_ms=sum(leg.search_ms for leg in legs),
        goal_offset_m=math.dist(reached, asked) * resolution,
        smoothed=smoothed_metrics,
        legs=tuple(
            LegMetrics(
                cost=leg.cost,
                length_m=float(length) * resolution,
                turns=int(turns),
                nodes=int(count),
                expanded=leg.expanded,
                search_ms=leg.search_ms,
                goal_offset_m=math.dist(leg.reached, leg.target) * resolution,
                goal_field=leg.goal_field,
            )
            for leg, (length, turns, count) in zip(legs, out.legs.tolist(), strict=True)
        ),
    )
    return PlanResult(cells, out.poses, metrics, reached, ends, smoothed, stopped_by)


def _wrap(yaw: float | None) -> float | None:
    """A yaw asked for, in (-pi, pi] as every answered yaw is."""
    if yaw is None:
        return None
    wrapped = math.remainder(float(yaw), 2.0 * math.pi)  # exact, in [-pi, pi]
    return math.pi if wrapped == -math.pi else wrapped


def _angle(yaw: float | None) -> float:
    return math.nan if yaw is None else float(yaw)


def plan_world(
    cpgm_map: Cpgm,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    params: PlannerParams | None = None,
    **options: Any,
) -> PlanResult:
    """:func:`plan` between world points ``(x, y)`` [m], each taken as the cell that holds it."""
    start = cell_at_point(cpgm_map.map, start_xy, "start")
    goal = cell_at_point(cpgm_map.map, goal_xy, "goal")
    return plan(cpgm_map, start, goal, params, **options)
