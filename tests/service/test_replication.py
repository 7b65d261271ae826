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
        self.refuse: set[int] = set()

    def held(self) -> dict[str, int]:
        with self.lock:
            return dict(self.versions)

    def apply_records(self, name: str, records: Sequence[bytes]) -> int:
        with self.lock:
            for data in records:
                record = json.loads(data)
                version = record["version"]
                if version in self.refuse:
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


def test_after_redis_returns_names_wait_until_caught_up(server: RedisServer) -> None:
    writer, reader = _pair(server, follow_block_ms=100)
    versions = Versions()
    follower = Follower(reader, versions)
    try:
        _append(writer, "a", 1, grid_stored=True)
        follower.start()
        wait_until(lambda: versions.held() == {"a": 1}, 10, "the first catch-up")
        versions.refuse.add(2)
        server.kill()
        wait_until(lambda: not reader.available, 10, "the reader to notice")
        # Redis away: nothing is stale, plans by name go on at once.
        follower.wait_fresh("a", 0.0)
        server.start()
        wait_until(lambda: writer.available and reader.available, 10, "Redis back")
        _append(writer, "a", 2)
        # Version 2 cannot be applied here: "a" stays stale, plans by name wait, then 503.
        wait_until(lambda: follower.stale() == ["a"], 10, "a stale name")
        with pytest.raises(StoreUnavailable, match="catching up"):
            follower.wait_fresh("a", 0.2)
        versions.refuse.clear()
        wait_until(lambda: versions.held() == {"a": 2}, 10, "the retry")
        wait_until(lambda: follower.stale() == [], 10, "fresh again")
        follower.wait_fresh("a", 0.0)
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
