"""The bounded pool of planning threads shared by both transports.

The kernels release the GIL, so threads plan in parallel. At most
``workers + queue_limit`` requests are admitted at once; the next one is
refused with :class:`~service.errors.Overloaded` at once rather than queued
without bound. The pool knows since when each worker has been busy with its
present work (:meth:`WorkerPool.longest_running_s`), so that a worker stuck
past every deadline can be told apart from a busy one.
"""

from __future__ import annotations

import asyncio
import itertools
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import ParamSpec, TypeVar

from service.errors import Overloaded

__all__ = ["WorkerPool"]

P = ParamSpec("P")
T = TypeVar("T")


class WorkerPool:
    """``workers`` threads and room for ``queue_limit`` waiting requests."""

    def __init__(self, workers: int, queue_limit: int) -> None:
        self.workers = workers
        self.capacity = workers + queue_limit
        self._executor = ThreadPoolExecutor(workers, thread_name_prefix="cpgm-worker")
        self._lock = threading.Lock()
        self._admitted = 0
        self._closed = False
        self._running: dict[int, float] = {}  # started work -> its time.monotonic() start
        self._ids = itertools.count()
        self.on_change: Callable[[int], None] = lambda admitted: None

    @property
    def admitted(self) -> int:
        """Requests running or waiting now."""
        return self._admitted

    def longest_running_s(self) -> float:
        """How long the work running longest has been running [s] (0 when none runs)."""
        with self._lock:
            oldest = min(self._running.values(), default=None)
        return 0.0 if oldest is None else time.monotonic() - oldest

    def _timed(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> T:
        """``fn``, with its start and end recorded (it runs on a worker)."""
        key = next(self._ids)
        with self._lock:
            self._running[key] = time.monotonic()
        try:
            return fn(*args, **kwargs)
        finally:
            with self._lock:
                del self._running[key]

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Run ``fn`` on a worker; raise :class:`Overloaded` when full or shut down."""
        with self._lock:
            if self._closed:
                raise Overloaded("the service is shutting down", shutting_down=True)
            if self._admitted >= self.capacity:
                raise Overloaded(
                    "all planning workers are busy and the queue is full",
                    workers=self.workers,
                    queued=self.capacity - self.workers,
                )
            self._admitted += 1
            admitted = self._admitted
        self.on_change(admitted)
        try:
            future = self._executor.submit(self._timed, fn, *args, **kwargs)
        except BaseException:
            self._release(None)
            raise
        future.add_done_callback(self._release)
        return future

    def try_submit(self, fn: Callable[[], T]) -> Future[T] | None:
        """Run ``fn`` on a worker that is idle now; ``None`` when every worker is busy.

        For work that can also be done by the caller itself (a batch's tasks):
        it never queues behind other requests and never refuses with OVERLOADED.
        """
        with self._lock:
            if self._closed or self._admitted >= self.workers:
                return None
            self._admitted += 1
            admitted = self._admitted
        self.on_change(admitted)
        try:
            future = self._executor.submit(self._timed, fn)
        except BaseException:
            self._release(None)
            raise
        future.add_done_callback(self._release)
        return future

    async def run(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> T:
        """Await ``fn`` run on a worker, from the event loop."""
        return await asyncio.wrap_future(self.submit(fn, *args, **kwargs))

    def shutdown(self) -> None:
        """Refuse new work and drop waiting work; running work finishes (cancel it first)."""
        with self._lock:
            self._closed = True
        self._executor.shutdown(wait=False, cancel_futures=True)

    def _release(self, _future: Future[T] | None) -> None:
        with self._lock:
            self._admitted -= 1
            admitted = self._admitted
        self.on_change(admitted)
