"""The HTTP API of docs/api.md, driven through httpx: in-process ASGI and a real uvicorn."""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import re
from collections.abc import AsyncIterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import httpx
import numpy as np
import numpy.typing as npt
import pytest
import zenoh

import cpgm
from tests.service.conftest import StartService
from tests.support.app import ServiceHandle
from tests.support.bodies import (
    FULL_EXAMPLE,
    long_plan,
    maps_body,
    open_map,
    plan_body,
    ros_data,
    ros_map,
    small_grid,
)
from tests.support.checks import Json, assert_error, metric_value, without_volatile
from tests.support.live import LiveServer
from tests.support.net import wait_until
from tests.support.zenoh import zenoh_ask


def core_plan(
    grid: list[list[int]],
    resolution: float,
    radius: float,
    start: tuple[int, int],
    goal: tuple[int, int],
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0),
    **planner: Any,
) -> tuple[cpgm.Cpgm, cpgm.PlanResult]:
    """The same problem solved by the core directly, as the expected answer."""
    occupancy = cpgm.OccupancyMap.from_grid(grid, resolution, origin)
    cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(radius), cpgm.CpgmParams())
    return cpgm_map, cpgm.plan(cpgm_map, start, goal, cpgm.PlannerParams(**planner))


def decode(layer: Json) -> npt.NDArray[Any]:
    """A base64 layer as docs/api.md defines it: little-endian, C order."""
    dtype = {"float32": "<f4", "uint8": "u1"}[layer["dtype"]]
    raw = base64.b64decode(layer["data"], validate=True)
    return np.frombuffer(raw, dtype=dtype).reshape(layer["shape"])


# ------------------------------------------------------------------- POST /plan
def test_the_spec_example_is_accepted_and_its_start_is_fatal(service: ServiceHandle) -> None:
    # Rw = 0.2 m and the start is 2 cells = 0.1 m from the obstacle at [0, 2]: D <= Rw.
    answer = service.ask("http", "plan", FULL_EXAMPLE)
    details = assert_error(answer, "START_BLOCKED", 422)
    assert details["zone"] == "fatal"


def test_a_straight_corridor_by_hand(service: ServiceHandle) -> None:
    # A point robot on an obstacle-free 1x4 row: P = 0 everywhere, 3 straight steps.
    body = plan_body(
        {"grid": [[0, 0, 0, 0]], "resolution": 0.5, "origin": {"x": 1.0, "y": -2.0, "yaw": 0.0}},
        start={"cell": [0, 0]},
        goal={"x": 2.9, "y": -1.9},
        planner={"mu1": 1.0, "mu2": 0.0},
    )
    answer = service.ask("http", "plan", body)
    assert answer.status == 200, answer.body
    # Every pose faces east, along the row (yaw 0); the smoothed path is one segment.
    assert answer.body["path"] == {
        "cells": [[0, 0], [0, 1], [0, 2], [0, 3]],
        "poses": [{"x": x, "y": -1.75, "yaw": 0.0} for x in (1.25, 1.75, 2.25, 2.75)],
        "goal_reached": {"cell": [0, 3], "x": 2.75, "y": -1.75},
        "partial": False,
        "stopped_by": None,
        "leg_ends": [3],
        "smoothed": {"poses": [{"x": x, "y": -1.75, "yaw": 0.0} for x in (1.25, 2.75)]},
    }
    metrics = answer.body["metrics"]
    assert metrics["length_cells"] == pytest.approx(3.0)
    assert metrics["length_m"] == pytest.approx(1.5)
    assert metrics["cost"] == pytest.approx(3.0)
    assert metrics["turns"] == 0
    assert metrics["nodes"] == 4
    assert metrics["dangerous_nodes"] == 0
    assert metrics["dangerous_node_ratio"] == 0.0
    assert metrics["zone_counts"] == {"safe": 4, "caution": 0, "danger": 0}
    # No obstacle at all: the clearance is to the centres just beyond the map's edge, 1 cell.
    assert metrics["min_clearance_m"] == pytest.approx(0.5)
    assert metrics["max_probability"] == 0.0
    assert metrics["optimal"] is True


def test_a_diagonal_costs_mu1_sqrt2_on_a_free_map(service: ServiceHandle) -> None:
    body = plan_body({"grid": [[0] * 3] * 3, "resolution": 1.0}, goal={"cell": [2, 2]})
    answer = service.ask("http", "plan", body)
    assert answer.status == 200
    assert answer.body["path"]["cells"] == [[0, 0], [1, 1], [2, 2]]
    assert answer.body["metrics"]["cost"] == pytest.approx(0.3 * 2 * math.sqrt(2))
    assert answer.body["metrics"]["length_cells"] == pytest.approx(2 * math.sqrt(2))


def test_plan_answers_what_the_core_computes(service: ServiceHandle) -> None:
    origin = (-1.0, 0.5, 0.0)
    body = plan_body(
        {
            "grid": small_grid(),
            "resolution": 0.1,
            "origin": {"x": origin[0], "y": origin[1], "yaw": origin[2]},
        },
        robot={"radius": 0.05},
        start={"cell": [4, 1]},
        goal={"x": -1.0 + 7.5 * 0.1, "y": 0.5 + 3.5 * 0.1},
        planner={"heuristic": "octile", "mu1": 0.2, "mu2": 0.8},
    )
    cpgm_map, expected = core_plan(
        small_grid(), 0.1, 0.05, (4, 1), (3, 7), origin, mu1=0.2, mu2=0.8, heuristic="octile"
    )
    answer = service.ask("http", "plan", body)
    assert answer.status == 200, answer.body
    assert answer.body["map_id"] == cpgm_map.map.map_id
    assert answer.body["cpgm_id"] == cpgm_map.cpgm_id
    assert answer.body["path"]["cells"] == expected.cells.tolist()
    # Poses are cell centres: origin + (index + 0.5) * resolution.
    for (row, col), pose in zip(
        answer.body["path"]["cells"], answer.body["path"]["poses"], strict=True
    ):
        assert pose["x"] == pytest.approx(origin[0] + (col + 0.5) * 0.1)
        assert pose["y"] == pytest.approx(origin[1] + (row + 0.5) * 0.1)
    wire = answer.body["metrics"]
    core = dataclasses.asdict(expected.metrics)
    for name in ("cost", "length_cells", "length_m", "mean_probability", "max_probability"):
        assert wire[name] == pytest.approx(core[name]), name
    for name in ("turns", "nodes", "dangerous_nodes", "expanded", "optimal", "zone_counts"):
        assert wire[name] == core[name], name
    assert wire["min_clearance_m"] == pytest.approx(core["min_clearance_m"])
    assert answer.body["layers"] == {}


def test_a_grid_and_the_same_map_as_ros_data_get_the_same_map_id(
    start_service: StartService,
) -> None:
    handle = start_service()
    grid = np.array(small_grid())
    as_grid = plan_body({"grid": small_grid(), "resolution": 0.1})
    as_list = plan_body(
        {"data": (grid * 100).ravel().tolist(), "width": 8, "height": 6, "resolution": 0.1}
    )
    as_b64 = plan_body(ros_map(grid.astype(bool), resolution=0.1))
    first, second, third = (handle.ask("http", "plan", b) for b in (as_grid, as_list, as_b64))
    assert first.body["map_id"] == second.body["map_id"] == third.body["map_id"]
    assert first.body["cache"] == {"map": "miss", "cpgm": "miss"}
    assert second.body["cache"] == third.body["cache"] == {"map": "hit", "cpgm": "hit"}
    assert handle.metric("cpgm_builds_total") == 1


def test_the_occupied_threshold_and_unknown_policy_shape_the_map(service: ServiceHandle) -> None:
    # ROS values: 64 < 65 is free, 65 is occupied, -1 is unknown (an obstacle by default).
    data = {"data": [0, 64, 65, -1], "width": 4, "height": 1, "resolution": 1.0}
    answer = service.ask("http", "maps", {"map": data, "robot": {"radius": 0}, "layers": ["zone"]})
    assert answer.status == 200
    assert decode(answer.body["layers"]["zone"]).tolist() == [[0, 0, 4, 4]]
    freed = {**data, "unknown": "free", "occupied_threshold": 66}
    answer = service.ask("http", "maps", {"map": freed, "robot": {"radius": 0}, "layers": ["zone"]})
    assert decode(answer.body["layers"]["zone"]).tolist() == [[0, 0, 0, 0]]


# -------------------------------------------------------------------- layers
HAND_GRID = [[1, 0, 0, 0, 0]]
"""At 1 m/cell, D = 0, 1, 2, 3, 4 m from the obstacle; with Ri = Rw = 1 m (decay 1/m):
obstacle, fatal (D <= Rw), caution (1.5 < D <= 2), safe, safe."""
HAND_ZONES = [[4, 3, 1, 0, 0]]
HAND_PROBABILITY = [[1.0, 1.0, math.exp(-1.0), 0.0, 0.0]]


def test_base64_layers_decode_to_the_cores_arrays(service: ServiceHandle) -> None:
    body = maps_body(
        plan_body(
            {"grid": HAND_GRID, "resolution": 1.0},
            robot={"radius": 1.0},
            layers=["probability", "zone", "distance"],
        )
    )
    answer = service.ask("http", "maps", body)
    assert answer.status == 200, answer.body
    layers = answer.body["layers"]
    assert set(layers) == {"probability", "zone", "distance"}
    assert layers["probability"]["dtype"] == "float32"
    assert layers["zone"]["dtype"] == "uint8"
    assert layers["distance"]["dtype"] == "float32"
    assert all(layer["shape"] == [1, 5] for layer in layers.values())
    assert decode(layers["zone"]).tolist() == HAND_ZONES
    np.testing.assert_allclose(decode(layers["probability"]), HAND_PROBABILITY, rtol=1e-6)

    expected = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(HAND_GRID, 1.0), cpgm.Robot.circle(1.0), cpgm.CpgmParams()
    )
    np.testing.assert_array_equal(decode(layers["probability"]), expected.probability)
    np.testing.assert_array_equal(decode(layers["zone"]), expected.zone)
    np.testing.assert_array_equal(decode(layers["distance"]), expected.distance_m)
    assert decode(layers["distance"])[0, :3].tolist() == [0.0, 1.0, 2.0]


def test_base64_layers_of_a_bigger_map_match_the_core_cell_for_cell(
    service: ServiceHandle,
) -> None:
    rng = np.random.default_rng(7)
    occupied = rng.random((37, 53)) < 0.15  # not square: catches a transposed shape
    body = {
        "map": ros_map(occupied, resolution=0.05),
        "robot": {"inscribed_radius": 0.05, "circumscribed_radius": 0.1},
        "cpgm": {"mode": "zoned", "zone_values": [0.9, 0.4, 0.1]},
        "layers": ["distance", "zone", "probability"],
    }
    answer = service.ask("http", "maps", body)
    assert answer.status == 200, answer.body
    occupancy = cpgm.OccupancyMap.from_ros(
        np.where(occupied, 100, 0).astype(np.int8).ravel().tobytes(), 53, 37, 0.05
    )
    expected = cpgm.build_cpgm(
        occupancy, cpgm.Robot(0.05, 0.1), cpgm.CpgmParams(mode="zoned", zone_values=(0.9, 0.4, 0.1))
    )
    layers = answer.body["layers"]
    assert layers["zone"]["shape"] == [37, 53]
    np.testing.assert_array_equal(decode(layers["probability"]), expected.probability)
    np.testing.assert_array_equal(decode(layers["zone"]), expected.zone)
    np.testing.assert_array_equal(decode(layers["distance"]), expected.distance_m)
    counts = np.bincount(expected.zone.ravel(), minlength=5)
    names = ("safe", "caution", "danger", "fatal", "obstacle")
    assert answer.body["zone_counts"] == {n: int(c) for n, c in zip(names, counts, strict=True)}


def test_list_layers_are_rows_of_numbers_with_null_for_infinite_distance(
    service: ServiceHandle,
) -> None:
    body = plan_body(
        {"grid": HAND_GRID, "resolution": 1.0},
        robot={"radius": 1.0},
        start={"cell": [0, 2]},
        goal={"cell": [0, 4]},
        layers=["zone", "probability", "distance"],
        layer_encoding="list",
    )
    answer = service.ask("http", "plan", body)
    assert answer.status == 200, answer.body
    layers = answer.body["layers"]
    assert layers["zone"] == HAND_ZONES
    assert layers["probability"][0] == pytest.approx(HAND_PROBABILITY[0], rel=1e-6)
    expected = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(HAND_GRID, 1.0), cpgm.Robot.circle(1.0)
    ).distance_m
    assert layers["distance"] == [[None if math.isinf(d) else float(d) for d in expected[0]]]
    assert layers["distance"][0][:3] == [0.0, 1.0, 2.0]


def test_a_map_without_obstacles_has_no_finite_distance(service: ServiceHandle) -> None:
    # docs/method.md section 3: with no obstacle, D = +inf everywhere; JSON has no inf, so null.
    body = {
        "map": {"grid": [[0, 0], [0, 0]], "resolution": 0.05},
        "robot": {"radius": 0.1},
        "layers": ["distance"],
        "layer_encoding": "list",
    }
    answer = service.ask("http", "maps", body)
    assert answer.body["layers"]["distance"] == [[None, None], [None, None]]


def test_a_layer_asked_twice_is_sent_once(service: ServiceHandle) -> None:
    body = maps_body(plan_body(layers=["zone", "zone"]))
    assert list(service.ask("http", "maps", body).body["layers"]) == ["zone"]


# ------------------------------------------------------------ POST /maps, GET
def test_post_maps_then_get_maps_by_id(start_service: StartService) -> None:
    handle = start_service()
    grid = [[0, 0, -1, 1], [0, 1, 0, 0], [-1, 0, 0, 0]]
    body = {"map": {"grid": grid, "resolution": 0.25, "origin": {"x": 2.0, "y": 3.0, "yaw": 0.5}}}
    first = handle.ask("http", "maps", {**body, "robot": {"radius": 0.1}})
    assert first.status == 200, first.body
    assert first.body["cache"] == {"map": "miss", "cpgm": "miss"}
    assert (first.body["width"], first.body["height"]) == (4, 3)
    assert first.body["build_ms"] >= 0.0
    assert sum(first.body["zone_counts"].values()) == 12
    assert first.body["zone_counts"]["obstacle"] == 4  # two occupied + two unknown cells

    again = handle.ask("http", "maps", {**body, "robot": {"radius": 0.1}})
    assert again.body["cache"] == {"map": "hit", "cpgm": "hit"}
    assert again.body["build_ms"] == 0.0
    assert without_volatile(again.body) == without_volatile(first.body)

    other = handle.ask("http", "maps", {"map_id": first.body["map_id"], "robot": {"radius": 0.3}})
    assert other.body["cache"] == {"map": "hit", "cpgm": "miss"}

    info = handle.client.get(f"/maps/{first.body['map_id']}")
    assert info.status_code == 200
    assert info.json() == {
        "map_id": first.body["map_id"],
        "width": 4,
        "height": 3,
        "resolution": 0.25,
        "origin": {"x": 2.0, "y": 3.0, "yaw": 0.5},
        "unknown": "obstacle",
        "cell_counts": {"free": 8, "occupied": 2, "unknown": 2},
        "cpgm_ids": [first.body["cpgm_id"], other.body["cpgm_id"]],
    }
    # The zenoh twin, <prefix>/maps/<map_id>, answers the same body on the asked key.
    assert handle.session is not None
    key = f"cpgm/maps/{first.body['map_id']}"
    twin = zenoh_ask(handle.session, key, None)
    assert twin.ok
    assert twin.key == key
    assert twin.body == info.json()
    unknown = zenoh_ask(handle.session, f"cpgm/maps/{'0' * 64}", None)
    assert_error(unknown, "MAP_NOT_FOUND", 404)
    # "zzz" is a name (of no map here); "z z" is neither a name nor an id.
    assert_error(zenoh_ask(handle.session, "cpgm/maps/zzz", None), "MAP_NOT_FOUND", 404)
    assert_error(zenoh_ask(handle.session, "cpgm/maps/z z", None), "VALIDATION_ERROR", 422)


def test_get_maps_with_a_malformed_id_is_a_validation_error(service: ServiceHandle) -> None:
    # Neither 64 hex digits (a map_id) nor a name ("not-a-hex-id" would be one).
    response = service.client.get("/maps/not%20a%20name")
    assert response.status_code == 422
    assert response.json()["error"]["code"] == "VALIDATION_ERROR"


# --------------------------------------------------------------------- cache
def test_a_map_sent_inline_then_by_id_is_a_hit_and_is_not_rebuilt(
    start_service: StartService,
) -> None:
    handle = start_service()
    inline = plan_body(robot={"radius": 0.05})
    first = handle.ask("http", "plan", inline)
    assert first.body["cache"] == {"map": "miss", "cpgm": "miss"}
    assert handle.metric("cpgm_builds_total") == 1

    by_id = plan_body(map_id=first.body["map_id"], robot={"radius": 0.05})
    second = handle.ask("http", "plan", by_id)
    assert second.status == 200, second.body
    assert second.body["cache"] == {"map": "hit", "cpgm": "hit"}
    assert second.body["cpgm_id"] == first.body["cpgm_id"]
    assert second.body["metrics"]["build_ms"] == 0.0
    assert without_volatile(second.body) == without_volatile(first.body)
    assert handle.metric("cpgm_builds_total") == 1
    assert handle.metric("cpgm_cache_events_total", kind="cpgm", event="hit") == 1

    # A different robot on the same map_id: same map, a new CPGM, built once more.
    bigger = plan_body(map_id=first.body["map_id"], robot={"radius": 0.1})
    third = handle.ask("http", "plan", bigger)
    assert third.body["cache"] == {"map": "hit", "cpgm": "miss"}
    assert third.body["map_id"] == first.body["map_id"]
    assert third.body["cpgm_id"] != first.body["cpgm_id"]
    assert handle.metric("cpgm_builds_total") == 2
    # Other CPGM parameters are another CPGM too.
    zoned = {**bigger, "cpgm": {"mode": "zoned"}}
    assert handle.ask("http", "plan", zoned).body["cache"] == {"map": "hit", "cpgm": "miss"}
    assert handle.metric("cpgm_builds_total") == 3
    assert handle.metric("cpgm_cache_entries", kind="map") == 1
    assert handle.metric("cpgm_cache_entries", kind="cpgm") == 3


def test_an_evicted_map_id_is_not_found(start_service: StartService) -> None:
    # Room for one map and its CPGM, not two: the second map's CPGM pushes out the
    # least recently used entries, the first CPGM and then the first map.
    occupancy = cpgm.OccupancyMap.from_grid(small_grid(), 0.1)
    one = occupancy.nbytes + cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.0)).nbytes
    handle = start_service(cache_bytes=one + occupancy.nbytes // 2)
    first = handle.ask("http", "plan", plan_body())
    other_grid = [row[::-1] for row in small_grid()]
    second = handle.ask("http", "plan", plan_body({"grid": other_grid, "resolution": 0.1}))
    assert second.status == 200
    assert [m.map_id for m in handle.runtime.store.maps()] == [second.body["map_id"]]
    assert [c.cpgm_id for c in handle.runtime.store.cpgms()] == [second.body["cpgm_id"]]
    gone = handle.ask("http", "plan", plan_body(map_id=first.body["map_id"]))
    assert_error(gone, "MAP_NOT_FOUND", 404)
    kept = handle.ask("http", "plan", plan_body(map_id=second.body["map_id"]))
    assert kept.status == 200
    assert handle.metric("cpgm_cache_events_total", kind="map", event="eviction") == 1
    assert handle.metric("cpgm_cache_events_total", kind="cpgm", event="eviction") == 1


def test_16_concurrent_identical_requests_build_the_cpgm_once(
    start_service: StartService,
) -> None:
    handle = start_service(workers=16, queue_limit=16)
    rng = np.random.default_rng(16)
    occupied = rng.random((2000, 2000)) < 0.02
    occupied[:20, :20] = False
    # The map is big (its build takes a while); the search is short, start and goal close.
    body = json.dumps(
        plan_body(
            {"data": ros_data(occupied), "width": 2000, "height": 2000, "resolution": 0.05},
            robot={"radius": 0.1},
            goal={"cell": [15, 12]},
        )
    ).encode()
    with ThreadPoolExecutor(16) as threads:
        answers = list(threads.map(lambda _: handle.ask("http", "plan", body), range(16)))

    assert [a.status for a in answers] == [200] * 16, [a.body for a in answers if a.status != 200]
    outcomes = sorted(a.body["cache"]["cpgm"] for a in answers)
    assert outcomes == ["hit"] * 15 + ["miss"]
    assert handle.metric("cpgm_builds_total") == 1
    assert len({json.dumps(without_volatile(a.body), sort_keys=True) for a in answers}) == 1


def test_16_concurrent_requests_by_map_id_for_a_new_robot_build_its_cpgm_once(
    start_service: StartService,
) -> None:
    # Tiny bodies this time: the 16 requests reach the cache together, while the
    # CPGM of the big robot (a wide distance window) is still being built.
    handle = start_service(workers=16, queue_limit=16)
    occupied = np.random.default_rng(17).random((2000, 2000)) < 0.02
    occupied[:60, :60] = False
    upload = handle.ask("http", "maps", {"map": ros_map(occupied), "robot": {"radius": 0.1}})
    assert upload.status == 200
    body = plan_body(map_id=upload.body["map_id"], robot={"radius": 2.0}, goal={"cell": [1, 2]})
    with ThreadPoolExecutor(16) as threads:
        answers = list(threads.map(lambda _: handle.ask("http", "plan", body), range(16)))

    assert [a.status for a in answers] == [200] * 16, [a.body for a in answers if a.status != 200]
    assert sorted(a.body["cache"]["cpgm"] for a in answers) == ["hit"] * 15 + ["miss"]
    assert {a.body["cache"]["map"] for a in answers} == {"hit"}
    assert handle.metric("cpgm_builds_total") == 2  # the upload's robot, then this one
    assert len({a.body["cpgm_id"] for a in answers}) == 1


# ------------------------------------------------------- health, ids, errors
def test_health_readiness_and_metrics(service: ServiceHandle) -> None:
    assert service.client.get("/healthz").json() == {"status": "ok"}
    ready = service.client.get("/readyz")
    assert ready.status_code == 200
    assert ready.json() == {
        "status": "ready",
        "kernels": True,
        "zenoh": True,
        "ros2": None,
        "named_maps": {"durable": False, "data_dir": None, "names": 0, "unrecovered": []},
        "store": None,
        "stuck_worker": False,
    }
    metrics = service.client.get("/metrics")
    assert metrics.headers["content-type"].startswith("text/plain")
    assert "cpgm_ready 1.0" in metrics.text
    docs = service.client.get("/docs")
    assert docs.status_code == 200
    assert "/openapi.json" in docs.text


def test_readiness_without_zenoh(start_service: StartService) -> None:
    handle = start_service(zenoh_enabled=False)
    assert handle.client.get("/readyz").json() == {
        "status": "ready",
        "kernels": True,
        "zenoh": None,
        "ros2": None,
        "named_maps": {"durable": False, "data_dir": None, "names": 0, "unrecovered": []},
        "store": None,
        "stuck_worker": False,
    }


def test_the_request_id_is_echoed_or_made_up(service: ServiceHandle) -> None:
    given = service.client.post("/plan", json=plan_body(), headers={"X-Request-ID": "robot-7-42"})
    assert given.headers["x-request-id"] == "robot-7-42"
    made = service.client.post("/plan", json=plan_body())
    assert re.fullmatch(r"[0-9a-f]{32}", made.headers["x-request-id"])
    failed = service.client.post("/plan", content=b"{", headers={"X-Request-ID": "bad-1"})
    assert failed.headers["x-request-id"] == "bad-1"


def test_unknown_routes_and_methods_answer_in_the_error_shape(service: ServiceHandle) -> None:
    missing = service.client.get("/nope")
    assert missing.status_code == 404
    assert set(missing.json()["error"]) == {"code", "message", "details"}
    wrong = service.client.get("/plan")
    assert wrong.status_code == 405
    assert wrong.json()["error"]["code"] == "METHOD_NOT_ALLOWED"


def test_a_chunked_body_over_the_limit_is_refused_while_streaming(
    start_service: StartService,
) -> None:
    handle = start_service(max_body_bytes=1000, zenoh_enabled=False)

    async def chunks() -> AsyncIterator[bytes]:
        for _ in range(10):
            yield b" " * 400

    response = handle.client.post("/plan", content=chunks())
    assert "content-length" not in response.request.headers
    assert response.status_code == 413
    assert response.json()["error"]["code"] == "PAYLOAD_TOO_LARGE"


# ------------------------------------------------------------------ OpenAPI
EXPECTED_STATUSES = {
    ("/plan", "post"): {"200", "401", "404", "413", "422", "503"},
    ("/plan/batch", "post"): {"200", "401", "404", "413", "422", "503"},
    ("/maps", "post"): {"200", "401", "404", "413", "422", "503"},
    ("/maps", "get"): {"200", "401", "422", "503"},
    ("/maps/{name}", "get"): {"200", "401", "404", "422", "503"},
    ("/maps/{name}/updates", "post"): {"200", "401", "404", "409", "413", "422", "503"},
    ("/paths/validate", "post"): {"200", "401", "404", "413", "422", "503"},
    ("/maps/{map_id}/image.png", "get"): {"200", "401", "404", "422", "503"},
    ("/healthz", "get"): {"200"},
    ("/readyz", "get"): {"200", "503"},
    ("/metrics", "get"): {"200"},
}
"""What each route can answer, reasoned from docs/api.md and the settings.

/plan, /plan/batch, /maps: the key (401), map_id (404), body or cell limit (413), schema or
planning failure (422), full queue (503). GET /maps/{id}: no body, but the key,
the id's format and the pool apply; so do its picture's parameters. GET /maps:
the key, the pool, and parameters it does not take. /readyz: 503 while starting.
"""


def test_openapi_lists_every_status_code_each_route_can_answer(service: ServiceHandle) -> None:
    document = service.client.get("/openapi.json").json()
    found = {
        (path, method): set(operation["responses"])
        for path, operations in document["paths"].items()
        for method, operation in operations.items()
    }
    assert found == EXPECTED_STATUSES
    error_ref = "#/components/schemas/ErrorBody"
    for (path, method), statuses in EXPECTED_STATUSES.items():
        responses = document["paths"][path][method]["responses"]
        for status in statuses - {"200"}:
            if path == "/readyz":
                continue
            schema = responses[status]["content"]["application/json"]["schema"]
            assert schema == {"$ref": error_ref}, (path, status)
    for path, model in (("/plan", "PlanRequest"), ("/maps", "MapsRequest")):
        body = document["paths"][path]["post"]["requestBody"]
        assert body["required"] is True
        ref = body["content"]["application/json"]["schema"]["$ref"]
        assert ref == f"#/components/schemas/{model}"
        assert model in document["components"]["schemas"]
    ok = document["paths"]["/plan"]["post"]["responses"]["200"]["content"]["application/json"]
    assert ok["schema"] == {"$ref": "#/components/schemas/PlanResponse"}


def test_every_reference_in_the_openapi_document_resolves(service: ServiceHandle) -> None:
    document = service.client.get("/openapi.json").json()
    text = json.dumps(document)
    names = set(re.findall(r'"#/components/schemas/([^"]+)"', text))
    assert names
    assert names <= set(document["components"]["schemas"])


# ---------------------------------------------------- a real uvicorn process
LONG_PLAN_S = 5.0
"""How long the caller of a long plan waits for it: the time it keeps a worker busy."""


def test_a_real_server_answers_http_and_zenoh_alike(
    live_server: LiveServer, live_session: zenoh.Session
) -> None:
    body = plan_body(robot={"radius": 0.05}, layers=["probability"], layer_encoding="list")
    response = live_server.http.post("/plan", json=body)
    assert response.status_code == 200, response.text
    reply = zenoh_ask(live_session, "cpgm/plan", json.dumps(body).encode())
    assert reply.ok
    assert without_volatile(reply.body) == without_volatile(response.json())
    _, expected = core_plan(small_grid(), 0.1, 0.05, (0, 0), (5, 7))
    assert response.json()["path"]["cells"] == expected.cells.tolist()


def test_health_and_a_small_zenoh_plan_are_answered_while_a_long_plan_runs(
    live_server: LiveServer, live_session: zenoh.Session
) -> None:
    # Long by construction (65 legs of ~4 M expansions): its caller gives up after
    # LONG_PLAN_S, and the service then stops it.
    size = 2000
    payload = json.dumps(plan_body(open_map(size), **long_plan(size))).encode()
    small = json.dumps(plan_body()).encode()

    def long_plan_call() -> httpx.Response:
        with httpx.Client(base_url=live_server.url, timeout=LONG_PLAN_S) as client:
            return client.post("/plan", content=payload)

    def admitted() -> float:
        return metric_value(live_server.http.get("/metrics").text, "cpgm_pool_admitted")

    with ThreadPoolExecutor(1) as thread:
        running: Future[httpx.Response] = thread.submit(long_plan_call)
        wait_until(lambda: running.done() or admitted() >= 1, 60, "the long plan to start")
        health = live_server.http.get("/healthz")
        reply = zenoh_ask(live_session, "cpgm/plan", small)
        answered_while_running = not running.done()
        with pytest.raises(httpx.ReadTimeout):
            running.result(LONG_PLAN_S + 60)

    assert health.status_code == 200
    assert reply.ok, reply.body
    assert reply.body["path"]["cells"][-1] == [5, 7]
    assert answered_while_running, "the long plan ended first"
    # Its caller gone, its search is stopped: the workers are idle again.
    wait_until(lambda: admitted() == 0, 30, "the long plan to be stopped")
