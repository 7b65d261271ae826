"""Typed errors raised by the planning core.

The hierarchy, so that callers can catch as broadly or narrowly as they need::

    CpgmError
    ├── InvalidInput            inconsistent or malformed input (also a ValueError)
    ├── VersionConflict         an update was made for a version that is no longer the latest
    └── PlanningError           the inputs are valid but no path can be returned
        ├── OutOfBounds
        │   ├── StartOutOfBounds
        │   └── GoalOutOfBounds
        ├── CellBlocked         carries the zone code of the cell
        │   ├── StartBlocked
        │   └── GoalBlocked
        ├── NoPath              carries the number of expansions done, as do:
        ├── SearchLimit
        │   ├── Timeout
        │   └── ExpansionLimit
        └── Cancelled           SearchWorkspace.cancel() stopped the search

Every error keeps its keyword details in ``details`` (plain JSON-friendly
values), which adapters can forward to clients unchanged.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "Cancelled",
    "CellBlocked",
    "CpgmError",
    "ExpansionLimit",
    "GoalBlocked",
    "GoalOutOfBounds",
    "InvalidInput",
    "NoPath",
    "OutOfBounds",
    "PlanningError",
    "SearchLimit",
    "StartBlocked",
    "StartOutOfBounds",
    "Timeout",
    "VersionConflict",
]


class CpgmError(Exception):
    """Base class of every error the core raises."""

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        self.message = message
        self.details: dict[str, Any] = details


class InvalidInput(CpgmError, ValueError):
    """Inputs are malformed or inconsistent (ragged grid, Ri > Rw, mu1 + mu2 != 1, NaN...)."""


class VersionConflict(CpgmError):
    """An update names a ``base_version`` that is not the map's latest; ``latest_version`` is."""

    def __init__(self, message: str, *, latest_version: int, **details: Any) -> None:
        super().__init__(message, latest_version=latest_version, **details)
        self.latest_version = latest_version


class PlanningError(CpgmError):
    """The request is well formed but the planner cannot return a path."""


class OutOfBounds(PlanningError):
    """A start or goal point lies outside the grid."""


class StartOutOfBounds(OutOfBounds):
    """The start point lies outside the grid."""


class GoalOutOfBounds(OutOfBounds):
    """The goal point lies outside the grid."""


class CellBlocked(PlanningError):
    """A start or goal cell is in zone obstacle or fatal; ``zone`` names it."""

    def __init__(self, message: str, *, zone: str, **details: Any) -> None:
        super().__init__(message, zone=zone, **details)
        self.zone = zone


class StartBlocked(CellBlocked):
    """The start cell is not passable."""


class GoalBlocked(CellBlocked):
    """The goal cell is not passable."""


class _Searched(PlanningError):
    """A search ran and ended without a path; ``expanded`` says how far it got."""

    def __init__(self, message: str, *, expanded: int, **details: Any) -> None:
        super().__init__(message, expanded=expanded, **details)
        self.expanded = expanded


class NoPath(_Searched):
    """No passable path joins start and goal."""


class SearchLimit(_Searched):
    """The search stopped at a limit before reaching the goal."""


class Timeout(SearchLimit):
    """``timeout_ms`` elapsed before the goal was reached."""


class ExpansionLimit(SearchLimit):
    """``max_expansions`` nodes were expanded before the goal was reached."""


class Cancelled(_Searched):
    """Another thread cancelled the search (:meth:`cpgm.SearchWorkspace.cancel`)."""
