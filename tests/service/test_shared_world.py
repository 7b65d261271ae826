"""Many replicas, one world: three ``cpgm serve`` behind a zenoh router, one redis-server.

Every process is real (tests/support/fleet.py), all on 127.0.0.1: a map uploaded
to replica 1 is planned by ``map_id`` on the others over HTTP and zenoh; an update
on replica 3 is what a plan by name on replica 1 uses next; two updates on the same
``base_version`` on two replicas: one wins; Redis SIGKILLed during a stream of
plans and updates and restarted from its AOF: no plan on a held map fails and
every acknowledged update is there; a replica SIGKILLed and restarted holds every
name at its newest version when it says it is ready. Expected maps and paths
come from the core run on grids the test writes itself.
"""

from __future__ import annotations

import json
import signal
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import zenoh
from cpgm_client import zenoh_config

import cpgm
from service.redis_log import RedisLog
from service.shared_store import SharedStore
from tests.support.checks import Json
from tests.support.fleet import Fleet, fleet
from tests.support.live import LiveServer
from tests.support.net import wait_until
from tests.support.redis import store_settings
from tests.support.zenoh import wait_for_queryable

pytestmark = pytest.mark.timeout(300)

ROBOT: Json = {"radius": 0.2}
HEIGHT, WIDTH = 20, 30  # cells of 0.1 m
START, GOAL = [5, 5], [5, 25]
QUERY_TIMEOUT_S = 10.0


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Fleet]:
    with fleet(tmp_path_factory.mktemp("fleet"), replicas=3, workers=1) as started:
        yield started


@pytest.fixture(scope="module")
def session(world: Fleet) -> Iterator[zenoh.Session]:
    with zenoh.open(zenoh_config(world.router.endpoint)) as opened:
        wait_for_queryable(opened, "cpgm/plan")
        yield opened


def grid_of(cells: npt.NDArray[np.int8]) -> list[list[int]]:
    grid: list[list[int]] = cells.tolist()
    return grid


def occupancy(cells: npt.NDArray[np.int8]) -> cpgm.OccupancyMap:
    return cpgm.OccupancyMap.from_grid(cells, 0.1)


def expected_cells(cells: npt.NDArray[np.int8]) -> list[list[int]]:
    built = cpgm.build_cpgm(occupancy(cells), cpgm.Robot.circle(0.2))
    path: list[list[int]] = cpgm.plan(built, START, GOAL, cpgm.PlannerParams()).cells.tolist()
    return path


def post(replica: LiveServer, path: str, body: Json) -> tuple[int, Any]:
    response = replica.http.post(path, json=body)
    return response.status_code, response.json()


def upload(replica: LiveServer, cells: npt.NDArray[np.int8], **extra: Any) -> Any:
    status, body = post(
        replica,
        "/maps",
        {"map": {"grid": grid_of(cells), "resolution": 0.1}, "robot": ROBOT, **extra},
    )
    assert status == 200, body
    return body


def plan(replica: LiveServer, **where: Any) -> tuple[int, Any]:
    return post(
        replica,
        "/plan",
        {"robot": ROBOT, "start": {"cell": START}, "goal": {"cell": GOAL}, **where},
    )


def cell_patch(x: int, y: int, value: int) -> Json:
    return {"x": x, "y": y, "width": 1, "height": 1, "data": [value]}


def zenoh_everyone(session: zenoh.Session, body: Json) -> list[Any]:
    """The replies of every replica to one plan query (no consolidation)."""
    replies = session.get(
        "cpgm/plan",
        payload=json.dumps(body).encode(),
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
        timeout=QUERY_TIMEOUT_S,
    )
    out = []
    for reply in replies:
        sample = reply.ok if reply.ok is not None else reply.err
        assert sample is not None
        out.append(json.loads(sample.payload.to_bytes()))
    return out


def test_a_map_uploaded_to_replica_1_is_planned_by_map_id_everywhere(
    world: Fleet, session: zenoh.Session
) -> None:
    r1, r2, r3 = world.replicas
    cells = np.zeros((HEIGHT, WIDTH), np.int8)
    cells[0:14, 15] = 1
    answer = upload(r1, cells)
    assert answer["map_id"] == occupancy(cells).map_id
    expected = expected_cells(cells)
    for replica in (r2, r3):
        status, body = plan(replica, map_id=answer["map_id"])
        assert status == 200, body
        assert body["path"]["cells"] == expected
    # Over zenoh, each of the three replicas answers the same query: none asks for a re-send.
    cells[0:3, 20] = 1  # another map, so that the replicas' caches of the first do not count
    other = upload(r1, cells)
    by_id = {"robot": ROBOT, "start": {"cell": START}, "goal": {"cell": GOAL}}
    replies = zenoh_everyone(session, {**by_id, "map_id": other["map_id"]})
    assert len(replies) == 3, replies
    for reply in replies:
        assert reply.get("path", {}).get("cells") == expected_cells(cells), reply


def test_an_update_on_replica_3_is_what_replica_1_plans_on_next(
    world: Fleet, session: zenoh.Session
) -> None:
    r1, _, r3 = world.replicas
    cells = np.zeros((HEIGHT, WIDTH), np.int8)
    version = upload(r1, cells, name="floor-1")["version"]
    assert version == 1
    for step in range(12):
        x, value = 10 + step, step % 2
        cells[10, x] = value
        status, body = post(
            r3,
            "/maps/floor-1/updates",
            {"patches": [cell_patch(x, 10, 100 * value)], "base_version": version},
        )
        assert status == 200, body
        version = body["version"]
        assert body["map_id"] == occupancy(cells).map_id
        status, planned = plan(r1, map_name="floor-1")
        assert status == 200, planned
        assert (planned["map_version"], planned["map_id"]) == (version, body["map_id"])
    assert planned["path"]["cells"] == expected_cells(cells)
    replies = zenoh_everyone(
        session,
        {"map_name": "floor-1", "robot": ROBOT, "start": {"cell": START}, "goal": {"cell": GOAL}},
    )
    assert [reply.get("map_version") for reply in replies] == [version] * 3, replies


def test_the_same_base_version_on_two_replicas_one_wins(world: Fleet) -> None:
    r1, r2, _ = world.replicas
    cells = np.zeros((HEIGHT, WIDTH), np.int8)
    upload(r1, cells, name="race")
    plan(r2, map_name="race")  # held on both
    for attempt in range(5):
        base = 1 + attempt

        def send(replica: LiveServer, base: int = base) -> tuple[int, Any]:
            patch = cell_patch(3 if replica is r1 else 4, 3, 100 * ((base + 1) % 2))
            return post(replica, "/maps/race/updates", {"patches": [patch], "base_version": base})

        with ThreadPoolExecutor(2) as pool:
            answers = list(pool.map(send, [r1, r2]))
        assert sorted(status for status, _ in answers) == [200, 409], answers
        (lost,) = [body for status, body in answers if status == 409]
        assert lost["error"]["code"] == "VERSION_CONFLICT"
        assert lost["error"]["details"]["latest_version"] == base + 1


def _logged(world: Fleet, name: str) -> dict[int, str]:
    """Version -> map_id of every record of ``name`` in Redis."""
    store = SharedStore(store_settings(world.redis.url, prefix=world.prefix), max_cells=1 << 20)
    store.start(wait_s=5)
    try:
        return {record.version: record.map_id for record in RedisLog(store).records(name)}
    finally:
        store.close()


def test_redis_sigkilled_mid_stream_plans_go_on_acknowledged_updates_stay(
    world: Fleet,
) -> None:
    r1, r2, r3 = world.replicas
    cells = np.zeros((HEIGHT, WIDTH), np.int8)
    first = upload(r1, cells, name="floor-2")
    for replica in (r2, r3):
        assert plan(replica, map_name="floor-2")[0] == 200  # held everywhere
    acknowledged: dict[int, str] = {1: first["map_id"]}
    version, refused, acked_after = 1, 0, 0
    for step in range(60):
        if step == 20:
            world.redis.kill()
        if step == 40:
            world.redis.start()
        for replica in (r1, r2):
            for where in ({"map_name": "floor-2"}, {"map_id": first["map_id"]}):
                status, body = plan(replica, **where)
                assert status == 200, (step, body)  # never fails on a held map
        x = step % WIDTH
        patch = cell_patch(x, 15, 100 * ((step // WIDTH + 1) % 2))
        status, body = post(
            r3, "/maps/floor-2/updates", {"patches": [patch], "base_version": version}
        )
        if status == 200:
            version = body["version"]
            acknowledged[version] = body["map_id"]
            acked_after += step >= 40
        elif status == 409:  # an append Redis did, whose answer was lost: read it again
            version = body["error"]["details"]["latest_version"]
        else:
            assert (status, body["error"]["code"]) == (503, "STORE_UNAVAILABLE"), body
            refused += 1
        time.sleep(0.05)
    assert refused > 0, "Redis was never away for an update"
    assert acked_after > 0, "no update was acknowledged after Redis came back"
    logged = _logged(world, "floor-2")
    for acked, map_id in acknowledged.items():
        assert logged.get(acked) == map_id, f"acknowledged version {acked} is not in Redis"
    newest = max(logged)
    for replica in world.replicas:
        status, body = plan(replica, map_name="floor-2")
        assert status == 200, body
        assert (body["map_version"], body["map_id"]) == (newest, logged[newest])
        ready = replica.get("/readyz")
        assert ready.status_code == 200, ready.json()
        assert ready.json()["store"]["available"] is True


def test_a_restarted_replica_is_ready_only_once_caught_up(world: Fleet) -> None:
    r1 = world.replicas[0]
    restarted = world.restart(1, signal.SIGKILL)
    # While it is away, the others change the world.
    cells = np.zeros((HEIGHT, WIDTH), np.int8)
    upload(r1, cells, name="while-away")
    version = 1
    for x in range(5):
        status, body = post(
            r1,
            "/maps/while-away/updates",
            {"patches": [cell_patch(x, 2, 100)], "base_version": version},
        )
        assert status == 200, body
        version = body["version"]
    names = sorted(_logged_names(world))
    restarted.wait_listening()
    wait_until(
        lambda: restarted.get("/readyz").status_code == 200, 120, "the restarted replica ready"
    )
    body = restarted.get("/readyz").json()
    assert body["store"]["caught_up"] is True
    assert body["named_maps"]["names"] == len(names)
    # Ready means at the newest versions already: a plan by name needs no catch-up.
    status, planned = plan(restarted, map_name="while-away")
    assert status == 200, planned
    assert planned["map_version"] == version == 6
    catch_ups = [
        line
        for line in restarted.get("/metrics").text.splitlines()
        if line.startswith("cpgm_store_read_catch_ups_total")
    ]
    assert catch_ups == ["cpgm_store_read_catch_ups_total 0.0"], catch_ups


def _logged_names(world: Fleet) -> list[str]:
    store = SharedStore(store_settings(world.redis.url, prefix=world.prefix), max_cells=1 << 20)
    store.start(wait_s=5)
    try:
        return store.names()
    finally:
        store.close()
