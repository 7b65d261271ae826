"""The exit status of ``cpgm``, one per class of failure, and how a failure becomes one.

A failure of a request is answered by the service's handler with its error
code (``service.errors``); the exit status is that code's (:data:`EXIT_OF_CODE`).
The command line adds its own: usage, map files, outputs, the service it asks.
"""

from __future__ import annotations

import enum

__all__ = ["EXIT_CODES", "EXIT_OF_CODE", "CliFailure", "Exit", "exit_table"]


class Exit(enum.IntEnum):
    """The exit status of ``cpgm``, one per class of failure."""

    OK = 0
    INTERNAL = 1
    USAGE = 2
    MAP_FILE = 3
    INVALID = 4
    POINT = 5
    NO_PATH = 6
    LIMIT = 7
    OUTPUT = 8
    SERVICE = 9
    INTERRUPTED = 130


EXIT_CODES: tuple[tuple[Exit, str], ...] = (
    (Exit.OK, "success"),
    (Exit.INTERNAL, "internal error: a bug (--debug prints its traceback)"),
    (Exit.USAGE, "usage: an unknown option, a missing argument, options that do not go together"),
    (
        Exit.MAP_FILE,
        "the map file is missing, unreadable or malformed, or an image is not its YAML",
    ),
    (Exit.INVALID, "invalid parameters (VALIDATION_ERROR): mu1 + mu2 != 1, Ri > Rw..."),
    (
        Exit.POINT,
        "start, goal or a via point outside the map or blocked (GOAL_OUT_OF_BOUNDS, ...)",
    ),
    (Exit.NO_PATH, "no path joins start and goal (NO_PATH: separate regions, or too wide)"),
    (
        Exit.LIMIT,
        "the search stopped at --timeout-ms or --max-expansions (TIMEOUT, EXPANSION_LIMIT)",
    ),
    (Exit.OUTPUT, "--output or --png cannot be written"),
    (Exit.SERVICE, "cpgm maps: the service cannot be reached, or answered an error (its code)"),
    (Exit.INTERRUPTED, "interrupted (Ctrl-C)"),
)
"""Each exit status and when it is returned (``--help`` and the README show this table)."""

EXIT_OF_CODE: dict[str, Exit] = {
    "VALIDATION_ERROR": Exit.INVALID,
    "START_OUT_OF_BOUNDS": Exit.POINT,
    "GOAL_OUT_OF_BOUNDS": Exit.POINT,
    "START_BLOCKED": Exit.POINT,
    "GOAL_BLOCKED": Exit.POINT,
    "NO_PATH": Exit.NO_PATH,
    "TIMEOUT": Exit.LIMIT,
    "EXPANSION_LIMIT": Exit.LIMIT,
}
"""The exit status of each error code a local plan or render can end with; any other code
(the service's own: limits, cache, transports) would be a bug here: :attr:`Exit.INTERNAL`."""


def exit_table() -> str:
    """The exit statuses as ``--help`` lists them."""
    rows = "\n".join(f"  {int(code):>3}  {when}" for code, when in EXIT_CODES)
    return f"exit status:\n{rows}\n"


class CliFailure(Exception):
    """A failure to report on one line of stderr, with its exit status."""

    def __init__(self, status: Exit, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
