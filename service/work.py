"""The bound of one request's work: its caller's cancel flag, its deadline, its answer's size.

Searches stop through their workspaces (:mod:`service.cancel`, ``planner.timeout_ms``).
The rest of a request's work that grows with its input, decoding a map file, parsing
its YAML, drawing a picture, takes a checkpoint instead (:mod:`cpgm.checkpoint`):
:func:`checkpoint` is the one of the request the calling thread is working on,
which raises :class:`~service.errors.ClientDisconnected` once its caller has gone
and :class:`~service.errors.DeadlinePassed` (``TIMEOUT``) once its deadline has
passed. The handler opens a :func:`bound` around each request's work; outside one
(the CLI, tests of the core) the checkpoint never stops anything.

A request's deadline is the querier's own (zenoh ``timeout_ms``) or, at the latest,
``CPGM_MAX_TIMEOUT_MS`` after its work began (:func:`deadline_of`): one request works
no longer than that, whichever transport brought it, so that a worker busy for much
longer is stuck (:meth:`service.pool.WorkerPool.longest_running_s`).
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from collections.abc import Iterator
from dataclasses import dataclass

from cpgm.checkpoint import Checkpoint, never
from service.cancel import CancelToken
from service.errors import DeadlinePassed

__all__ = ["WorkBound", "bound", "checkpoint", "deadline_of", "output_bytes"]


@dataclass(frozen=True, slots=True)
class WorkBound:
    """What stops one request's work, and how large its answer may grow."""

    cancel: CancelToken | None = None
    deadline: float | None = None
    """``time.monotonic()`` past which the work stops."""
    max_output_bytes: int | None = None
    """Largest answer (``CPGM_MAX_RESPONSE_BYTES``): a picture is refused once over it."""

    def check(self) -> None:
        """Return while the work may go on; raise once it must stop."""
        if self.cancel is not None:
            self.cancel.check()
        if self.deadline is not None:
            late_s = time.monotonic() - self.deadline
            if late_s > 0:
                raise DeadlinePassed(
                    f"the request's deadline passed {late_s * 1e3:.0f} ms ago, while it was "
                    "still working (the querier's timeout_ms, or CPGM_MAX_TIMEOUT_MS): give "
                    "a longer timeout_ms, or ask for less (a smaller picture, a smaller map)",
                    late_ms=round(late_s * 1e3, 3),
                )


_CURRENT: contextvars.ContextVar[WorkBound | None] = contextvars.ContextVar(
    "cpgm_work_bound", default=None
)


def deadline_of(call_deadline: float | None, max_timeout_ms: float) -> float:
    """The deadline of work that begins now: the caller's, or ``max_timeout_ms`` from now."""
    cap = time.monotonic() + max_timeout_ms / 1e3
    return cap if call_deadline is None else min(call_deadline, cap)


@contextlib.contextmanager
def bound(
    cancel: CancelToken | None,
    deadline: float | None,
    max_output_bytes: int | None = None,
) -> Iterator[WorkBound]:
    """Make ``cancel`` and ``deadline`` the bound of the work this thread does in the block."""
    work = WorkBound(cancel, deadline, max_output_bytes)
    token = _CURRENT.set(work)
    try:
        yield work
    finally:
        _CURRENT.reset(token)


def checkpoint() -> Checkpoint:
    """The checkpoint of the request this thread is working on (one that never stops
    anything outside a :func:`bound`)."""
    work = _CURRENT.get()
    return never if work is None else work.check


def output_bytes() -> int | None:
    """The answer size limit of the request this thread is working on, if any."""
    work = _CURRENT.get()
    return None if work is None else work.max_output_bytes
