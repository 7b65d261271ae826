"""CancelToken and DeadlineWatch: what stops a call's searches, and what it is answered with."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import cpgm
from service.cancel import CancelToken, DeadlineWatch
from service.errors import ClientDisconnected, DeadlinePassed, describe


def _open_cpgm(size: int) -> cpgm.Cpgm:
    return cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(np.zeros((size, size), dtype=np.int8)), cpgm.Robot.circle(0.0)
    )


def test_a_cancelled_token_stops_a_workspace_bound_afterwards() -> None:
    token = CancelToken()
    token.cancel()
    workspace = cpgm.SearchWorkspace()
    token.bind(workspace)
    with pytest.raises(cpgm.Cancelled):
        cpgm.plan(_open_cpgm(4), (0, 0), (3, 3), workspace=workspace)
    assert token.unbind(workspace)  # stopped by it: the caller resumes it


def test_a_disconnect_is_answered_client_disconnected_and_checked() -> None:
    token = CancelToken()
    token.check()  # nothing yet
    token.cancel()
    assert token.cancelled
    assert token.stopped
    with pytest.raises(ClientDisconnected):
        token.check()
    assert describe(token.error(12)).code == "CLIENT_DISCONNECTED"


def test_an_expired_token_is_answered_timeout_but_does_not_say_the_caller_left() -> None:
    token = CancelToken()
    token.expire()
    assert token.stopped
    assert not token.cancelled
    token.check()  # a deadline is not a disconnect
    info = describe(token.error(12))
    assert (info.code, info.status) == ("TIMEOUT", 422)
    assert info.details == {"expanded": 12}
    assert isinstance(token.error(0), DeadlinePassed)


class _Recorded(CancelToken):
    """A token that notes when it was expired."""

    def __init__(self) -> None:
        super().__init__()
        self.expired_at: float | None = None
        self.done = threading.Event()

    def expire(self) -> None:
        self.expired_at = time.monotonic()
        super().expire()
        self.done.set()


def test_the_watch_expires_each_token_at_its_deadline_and_not_before() -> None:
    watch = DeadlineWatch()
    later, sooner = _Recorded(), _Recorded()
    now = time.monotonic()
    try:
        with watch.watching(later, now + 0.2), watch.watching(sooner, now + 0.05):
            assert sooner.done.wait(30)
            assert later.done.wait(30)
    finally:
        watch.close()
    assert sooner.expired_at is not None
    assert later.expired_at is not None
    assert sooner.expired_at >= now + 0.05
    assert later.expired_at >= now + 0.2
    assert sooner.expired_at <= later.expired_at


def test_a_token_no_longer_watched_is_not_expired() -> None:
    watch = DeadlineWatch()
    left, kept = _Recorded(), _Recorded()
    now = time.monotonic()
    try:
        with watch.watching(left, now + 0.05):
            pass  # the call ended before its deadline
        with watch.watching(kept, now + 0.1):
            assert kept.done.wait(30)
    finally:
        watch.close()
    assert not left.stopped


def test_the_watch_stops_a_running_search_of_many_legs() -> None:
    # 65 legs between the far corners, with no heuristic: ~65 M expansions, long by
    # construction; whichever leg runs at the deadline is stopped.
    cpgm_map = _open_cpgm(1000)
    params = cpgm.PlannerParams(heuristic=cpgm.Heuristic.EUCLIDEAN, gamma=0.0, timeout_ms=60_000)
    workspace = cpgm.SearchWorkspace()
    token = CancelToken()
    watch = DeadlineWatch()
    token.bind(workspace)
    try:
        with watch.watching(token, time.monotonic() + 0.05), pytest.raises(cpgm.Cancelled):
            cpgm.plan(cpgm_map, (0, 0), (999, 999), params, via=[(999, 999), (0, 0)] * 32,
                      workspace=workspace)  # fmt: skip
    finally:
        watch.close()
    assert token.stopped
    assert describe(token.error(0)).code == "TIMEOUT"
