"""The model's constants, defined once for the kernels and for Python alike.

- :class:`Zone`: the zone codes of a CPGM cell.
- :class:`Heuristic`: the search heuristics, by the integer code the kernel dispatches on.
- :data:`MOTIONS`: the motion model, one ``(drow, dcol, length)`` row per move, and
  :func:`turned`, what a turn between two steps is.

The compiled kernels read these as compile-time constants, so a new heuristic
or zone is a new member here plus the code that gives it meaning.
"""

from __future__ import annotations

import math
from enum import IntEnum

from numba import njit

__all__ = [
    "MOTIONS",
    "STRAIGHT_MOTIONS",
    "ZONE_CODES",
    "ZONE_NAMES",
    "Heuristic",
    "Zone",
    "turned",
]


class Zone(IntEnum):
    """Zone of a cell, by its distance ``D`` to the nearest obstacle (``Rw``: circumscribed radius).

    Codes grow with danger: a cell is passable when its code is below ``FATAL``.
    """

    SAFE = 0
    """``D > safe_factor * Rw``."""
    CAUTION = 1
    """``danger_factor * Rw < D <= safe_factor * Rw``."""
    DANGER = 2
    """``Rw < D <= danger_factor * Rw``."""
    FATAL = 3
    """``D <= Rw``: the robot would touch the obstacle. Not passable."""
    OBSTACLE = 4
    """Occupied, or unknown treated as occupied. Not passable."""

    @property
    def label(self) -> str:
        """The zone's name on the wire and in the docs: ``"safe"``, ``"caution"``..."""
        return self.name.lower()


ZONE_NAMES: tuple[str, ...] = tuple(zone.label for zone in Zone)
"""Zone name by code: ``ZONE_NAMES[code]``."""
ZONE_CODES: dict[str, int] = {zone.label: int(zone) for zone in Zone}
"""Zone code by name."""


class Heuristic(IntEnum):
    """The search's estimate of the cost still to pay from a cell to the goal.

    Each weighs a length [cells] by ``gamma``; with ``gamma`` at most
    :meth:`largest_admissible_gamma` (``mu1`` or more) it is admissible (never above
    the true cost) and consistent, so the path found is a cheapest one.
    docs/method.md proves it for each.
    """

    EUCLIDEAN = 0
    """``gamma`` times the straight-line distance (the paper's)."""
    OCTILE = 1
    """``gamma`` times the shortest 8-connected distance on an empty grid: tighter."""
    MODEL = 2
    """The octile (4-connected: Manhattan) length times ``gamma``, plus the least
    collision cost any path pays: ``mu2 * p_min`` per step of the fewest steps
    there are, ``p_min`` the least probability of a passable cell. The default."""
    LANDMARKS = 3
    """The larger of ``MODEL`` and a bound from exact cost-to-go tables of a few
    landmarks (ALT), built once per CPGM and planner weights."""

    @property
    def label(self) -> str:
        """The heuristic's name on the wire: ``"euclidean"``, ``"octile"``..."""
        return self.name.lower()

    def largest_admissible_gamma(
        self, mu1: float, mu2: float, p_min: float, *, diagonal: bool
    ) -> float:
        """The largest ``gamma`` with which this heuristic is admissible and consistent on a
        CPGM whose passable cells all have ``P >= p_min`` (docs/method.md proves each).

        Every step pays at least ``mu2 * p_min`` of collision cost. The pure length
        heuristics leave it out, so they may weigh the length by more than ``mu1``: by
        that floor per unit of the longest step (a diagonal's ``sqrt(2)``). The model
        heuristic counts it already (and the landmark one holds the model's), so theirs
        is ``mu1``. Each heuristic has its branch: a new one without raises.

        >>> Heuristic.OCTILE.largest_admissible_gamma(0.3, 0.7, 0.0, diagonal=True)
        0.3
        >>> round(Heuristic.EUCLIDEAN.largest_admissible_gamma(0.3, 0.7, 0.3, diagonal=False), 6)
        0.51
        """
        floor = mu2 * p_min
        if self is Heuristic.EUCLIDEAN or self is Heuristic.OCTILE:
            return mu1 + (floor / math.sqrt(2.0) if diagonal else floor)
        if self is Heuristic.MODEL or self is Heuristic.LANDMARKS:
            return mu1
        raise ValueError(f"no admissibility rule for heuristic {self.label}")  # pragma: no cover

    @classmethod
    def parse(cls, value: Heuristic | str) -> Heuristic:
        """``value`` itself, or the heuristic it names; :class:`ValueError` otherwise."""
        if isinstance(value, Heuristic):
            return value
        for heuristic in cls:
            if heuristic.label == value:
                return heuristic
        names = ", ".join(f'"{h.label}"' for h in cls)
        raise ValueError(f"heuristic must be one of {names}")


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
"""The motion model, ``(drow, dcol, length [cells])``, in the order the search tries them."""
STRAIGHT_MOTIONS = 4
"""The first ``STRAIGHT_MOTIONS`` rows of :data:`MOTIONS` are the 4-connected moves."""


@njit(cache=True, nogil=True, inline="always")
def turned(dr0: float, dc0: float, dr1: float, dc1: float) -> bool:
    """Whether the heading changes from step ``(dr0, dc0)`` to step ``(dr1, dc1)``: the
    steps are not parallel, or the second goes back. The one definition of a turn, for
    the search's tie-break, a path's metrics and a smoothed path's alike (for two grid
    moves, it is "not the same move").

    >>> turned(0, 1, 0, 1), turned(0, 1, 1, 1), turned(0, 1, 0, -1), turned(0, 1, 0, 3)
    (False, True, True, False)
    """
    return bool(dr0 * dc1 != dc0 * dr1 or dr0 * dr1 + dc0 * dc1 < 0)
