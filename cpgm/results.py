"""What a plan answers: the path, its smoothed version, and their metrics.

These are plain frozen dataclasses whose attribute docstrings state each
field's meaning and unit; the service sends them as they are (its JSON Schema
takes the docstrings as descriptions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cpgm.errors import SearchLimit

__all__ = [
    "LegMetrics",
    "PathMetrics",
    "PathZoneCounts",
    "PlanResult",
    "SmoothedMetrics",
    "SmoothedPath",
]


@dataclass(frozen=True, slots=True)
class PathZoneCounts:
    """Path cells in each passable zone (a path never enters an obstacle; fatal cells,
    only when leaving the fatal zone, are counted by ``fatal_steps``)."""

    safe: int
    caution: int
    danger: int


@dataclass(frozen=True, slots=True)
class SmoothedMetrics:
    """Metrics of the smoothed path, over the cells its segments sweep."""

    length_cells: float
    """Sum of the segments' lengths [cells]."""
    length_m: float
    """Sum of the segments' lengths [m]."""
    waypoints: int
    """Poses of the smoothed path, start and end included."""
    turns: int
    """Waypoints where the heading changes."""
    min_clearance_m: float
    """Least distance from a swept cell's centre to an obstacle cell's [m]."""
    max_probability: float
    """Largest collision probability of a swept cell."""
    collision_integral_m: float
    """Integral of the collision probability along the segments, ``P ds`` [m];
    never above the grid path's."""


@dataclass(frozen=True, slots=True)
class LegMetrics:
    """One leg of a path through via points: from a point to the next."""

    cost: float
    """Cost of the leg: ``mu1 * length + mu2 * P`` over the cells it enters."""
    length_m: float
    """Length of the leg [m]."""
    turns: int
    """Direction changes between the leg's consecutive steps."""
    nodes: int
    """Cells of the leg, both ends included."""
    expanded: int
    """Cells its search expanded."""
    search_ms: float
    """Time its search took [ms]."""
    goal_offset_m: float
    """Distance from the point the leg was asked to reach to the cell it reached [m]."""
    goal_field: bool
    """The leg followed a goal field instead of searching (``expanded`` 0,
    ``search_ms`` the time spent following it)."""


@dataclass(frozen=True, slots=True)
class PathMetrics:
    """The paper's four path metrics (length, time, dangerous nodes, turns) and more."""

    cost: float
    """Cost of the path: ``mu1 * length + mu2 * P`` summed over the cells it enters
    (plus the stated extra cost of any fatal cell, when leaving the fatal zone)."""
    length_cells: float
    """Sum of the step lengths (1 straight, sqrt(2) diagonal) [cells]."""
    length_m: float
    """Length [m]."""
    turns: int
    """Direction changes between consecutive steps."""
    nodes: int
    """Cells on the path, start and end included."""
    dangerous_nodes: int
    """Path cells in zone danger (the paper's dangerous nodes)."""
    dangerous_node_ratio: float
    """``dangerous_nodes / nodes``."""
    danger_or_caution_nodes: int
    """Path cells in zone danger or caution (every grey cell of the paper's figures)."""
    danger_or_caution_ratio: float
    """``danger_or_caution_nodes / nodes``."""
    zone_counts: PathZoneCounts
    """Path cells per passable zone."""
    fatal_steps: int
    """Path cells in zone fatal: the leading stretch of a start allowed to leave it."""
    min_clearance_m: float
    """Least distance from a path cell's centre to an obstacle cell's centre [m]
    (on a map with no obstacle at all, to the map's edge)."""
    max_probability: float
    """Largest collision probability of a path cell."""
    mean_probability: float
    """Mean collision probability of the path's cells."""
    collision_integral_m: float
    """Integral of the collision probability along the path, ``P ds`` [m]."""
    expanded: int
    """Cells the searches expanded (popped from the open list)."""
    optimal: bool
    """The cost is the least possible: every leg followed a goal field or searched with
    a heuristic admissible on this CPGM (with its ``gamma``; see docs/method.md), and
    the path is complete."""
    build_ms: float
    """Time the CPGM took to build [ms] (the service: what this request spent)."""
    search_ms: float
    """Time the searches took [ms]."""
    goal_offset_m: float
    """Distance from the asked goal to the cell reached [m]; above 0 only with a goal
    tolerance or a partial path."""
    smoothed: SmoothedMetrics | None
    """Metrics of the smoothed path, when one was made."""
    legs: tuple[LegMetrics, ...]
    """Per leg, from the start through each via point to the goal."""
    goal_field: bool
    """Every leg followed a goal field (exact costs to the goal, built in advance): no
    search ran, and ``search_ms`` is the time spent following it."""


@dataclass(frozen=True, slots=True)
class SmoothedPath:
    """An any-angle shortcut of a grid path: a few of its cells, joined by straight segments."""

    points: npt.NDArray[np.float64]
    """``(M, 2)`` waypoints ``(row, col)`` in cell coordinates (cell centres are whole)."""
    poses: npt.NDArray[np.float64]
    """``(M, 3)`` world ``x, y`` [m] and ``yaw`` [rad] of the waypoints."""


@dataclass(frozen=True, slots=True)
class PlanResult:
    """A planned path and its metrics.

    ``cells`` is ``(N, 2)`` of ``[row, col]`` from start to end; ``poses`` is
    ``(N, 3)``: the world ``x, y`` [m] of those cells' centres and the ``yaw``
    [rad] of travel (at the end: the goal's yaw when it was given).
    """

    cells: npt.NDArray[np.int64]
    poses: npt.NDArray[np.float64]
    metrics: PathMetrics
    reached: tuple[int, int]
    """The cell the path ends at: the goal, or (tolerance, partial) another."""
    leg_ends: tuple[int, ...]
    """Index in ``cells`` of the end of each leg."""
    smoothed: SmoothedPath | None = None
    stopped_by: SearchLimit | None = None
    """For a partial path: the limit that stopped the search."""

    @property
    def partial(self) -> bool:
        """The search stopped at a limit; the path ends at the cell nearest the goal it reached."""
        return self.stopped_by is not None
