"""A zenoh querier's own deadline (attachment ``timeout_ms``) bounds the work done for it.

A real ``cpgm serve`` with one worker, real zenoh sessions on loopback. The slow
plan is long by construction (:func:`~tests.support.bodies.long_plan`: 65 legs of
about 4 million expansions each on an open 2000 x 2000 map), so only the deadline
can end it. Its map is cached first, so the deadline only has the search to cut.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
import zenoh
from cpgm_client import Cell, Client, DeadlineExceeded, OccupancyGrid, zenoh_config

from tests.paths import REPO
from tests.support.bodies import long_plan, open_map, plan_body
from tests.support.checks import Json, assert_error, metric_value
from tests.support.live import LiveServer
from tests.support.net import wait_until
from tests.support.zenoh import wait_for_queryable, zenoh_ask

SIZE = 2000
DEADLINE_MS = 300.0
"""The querier's deadline on the slow plan."""
STOP_WITHIN_MS = 100.0
"""How long past its deadline the service may still work for a querier (the issue's bound)."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("deadline"), workers=1)
    try:
        live.wait_ready()
        yield live
    finally:
        live.stop()


@pytest.fixture(scope="module")
def session(server: LiveServer) -> Iterator[zenoh.Session]:
    with zenoh.open(zenoh_config(server.endpoint)) as opened:
        wait_for_queryable(opened, "cpgm/plan")
        yield opened


@pytest.fixture(scope="module")
def open_map_id(server: LiveServer) -> str:
    body = {"map": open_map(SIZE), "robot": {"radius": 0.0}}
    response = server.http.post("/maps", json=body)
    assert response.status_code == 200, response.text
    map_id: str = response.json()["map_id"]
    return map_id


def _slow_plan(map_id: str) -> Json:
    return {"map_id": map_id, "robot": {"radius": 0.0}, **long_plan(SIZE)}


def _query(
    session: zenoh.Session, body: Json, request_id: str, timeout_ms: float | None
) -> tuple[Json | None, float]:
    """Ask ``cpgm/plan``; the reply body (None when none came in time) and the seconds taken.

    The zenoh query itself waits exactly as long as the deadline it announces.
    """
    attachment: dict[str, Any] = {"request_id": request_id}
    if timeout_ms is not None:
        attachment["timeout_ms"] = timeout_ms
    wait_s = 90.0 if timeout_ms is None else timeout_ms / 1e3
    started = time.perf_counter()
    answer = None
    for reply in session.get(
        "cpgm/plan",
        payload=json.dumps(body).encode(),
        attachment=json.dumps(attachment).encode(),
        timeout=wait_s,
    ):
        sample = reply.ok if reply.ok is not None else reply.err
        assert sample is not None
        try:
            answer = json.loads(sample.payload.to_bytes())
        except ValueError:
            answer = None  # zenoh's own "Timeout": nobody replied in time
        break
    return answer, time.perf_counter() - started


def _record(server: LiveServer, request_id: str) -> Json:
    """The log line of the request ``request_id`` (waits for it: it comes once it is done)."""

    def logged() -> list[Json]:
        return [r for r in server.log_records() if r.get("request_id") == request_id]

    wait_until(lambda: bool(logged()), 30, f"the log line of {request_id}")
    [record] = logged()
    return record


def test_a_running_search_stops_at_the_queriers_deadline(
    server: LiveServer,
    session: zenoh.Session,
    open_map_id: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    before = server.get("/metrics").text
    answer, waited_s = _query(session, _slow_plan(open_map_id), "slow-1", DEADLINE_MS)
    # The querier gave up at its deadline (or got the TIMEOUT just then); right after,
    # a quick plan from another querier is answered without waiting for the slow one.
    quick, quick_s = _query(session, plan_body(), "quick-1", None)

    assert answer is None or answer["error"]["code"] == "TIMEOUT", answer
    assert quick is not None
    assert "path" in quick, quick
    slow = _record(server, "slow-1")
    assert slow["code"] == "TIMEOUT"
    assert slow["duration_ms"] <= DEADLINE_MS + STOP_WITHIN_MS, slow
    # It did search until then: the cap cut a search that had started, not an idle one.
    assert slow["expanded"] > 0
    after = server.get("/metrics").text
    timeouts = {"transport": "zenoh", "route": "plan", "code": "TIMEOUT"}
    assert metric_value(after, "cpgm_requests_total", **timeouts) == (
        metric_value(before, "cpgm_requests_total", **timeouts) + 1
    )
    with capsys.disabled():
        print(
            f"\nzenoh deadline {DEADLINE_MS:.0f} ms: the search stopped after "
            f"{slow['duration_ms']:.0f} ms ({slow['expanded']} cells expanded; querier waited "
            f"{waited_s * 1e3:.0f} ms); the next quick plan took {quick_s * 1e3:.0f} ms"
        )


def test_a_query_whose_deadline_passed_in_the_queue_is_not_planned(
    server: LiveServer, session: zenoh.Session, open_map_id: str
) -> None:
    # The only worker is busy for 1 s (the blocker's deadline ends its long plan); a
    # query waiting behind it with a 200 ms deadline must not be planned once it is free.
    blocker = {"request_id": "blocker", "timeout_ms": 1000}
    replies = session.get(
        "cpgm/plan",
        payload=json.dumps(_slow_plan(open_map_id)).encode(),
        attachment=json.dumps(blocker).encode(),
        timeout=5.0,
    )
    wait_until(
        lambda: metric_value(server.get("/metrics").text, "cpgm_pool_admitted") == 1,
        10,
        "the blocking plan to be admitted",
        interval_s=0.005,
    )
    answer, _ = _query(session, _slow_plan(open_map_id), "expired-1", 200)
    list(replies)  # the blocker's TIMEOUT
    quick, _ = _query(session, plan_body(), "after-expired", None)

    assert answer is None, answer  # nothing could reach the querier in time
    expired = _record(server, "expired-1")
    assert expired["code"] == "TIMEOUT"
    assert expired["expanded"] is None, expired
    assert expired["search_ms"] is None, expired
    assert expired["duration_ms"] < 50, expired  # refused, not planned
    assert _record(server, "blocker")["code"] == "TIMEOUT"
    assert quick is not None
    assert "path" in quick, quick


def test_the_client_library_sends_its_deadline(server: LiveServer) -> None:
    grid = OccupancyGrid(np.zeros((SIZE, SIZE), dtype=bool), resolution_m=0.05)
    slow = long_plan(SIZE)
    with Client.zenoh(server.endpoint, timeout_s=DEADLINE_MS / 1e3, retries=0) as client:
        handle = client.upload_map(grid, robot=0.0, timeout_s=60.0)  # built before the clock runs
        started = time.perf_counter()
        with pytest.raises(DeadlineExceeded):
            client.plan(
                handle,
                Cell(*slow["start"]["cell"]),
                Cell(*slow["goal"]["cell"]),
                via=[Cell(*point["cell"]) for point in slow["via"]],
                robot=0.0,
                request_id="library-1",
                planner=slow["planner"],
            )
        waited_s = time.perf_counter() - started
    record = _record(server, "library-1")
    assert record["code"] == "TIMEOUT", record
    assert record["duration_ms"] <= DEADLINE_MS + STOP_WITHIN_MS, record
    assert waited_s < (DEADLINE_MS + STOP_WITHIN_MS) / 1e3 + 1.0


@pytest.mark.parametrize("timeout_ms", ["soon", 0, -5, True, 1e400])
def test_a_malformed_deadline_is_refused_with_what_to_send(
    session: zenoh.Session, timeout_ms: Any
) -> None:
    raw = json.dumps({"timeout_ms": timeout_ms}).encode()  # 1e400 is written as Infinity
    answer = zenoh_ask(session, "cpgm/plan", json.dumps(plan_body()).encode(), raw)
    details = assert_error(answer, "VALIDATION_ERROR", 422)
    assert "timeout_ms" in answer.body["error"]["message"]
    assert "timeout_ms" in details


def test_the_readme_zenoh_example_sends_its_deadline(
    server: LiveServer, capsys: pytest.CaptureFixture[str]
) -> None:
    snippets = re.findall(r"```python\n(.*?)```", (REPO / "README.md").read_text(), re.S)
    [snippet] = [s for s in snippets if '"cpgm/plan"' in s]
    assert '"timeout_ms"' in snippet
    exec(snippet.replace("tcp/127.0.0.1:7447", server.endpoint), {})
    printed = capsys.readouterr().out
    assert "'path'" in printed, printed
    requests = [r for r in server.log_records() if r.get("request_id") == "robot-7-0001"]
    assert [r["code"] for r in requests] == ["OK"]


def test_a_batch_stops_at_the_queriers_deadline(
    server: LiveServer, session: zenoh.Session, open_map_id: str
) -> None:
    # Four long tasks: the first is cut at the deadline, the rest never search.
    slow = long_plan(SIZE)
    planner = slow.pop("planner")
    body = {
        "map_id": open_map_id,
        "robot": {"radius": 0.0},
        "tasks": [slow] * 4,
        "planner": planner,
    }
    attachment = json.dumps({"request_id": "batch-1", "timeout_ms": DEADLINE_MS}).encode()
    # This querier waits longer than it announced, to see what the service made of it.
    answer = zenoh_ask(session, "cpgm/plan/batch", json.dumps(body).encode(), attachment, 10.0)
    record = _record(server, "batch-1")
    assert record["duration_ms"] <= DEADLINE_MS + STOP_WITHIN_MS, record
    assert answer.status == 200, answer.body
    codes = [result["error"]["code"] for result in answer.body["results"]]
    assert codes == ["TIMEOUT"] * 4, answer.body["results"]
