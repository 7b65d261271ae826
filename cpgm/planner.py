"""The improved A* of the paper (formulas 6 and 7) on a CPGM, and its path metrics.

Moving from cell ``a`` to its neighbour ``b`` costs ``mu1 * k + mu2 * P(b)``
(``k`` = 1 straight, sqrt(2) diagonal); the heuristic is ``gamma * dist(n, goal)``
in cells. Diagonal moves never cut a corner: both orthogonal cells they pass
must be passable.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from cpgm import _kernels
from cpgm._validate import number
from cpgm.costmap import ZONE_CODES, ZONE_NAMES, Cpgm
from cpgm.errors import (
    Cancelled,
    CellBlocked,
    ExpansionLimit,
    GoalBlocked,
    GoalOutOfBounds,
    InvalidInput,
    NoPath,
    OutOfBounds,
    StartBlocked,
    StartOutOfBounds,
    Timeout,
)
from cpgm.grid import OccupancyMap

__all__ = [
    "MOTIONS",
    "Heuristic",
    "PathMetrics",
    "PlanResult",
    "PlannerParams",
    "SearchWorkspace",
    "cell_at_point",
    "plan",
    "plan_world",
]

Heuristic: TypeAlias = Literal["euclidean", "octile"]
Cell: TypeAlias = tuple[int, int]

MOTIONS: tuple[tuple[int, int, float], ...] = (
    (-1, 0, 1.0),
    (1, 0, 1.0),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (-1, -1, math.sqrt(2.0)),
    (-1, 1, math.sqrt(2.0)),
    (1, -1, math.sqrt(2.0)),
    (1, 1, math.sqrt(2.0)),
)
"""The motion model, ``(drow, dcol, length [cells])``; the first four are the 4-connected moves.
The search kernel uses the same order."""

MU_SUM_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class PlannerParams:
    """Weights and limits of the search.

    Attributes
    ----------
    mu1, mu2 : float
        Weights of path length and collision probability, ``>= 0``, summing to 1
        within 1e-9. ``mu1 = 1, mu2 = 0`` is the paper's traditional A*.
    gamma : float or None
        Heuristic weight; ``None`` means ``mu1``, which is admissible. A larger
        value is weighted A*: faster, and the cost is no longer guaranteed minimal.
    heuristic : {"euclidean", "octile"}
        Distance to the goal in cells; octile is tighter on an 8-connected grid.
    diagonal : bool
        8-connected when true, 4-connected when false.
    max_expansions : int or None
        Stop with :class:`~cpgm.errors.ExpansionLimit` after this many expansions.
    timeout_ms : float or None
        Stop with :class:`~cpgm.errors.Timeout` after this long [ms].
    """

    mu1: float = 0.3
    mu2: float = 0.7
    gamma: float | None = None
    heuristic: Heuristic = "euclidean"
    diagonal: bool = True
    max_expansions: int | None = None
    timeout_ms: float | None = 5000.0

    def __post_init__(self) -> None:
        mu1, mu2 = number("mu1", self.mu1), number("mu2", self.mu2)
        if not (math.isfinite(mu1) and math.isfinite(mu2) and mu1 >= 0.0 and mu2 >= 0.0):
            raise InvalidInput("mu1 and mu2 must be finite and >= 0", mu1=mu1, mu2=mu2)
        if abs(mu1 + mu2 - 1.0) > MU_SUM_TOLERANCE:
            raise InvalidInput("mu1 + mu2 must equal 1", mu1=mu1, mu2=mu2)
        gamma = None if self.gamma is None else number("gamma", self.gamma)
        if gamma is not None and not (math.isfinite(gamma) and gamma >= 0.0):
            raise InvalidInput("gamma must be a finite number >= 0", gamma=gamma)
        if self.heuristic not in ("euclidean", "octile"):
            raise InvalidInput(
                'heuristic must be "euclidean" or "octile"', heuristic=self.heuristic
            )
        if self.max_expansions is not None and not (
            isinstance(self.max_expansions, int | np.integer)
            and not isinstance(self.max_expansions, bool)
            and self.max_expansions >= 1
        ):
            raise InvalidInput(
                "max_expansions must be an integer >= 1", max_expansions=self.max_expansions
            )
        timeout_ms = None if self.timeout_ms is None else number("timeout_ms", self.timeout_ms)
        if timeout_ms is not None and not (math.isfinite(timeout_ms) and timeout_ms > 0.0):
            raise InvalidInput("timeout_ms must be a finite number > 0", timeout_ms=timeout_ms)
        object.__setattr__(self, "mu1", mu1)
        object.__setattr__(self, "mu2", mu2)
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "timeout_ms", timeout_ms)
        if self.max_expansions is not None:
            object.__setattr__(self, "max_expansions", int(self.max_expansions))

    @property
    def effective_gamma(self) -> float:
        return float(self.mu1 if self.gamma is None else self.gamma)

    @property
    def admissible(self) -> bool:
        """Whether the heuristic never overestimates, so the returned cost is minimal."""
        return self.effective_gamma <= self.mu1


@dataclass(frozen=True, slots=True)
class PathMetrics:
    """The paper's four path metrics and what robots need besides (SPEC section 1).

    ``min_clearance_m`` is ``inf`` when the whole path lies beyond the look
    radius ``safe_factor * Rw`` of every obstacle.
    """

    cost: float
    length_cells: float
    length_m: float
    turns: int
    nodes: int
    dangerous_nodes: int
    dangerous_node_ratio: float
    zone_counts: dict[str, int]
    min_clearance_m: float
    max_probability: float
    mean_probability: float
    expanded: int
    optimal: bool
    build_ms: float
    search_ms: float

    def as_dict(self) -> dict[str, Any]:
        """The metrics as a plain dict (a shallow copy; ``zone_counts`` copied too)."""
        values = {name: getattr(self, name) for name in self.__dataclass_fields__}
        values["zone_counts"] = dict(self.zone_counts)
        return values


@dataclass(frozen=True, slots=True)
class PlanResult:
    """A planned path and its metrics.

    ``cells`` is ``(N, 2)`` of ``[row, col]`` from start to goal; ``poses`` is
    ``(N, 2)`` of the world ``(x, y)`` [m] of those cells' centres.
    """

    cells: npt.NDArray[np.int64]
    poses: npt.NDArray[np.float64]
    metrics: PathMetrics


class SearchWorkspace:
    """Per-cell work arrays of the search, reused between searches.

    Cells carry a generation stamp instead of being cleared, so a search on a
    map of a size seen before allocates no per-cell array. A workspace serves one
    search at a time: keep one per thread. :meth:`cancel`, called from any
    thread, stops the search running on it within a few thousand expansions.
    """

    _INITIAL_HEAP = 4096

    def __init__(self) -> None:
        self._cells = 0
        self._generation = 1
        self.g = np.empty(0, np.float64)
        self.parent = np.empty(0, np.int32)
        self.stamp = np.zeros(0, np.int32)
        self.position = np.empty(0, np.int32)
        self.heap_key = np.empty(self._INITIAL_HEAP, np.int64)
        self.heap_value = np.empty(self._INITIAL_HEAP, np.int64)
        # Read by the search kernel: 0 no deadline, > 0 a deadline [ns], < 0 cancelled.
        self.deadline = np.zeros(1, np.int64)
        self._cancelled = False

    @property
    def nbytes(self) -> int:
        arrays = (self.g, self.parent, self.stamp, self.position, self.heap_key, self.heap_value)
        return sum(int(a.nbytes) for a in arrays)

    def prepare(self, cells: int) -> int:
        """Make room for ``cells`` cells and return the generation of the next search."""
        # Reuse a larger workspace unless it is wastefully larger.
        if not self._cells >= cells >= self._cells // 4:
            self._cells = cells
            self.g = np.empty(cells, np.float64)
            self.parent = np.empty(cells, np.int32)
            self.stamp = np.zeros(cells, np.int32)
            self.position = np.empty(cells, np.int32)
            self._generation = 1
        elif self._generation > np.iinfo(np.int32).max - 2:
            self.stamp.fill(0)
            self._generation = 1
        generation = self._generation
        self._generation += 2  # the search uses generation (open) and generation + 1 (closed)
        return generation

    def cancel(self) -> None:
        """Stop the search running on this workspace, and any later one, with :class:`Cancelled`."""
        self._cancelled = True
        self.deadline[0] = -1

    @property
    def cancelled(self) -> bool:
        return self._cancelled

    def arm(self, timeout_ms: float | None) -> None:
        """Set the deadline of the next search (none when ``timeout_ms`` is None)."""
        if self._cancelled:
            self.deadline[0] = -1
        elif timeout_ms is None:
            self.deadline[0] = 0
        else:
            self.deadline[0] = _kernels.clock_ns() + math.ceil(timeout_ms * 1e6)

    def keep_heap(self, key: npt.NDArray[np.int64], value: npt.NDArray[np.int64]) -> None:
        """Keep the heap arrays a search grew, for the next search."""
        if key.dtype != np.int64 or value.dtype != np.int64 or key.shape != value.shape:
            raise InvalidInput("heap arrays must be two int64 arrays of one length")
        self.heap_key, self.heap_value = key, value


def _check_cell(
    cpgm_map: Cpgm,
    cell: Sequence[int] | npt.NDArray[np.integer[Any]],
    which: Literal["start", "goal"],
) -> Cell:
    values = list(cell)
    if len(values) != 2 or not all(
        isinstance(v, int | np.integer) and not isinstance(v, bool) for v in values
    ):
        raise InvalidInput(f"{which} must be a (row, col) pair of integers", **{which: values})
    row, col = int(values[0]), int(values[1])
    height, width = cpgm_map.shape
    if not cpgm_map.map.contains(row, col):
        error: type[OutOfBounds] = StartOutOfBounds if which == "start" else GoalOutOfBounds
        raise error(
            f"{which} cell [{row}, {col}] is outside the {height}x{width} grid",
            cell=[row, col],
            shape=[height, width],
        )
    zone = int(cpgm_map.zone[row, col])
    if zone >= ZONE_CODES["fatal"]:
        blocked: type[CellBlocked] = StartBlocked if which == "start" else GoalBlocked
        raise blocked(
            f"{which} cell [{row}, {col}] is in zone {ZONE_NAMES[zone]}",
            zone=ZONE_NAMES[zone],
            cell=[row, col],
        )
    return row, col


def plan(
    cpgm_map: Cpgm,
    start: Sequence[int],
    goal: Sequence[int],
    params: PlannerParams | None = None,
    *,
    workspace: SearchWorkspace | None = None,
) -> PlanResult:
    """Plan from cell ``start`` to cell ``goal`` (each ``(row, col)``) on ``cpgm_map``.

    Raises
    ------
    StartOutOfBounds, GoalOutOfBounds, StartBlocked, GoalBlocked
        The endpoints are outside the grid or not passable.
    NoPath, Timeout, ExpansionLimit
        The search ended without reaching the goal.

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
    start_rc = _check_cell(cpgm_map, start, "start")
    goal_rc = _check_cell(cpgm_map, goal, "goal")
    workspace = workspace or SearchWorkspace()

    padded_width = cpgm_map.shape[1] + 2
    search = cpgm_map.search_costs.reshape(-1)
    if workspace.cancelled:
        raise Cancelled("the workspace was cancelled", expanded=0)
    generation = workspace.prepare(search.size)
    workspace.arm(params.timeout_ms)

    started = time.perf_counter()
    status, expanded, padded_path, heap_key, heap_value = _kernels.astar(
        search,
        padded_width,
        (start_rc[0] + 1) * padded_width + start_rc[1] + 1,
        (goal_rc[0] + 1) * padded_width + goal_rc[1] + 1,
        params.mu1,
        params.mu2,
        params.effective_gamma,
        params.heuristic == "octile",
        params.diagonal,
        params.max_expansions or 0,
        workspace.deadline,
        workspace.g,
        workspace.parent,
        workspace.stamp,
        workspace.position,
        generation,
        workspace.heap_key,
        workspace.heap_value,
    )
    search_ms = (time.perf_counter() - started) * 1e3
    workspace.keep_heap(heap_key, heap_value)

    if status == _kernels.SEARCH_NO_PATH:
        raise NoPath(
            f"no passable path from {list(start_rc)} to {list(goal_rc)}", expanded=expanded
        )
    if status == _kernels.SEARCH_TIMEOUT:
        raise Timeout(
            f"search stopped after {params.timeout_ms} ms",
            expanded=expanded,
            timeout_ms=params.timeout_ms,
        )
    if status == _kernels.SEARCH_CANCELLED:
        raise Cancelled("search cancelled", expanded=expanded)
    if status == _kernels.SEARCH_EXPANSION_LIMIT:
        raise ExpansionLimit(
            f"search stopped after {expanded} expansions",
            expanded=expanded,
            max_expansions=params.max_expansions,
        )

    rows, cols = np.divmod(padded_path, padded_width)
    cells = np.stack([rows - 1, cols - 1], axis=1)
    metrics = path_metrics(
        cpgm_map,
        cells,
        cost=float(workspace.g[padded_path[-1]]),
        expanded=expanded,
        optimal=params.admissible,
        search_ms=search_ms,
    )
    return PlanResult(cells, cpgm_map.map.cells_to_world(cells), metrics)


def cell_at_point(
    occupancy: OccupancyMap, point: tuple[float, float], which: Literal["start", "goal"]
) -> Cell:
    """The ``(row, col)`` of the cell holding world point ``(x, y)`` [m].

    Raises :class:`StartOutOfBounds` or :class:`GoalOutOfBounds` (by ``which``)
    when the point lies outside the map.
    """
    cell = occupancy.world_to_cell(*point)
    if not occupancy.contains(*cell):
        error: type[OutOfBounds] = StartOutOfBounds if which == "start" else GoalOutOfBounds
        raise error(
            f"{which} point ({point[0]}, {point[1]}) is outside the map",
            point=list(point),
            cell=list(cell),
            shape=list(occupancy.shape),
        )
    return cell


def plan_world(
    cpgm_map: Cpgm,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    params: PlannerParams | None = None,
    *,
    workspace: SearchWorkspace | None = None,
) -> PlanResult:
    """:func:`plan` between world points ``(x, y)`` [m], each taken as the cell that holds it."""
    start = cell_at_point(cpgm_map.map, start_xy, "start")
    goal = cell_at_point(cpgm_map.map, goal_xy, "goal")
    return plan(cpgm_map, start, goal, params, workspace=workspace)


def path_metrics(
    cpgm_map: Cpgm,
    cells: npt.NDArray[np.int64],
    *,
    cost: float,
    expanded: int,
    optimal: bool,
    search_ms: float,
) -> PathMetrics:
    """Metrics of the path ``cells`` (``(N, 2)``, start first) on ``cpgm_map``."""
    rows, cols = cells[:, 0], cells[:, 1]
    steps = np.diff(cells, axis=0)
    diagonal = np.all(steps != 0, axis=1)
    length_cells = float(np.count_nonzero(~diagonal) + math.sqrt(2.0) * np.count_nonzero(diagonal))
    turns = int(np.count_nonzero(np.any(steps[1:] != steps[:-1], axis=1)))
    zones = np.bincount(cpgm_map.zone[rows, cols], minlength=len(ZONE_NAMES))
    zone_counts = {name: int(zones[ZONE_CODES[name]]) for name in ("safe", "caution", "danger")}
    probability = cpgm_map.probability[rows, cols].astype(np.float64)
    nodes = int(cells.shape[0])
    dangerous = zone_counts["danger"]
    return PathMetrics(
        cost=float(cost),
        length_cells=length_cells,
        length_m=length_cells * cpgm_map.map.resolution,
        turns=turns,
        nodes=nodes,
        dangerous_nodes=dangerous,
        dangerous_node_ratio=dangerous / nodes,
        zone_counts=zone_counts,
        min_clearance_m=float(cpgm_map.distance_m[rows, cols].min()),
        max_probability=float(probability.max()),
        mean_probability=float(probability.mean()),
        expanded=int(expanded),
        optimal=bool(optimal),
        build_ms=float(cpgm_map.build_ms),
        search_ms=float(search_ms),
    )
