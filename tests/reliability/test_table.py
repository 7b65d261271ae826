"""One test per row of the reliability table in docs/reliability.md, each against a real
``cpgm serve`` on 127.0.0.1: what was sent, and the bound that now holds.

Bodies are a few MB, with the limits set low through the settings; the bounds checked
are the ratios docs/reliability.md states (bytes of memory per byte of body, per cell).
"""

from __future__ import annotations

import datetime
import json
import socket
import time
from pathlib import Path

import httpx
import pytest
import zenoh
from cpgm_client import zenoh_config

from service import models
from tests.reliability.support import (
    HealthProbe,
    Memory,
    data_base64_body,
    data_list_body,
    grid_list_body,
    live_service,
    raw_exchange,
)
from tests.support.bodies import long_plan, open_map
from tests.support.checks import metric_value, valid
from tests.support.live import LiveServer
from tests.support.net import wait_until
from tests.support.zenoh import wait_for_queryable, zenoh_ask

MIB = 1 << 20

PARSE_BYTES_PER_BODY_BYTE = 3
"""Memory a body may cost before it is refused or planned: docs/reliability.md."""
MAP_BYTES_PER_CELL = 48
"""Memory a map costs once planned: the map, its CPGM and the build's scratch (~28 bytes a
cell, whichever the form)."""
RSS_NOISE = 48 * MIB
"""Allocator and interpreter noise allowed on top of a bound."""
HEALTHZ_P99_S = 0.050


def small_plan(start: list[int] | None = None) -> dict[str, object]:
    return {
        "map": {"grid": [[0] * 8 for _ in range(8)], "resolution": 0.05},
        "robot": {"radius": 0.0},
        "start": {"cell": start or [0, 0]},
        "goal": {"cell": [7, 7]},
    }


def post(server_url: str, path: str, body: bytes, **headers: str) -> httpx.Response:
    with httpx.Client(base_url=server_url, timeout=120) as client:
        return client.post(
            path, content=body, headers={"content-type": "application/json", **headers}
        )


def error_code(response: httpx.Response) -> str:
    assert response.headers["content-type"].startswith("application/json"), response.text
    return str(response.json()["error"]["code"])


# ---------------------------------------------------------------- 1, 2: list forms
@pytest.mark.parametrize("form", ["grid", "data"])
def test_rows_1_2_a_large_list_map_costs_a_bounded_multiple_and_healthz_stays_fast(
    tmp_path: Path, form: str
) -> None:
    side = 2048
    body = grid_list_body(side, side) if form == "grid" else data_list_body(side, side)
    with live_service(tmp_path) as server:
        memory = Memory(server.process.pid)
        with HealthProbe(server.url) as probe:
            # Again (read each time, then a cache hit) until the probe has samples
            # enough for a p99 taken during uploads only.
            while probe.count() < 100:
                answer = post(server.url, "/maps", body)
                assert answer.status_code == 200, answer.text[:300]
                assert answer.json()["width"] == side
        growth = memory.peak_growth()
        bound = PARSE_BYTES_PER_BODY_BYTE * len(body) + MAP_BYTES_PER_CELL * side * side
        print(
            f"{form}: body {len(body) / MIB:.1f} MiB, peak +{growth / MIB:.1f} MiB, "
            f"bound {bound / MIB:.1f} MiB, healthz p99 {probe.p99() * 1e3:.1f} ms"
        )
        assert growth <= bound + RSS_NOISE
        assert probe.failures == 0
        assert probe.p99() <= HEALTHZ_P99_S


# ------------------------------------------------------- 3: cells counted first
def test_row_3_a_map_over_the_cell_limit_is_refused_before_it_is_parsed(tmp_path: Path) -> None:
    body = grid_list_body(1, 8_000_000)  # 16 MB of one row, 8x the cell limit below
    with live_service(tmp_path, CPGM_MAX_CELLS="1000000") as server:
        memory = Memory(server.process.pid)
        started = time.perf_counter()
        answer = post(server.url, "/maps", body)
        elapsed = time.perf_counter() - started
        assert answer.status_code == 413
        assert error_code(answer) == "PAYLOAD_TOO_LARGE"
        assert answer.json()["error"]["details"] == {"cells": 8_000_000, "max_cells": 1_000_000}
        assert memory.peak_growth() <= PARSE_BYTES_PER_BODY_BYTE * len(body) + RSS_NOISE
        assert elapsed < 10  # was 44.6 s for 200 MB


# ------------------------------------------------ 4: bodies admitted by bytes
def test_row_4_bodies_in_flight_are_bounded_across_connections(tmp_path: Path) -> None:
    size = 12 * MIB
    with live_service(
        tmp_path,
        CPGM_MAX_BODY_BYTES=str(16 * MIB),
        CPGM_MAX_INFLIGHT_BODY_BYTES=str(32 * MIB),
    ) as server:
        memory = Memory(server.process.pid)
        head = (
            f"POST /maps HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            f"Content-Length: {size}\r\n\r\n"
        ).encode()
        held: list[socket.socket] = []
        refused = 0
        try:
            for _ in range(10):
                sock = socket.create_connection(("127.0.0.1", server.http_port), timeout=10)
                held.append(sock)
                sock.sendall(head)
                sock.settimeout(0.5)
                try:
                    answer = sock.recv(65536)
                except TimeoutError:
                    sock.settimeout(10)
                    sock.sendall(b" " * (size - 1))  # all but the last byte, held open
                    continue
                sock.settimeout(5)
                while chunk := sock.recv(65536):  # the server closes: the body stays unread
                    answer += chunk
                assert answer.startswith(b"HTTP/1.1 503"), answer[:200]
                assert b"retry-after: 1" in answer.lower()
                assert b'"OVERLOADED"' in answer
                refused += 1
            time.sleep(0.5)
            assert refused == 8  # 2 x 12 MiB fit in 32 MiB
            inflight = metric_value(server.get("/metrics").text, "cpgm_inflight_body_bytes")
            assert inflight == 2 * size
            assert memory.rss() - memory.before <= 2 * 32 * MIB + RSS_NOISE
        finally:
            for sock in held:
                sock.close()


# ------------------------------------------------------- 5: connections time out
def test_row_5_idle_partial_and_stalled_connections_are_closed(tmp_path: Path) -> None:
    env = {
        "CPGM_HTTP_HEADER_TIMEOUT_S": "1",
        "CPGM_HTTP_BODY_TIMEOUT_S": "1",
        "CPGM_HTTP_KEEP_ALIVE_TIMEOUT_S": "1",
    }
    starts = [
        b"",  # idle
        b"POST /maps HTTP/1.1\r\nHost: x\r\n",  # partial headers
        b"POST /maps HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\n{",  # body stalls
        b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n",  # then idle keep-alive
        b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\nGET /hea",  # a second request stalls
    ]
    with live_service(tmp_path, 2, **env) as server:
        memory = Memory(server.process.pid)
        sockets = []
        for index in range(500):
            sock = socket.create_connection(("127.0.0.1", server.http_port), timeout=10)
            sock.sendall(starts[index % len(starts)])
            sockets.append(sock)
        assert server.get("/healthz").status_code == 200  # the slowloris holds nothing
        deadline = time.monotonic() + 6
        answers: dict[int, bytes] = {}
        for index, sock in enumerate(sockets):
            sock.settimeout(max(0.1, deadline - time.monotonic()))
            data = b""
            while chunk := sock.recv(65536):  # until the server closes (a timeout fails)
                data += chunk
            answers[index] = data
            sock.close()
        assert time.monotonic() < deadline
        assert all(answers[i].startswith(b"HTTP/1.1 408") for i in range(0, 500, 5))
        assert all(answers[i].startswith(b"HTTP/1.1 408") for i in range(1, 500, 5))
        assert all(b'"REQUEST_TIMEOUT"' in answers[i] for i in range(2, 500, 5))
        assert all(answers[i].startswith(b"HTTP/1.1 200") for i in range(3, 500, 5))
        for i in range(4, 500, 5):
            assert answers[i].startswith(b"HTTP/1.1 200")
            assert answers[i].count(b"HTTP/1.1 408") == 1
        assert memory.peak_growth() <= RSS_NOISE


# ------------------------------------------------------- 6: no orphaned work
LONG_SIDE = 2000


def _long_search_body(map_id: str) -> bytes:
    """A plan that searches for minutes by construction (:func:`long_plan`)."""
    return json.dumps({"map_id": map_id, "robot": {"radius": 0.0}, **long_plan(LONG_SIDE)}).encode()


def _open_map(server_url: str) -> str:
    body = json.dumps({"map": open_map(LONG_SIDE), "robot": {"radius": 0.0}}).encode()
    answer = post(server_url, "/maps", body)
    assert answer.status_code == 200, answer.text
    return str(answer.json()["map_id"])


def _admitted(server: LiveServer) -> float:
    return metric_value(server.get("/metrics").text, "cpgm_pool_admitted")


def test_row_6_a_disconnected_client_s_work_is_cancelled(tmp_path: Path) -> None:
    with live_service(tmp_path, workers=1) as server:
        map_id = _open_map(server.url)
        running = _send_and_hold(server.http_port, _long_search_body(map_id), "running-1")
        wait_until(lambda: _admitted(server) == 1, 30, "the long plan to reach the worker")
        queued = _send_and_hold(server.http_port, _long_search_body(map_id), "queued-1")
        wait_until(lambda: _admitted(server) == 2, 30, "the second plan to queue")
        queued.close()
        record = _record(server, "queued-1")
        assert record["code"] == "CLIENT_DISCONNECTED"
        assert record["map_id"] is None  # never started: no map resolved, nothing built
        closed_at = time.time()
        running.close()
        record = _record(server, "running-1")
        assert record["code"] == "CLIENT_DISCONNECTED"
        stopped_after_s = _log_time(record) - closed_at
        print(f"search stopped {stopped_after_s * 1e3:.0f} ms after the disconnect")
        assert stopped_after_s <= 0.100 + 0.002  # log stamps have ms resolution
        # The worker is free again: a quick plan is answered at once.
        started = time.perf_counter()
        answer = server.http.post("/plan", json=small_plan())
        assert answer.status_code == 200
        assert time.perf_counter() - started < 1.0
        metrics = server.get("/metrics").text
        assert metric_value(
            metrics, "cpgm_requests_total", transport="http", route="plan",
            code="CLIENT_DISCONNECTED",
        ) == 2  # fmt: skip


def _send_and_hold(port: int, body: bytes, request_id: str) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    sock.sendall(
        (
            f"POST /plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            f"X-Request-ID: {request_id}\r\nContent-Length: {len(body)}\r\n\r\n"
        ).encode()
        + body
    )
    return sock


def _record(server: LiveServer, request_id: str, timeout_s: float = 30) -> dict[str, object]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for record in server.log_records():
            if record.get("request_id") == request_id and record.get("logger") == "cpgm.request":
                return dict(record)
        time.sleep(0.02)
    raise AssertionError(f"no log line for {request_id}")


def _log_time(record: dict[str, object]) -> float:
    stamp = datetime.datetime.strptime(str(record["ts"]), "%Y-%m-%dT%H:%M:%S.%fZ")
    return stamp.replace(tzinfo=datetime.UTC).timestamp()


# --------------------------------------------------- 7: answers have a size limit
def test_row_7_an_answer_over_the_size_limit_is_refused_before_it_is_built(
    tmp_path: Path,
) -> None:
    side = 1000
    with live_service(tmp_path, CPGM_MAX_RESPONSE_BYTES=str(4 * MIB)) as server:
        map_id = post(server.url, "/maps", data_base64_body(side, side)).json()["map_id"]
        memory = Memory(server.process.pid)
        by_id = {"map_id": map_id, "robot": {"radius": 0.0}}
        request = {**by_id, "layers": ["probability", "zone", "distance"], "layer_encoding": "list"}
        started = time.perf_counter()
        answer = server.http.post("/maps", json=request)
        assert answer.status_code == 413
        assert error_code(answer) == "PAYLOAD_TOO_LARGE"
        message = answer.json()["error"]["message"]
        assert "base64" in message
        assert "zone" in message
        assert time.perf_counter() - started < 5
        assert memory.peak_growth() <= 2 * 4 * MIB + MAP_BYTES_PER_CELL * side * side + RSS_NOISE
        fits = server.http.post("/maps", json={**by_id, "layers": ["zone"]})
        assert fits.status_code == 200
        assert len(fits.content) <= 4 * MIB


# ------------------------------------------------------------ 8, 9: valid answers
def test_row_8_max_expansions_beyond_the_kernel_is_a_validation_error(tmp_path: Path) -> None:
    with live_service(tmp_path) as server:
        answer = server.http.post(
            "/plan", json={**small_plan(), "planner": {"max_expansions": 2**63}}
        )
        assert answer.status_code == 422
        assert error_code(answer) == "VALIDATION_ERROR"


def test_row_9_every_200_is_inside_its_schema_and_extremes_are_422(tmp_path: Path) -> None:
    plan = small_plan()
    with live_service(tmp_path) as server:
        for field, value in (("resolution", 1e308), ("origin", {"x": 1.7e308})):
            body = {**plan, "map": {**plan["map"], field: value}}  # type: ignore[dict-item]
            answer = server.http.post("/plan", json=body)
            assert answer.status_code == 422, (field, answer.text[:200])
        extreme = {
            **plan,
            "map": {**plan["map"], "resolution": 1e4, "origin": {"x": 1e9, "y": -1e9}},  # type: ignore[dict-item]
            "robot": {"radius": 0.0},
            "ros_path": {},
        }
        answer = server.http.post("/plan", json=extreme)
        assert answer.status_code == 200, answer.text[:300]
        valid(models.PlanResponse, json.loads(answer.content))  # finite numbers, right types


# ------------------------------------------------------- 10, 11: zenoh and ids
def test_row_10_an_oversized_blank_zenoh_payload_is_too_large_not_empty(tmp_path: Path) -> None:
    with live_service(tmp_path, CPGM_ZENOH_ENABLED="true", CPGM_MAX_BODY_BYTES=str(MIB)) as server:
        with zenoh.open(zenoh_config(connect=[server.endpoint])) as session:
            wait_for_queryable(session, "cpgm/plan")
            answer = zenoh_ask(session, "cpgm/plan", b" " * (5 * MIB))
        assert answer.status == 413
        assert answer.body["error"]["code"] == "PAYLOAD_TOO_LARGE"


def test_row_11_request_ids_are_capped_in_length_and_charset(tmp_path: Path) -> None:
    long_id = "x" * 60_000
    with live_service(tmp_path, CPGM_ZENOH_ENABLED="true") as server:
        answer = server.http.post("/plan", json=small_plan(), headers={"X-Request-ID": long_id})
        assert answer.status_code == 200
        replaced = answer.headers["x-request-id"]
        assert len(replaced) == 32
        kept = server.http.post("/plan", json=small_plan(), headers={"X-Request-ID": "robot-7:42"})
        assert kept.headers["x-request-id"] == "robot-7:42"
        with zenoh.open(zenoh_config(connect=[server.endpoint])) as session:
            wait_for_queryable(session, "cpgm/plan")
            payload = json.dumps(small_plan()).encode()
            huge = zenoh_ask(session, "cpgm/plan", payload, {"request_id": "y" * MIB})
            assert huge.status == 422  # the attachment is bounded before it is read
            odd = zenoh_ask(session, "cpgm/plan", payload, {"request_id": "z" * 129})
            assert odd.status == 200
        time.sleep(0.2)
        log = server.log_text()
        assert "x" * 129 not in log
        assert "y" * 129 not in log
        assert "z" * 129 not in log


# ---------------------------------------------------------- 12: key before all
def test_row_12_authentication_comes_before_validation(tmp_path: Path) -> None:
    with live_service(tmp_path, CPGM_API_KEY="secret") as server:
        for path in ("/maps/zzz", "/maps/zzz/image.png?scale=-1"):
            answer = server.get(path)
            assert answer.status_code == 401, path
            assert error_code(answer) == "UNAUTHORIZED"
        answer = server.http.post("/plan", content=b"not json")
        assert answer.status_code == 401


# ------------------------------------------------------- 13: every route counted
def test_row_13_every_route_is_counted(tmp_path: Path) -> None:
    with live_service(tmp_path) as server:
        server.get("/maps/" + "a" * 64)
        server.get("/no/such/route")
        server.http.put("/plan")
        server.get("/healthz")
        metrics = server.get("/metrics").text

        def count(route: str, code: str) -> float:
            return metric_value(
                metrics, "cpgm_requests_total", transport="http", route=route, code=code
            )

        assert count("map_info", "MAP_NOT_FOUND") == 1
        assert count("unmatched", "NOT_FOUND") == 1
        assert count("unmatched", "METHOD_NOT_ALLOWED") == 1
        assert count("healthz", "OK") >= 2


# ------------------------------------------------ 14: JSON even from the parser
def test_row_14_unreadable_requests_get_the_json_error_shape(tmp_path: Path) -> None:
    with live_service(tmp_path) as server:
        for request in (
            b"POST /plan HTTP/1.1\r\nHost: x\r\nContent-Length: 12abc\r\n\r\n",
            b"GET /" + b"a" * 200_000 + b" HTTP/1.1\r\nHost: x\r\n\r\n",
        ):
            raw = raw_exchange(server.http_port, request)
            head, _, body = raw.partition(b"\r\n\r\n")
            assert head.startswith(b"HTTP/1.1 400"), raw[:200]
            assert b"content-type: application/json" in head
            assert json.loads(body)["error"]["code"] == "BAD_REQUEST"
        metrics = server.get("/metrics").text
        assert metric_value(
            metrics, "cpgm_requests_total", transport="http", route="unmatched", code="BAD_REQUEST"
        ) == 2  # fmt: skip


# ------------------------------------------------------ 15: errors say what is wrong
def test_row_15_a_grid_value_out_of_range_is_named(tmp_path: Path) -> None:
    with live_service(tmp_path) as server:
        body = (
            b'{"map":{"grid":[[0,0,0],[0,18446744073709551616,0]],"resolution":0.05},'
            b'"robot":{"radius":0.0}}'
        )
        answer = post(server.url, "/maps", body)
        assert answer.status_code == 422
        message = answer.json()["error"]["message"]
        assert "map.grid[1][1]" in message
        assert "18446744073709551616" in message
        assert "out of range" in message


def test_row_9_values_at_every_bound_answer_valid_200s_or_4xx_never_5xx(tmp_path: Path) -> None:
    plan = small_plan()
    extremes: list[dict[str, object]] = [
        {"robot": {"radius": 1e4}},
        {"robot": {"footprint": [[-1e4, -1e4], [1e4, -1e4], [1e4, 1e4]]}},
        {"robot": {"inscribed_radius": 0.0, "circumscribed_radius": 1e4}},
        {"cpgm": {"decay": 1e9, "danger_factor": 1e3, "safe_factor": 1e3}},
        {"planner": {"gamma": 1e6, "fatal_step_cost": 1e6, "goal_tolerance_m": 1e4}},
        {
            "planner": {"allow_start_in_fatal": True, "fatal_step_cost": 1e6},
            "robot": {"radius": 0.2},
        },
        {"planner": {"mu1": 1.0, "mu2": 0.0, "max_expansions": 2**62}},
        {"map": {**plan["map"], "resolution": 1e-4}, "planner": {"goal_tolerance_m": 1e4}},  # type: ignore[dict-item]
        {"goal": {"x": 1e9, "y": -1e9, "yaw": 1e300}, "start": {"cell": [0, 0], "yaw": -1e300}},
    ]
    with live_service(tmp_path) as server:
        for extra in extremes:
            answer = server.http.post("/plan", json={**plan, "ros_path": {}, **extra})
            assert answer.status_code < 500, (extra, answer.text[:300])
            if answer.status_code == 200:
                valid(models.PlanResponse, json.loads(answer.content))
            else:
                assert error_code(answer)
