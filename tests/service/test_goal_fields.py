"""Goal fields on the wire: built by ``POST /maps``, kept in the cache, answering plans.

The oracle of a plan answered from a field is the core's plan of the same request
searched (no field), and csgraph through tests/cpgm; here, what the service adds:
the request and answer shapes, the cache (hits, its byte budget), the planner
parameters a field serves, the limits, and the fields it builds on its own.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pytest

import cpgm
from tests.service.conftest import StartService
from tests.support.app import ServiceHandle
from tests.support.checks import assert_error

RESOLUTION = 0.1
Json = dict[str, Any]


def shelves() -> list[list[int]]:
    """A 30 x 40 floor with two shelves: plans around them are long enough to see."""
    grid = np.zeros((30, 40), np.int8)
    grid[10, 3:35] = 1
    grid[20, 6:38] = 1
    return grid.tolist()


def maps_request(**extra: Any) -> Json:
    return {
        "map": {"grid": shelves(), "resolution": RESOLUTION},
        "robot": {"radius": 0.1},
        "cpgm": {"mode": "zoned"},
        **extra,
    }


def plan_request(map_id: str, start: Json, goal: Json, **extra: Any) -> Json:
    return {"map_id": map_id, "robot": {"radius": 0.1}, "cpgm": {"mode": "zoned"},
            "start": start, "goal": goal, **extra}  # fmt: skip


def core_plan(start: tuple[int, int], goal: tuple[int, int], **planner: Any) -> cpgm.PlanResult:
    occupancy = cpgm.OccupancyMap.from_grid(np.array(shelves(), np.int8), RESOLUTION)
    c = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.1), cpgm.CpgmParams(mode="zoned"))
    return cpgm.plan(c, start, goal, cpgm.PlannerParams(**planner))


@pytest.mark.parametrize("transport", ["http", "zenoh"])
def test_maps_builds_the_fields_asked_and_plans_to_them_need_no_search(
    service: ServiceHandle, transport: str
) -> None:
    goals = [{"cell": [29, 39]}, {"x": 0.05, "y": 2.95}]
    first = service.ask(transport, "maps", maps_request(goal_fields=goals))  # type: ignore[arg-type]
    assert first.status == 200, first.body
    fields = first.body["goal_fields"]
    assert [f["cell"] for f in fields] == [[29, 39], [29, 0]]
    padded = 32 * 42
    for field in fields:
        assert field["bytes"] == 9 * padded
        assert 0 < field["reachable_cells"] <= 30 * 40
        assert (field["cache"], field["build_ms"] > 0) in (("miss", True), ("hit", False))
    again = service.ask(transport, "maps", maps_request(goal_fields=goals))  # type: ignore[arg-type]
    assert [(f["cache"], f["build_ms"]) for f in again.body["goal_fields"]] == [("hit", 0.0)] * 2

    map_id = first.body["map_id"]
    answer = service.ask(
        transport,  # type: ignore[arg-type]
        "plan",
        plan_request(map_id, {"cell": [0, 0]}, {"cell": [29, 39]}),
    )
    assert answer.status == 200, answer.body
    metrics = answer.body["metrics"]
    assert metrics["goal_field"] is True
    assert metrics["legs"][0]["goal_field"] is True
    assert metrics["expanded"] == 0
    assert metrics["optimal"] is True
    searched = core_plan((0, 0), (29, 39))
    assert math.isclose(metrics["cost"], searched.metrics.cost, rel_tol=1e-9)
    assert answer.body["path"]["cells"][0] == [0, 0]
    assert answer.body["path"]["cells"][-1] == [29, 39]


def test_a_field_serves_only_plans_with_its_weights_moves_and_exit(
    service: ServiceHandle,
) -> None:
    built = service.ask("http", "maps", maps_request(goal_fields=[{"cell": [29, 39]}]))
    map_id = built.body["map_id"]
    goal = {"cell": [29, 39]}
    # Another heuristic, gamma or limit: the same costs, so the field answers.
    planner = {"heuristic": "euclidean", "gamma": 0.9, "max_expansions": 10}
    same = plan_request(map_id, {"cell": [0, 5]}, goal, planner=planner)
    answer = service.ask("http", "plan", same)
    assert answer.body["metrics"]["goal_field"] is True
    # Other weights or moves: a search (and its own cost).
    others: list[Json] = [{"mu1": 0.5, "mu2": 0.5}, {"diagonal": False}, {"corner_cutting": True}]
    for other in others:
        body = plan_request(map_id, {"cell": [0, 5]}, goal, planner=other)
        answer = service.ask("http", "plan", body)
        assert answer.status == 200, answer.body
        assert answer.body["metrics"]["goal_field"] is False, other
        assert answer.body["metrics"]["expanded"] > 0
    # A batch's tasks to the goal are answered from it too.
    batch = {"map_id": map_id, "robot": {"radius": 0.1}, "cpgm": {"mode": "zoned"},
             "tasks": [{"start": {"cell": [0, 0]}, "goal": goal},
                       {"start": {"cell": [0, 0]}, "goal": {"cell": [0, 39]}}]}  # fmt: skip
    answer = service.ask("http", "plan/batch", batch)
    assert [r["metrics"]["goal_field"] for r in answer.body["results"]] == [True, False]


def test_goal_fields_are_refused_like_plans_goals_and_over_their_limit(
    start_service: StartService,
) -> None:
    handle = start_service(max_goal_fields=2)
    too_many = maps_request(goal_fields=[{"cell": [0, 0]}] * 3)
    details = assert_error(handle.ask("http", "maps", too_many), "PAYLOAD_TOO_LARGE", 413)
    assert details == {"goal_fields": 3, "max_goal_fields": 2}
    outside = maps_request(goal_fields=[{"x": 100.0, "y": 0.5}])
    assert_error(handle.ask("http", "maps", outside), "GOAL_OUT_OF_BOUNDS", 422)
    for cell in ([100, 0], [0, 100], [-1, 0], [2**40, 2**40]):  # past every edge: the fuzzer's
        beyond = maps_request(goal_fields=[{"cell": cell}])
        assert_error(handle.ask("http", "maps", beyond), "GOAL_OUT_OF_BOUNDS", 422)
    shelf = maps_request(goal_fields=[{"cell": [10, 20]}])  # on a shelf, no tolerance
    assert_error(handle.ask("http", "maps", shelf), "GOAL_BLOCKED", 422)
    with_yaw = maps_request(goal_fields=[{"cell": [0, 0], "yaw": 1.0}])
    assert_error(handle.ask("http", "maps", with_yaw), "VALIDATION_ERROR", 422)
    # A blocked goal with a tolerance: the field ends where a search would.
    tolerant = maps_request(goal_fields=[{"cell": [10, 20]}], planner={"goal_tolerance_m": 0.5})
    answer = handle.ask("http", "maps", tolerant)
    assert answer.status == 200, answer.body
    plan = plan_request(answer.body["map_id"], {"cell": [0, 0]}, {"cell": [10, 20]},
                        planner={"goal_tolerance_m": 0.5})  # fmt: skip
    planned = handle.ask("http", "plan", plan)
    assert planned.body["metrics"]["goal_field"] is True
    searched = core_plan((0, 0), (10, 20), goal_tolerance_m=0.5)
    assert math.isclose(planned.body["metrics"]["cost"], searched.metrics.cost, rel_tol=1e-9)


def test_fields_count_in_the_cache_budget(start_service: StartService) -> None:
    handle = start_service(goal_field_after=0)
    before = handle.metric("cpgm_cache_bytes")
    answer = handle.ask("http", "maps", maps_request(goal_fields=[{"cell": [29, 39]}]))
    grown = handle.metric("cpgm_cache_bytes") - before
    field_bytes = answer.body["goal_fields"][0]["bytes"]
    assert grown >= field_bytes
    assert handle.metric("cpgm_cache_entries", kind="field") == 1
    # A budget that holds the map and its CPGM but not a field as well: the field is
    # built, answered, and not kept (the CPGM stays: it is what plans need first).
    small = start_service(cache_bytes=int(grown - field_bytes // 2), goal_field_after=0)
    answer = small.ask("http", "maps", maps_request(goal_fields=[{"cell": [29, 39]}]))
    assert answer.body["goal_fields"][0]["cache"] == "miss"
    plan = plan_request(answer.body["map_id"], {"cell": [0, 0]}, {"cell": [29, 39]})
    planned = small.ask("http", "plan", plan)
    assert planned.status == 200, planned.body
    assert small.metric("cpgm_cache_bytes") <= grown - field_bytes // 2


def test_a_goal_planned_often_gets_its_field_from_an_idle_worker(
    start_service: StartService,
) -> None:
    handle = start_service(goal_field_after=3, workers=2)
    built = handle.ask("http", "maps", maps_request())
    plan = plan_request(built.body["map_id"], {"cell": [0, 0]}, {"cell": [29, 39]})
    searched = [handle.ask("http", "plan", plan).body["metrics"] for _ in range(3)]
    assert [m["goal_field"] for m in searched] == [False] * 3
    deadline = time.monotonic() + 30.0  # the field is built after the third plan, on its own
    while True:
        metrics = handle.ask("http", "plan", plan).body["metrics"]
        if metrics["goal_field"] or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert metrics["goal_field"] is True
    assert math.isclose(metrics["cost"], searched[0]["cost"], rel_tol=1e-9)
    assert handle.metric("cpgm_goal_field_plans_total") >= 1
