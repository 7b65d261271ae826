"""Stopping long work that is not a search: checkpoints.

A search stops through its workspace's control word
(:meth:`cpgm.SearchWorkspace.cancel`, ``timeout_ms``). The other work that
grows with its input (decoding a map file, drawing a picture) takes a
*checkpoint* instead: a function of no arguments that it calls between
bounded steps, which returns to let the work go on and raises to stop it (the
caller's deadline passed, its request was cancelled). Whatever it raises
reaches the caller unchanged; the core never catches it.

>>> from cpgm.checkpoint import every_step
>>> steps = []
>>> check = every_step(lambda: steps.append(1))
>>> check(); check()
>>> len(steps)
2
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeAlias

__all__ = ["Checkpoint", "every_step", "never"]

Checkpoint: TypeAlias = Callable[[], None]
"""Called between bounded steps of long work; raises to stop it."""


def never() -> None:
    """The checkpoint of work that nobody stops."""


def every_step(check: Checkpoint | None) -> Checkpoint:
    """``check``, or :func:`never` when it is ``None``."""
    return never if check is None else check
