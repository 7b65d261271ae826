"""The planner's parameters: weights, heuristic, moves, limits and the options around the search."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cpgm import errors
from cpgm._validate import number
from cpgm.model import MOTIONS, STRAIGHT_MOTIONS, Heuristic

__all__ = ["MU_SUM_TOLERANCE", "PlannerParams"]

MU_SUM_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True)
class PlannerParams:
    """Weights, limits and options of the search.

    Attributes
    ----------
    mu1, mu2 : float
        Weights of path length and collision probability, ``>= 0``, summing to 1
        within 1e-9. ``mu1 = 1, mu2 = 0`` is the paper's traditional A*.
    gamma : float or None
        Weight of the heuristic's length term; ``None`` means ``mu1``, which is
        admissible. A larger value is weighted A*: faster, and the cost is no
        longer guaranteed minimal, except up to
        :meth:`~cpgm.Heuristic.largest_admissible_gamma` (``"euclidean"`` and
        ``"octile"`` stay admissible a little above ``mu1`` on a CPGM whose passable
        cells all have ``P > 0``).
    heuristic : Heuristic or its name
        ``"model"`` (default), ``"landmarks"``, ``"octile"`` or ``"euclidean"``:
        see :class:`~cpgm.model.Heuristic`.
    diagonal : bool
        8-connected when true, 4-connected when false.
    corner_cutting : bool
        Let a diagonal step pass between two blocked orthogonal cells (as many
        grid A* codes do); off by default.
    max_expansions : int or None
        Stop with :class:`~cpgm.errors.ExpansionLimit` after this many expansions.
    timeout_ms : float or None
        Stop with :class:`~cpgm.errors.Timeout` after this long [ms].
    goal_tolerance_m : float
        When the goal is blocked or unreachable, end at the reachable passable
        cell nearest to it within this distance [m] (ties: the cheapest). 0: none.
    allow_start_in_fatal : bool
        A start in the fatal zone may step through fatal cells (never obstacle
        cells), each at ``fatal_step_cost`` extra, until it reaches a passable one.
    fatal_step_cost : float
        Extra cost of each step into a fatal cell when leaving the fatal zone.
    allow_partial : bool
        On a timeout or the expansion limit, return the path to the expanded
        cell nearest the goal instead of raising.
    smooth : bool
        Also make the smoothed any-angle path (:attr:`PlanResult.smoothed`).
    landmarks : int
        Landmarks of the ``"landmarks"`` heuristic's tables.
    prefer_straight : bool
        Among ways to a cell of equal cost, keep the one that goes straight on,
        so that paths turn less at the same cost; false keeps the first found
        (for comparison).
    """

    mu1: float = 0.3
    mu2: float = 0.7
    gamma: float | None = None
    heuristic: Heuristic = Heuristic.MODEL
    diagonal: bool = True
    corner_cutting: bool = False
    max_expansions: int | None = None
    timeout_ms: float | None = 5000.0
    goal_tolerance_m: float = 0.0
    allow_start_in_fatal: bool = False
    fatal_step_cost: float = 1.0
    allow_partial: bool = False
    smooth: bool = True
    landmarks: int = 8
    prefer_straight: bool = True

    def __post_init__(self) -> None:
        mu1, mu2 = number("mu1", self.mu1), number("mu2", self.mu2)
        if not (math.isfinite(mu1) and math.isfinite(mu2) and mu1 >= 0.0 and mu2 >= 0.0):
            raise errors.InvalidInput("mu1 and mu2 must be finite and >= 0", mu1=mu1, mu2=mu2)
        if abs(mu1 + mu2 - 1.0) > MU_SUM_TOLERANCE:
            raise errors.InvalidInput("mu1 + mu2 must equal 1", mu1=mu1, mu2=mu2)
        gamma = None if self.gamma is None else number("gamma", self.gamma)
        if gamma is not None and not (math.isfinite(gamma) and gamma >= 0.0):
            raise errors.InvalidInput("gamma must be a finite number >= 0", gamma=gamma)
        try:
            heuristic = Heuristic.parse(self.heuristic)
        except ValueError as exc:
            raise errors.InvalidInput(str(exc), heuristic=repr(self.heuristic)) from None
        for flag in (
            "diagonal",
            "corner_cutting",
            "allow_start_in_fatal",
            "allow_partial",
            "smooth",
            "prefer_straight",
        ):
            value = getattr(self, flag)
            if not isinstance(value, bool | np.bool_):
                raise errors.InvalidInput(f"{flag} must be true or false", **{flag: repr(value)})
        max_expansions = _integer("max_expansions", self.max_expansions, 1, 2**62)
        landmarks = _integer("landmarks", self.landmarks, 1, 64)
        timeout_ms = None if self.timeout_ms is None else number("timeout_ms", self.timeout_ms)
        if timeout_ms is not None and not (math.isfinite(timeout_ms) and timeout_ms > 0.0):
            raise errors.InvalidInput(
                "timeout_ms must be a finite number > 0", timeout_ms=timeout_ms
            )
        tolerance = number("goal_tolerance_m", self.goal_tolerance_m)
        if not (math.isfinite(tolerance) and tolerance >= 0.0):
            raise errors.InvalidInput(
                "goal_tolerance_m must be a finite number >= 0 [m]", goal_tolerance_m=tolerance
            )
        fatal_step_cost = number("fatal_step_cost", self.fatal_step_cost)
        if not (math.isfinite(fatal_step_cost) and fatal_step_cost >= 0.0):
            raise errors.InvalidInput(
                "fatal_step_cost must be a finite number >= 0", fatal_step_cost=fatal_step_cost
            )
        for name, value in (
            ("mu1", mu1),
            ("mu2", mu2),
            ("gamma", gamma),
            ("heuristic", heuristic),
            ("max_expansions", max_expansions),
            ("landmarks", landmarks),
            ("timeout_ms", timeout_ms),
            ("goal_tolerance_m", tolerance),
            ("fatal_step_cost", fatal_step_cost),
        ):
            object.__setattr__(self, name, value)

    @property
    def effective_gamma(self) -> float:
        return float(self.mu1 if self.gamma is None else self.gamma)

    @property
    def admissible(self) -> bool:
        """Whether the heuristic never overestimates on any CPGM, so the returned cost is
        minimal: ``gamma <= mu1``. On a given CPGM, :meth:`admissible_on` may say more."""
        return self.admissible_on(0.0)

    def admissible_on(self, p_min: float) -> bool:
        """Whether the heuristic never overestimates on a CPGM whose passable cells all have
        ``P >= p_min`` (``Cpgm.p_min``), so the returned cost is minimal there."""
        largest = self.heuristic.largest_admissible_gamma(
            self.mu1, self.mu2, p_min, diagonal=self.diagonal
        )
        return self.effective_gamma <= largest

    @property
    def motions(self) -> int:
        """Rows of :data:`~cpgm.model.MOTIONS` the search uses."""
        return len(MOTIONS) if self.diagonal else STRAIGHT_MOTIONS


def _integer(name: str, value: object, low: int, high: int) -> Any:
    """``value`` as an int in ``[low, high]`` (``None`` stays ``None``), or InvalidInput."""
    if value is None:
        return None
    if (
        isinstance(value, bool)
        or not isinstance(value, int | np.integer)
        or not (low <= value <= high)
    ):
        raise errors.InvalidInput(
            f"{name} must be an integer in [{low}, {high}]", **{name: repr(value)}
        )
    return int(value)
