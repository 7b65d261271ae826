"""The shared store against a real redis-server: round trips, refusals, versions, faults.

Expected values come from what the test wrote (the maps it made, the versions it
was told were acknowledged), never from the store under test.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import redis

import cpgm
from cpgm import encode_grid
from service.metrics import ServiceMetrics
from service.shared_store import (
    AppendConflict,
    Head,
    Record,
    SharedStore,
    StoreCorrupt,
    StoreUnavailable,
    grid_bound,
    open_store,
    redacted,
)
from tests.paths import REPO
from tests.support.net import wait_until
from tests.support.redis import RedisServer, store_settings
from tests.support.tls import CertificateAuthority

MAX_CELLS = 1 << 20


def _map(seed: int, shape: tuple[int, int] = (40, 60)) -> cpgm.OccupancyMap:
    rng = np.random.default_rng(seed)
    grid = rng.choice(np.array([0, 0, 0, 1, -1], dtype=np.int8), size=shape)
    return cpgm.OccupancyMap(grid, 0.05, (1.5, -2.0, 0.25), "free" if seed % 2 else "obstacle")


def _record(name: str, version: int, map_id: str, **extra: Any) -> bytes:
    body = {"format": "cpgm.version.v1", "name": name, "version": version, "map_id": map_id}
    body.update(extra)
    return json.dumps(body, sort_keys=True, separators=(",", ":")).encode()


@pytest.fixture
def store(redis_server: RedisServer) -> Iterator[SharedStore]:
    metrics = ServiceMetrics()
    opened = open_store(store_settings(redis_server.url), max_cells=MAX_CELLS, metrics=metrics)
    assert opened is not None
    with opened:
        assert opened.available, opened.status()
        yield opened


def _raw(server: RedisServer) -> redis.Redis:
    return redis.Redis.from_url(server.url, socket_timeout=5)


def _metric(store: SharedStore, name: str, **labels: str) -> float:
    assert store.metrics is not None
    value = store.metrics.registry.get_sample_value(name, labels)
    return 0.0 if value is None else value


# ------------------------------------------------------------------ settings


def test_no_url_no_store() -> None:
    settings = store_settings("redis://127.0.0.1:1/0").model_copy(update={"url": None})
    assert open_store(settings, max_cells=1) is None


def test_password_in_url_and_setting_is_refused(redis_server: RedisServer) -> None:
    settings = store_settings("redis://:a@127.0.0.1:1/0", password="b")
    with pytest.raises(ValueError, match="password is in CPGM_STORE_URL and CPGM_STORE_PASSWORD"):
        SharedStore(settings, max_cells=1)


def test_other_schemes_are_refused() -> None:
    with pytest.raises(ValueError, match=r"redis:// or rediss://"):
        SharedStore(store_settings("http://127.0.0.1:6379"), max_cells=1)


def test_redacted_hides_the_password() -> None:
    assert redacted("rediss://u:pw@h:1/0") == "rediss://u:***@h:1/0"
    assert redacted("redis://h:1/0") == "redis://h:1/0"


# --------------------------------------------------------------------- grids


def test_grid_round_trip(store: SharedStore) -> None:
    occupancy = _map(1)
    blob = encode_grid(occupancy)
    assert store.get_grid(occupancy.map_id) is None
    store.put_grid(occupancy.map_id, blob)
    assert store.get_grid(occupancy.map_id) == blob
    loaded = store.load_map(occupancy.map_id)
    assert loaded is not None
    np.testing.assert_array_equal(loaded.cells, occupancy.cells)
    assert (loaded.resolution, loaded.origin, loaded.unknown) == (
        occupancy.resolution,
        occupancy.origin,
        occupancy.unknown,
    )
    assert loaded.map_id == occupancy.map_id
    assert _metric(store, "cpgm_store_lookups_total", result="hit") == 2
    assert _metric(store, "cpgm_store_lookups_total", result="miss") == 1


def test_the_read_bound_holds_for_incompressible_cells() -> None:
    rng = np.random.default_rng(0)
    cells = rng.choice(np.array([-1, 0, 1], dtype=np.int8), size=(300, 700))
    assert len(encode_grid(cpgm.OccupancyMap(cells))) <= grid_bound(cells.size)
    # Level 0 stores the cells: the worst case zlib writes.
    stored = encode_grid(cpgm.OccupancyMap(cells), level=0)
    assert len(encode_grid(cpgm.OccupancyMap(cells))) < len(stored) <= grid_bound(cells.size)


def _corrupt(store: SharedStore, server: RedisServer, map_id: str, value: bytes) -> None:
    with _raw(server) as raw:
        raw.set(f"{store.settings.prefix}grid:{map_id}", value)


def test_a_flipped_byte_is_refused(store: SharedStore, redis_server: RedisServer) -> None:
    occupancy = _map(2)
    blob = bytearray(encode_grid(occupancy))
    store.put_grid(occupancy.map_id, bytes(blob))
    # A byte of the header (the resolution) and, apart, a byte of the cells.
    for index in (20, len(blob) - 8):
        bad = bytearray(blob)
        bad[index] ^= 0x01
        _corrupt(store, redis_server, occupancy.map_id, bytes(bad))
        with pytest.raises(StoreCorrupt, match=occupancy.map_id):
            store.load_map(occupancy.map_id)
    assert _metric(store, "cpgm_store_requests_total", op="load_map", outcome="corrupt") == 2
    # The store still answers, and a good value is taken again.
    store.put_grid(occupancy.map_id, bytes(blob))
    loaded = store.load_map(occupancy.map_id)
    assert loaded is not None
    assert loaded.map_id == occupancy.map_id


def test_foreign_values_are_refused(store: SharedStore, redis_server: RedisServer) -> None:
    occupancy, other = _map(3), _map(4)
    cases = {
        "not a grid": b"hello",
        "empty": b"",
        "another map's grid": encode_grid(other),
        "truncated": encode_grid(occupancy)[:-5],
    }
    for what, value in cases.items():
        _corrupt(store, redis_server, occupancy.map_id, value)
        with pytest.raises(StoreCorrupt, match="was refused"):
            store.load_map(occupancy.map_id)
        assert what


def test_a_value_of_another_type_is_refused(store: SharedStore, redis_server: RedisServer) -> None:
    occupancy = _map(5)
    with _raw(redis_server) as raw:
        raw.rpush(f"{store.settings.prefix}grid:{occupancy.map_id}", b"x")
    with pytest.raises(StoreCorrupt, match="WRONGTYPE"):
        store.get_grid(occupancy.map_id)
    assert store.available


def test_size_limits_apply_to_what_is_read(redis_server: RedisServer) -> None:
    # Compressible (mostly free) so that its bytes are under the read bound of
    # 1000 cells: the header's cell count is what refuses it.
    cells = np.zeros((64, 64), np.int8)
    cells[10:20, 5:50] = 1
    big = cpgm.OccupancyMap(cells, 0.05)
    settings = store_settings(redis_server.url)
    with SharedStore(settings, max_cells=1000) as small:
        small.start(wait_s=5)
        # The grid is written by a replica that allows more cells.
        with SharedStore(settings, max_cells=MAX_CELLS) as large:
            large.start(wait_s=5)
            large.put_grid(big.map_id, encode_grid(big))
        with pytest.raises(StoreCorrupt, match="over the limit of 1000 cells"):
            small.load_map(big.map_id)
        # A value longer than any grid of 1000 cells is refused unread past the bound.
        _corrupt(small, redis_server, big.map_id, b"x" * 50_000)
        with pytest.raises(StoreCorrupt, match="longer than any map"):
            small.get_grid(big.map_id)


# ---------------------------------------------------------------- named maps


def test_versions_records_and_latest(store: SharedStore) -> None:
    maps = [_map(10 + i) for i in range(5)]
    assert store.latest("floor-1") == 0
    assert store.head("floor-1") is None
    assert store.records("floor-1") == []
    for version, occupancy in enumerate(maps, start=1):
        record = _record("floor-1", version, occupancy.map_id)
        store.append("floor-1", version, record, occupancy.map_id, grid_stored=version == 1)
    assert store.latest("floor-1") == 5
    assert store.head("floor-1") == Head("floor-1", 5, maps[-1].map_id, 1)
    after = store.records("floor-1", after=2)
    assert [r.version for r in after] == [3, 4, 5]
    assert after[0] == Record("floor-1", 3, _record("floor-1", 3, maps[2].map_id))
    assert [r.version for r in store.records("floor-1", after=0, limit=2)] == [1, 2]
    assert store.names() == ["floor-1"]
    assert store.locate(maps[3].map_id) == ("floor-1", 4)
    assert store.locate(_map(99).map_id) is None


@pytest.mark.parametrize(("version", "latest"), [(1, 2), (2, 2), (4, 2)])
def test_append_is_refused_unless_next(store: SharedStore, version: int, latest: int) -> None:
    a, b = _map(20), _map(21)
    store.append("n", 1, _record("n", 1, a.map_id), a.map_id, grid_stored=True)
    store.append("n", 2, _record("n", 2, b.map_id), b.map_id, grid_stored=False)
    with pytest.raises(AppendConflict) as caught:
        store.append("n", version, b"{}", a.map_id, grid_stored=False)
    assert caught.value.latest == latest
    assert [r.version for r in store.records("n")] == [1, 2]
    assert store.head("n") == Head("n", 2, b.map_id, 1)


def test_names_are_checked_before_redis_is_asked(store: SharedStore) -> None:
    for name in ("", "a/b", "x" * 65, "floor 1"):
        with pytest.raises(ValueError, match="is not a map name"):
            store.records(name)


def test_two_writers_same_base_version_one_wins(redis_server: RedisServer) -> None:
    """Two replicas append the same next version at once, 50 times: one wins each time."""
    settings = store_settings(redis_server.url)
    replicas = [SharedStore(settings, max_cells=MAX_CELLS) for _ in range(2)]
    for replica in replicas:
        replica.start(wait_s=5)
    rounds = 50
    barrier = threading.Barrier(2)
    outcomes: list[list[str]] = [[], []]

    def write(index: int) -> None:
        replica = replicas[index]
        for version in range(1, rounds + 1):
            record = _record("race", version, _map(0).map_id, writer=index)
            barrier.wait(10)
            try:
                replica.append("race", version, record, _map(0).map_id, grid_stored=False)
            except AppendConflict as exc:
                outcomes[index].append(f"conflict {exc.latest}")
            else:
                outcomes[index].append("won")
            barrier.wait(10)

    threads = [threading.Thread(target=write, args=(i,)) for i in range(2)]
    try:
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(60)
        records = replicas[0].records("race", limit=rounds + 10)
    finally:
        for replica in replicas:
            replica.close()
    assert all(len(o) == rounds for o in outcomes)
    winners = []
    for version in range(rounds):
        pair = (outcomes[0][version], outcomes[1][version])
        # The loser is told the winner's version is the latest.
        assert sorted(pair) == [f"conflict {version + 1}", "won"], (version, pair)
        winners.append(pair.index("won"))
    assert [r.version for r in records] == list(range(1, rounds + 1))
    assert [json.loads(r.data)["writer"] for r in records] == winners


def test_log_is_trimmed_but_keeps_the_newest_stored_grid(redis_server: RedisServer) -> None:
    settings = store_settings(redis_server.url, log_keep=16)
    occupancy = _map(30)
    with SharedStore(settings, max_cells=MAX_CELLS) as store:
        store.start(wait_s=5)
        for version in range(1, 41):
            store.append(
                "t",
                version,
                _record("t", version, occupancy.map_id),
                occupancy.map_id,
                grid_stored=version == 5,
            )
        # The newest stored grid (5) is older than the 16 newest records: kept from 5.
        assert store.records("t", limit=100)[0].version == 5
        store.append("t", 41, b"{}", occupancy.map_id, grid_stored=True)
        for version in range(42, 61):
            store.append("t", version, b"{}", occupancy.map_id, grid_stored=False)
        # Grid stored at 41, within the 16 newest of 60: the 16 newest (45..60) and
        # everything from 41 on is kept, nothing older.
        assert store.records("t", limit=100)[0].version == 41


def test_prefixes_keep_deployments_apart(redis_server: RedisServer) -> None:
    a_settings, b_settings = store_settings(redis_server.url), store_settings(redis_server.url)
    occupancy = _map(31)
    with (
        SharedStore(a_settings, max_cells=MAX_CELLS) as a,
        SharedStore(b_settings, max_cells=MAX_CELLS) as b,
    ):
        a.start(wait_s=5)
        b.start(wait_s=5)
        a.put_grid(occupancy.map_id, encode_grid(occupancy))
        a.append("shared-name", 1, b"{}", occupancy.map_id, grid_stored=True)
        assert b.get_grid(occupancy.map_id) is None
        assert b.latest("shared-name") == 0
        assert b.names() == []


def test_follow_wakes_on_a_new_record(redis_server: RedisServer) -> None:
    settings = store_settings(redis_server.url, follow_block_ms=5000)
    occupancy = _map(32)
    with (
        SharedStore(settings, max_cells=MAX_CELLS) as writer,
        SharedStore(settings, max_cells=MAX_CELLS) as follower,
    ):
        writer.start(wait_s=5)
        follower.start(wait_s=5)
        writer.append("f", 1, b"one", occupancy.map_id, grid_stored=True)
        # Nothing after version 1 yet: an empty answer once the block ends.
        assert follower.follow({"f": 1}, block_ms=50) == []
        # Already there: answered at once.
        assert follower.follow({"f": 0}, block_ms=50) == [Record("f", 1, b"one")]
        timer = threading.Timer(
            0.2,
            lambda: writer.append("f", 2, b"two", occupancy.map_id, grid_stored=False),
        )
        timer.start()
        try:
            got = follower.follow({"f": 1, "other": 0})
        finally:
            timer.join()
        assert got == [Record("f", 2, b"two")]


def test_a_corrupted_log_entry_is_refused(store: SharedStore, redis_server: RedisServer) -> None:
    occupancy = _map(33)
    store.append("c", 1, b"{}", occupancy.map_id, grid_stored=True)
    with _raw(redis_server) as raw:
        raw.xadd(f"{store.settings.prefix}log:c", {"record": b"{}", "extra": b"1"}, id="2-0")
        raw.xadd(f"{store.settings.prefix}log:c", {"record": b"{}"}, id="3-5")
    with pytest.raises(StoreCorrupt, match="one 'record' field"):
        store.records("c", after=1)
    with pytest.raises(StoreCorrupt, match="is not <version>-0"):
        store.records("c", after=2)


# -------------------------------------------------------------------- faults


@pytest.fixture
def own_redis(tmp_path: Path) -> Iterator[RedisServer]:
    """A redis-server for one test, which the test may kill, stop and restart."""
    server = RedisServer(tmp_path / "redis")
    try:
        yield server.start()
    finally:
        if server.process is not None and server.process.poll() is None:
            os.kill(server.process.pid, signal.SIGCONT)
        server.stop()


def test_redis_away_fails_fast_and_comes_back(own_redis: RedisServer) -> None:
    occupancy = _map(40)
    changes: list[bool] = []
    with SharedStore(store_settings(own_redis.url), max_cells=MAX_CELLS) as store:
        store.on_change(changes.append)
        store.start(wait_s=5)
        store.put_grid(occupancy.map_id, encode_grid(occupancy))
        own_redis.kill()
        with pytest.raises(StoreUnavailable) as caught:
            store.get_grid(occupancy.map_id)
        assert caught.value.retry_after_s == 1
        status = store.status()
        assert not status.available
        assert status.error
        # Known away: refused without asking Redis again.
        with pytest.raises(StoreUnavailable, match="is unavailable"):
            store.latest("x")
        own_redis.start()
        wait_until(lambda: store.available, 10, "the store to notice Redis is back")
        assert store.get_grid(occupancy.map_id) == encode_grid(occupancy)
    assert changes[:3] == [True, False, True]


def test_a_frozen_redis_is_noticed_within_the_bounds(own_redis: RedisServer) -> None:
    """SIGSTOP: connections stay open and nothing answers; the command bound ends the wait."""
    assert own_redis.process is not None
    settings = store_settings(own_redis.url, timeout_s=0.3, connect_timeout_s=0.3)
    with SharedStore(settings, max_cells=MAX_CELLS) as store:
        store.start(wait_s=5)
        assert store.latest("x") == 0
        os.kill(own_redis.process.pid, signal.SIGSTOP)
        try:
            with pytest.raises(StoreUnavailable):
                store.latest("x")
            assert not store.available
        finally:
            os.kill(own_redis.process.pid, signal.SIGCONT)
        wait_until(lambda: store.available, 10, "the store to notice Redis answers again")
        assert store.latest("x") == 0


def test_acknowledged_appends_survive_sigkill(own_redis: RedisServer) -> None:
    """A stream of appends, redis-server SIGKILLed in the middle and restarted from its AOF:
    every append that was acknowledged is there, byte for byte."""
    occupancy = _map(41)
    acknowledged: dict[int, bytes] = {}
    failures = 0
    stop = threading.Event()

    def stream(store: SharedStore) -> None:
        nonlocal failures
        version = 1
        while not stop.is_set() and version <= 2000:
            record = _record("k", version, occupancy.map_id, payload="x" * (version % 300))
            try:
                store.append("k", version, record, occupancy.map_id, grid_stored=version == 1)
            except StoreUnavailable:
                failures += 1
                time.sleep(0.01)
                continue
            else:
                acknowledged[version] = record
            version += 1

    with SharedStore(store_settings(own_redis.url), max_cells=MAX_CELLS) as store:
        store.start(wait_s=5)
        writer = threading.Thread(target=stream, args=(store,))
        writer.start()
        try:
            wait_until(lambda: len(acknowledged) >= 100, 60, "100 acknowledged appends")
            own_redis.kill()
            killed_at = len(acknowledged)
            own_redis.start()
            wait_until(lambda: len(acknowledged) >= killed_at + 100, 60, "appends after restart")
        finally:
            stop.set()
            writer.join(30)
        assert failures >= 1
        stored: dict[int, bytes] = {}
        while True:
            batch = store.records("k", after=max(stored, default=0), limit=500)
            if not batch:
                break
            stored.update((r.version, r.data) for r in batch)
    missing = [v for v in acknowledged if stored.get(v) != acknowledged[v]]
    assert missing == []
    assert sorted(stored) == list(range(1, max(stored) + 1))
    assert "Ready to accept connections" in own_redis.log_text()


def test_password_and_acl_user(tmp_path: Path) -> None:
    with RedisServer(tmp_path / "redis", extra={"requirepass": "s3cret"}) as server:
        host = f"127.0.0.1:{server.port}/0"
        for settings in (
            store_settings(f"redis://:s3cret@{host}"),
            store_settings(f"redis://{host}", password="s3cret"),
            store_settings(f"redis://{host}", username="default", password="s3cret"),
        ):
            with SharedStore(settings, max_cells=MAX_CELLS) as store:
                store.start(wait_s=5)
                assert store.available, store.status()
                assert store.latest("a") == 0
        with SharedStore(store_settings(f"redis://{host}", password="wrong"), max_cells=1) as bad:
            bad.start(wait_s=1)
            status = bad.status()
            assert not status.available
            assert status.error is not None
            assert "s3cret" not in repr(status)


def test_tls(tmp_path: Path) -> None:
    ca = CertificateAuthority.create(tmp_path / "tls")
    cert, key = ca.issue("redis", dns_names=("localhost",))
    with RedisServer(tmp_path / "redis", tls=(cert, key, ca.path)) as server:
        url = f"rediss://localhost:{server.port}/0"
        occupancy = _map(50)
        with SharedStore(store_settings(url, tls_ca_file=ca.path), max_cells=MAX_CELLS) as store:
            store.start(wait_s=5)
            assert store.available, store.status()
            store.put_grid(occupancy.map_id, encode_grid(occupancy))
            loaded = store.load_map(occupancy.map_id)
            assert loaded is not None
            assert loaded.map_id == occupancy.map_id
        # Without the CA the server's certificate is not trusted: never available.
        with SharedStore(store_settings(url), max_cells=MAX_CELLS) as untrusted:
            untrusted.start(wait_s=1)
            assert not untrusted.available
            assert "certificate" in (untrusted.status().error or "")


def test_durability_is_reported(store: SharedStore, tmp_path: Path) -> None:
    status = store.status()
    assert status.durable
    assert status.durability == "appendonly yes, appendfsync always"
    with (
        RedisServer(tmp_path / "redis", extra={"appendfsync": "everysec"}) as server,
        SharedStore(store_settings(server.url), max_cells=1) as lax,
    ):
        lax.start(wait_s=5)
        assert lax.available
        assert not lax.status().durable
        assert lax.status().details()["durability"] == "appendonly yes, appendfsync everysec"


def test_the_same_append_again_is_not_a_conflict(store: SharedStore) -> None:
    """A retry after a lost answer: the entry is there once and the retry succeeds."""
    occupancy = _map(60)
    record = _record("r", 1, occupancy.map_id)
    store.append("r", 1, record, occupancy.map_id, grid_stored=True)
    store.append("r", 1, record, occupancy.map_id, grid_stored=True)
    with pytest.raises(AppendConflict):
        store.append("r", 1, record + b" ", occupancy.map_id, grid_stored=True)
    assert store.records("r") == [Record("r", 1, record)]


def test_the_documented_acl_user_can_do_everything(tmp_path: Path) -> None:
    """docs/deploy.md's ACL line, as it is there: the store works with nothing more."""
    docs = (REPO / "docs" / "deploy.md").read_text()
    line = next(text for text in docs.splitlines() if text.startswith("ACL SETUSER cpgm "))
    occupancy = _map(70)
    with RedisServer(tmp_path / "redis") as server:
        with _raw(server) as raw:
            raw.execute_command(*line.replace(">PASSWORD", ">pw").split())
        settings = store_settings(server.url, username="cpgm", password="pw", prefix="cpgm:")
        with SharedStore(settings, max_cells=MAX_CELLS) as store:
            store.start(wait_s=5)
            assert store.status().durable, store.status()
            store.put_grid(occupancy.map_id, encode_grid(occupancy))
            assert store.load_map(occupancy.map_id) is not None
            store.append("acl", 1, b"one", occupancy.map_id, grid_stored=True)
            store.append("acl", 2, b"two", occupancy.map_id, grid_stored=False)
            assert store.head("acl") == Head("acl", 2, occupancy.map_id, 1)
            assert [r.data for r in store.records("acl")] == [b"one", b"two"]
            assert store.names() == ["acl"]
            assert store.locate(occupancy.map_id) == ("acl", 2)
            assert store.follow({"acl": 1}, block_ms=10) == [Record("acl", 2, b"two")]
        # And the user reaches nothing outside its prefix.
        other = store_settings(server.url, username="cpgm", password="pw", prefix="other:")
        with SharedStore(other, max_cells=MAX_CELLS) as outside:
            outside.start(wait_s=5)
            with pytest.raises(StoreUnavailable, match="refused the command"):
                outside.latest("acl")


def test_snapshots_are_known_and_trimmed_with_the_log(redis_server: RedisServer) -> None:
    settings = store_settings(redis_server.url, log_keep=16)
    occupancy = _map(80)
    blob = encode_grid(occupancy)
    with SharedStore(settings, max_cells=MAX_CELLS) as store:
        store.start(wait_s=5)
        store.append("s", 1, b"{}", occupancy.map_id, grid_stored=True)
        for version in range(2, 41):
            store.append("s", version, b"{}", occupancy.map_id, grid_stored=False)
        store.put_snapshot("s", 30, occupancy.map_id, blob)
        assert store.stored("s") == [1, 30]
        assert store.head("s") == Head("s", 40, occupancy.map_id, 30)
        with pytest.raises(ValueError, match="not appended"):
            store.put_snapshot("s", 41, occupancy.map_id, blob)
        # The next append trims the log to 26..41 (the 16 newest): snapshot 1 goes with it.
        store.append("s", 41, b"{}", occupancy.map_id, grid_stored=False)
        assert store.stored("s") == [30]
        assert store.records("s", limit=100)[0].version == 26


def test_a_user_without_a_command_is_refused_not_corrupt(tmp_path: Path) -> None:
    """The documented ACL less ZADD: the append script meets it inside; a clear refusal."""
    docs = (REPO / "docs" / "deploy.md").read_text()
    line = next(text for text in docs.splitlines() if text.startswith("ACL SETUSER cpgm "))
    occupancy = _map(71)
    with RedisServer(tmp_path / "redis") as server:
        with _raw(server) as raw:
            raw.execute_command(*line.replace(">PASSWORD", ">pw").replace(" +zadd", "").split())
        settings = store_settings(server.url, username="cpgm", password="pw", prefix="cpgm:")
        with SharedStore(settings, max_cells=MAX_CELLS) as store:
            store.start(wait_s=5)
            with pytest.raises(StoreUnavailable, match="refused the command"):
                store.append("acl", 1, b"one", occupancy.map_id, grid_stored=True)
