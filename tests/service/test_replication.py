"""The follower against a real redis-server: it applies what other replicas append.

The replica side is a small table of versions (what a named map holds is not
the point here; tests/service/test_shared_world.py runs the whole service).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

from service.metrics import ServiceMetrics
from service.replication import Follower
from service.shared_store import SharedStore, StoreUnavailable
from tests.support.net import wait_until
from tests.support.redis import RedisServer, store_settings

MAP_ID = "ab" * 32


class Versions:
    """Name -> version held; records must come in order, each exactly once."""

    def __init__(self) -> None:
        self.versions: dict[str, int] = {}
        self.applied: list[tuple[str, int]] = []
        self.lock = threading.Lock()
        self.refuse: set[int | tuple[str, int]] = set()
        """Versions (of any name, or ``(name, version)``) refused as not hashing right."""

    def held(self) -> dict[str, int]:
        with self.lock:
            return dict(self.versions)

    def apply_records(self, name: str, records: Sequence[bytes]) -> int:
        with self.lock:
            for data in records:
                record = json.loads(data)
                version = record["version"]
                if version in self.refuse or (name, version) in self.refuse:
                    raise ValueError(f"version {version} does not hash to its map_id")
                held = self.versions.get(name, 0)
                if version <= held:
                    continue
                if version != held + 1 and not record.get("grid_stored"):
                    raise AssertionError(f"{name}: {version} after {held}, no grid to start from")
                self.versions[name] = version
                self.applied.append((name, version))
            return self.versions.get(name, 0)


def _append(store: SharedStore, name: str, version: int, *, grid_stored: bool = False) -> None:
    record = {
        "name": name,
        "version": version,
        "grid_stored": grid_stored,
        "time_unix": time.time(),
    }
    store.append(name, version, json.dumps(record).encode(), MAP_ID, grid_stored=grid_stored)


@pytest.fixture
def server(tmp_path: Path) -> Iterator[RedisServer]:
    with RedisServer(tmp_path / "redis") as redis_server:
        yield redis_server


def _pair(server: RedisServer, **overrides: object) -> tuple[SharedStore, SharedStore]:
    settings = store_settings(server.url, **overrides)
    writer = SharedStore(settings, max_cells=16)
    reader = SharedStore(settings, max_cells=16, metrics=ServiceMetrics())
    writer.start(wait_s=5)
    reader.start(wait_s=5)
    return writer, reader


def test_starts_with_every_name_then_follows(server: RedisServer) -> None:
    writer, reader = _pair(server)
    versions = Versions()
    try:
        for version in range(1, 6):
            _append(writer, "a", version, grid_stored=version in (1, 4))
        _append(writer, "b", 1, grid_stored=True)
        follower = Follower(reader, versions, reader.metrics)
        assert not follower.ready
        follower.start()
        wait_until(lambda: follower.ready, 10, "the first catch-up")
        # "a" not held: from its newest stored grid (4), not from 1.
        assert versions.held() == {"a": 5, "b": 1}
        assert versions.applied[:2] == [("a", 4), ("a", 5)]
        for version in range(6, 26):
            _append(writer, "a", version)
        _append(writer, "b", 2)
        wait_until(lambda: versions.held() == {"a": 25, "b": 2}, 10, "the follower to apply")
        assert [v for n, v in versions.applied if n == "a"] == [4, *range(5, 26)]
        metrics = reader.metrics
        assert metrics is not None

        def lags() -> float | None:
            return metrics.registry.get_sample_value("cpgm_store_log_lag_seconds_count")

        # Observed just after each batch is applied: one per record, none twice.
        wait_until(lambda: lags() == len(versions.applied), 10, "the lag of every record")
    finally:
        follower.close()
        writer.close()
        reader.close()


def test_after_redis_returns_reads_by_name_catch_up_first(server: RedisServer) -> None:
    writer, reader = _pair(server, follow_block_ms=100)
    versions = Versions()
    follower = Follower(reader, versions, reader.metrics)
    try:
        _append(writer, "a", 1, grid_stored=True)
        follower.start()
        wait_until(lambda: versions.held() == {"a": 1}, 10, "the first catch-up")
        versions.refuse.add(2)
        server.kill()
        wait_until(lambda: not reader.available, 10, "the reader to notice")
        # Redis away: reads by name go on at once with what is held.
        started = time.monotonic()
        follower.before_read("a")
        assert time.monotonic() - started < reader.settings.timeout_s
        server.start()
        wait_until(lambda: writer.available and reader.available, 10, "Redis back")
        _append(writer, "a", 2)
        # Version 2 cannot be applied here: reads of "a" answer STORE_UNAVAILABLE, saying
        # why, rather than answer on version 1; the name is listed as unapplied.
        wait_until(lambda: "a" in follower.failed(), 10, "the refusal")
        with pytest.raises(StoreUnavailable, match="store: version 2 does not hash"):
            follower.before_read("a")
        assert "does not hash" in follower.details()["unapplied"]["a"]
        versions.refuse.clear()
        follower.before_read("a")
        assert versions.held() == {"a": 2}
        assert follower.failed() == {}
    finally:
        follower.close()
        writer.close()
        reader.close()


def test_the_gate_alone_brings_a_name_to_the_newest_version(server: RedisServer) -> None:
    writer, reader = _pair(server)
    versions = Versions()
    follower = Follower(reader, versions, reader.metrics)  # never started: no background
    try:
        _append(writer, "a", 1, grid_stored=True)
        follower.before_read("a")  # not held: loaded
        assert versions.held() == {"a": 1}
        for version in range(2, 5):
            _append(writer, "a", version)
        follower.before_read("a")
        assert versions.held() == {"a": 4}
        follower.before_read("a")  # up to date: one HGET, nothing applied
        follower.before_read("unknown")  # nowhere: the reader answers MAP_NOT_FOUND itself
        assert versions.applied == [("a", 1), ("a", 2), ("a", 3), ("a", 4)]
        metrics = reader.metrics
        assert metrics is not None
        assert metrics.registry.get_sample_value("cpgm_store_read_catch_ups_total") == 2
    finally:
        follower.close()
        writer.close()
        reader.close()


def test_a_name_that_cannot_be_applied_does_not_hold_readiness_back(
    server: RedisServer,
) -> None:
    writer, reader = _pair(server, follow_block_ms=50)
    versions = Versions()
    versions.refuse.add(("bad", 1))
    follower = Follower(reader, versions)
    calls = 0
    apply = versions.apply_records

    def counted(name: str, records: Sequence[bytes]) -> int:
        nonlocal calls
        calls += 1
        return apply(name, records)

    versions.apply_records = counted  # type: ignore[method-assign]
    try:
        _append(writer, "bad", 1, grid_stored=True)
        _append(writer, "good", 1, grid_stored=True)
        follower.start()
        wait_until(lambda: follower.ready, 10, "the first catch-up")
        assert versions.held() == {"good": 1}
        assert set(follower.failed()) == {"bad"}
        # The follower does not try the refused name again and again on its own.
        before = calls
        time.sleep(0.5)
        assert calls == before
    finally:
        follower.close()
        writer.close()
        reader.close()


def test_load_fetches_a_name_not_held(server: RedisServer) -> None:
    writer, reader = _pair(server)
    versions = Versions()
    follower = Follower(reader, versions)
    try:
        follower.start()
        wait_until(lambda: follower.ready, 10, "the first catch-up")
        for version in range(1, 4):
            _append(writer, "late", version, grid_stored=version == 2)
        assert follower.load("late")
        assert versions.held()["late"] == 3
        assert not follower.load("never-written")
    finally:
        follower.close()
        writer.close()
        reader.close()


def test_a_replica_started_while_redis_is_away_is_ready(server: RedisServer) -> None:
    server.kill()
    settings = store_settings(server.url)
    reader = SharedStore(settings, max_cells=16)
    reader.start(wait_s=5)
    follower = Follower(reader, Versions())
    try:
        follower.start()
        assert not reader.available
        assert follower.ready
        server.start()
        wait_until(lambda: reader.available, 10, "Redis back")
        # Ready once is ready for good.
        assert follower.ready
    finally:
        follower.close()
        reader.close()
