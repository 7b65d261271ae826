"""The service on a shared store: two replicas (two apps in this process) on one redis-server.

What one replica writes (a map by ``map_id``, a named map and its updates) the
other plans on; Redis away: plans on held maps go on, writes answer
``STORE_UNAVAILABLE``; a value under a map key that is not that map is refused.
Expected maps, ids and paths come from the core run on grids the test writes
itself; tests/service/test_shared_world.py runs the same with ``cpgm serve``
processes behind a zenoh router.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import redis

import cpgm
from service.settings import StoreSettings
from tests.support.app import ServiceHandle, running_service
from tests.support.checks import Json, assert_error
from tests.support.net import wait_until
from tests.support.redis import RedisServer, store_settings
from tests.support.settings import make_settings

ROBOT: Json = {"radius": 0.2}
EMPTY = [[0] * 30 for _ in range(20)]  # 20 x 30 cells of 0.1 m
WALL: Json = {"x": 15, "y": 0, "width": 1, "height": 14, "data": [100] * 14}
START, GOAL = [5, 5], [5, 25]


@contextlib.contextmanager
def replica(store: StoreSettings) -> Iterator[ServiceHandle]:
    with running_service(make_settings(zenoh_enabled=False, workers=1, store=store)) as handle:
        yield handle


@contextlib.contextmanager
def two(store: StoreSettings) -> Iterator[tuple[ServiceHandle, ServiceHandle]]:
    with replica(store) as one, replica(store) as other:
        yield one, other


def walled() -> cpgm.OccupancyMap:
    grid = np.array(EMPTY, np.int8)
    grid[0:14, 15] = 1
    return cpgm.OccupancyMap.from_grid(grid, 0.1)


def expected_cells(occupancy: cpgm.OccupancyMap) -> list[list[int]]:
    built = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.2))
    cells: list[list[int]] = cpgm.plan(built, START, GOAL, cpgm.PlannerParams()).cells.tolist()
    return cells


def upload(service: ServiceHandle, grid: list[list[int]], **extra: Any) -> Any:
    body = {"map": {"grid": grid, "resolution": 0.1}, "robot": ROBOT, **extra}
    return service.ask("http", "maps", body)


def plan(service: ServiceHandle, **where: Any) -> Any:
    body = {"robot": ROBOT, "start": {"cell": START}, "goal": {"cell": GOAL}, **where}
    return service.ask("http", "plan", body)


def update(service: ServiceHandle, name: str, **body: Any) -> Any:
    return service.ask("http", f"maps/{name}/updates", {"patches": [WALL], **body})  # type: ignore[arg-type]


@pytest.fixture
def shared(redis_server: RedisServer) -> StoreSettings:
    return store_settings(redis_server.url)


def test_a_map_uploaded_to_one_replica_is_planned_by_map_id_on_the_other(
    shared: StoreSettings,
) -> None:
    fresh = walled()
    with two(shared) as (one, other):
        answer = upload(one, fresh.cells.tolist())
        assert answer.status == 200, answer.body
        assert answer.body["map_id"] == fresh.map_id
        assert other.runtime.store.map(fresh.map_id) is None  # never sent there
        planned = plan(other, map_id=fresh.map_id)
        assert planned.status == 200, planned.body
        assert planned.body["path"]["cells"] == expected_cells(fresh)
        assert other.metric("cpgm_store_lookups_total", result="hit") == 1
        assert other.metric("cpgm_store_write_through_total", outcome="written") == 0
        assert one.metric("cpgm_store_write_through_total", outcome="written") == 1
        # A map sent inline in a plan is written through too (in the background).
        inline = plan(other, map={"grid": EMPTY, "resolution": 0.1})
        assert inline.status == 200, inline.body
        wait_until(
            lambda: other.metric("cpgm_store_write_through_total", outcome="written") == 1,
            10,
            "the inline map written",
        )
        again = plan(one, map_id=inline.body["map_id"])
        assert again.status == 200, again.body
        empty = cpgm.OccupancyMap.from_grid(np.array(EMPTY, np.int8), 0.1)
        assert again.body["path"]["cells"] == expected_cells(empty)
        # Still unknown everywhere: MAP_NOT_FOUND, as without a store.
        missing = plan(one, map_id="cd" * 32)
        assert_error(missing, "MAP_NOT_FOUND", 404)


def test_named_maps_and_their_updates_are_one_world(shared: StoreSettings) -> None:
    with two(shared) as (one, other):
        first = upload(one, EMPTY, name="floor-1")
        assert first.status == 200, first.body
        # Another replica updates it: it had never held "floor-1".
        answer = update(other, "floor-1", base_version=1)
        assert answer.status == 200, answer.body
        fresh = walled()
        assert (answer.body["version"], answer.body["map_id"]) == (2, fresh.map_id)
        assert answer.body["parent_map_id"] == first.body["map_id"]
        # The first replica's follower applies version 2 without being asked (no read)...
        wait_until(lambda: one.runtime.named.held() == {"floor-1": 2}, 10, "the follower")
        assert one.metric("cpgm_store_read_catch_ups_total") == 0
        # ...and a plan by name there is on it.
        planned = plan(one, map_name="floor-1")
        assert planned.status == 200, planned.body
        assert (planned.body["map_version"], planned.body["map_id"]) == (2, fresh.map_id)
        assert planned.body["path"]["cells"] == expected_cells(fresh)
        info = one.ask_get("maps/floor-1")
        assert (info.body["version"], info.body["map_id"]) == (2, fresh.map_id)
        # Both update version 2 at once: exactly one wins, the other is told the latest.
        erase: Json = {"x": 15, "y": 0, "width": 1, "height": 14, "data": [0] * 14}

        def send(service: ServiceHandle) -> Any:
            return service.ask(
                "http",
                "maps/floor-1/updates",  # type: ignore[arg-type]
                {"patches": [erase], "base_version": 2},
            )

        with ThreadPoolExecutor(2) as pool:
            answers = list(pool.map(send, [one, other]))
        statuses = sorted(a.status for a in answers)
        assert statuses == [200, 409], [a.body for a in answers]
        (lost,) = [a for a in answers if a.status == 409]
        details = assert_error(lost, "VERSION_CONFLICT", 409)
        assert (details["latest_version"], details["base_version"]) == (3, 2)
        # An update without base_version after another replica's goes on the newest one.
        last = update(one if lost is answers[0] else other, "floor-1")
        assert last.status == 200, last.body
        assert (last.body["version"], last.body["map_id"]) == (4, fresh.map_id)
        for service in (one, other):
            assert plan(service, map_name="floor-1").body["map_version"] == 4
        # An old version by its map_id, from any replica: rebuilt from the log.
        empty = cpgm.OccupancyMap.from_grid(np.array(EMPTY, np.int8), 0.1)
        assert plan(other, map_id=empty.map_id).body["path"]["cells"] == expected_cells(empty)


def test_a_replica_is_ready_once_it_holds_every_name_of_the_store(
    shared: StoreSettings,
) -> None:
    with replica(shared) as one:
        for index in range(3):
            assert upload(one, EMPTY, name=f"wing-{index}").status == 200
        assert update(one, "wing-1").status == 200
        with replica(shared) as late:
            # Ready means caught up: every name already held here, at its newest version.
            assert late.runtime.named.held() == {"wing-0": 1, "wing-1": 2, "wing-2": 1}
            store = late.ask_get("readyz").body["store"]
            assert store["caught_up"] is True
            assert (store["available"], store["unapplied"]) == (True, {})
            assert store["url"] == shared.url.get_secret_value()  # type: ignore[union-attr]


def test_redis_away_plans_on_held_maps_go_on_writes_are_refused(tmp_path: Path) -> None:
    with RedisServer(tmp_path / "redis") as server:
        settings = store_settings(server.url)
        with two(settings) as (one, other):
            kept = upload(one, EMPTY, name="floor-1")
            assert kept.status == 200, kept.body
            assert plan(other, map_name="floor-1").status == 200  # held there too now
            server.kill()
            wait_until(lambda: not one.runtime.shared.available, 10, "Redis noticed away")  # type: ignore[union-attr]
            wait_until(lambda: not other.runtime.shared.available, 10, "Redis noticed away")  # type: ignore[union-attr]
            for service in (one, other):
                by_name = plan(service, map_name="floor-1")
                assert by_name.status == 200, by_name.body
                assert plan(service, map_id=kept.body["map_id"]).status == 200
                inline = plan(service, map={"grid": walled().cells.tolist(), "resolution": 0.1})
                assert inline.status == 200, inline.body
            refused = [upload(one, EMPTY, name="floor-2"), update(other, "floor-1")]
            for answer in refused:
                details = assert_error(answer, "STORE_UNAVAILABLE", 503)
                assert details["retry_after_s"] == settings.retry_after_s
                assert answer.headers["retry-after"] == str(settings.retry_after_s)
            ready = one.ask_get("readyz")
            assert ready.status == 200, ready.body  # it still serves what it holds
            assert ready.body["store"]["available"] is False
            assert ready.body["store"]["error"]
            server.start()
            wait_until(lambda: one.runtime.shared.available, 10, "Redis back")  # type: ignore[union-attr]
            wait_until(lambda: other.runtime.shared.available, 10, "Redis back")  # type: ignore[union-attr]
            answer = update(other, "floor-1", base_version=1)
            assert answer.status == 200, answer.body
            planned = plan(one, map_name="floor-1")
            assert (planned.body["map_version"], planned.body["map_id"]) == (2, walled().map_id)


def test_a_corrupted_map_value_is_refused_and_the_replica_serves_on(
    shared: StoreSettings, redis_server: RedisServer
) -> None:
    fresh = walled()
    with two(shared) as (one, other):
        assert upload(one, fresh.cells.tolist()).status == 200
        key = f"{shared.prefix}grid:{fresh.map_id}"
        with redis.Redis.from_url(redis_server.url, socket_timeout=5) as raw:
            good = raw.get(key)
            assert good is not None
            bad = bytearray(good)
            bad[-8] ^= 0x01
            raw.set(key, bytes(bad))
        refused = plan(other, map_id=fresh.map_id)
        details = assert_error(refused, "MAP_NOT_FOUND", 404)
        assert details == {"map_id": fresh.map_id, "store": "refused"}
        assert "send it inline" in refused.body["error"]["message"]
        # It serves on; the map sent inline is planned and stored again, whole.
        inline = plan(other, map={"grid": fresh.cells.tolist(), "resolution": 0.1})
        assert inline.status == 200, inline.body
        with redis.Redis.from_url(redis_server.url, socket_timeout=5) as raw:
            wait_until(lambda: raw.get(key) == good, 10, "the good value written again")
