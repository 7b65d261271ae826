"""Stopping one request's work when its caller has gone, or its deadline has passed.

Each :class:`~service.handler.Call` that can be stopped carries a
:class:`CancelToken`; the handler binds the search workspaces the call uses to
it, so that stopping the token, from any thread, stops the call's running
searches within a few thousand expansions (the kernel polls its control word),
and any search it would start next ends at once.

Two things stop a token, and the error the stopped work is answered with says
which: :meth:`CancelToken.cancel` (the caller disconnected:
``CLIENT_DISCONNECTED``) and :meth:`CancelToken.expire`, called by
:class:`DeadlineWatch` when the caller's own deadline passes (``TIMEOUT``). The
deadline is the whole call's: a plan of many legs, or a batch of many tasks,
stops at it wherever it is.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import threading
import time
from collections.abc import Iterator

import cpgm
from service.errors import ClientDisconnected, DeadlinePassed, ServiceError

__all__ = ["CancelToken", "DeadlineWatch"]


class CancelToken:
    """Stopped once, by whoever learns that the caller has gone or no longer waits."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._disconnected = False
        self._expired = False
        self._workspaces: list[cpgm.SearchWorkspace] = []

    @property
    def cancelled(self) -> bool:
        """The caller disconnected."""
        return self._disconnected

    @property
    def stopped(self) -> bool:
        """The caller disconnected, or its deadline passed."""
        return self._disconnected or self._expired

    def cancel(self) -> None:
        """The caller disconnected: stop the bound searches now, and the later ones."""
        self._stop(expire=False)

    def expire(self) -> None:
        """The caller's deadline passed: stop the bound searches now, and the later ones."""
        self._stop(expire=True)

    def _stop(self, *, expire: bool) -> None:
        with self._lock:
            if expire:
                self._expired = True
            else:
                self._disconnected = True
            for workspace in self._workspaces:
                workspace.cancel()

    def check(self) -> None:
        """Raise :class:`ClientDisconnected` once the caller has gone."""
        if self._disconnected:
            raise ClientDisconnected("the caller disconnected: its work was cancelled")

    def error(self, expanded: int) -> ServiceError:
        """What a search this token stopped after ``expanded`` expansions is answered with."""
        if self._disconnected:
            return ClientDisconnected("the caller disconnected: its search was stopped")
        return DeadlinePassed(
            f"the caller's deadline passed while its search ran ({expanded} cells expanded): "
            "give a longer timeout_ms, or plan fewer legs",
            expanded=expanded,
        )

    def bind(self, workspace: cpgm.SearchWorkspace) -> None:
        """Let stopping this token stop searches on ``workspace`` (at once, if it is stopped)."""
        with self._lock:
            self._workspaces.append(workspace)
            if self.stopped:
                workspace.cancel()

    def unbind(self, workspace: cpgm.SearchWorkspace) -> bool:
        """Forget ``workspace``; whether this token stopped it (it needs resuming)."""
        with self._lock:
            self._workspaces.remove(workspace)
            return self.stopped


class DeadlineWatch:
    """One thread that expires each watched token when its deadline passes.

    Only calls that are running are watched (a call still queued at its
    deadline is refused when a worker takes it), so at most one entry a worker.
    """

    def __init__(self) -> None:
        self._wake = threading.Condition()
        self._entries: list[tuple[float, int, CancelToken]] = []
        self._order = itertools.count()
        self._thread: threading.Thread | None = None
        self._closed = False

    @contextlib.contextmanager
    def watching(self, token: CancelToken, deadline: float) -> Iterator[None]:
        """Expire ``token`` at ``deadline`` (``time.monotonic()``) while the block runs."""
        entry = (deadline, next(self._order), token)
        with self._wake:
            heapq.heappush(self._entries, entry)
            if self._thread is None and not self._closed:
                self._thread = threading.Thread(
                    target=self._run, name="cpgm-deadlines", daemon=True
                )
                self._thread.start()
            self._wake.notify()
        try:
            yield
        finally:
            with self._wake:
                if entry in self._entries:
                    self._entries.remove(entry)
                    heapq.heapify(self._entries)

    def close(self) -> None:
        """Stop the thread; tokens still watched are no longer expired."""
        with self._wake:
            self._closed = True
            self._wake.notify()

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._closed:
                    wait_s = self._entries[0][0] - time.monotonic() if self._entries else None
                    if wait_s is not None and wait_s <= 0:
                        break
                    self._wake.wait(wait_s)
                if self._closed:
                    return
                _, _, token = heapq.heappop(self._entries)
            token.expire()
