"""WorkerPool: bounded admission (OVERLOADED), worker threads, results and errors."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Iterator

import pytest

from service.errors import Overloaded, describe
from service.pool import WorkerPool


@pytest.fixture
def gate() -> Iterator[threading.Event]:
    """Work that blocks until the test opens the gate (always opened at the end)."""
    event = threading.Event()
    yield event
    event.set()


def test_with_no_queue_a_second_request_is_refused_while_the_worker_is_busy(
    gate: threading.Event,
) -> None:
    pool = WorkerPool(workers=1, queue_limit=0)
    try:
        running = pool.submit(gate.wait, 30)
        with pytest.raises(Overloaded) as refused:
            pool.submit(lambda: "never runs")
        info = describe(refused.value)
        assert (info.code, info.status) == ("OVERLOADED", 503)
        assert info.headers["Retry-After"].isdigit()
        assert info.details["workers"] == 1
        assert info.details["queued"] == 0

        gate.set()
        assert running.result(10) is True
        # Admission is given back when the work ends.
        assert pool.submit(lambda: "now it runs").result(10) == "now it runs"
    finally:
        pool.shutdown()


def test_workers_plus_queue_limit_requests_are_admitted_and_no_more(
    gate: threading.Event,
) -> None:
    pool = WorkerPool(workers=2, queue_limit=3)
    seen: list[int] = []
    pool.on_change = seen.append
    try:
        admitted = [pool.submit(gate.wait, 30) for _ in range(5)]
        assert pool.admitted == 5
        with pytest.raises(Overloaded):
            pool.submit(gate.wait, 30)
        assert pool.admitted == 5  # a refusal takes no room
        gate.set()
        for future in admitted:
            assert future.result(10) is True
    finally:
        pool.shutdown()
    assert pool.admitted == 0
    assert seen[:5] == [1, 2, 3, 4, 5]
    assert seen[-1] == 0


def test_work_runs_on_the_pools_threads_and_errors_reach_the_caller() -> None:
    pool = WorkerPool(workers=2, queue_limit=0)
    try:
        name = pool.submit(lambda: threading.current_thread().name).result(10)
        assert name.startswith("cpgm-worker")
        assert name != threading.current_thread().name

        def fail() -> None:
            raise ValueError("bad map")

        with pytest.raises(ValueError, match="bad map"):
            pool.submit(fail).result(10)
        assert pool.admitted == 0  # a failure gives its room back too
    finally:
        pool.shutdown()


def test_run_awaits_the_result_without_running_on_the_event_loop_thread() -> None:
    pool = WorkerPool(workers=1, queue_limit=0)

    async def main() -> tuple[str, str]:
        loop_thread = threading.current_thread().name
        worker_thread = await pool.run(lambda: threading.current_thread().name)
        return loop_thread, worker_thread

    try:
        loop_thread, worker_thread = asyncio.run(main())
    finally:
        pool.shutdown()
    assert worker_thread.startswith("cpgm-worker")
    assert worker_thread != loop_thread


def test_workers_run_in_parallel() -> None:
    pool = WorkerPool(workers=3, queue_limit=0)
    all_inside = threading.Barrier(3, timeout=10)
    try:
        futures = [pool.submit(all_inside.wait) for _ in range(3)]
        # Barrier.wait returns each caller's index: 0, 1, 2 once all three met.
        assert sorted(f.result(20) for f in futures) == [0, 1, 2]
    finally:
        pool.shutdown()


def test_shutdown_drops_waiting_work_and_refuses_new_work(gate: threading.Event) -> None:
    pool = WorkerPool(workers=1, queue_limit=2)
    running = pool.submit(gate.wait, 30)
    waiting = pool.submit(lambda: "waited")
    pool.shutdown()
    assert waiting.cancelled()
    gate.set()
    assert running.result(10) is True
    with pytest.raises(Overloaded) as refused:
        pool.submit(lambda: None)
    assert refused.value.details == {"shutting_down": True}
    assert pool.admitted == 0
