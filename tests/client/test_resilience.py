"""What the client does when the service cannot answer at once, on real servers.

- ``MAP_NOT_FOUND``: a map the service evicted is sent again inline, once, and
  the calls after go by ``map_id`` again (counted on the service's /metrics).
- ``OVERLOADED``: a call waits its ``Retry-After`` and tries again; with no
  retries left it raises :class:`Overloaded`.
- Deadlines: a call on a long plan ends at its ``timeout_s``.
- Failover: to the next HTTP base URL; between zenoh replicas behind a router,
  the serving one killed with SIGKILL while calls stream through.
"""

from __future__ import annotations

import asyncio
import json
import signal
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from cpgm_client import (
    AsyncClient,
    Client,
    DeadlineExceeded,
    HttpTransport,
    MapNotFound,
    OccupancyGrid,
    Overloaded,
    Retry,
    Unreachable,
    zenoh_config,
)
from prometheus_client.parser import text_string_to_metric_families

from tests.client.conftest import (
    Recording,
    Service,
    busy_plan,
    open_client,
    open_transport,
    square_map,
)
from tests.support.bodies import small_grid
from tests.support.checks import Transport
from tests.support.live import LiveServer
from tests.support.net import free_port, wait_until, zenoh_endpoint
from tests.support.zenoh import wait_for_queryable

SMALL_MAP = {"grid": small_grid(), "resolution": 0.1}
EVICTING_UPLOADS = 4
"""Maps uploaded after the first one: more than the tight server's cache holds with it."""
DEADLINE_S = 0.5
DEADLINE_SLACK_S = 2.5
"""A call may overrun its deadline by this much on a loaded machine, not more."""


def evict(service: Service, client: Client) -> None:
    """Push the tight server's cache to forget every map uploaded before."""
    for seed in range(1, EVICTING_UPLOADS + 1):
        client.upload_map(square_map(60, seed), robot=0.0)


def assert_unknown(service: Service, map_id: str) -> None:
    assert service.ask("http", f"maps/{map_id}").status == 404, "the map was not evicted"


@pytest.mark.parametrize("reference", ["handle", "map_id", "map"])
def test_an_evicted_map_is_sent_again_then_by_id(
    tight_server: Service, transport: Transport, reference: str
) -> None:
    recording = Recording(open_transport(tight_server, transport))
    with Client(recording) as client:
        grid = square_map(60, 0)
        handle = client.upload_map(grid, robot=0.0)
        evict(tight_server, client)
        assert_unknown(tight_server, handle.map_id)
        where: Any = {"handle": handle, "map_id": handle.map_id, "map": grid}[reference]
        lost = tight_server.requests("MAP_NOT_FOUND", "plan", transport)
        recording.sent.clear()

        first = client.plan(where, (0, 0), (59, 59), robot=0.0)
        second = client.plan(where, (0, 0), (59, 59), robot=0.0)

    assert recording.map_fields() == ["map_id", "map", "map_id"]
    assert tight_server.requests("MAP_NOT_FOUND", "plan", transport) == lost + 1
    assert first.map_id == second.map_id == handle.map_id
    assert second.cache.map == "hit"
    assert first.path.cells.tolist() == second.path.cells.tolist()


def test_a_batch_on_an_evicted_map_sends_it_again(
    tight_server: Service, transport: Transport
) -> None:
    with open_client(tight_server, transport) as client:
        handle = client.upload_map(square_map(60, 0), robot=0.0)
        evict(tight_server, client)
        assert_unknown(tight_server, handle.map_id)
        lost = tight_server.requests("MAP_NOT_FOUND", "plan_batch", transport)
        batch = client.plan_batch(handle, [((0, 0), (59, 59)), ((59, 0), (0, 59))])
    assert tight_server.requests("MAP_NOT_FOUND", "plan_batch", transport) == lost + 1
    assert len(batch.results) == 2
    assert not any(isinstance(result, Exception) for result in batch.results)


def test_the_async_client_sends_an_evicted_map_again(
    tight_server: Service, transport: Transport
) -> None:
    async def run() -> str:
        async with (
            AsyncClient.http(tight_server.url)
            if transport == "http"
            else AsyncClient.zenoh(tight_server.endpoint, retries=10)
        ) as client:
            handle = await client.upload_map(square_map(60, 0), robot=0.0)
            for seed in range(1, EVICTING_UPLOADS + 1):
                await client.upload_map(square_map(60, seed), robot=0.0)
            assert_unknown(tight_server, handle.map_id)
            return (await client.plan(handle, (0, 0), (59, 59))).map_id

    lost = tight_server.requests("MAP_NOT_FOUND", "plan", transport)
    assert len(asyncio.run(run())) == 64
    assert tight_server.requests("MAP_NOT_FOUND", "plan", transport) == lost + 1


def test_without_the_map_a_lost_map_id_is_raised(tight_server: Service) -> None:
    with Client.http(tight_server.url, remember_maps=0) as client:
        handle = client.upload_map(square_map(60, 0), robot=0.0)
        evict(tight_server, client)
        with pytest.raises(MapNotFound) as raised:
            client.plan(handle.map_id, (0, 0), (59, 59), robot=0.0)
    assert raised.value.details["map_id"] == handle.map_id


BUSY_S = 4.0
"""How long the busy plan keeps the tight server's only worker: its caller's deadline [s]."""


@pytest.fixture
def busy(tight_server: Service) -> Iterator[None]:
    """The tight server's only worker busy for :data:`BUSY_S`, for the test's first part."""
    with Client.http(tight_server.url, timeout_s=BUSY_S) as client, ThreadPoolExecutor(1) as pool:
        running = pool.submit(client.plan, **busy_plan())
        wait_until(
            lambda: running.done() or tight_server.metric("cpgm_pool_admitted") >= 1,
            60,
            "the busy plan to start",
        )
        assert not running.done(), running.exception()
        yield
        with pytest.raises(DeadlineExceeded):
            running.result()  # a plan long by construction: its deadline ends it
    # Its caller gone, the service stops it: the worker is idle again when the test ends.
    wait_until(lambda: tight_server.metric("cpgm_pool_admitted") == 0, 30, "the busy plan to stop")


@pytest.mark.usefixtures("busy")
def test_overloaded_calls_wait_their_retry_after_then_succeed(
    tight_server: Service, transport: Transport
) -> None:
    refused_before = tight_server.requests("OVERLOADED", "plan", transport)
    with (
        open_client(tight_server, transport, retries=0) as impatient,
        pytest.raises(Overloaded) as raised,
    ):
        impatient.plan(SMALL_MAP, (0, 0), (5, 7), robot=0.0)
    assert raised.value.retry_after_s == 1.0
    assert raised.value.status == 503

    with open_client(tight_server, transport, retries=60, timeout_s=90) as patient:
        started = time.monotonic()
        result = patient.plan(SMALL_MAP, (0, 0), (5, 7), robot=0.0)
        waited_s = time.monotonic() - started
    assert result.path.cells.tolist()[-1] == [5, 7]
    refused = tight_server.requests("OVERLOADED", "plan", transport) - refused_before - 1
    assert refused >= 1, "the patient call was never refused"
    assert waited_s >= refused * 1.0, f"{refused} refusals, waited only {waited_s:.2f} s"


@pytest.mark.usefixtures("busy")
def test_overloaded_is_raised_when_the_retries_run_out(tight_server: Service) -> None:
    with Client.http(tight_server.url, retries=1) as client:
        started = time.monotonic()
        with pytest.raises(Overloaded):
            client.plan(SMALL_MAP, (0, 0), (5, 7), robot=0.0)
    assert time.monotonic() - started >= 1.0  # it waited once before giving up


def test_a_call_ends_at_its_deadline(server: Service, transport: Transport) -> None:
    with open_client(server, transport) as client:
        started = time.monotonic()
        with pytest.raises(DeadlineExceeded):
            client.plan(**busy_plan(), timeout_s=DEADLINE_S)
        elapsed_s = time.monotonic() - started
    assert DEADLINE_S * 0.9 <= elapsed_s < DEADLINE_S + DEADLINE_SLACK_S


def test_an_async_call_ends_at_its_deadline(server: Service, transport: Transport) -> None:
    async def run() -> None:
        async with (
            AsyncClient.http(server.url, api_key=server.api_key)
            if transport == "http"
            else AsyncClient.zenoh(server.endpoint, api_key=server.api_key)
        ) as client:
            await client.plan(**busy_plan(), timeout_s=DEADLINE_S)

    started = time.monotonic()
    with pytest.raises(DeadlineExceeded):
        asyncio.run(run())
    assert time.monotonic() - started < DEADLINE_S + DEADLINE_SLACK_S


def test_http_fails_over_to_the_next_base_url(server: Service) -> None:
    dead = f"http://127.0.0.1:{free_port()}"
    transport = HttpTransport([dead, server.url])
    with Client(transport, api_key=server.api_key) as client:
        assert client.plan(SMALL_MAP, (0, 0), (5, 7), robot=0.0).path.cells.size
        assert transport.url == server.url  # and it stays there
        assert client.plan(SMALL_MAP, (0, 0), (5, 7), robot=0.0).path.cells.size
        assert transport.url == server.url


def test_no_service_at_all_is_unreachable() -> None:
    dead = [f"http://127.0.0.1:{free_port()}" for _ in range(2)]
    started = time.monotonic()
    with Client.http(dead, retries=3, timeout_s=10) as client, pytest.raises(Unreachable):
        client.plan(SMALL_MAP, (0, 0), (5, 7), robot=0.0)
    assert time.monotonic() - started < 10


# ---------------------------------------------------------------- zenoh failover
STREAM = 60
KILL_AT = 20
FAILOVER_MAP = OccupancyGrid(
    np.array([[1 if (r % 6 == 3 and c % 8 != 0) else 0 for c in range(24)] for r in range(18)]),
    resolution_m=0.1,
)


def zenoh_requests(replica: LiveServer, code: str | None = None) -> float:
    """Requests ``replica`` answered over zenoh (with ``code``, or any)."""
    return sum(
        sample.value
        for family in text_string_to_metric_families(replica.get("/metrics").text)
        for sample in family.samples
        if sample.name == "cpgm_requests_total"
        and sample.labels["transport"] == "zenoh"
        and code in (None, sample.labels["code"])
    )


@pytest.mark.timeout(180)
def test_zenoh_calls_survive_the_sigkill_of_the_serving_replica(tmp_path: Path) -> None:
    router = zenoh_endpoint()
    env = {"CPGM_ZENOH_MODE": "client", "CPGM_ZENOH_CONNECT": json.dumps([router])}
    with zenoh.open(zenoh_config(mode="router", listen=router)):
        replicas = [LiveServer(tmp_path, env=env, workers=1) for _ in range(2)]
        try:
            for replica in replicas:
                replica.wait_ready()
            with Client.zenoh(router, retries=Retry(retries=8), timeout_s=20) as client:
                session = client.transport.session  # type: ignore[attr-defined]
                wait_for_queryable(session, "cpgm/plan")
                handle = client.upload_map(FAILOVER_MAP, robot=0.05)
                expected = client.plan(handle, (0, 0), (17, 23)).path.cells.tolist()
                serving = None
                for index in range(STREAM):
                    if index == KILL_AT:
                        serving = max(replicas, key=zenoh_requests)
                        serving.process.send_signal(signal.SIGKILL)
                    assert client.plan(handle, (0, 0), (17, 23)).path.cells.tolist() == expected
            assert serving is not None
            assert serving.process.wait(10) == -signal.SIGKILL
            survivor = next(replica for replica in replicas if replica is not serving)
            assert zenoh_requests(survivor, "OK") > 0, "the survivor never answered"
            # The survivor had never seen the map: the client sent it again.
            assert zenoh_requests(survivor, "MAP_NOT_FOUND") >= 1
        finally:
            for replica in replicas:
                replica.stop()
