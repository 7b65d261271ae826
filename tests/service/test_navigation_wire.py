"""The navigation fields on the wire, over HTTP and zenoh alike: yaws, goal tolerance,
leaving the fatal zone, partial paths, smoothing, via points and fleet batches."""

from __future__ import annotations

import concurrent.futures
import itertools
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cpgm
from service import models
from tests.service.conftest import StartService
from tests.support.app import ServiceHandle
from tests.support.bodies import plan_body, small_grid
from tests.support.checks import TRANSPORTS, Transport, assert_error, valid

Json = dict[str, Any]
RESOLUTION = 0.1
"""Of :func:`small_grid` in :func:`plan_body`."""


def planned(service: ServiceHandle, transport: Transport, body: Json) -> Json:
    """A 200 answer's body, checked against the response schema."""
    answer = service.ask(transport, "plan", body)
    assert answer.status == 200, answer.body
    valid(models.PlanResponse, answer.body)
    return answer.body


def without_timings(value: Any) -> Any:
    """``value`` without what differs between two identical plans: timings and the cache."""
    if isinstance(value, dict):
        return {
            k: without_timings(v)
            for k, v in value.items()
            if not k.endswith("_ms") and k != "cache"
        }
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def core_map(radius: float = 0.0) -> cpgm.Cpgm:
    occupancy = cpgm.OccupancyMap.from_grid(small_grid(), RESOLUTION)
    return cpgm.build_cpgm(occupancy, cpgm.Robot.circle(radius))


# ---------------------------------------------------------------------- orientations
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_every_pose_has_a_yaw_and_the_goal_keeps_its_own(
    service: ServiceHandle, transport: Transport
) -> None:
    body = planned(service, transport, plan_body(goal={"x": 0.75, "y": 0.55, "yaw": -2.5}))
    poses = body["path"]["poses"]
    for here, there in itertools.pairwise(poses):
        travel = math.atan2(there["y"] - here["y"], there["x"] - here["x"])
        assert math.cos(here["yaw"] - travel) == pytest.approx(1.0, abs=1e-9)
        assert -math.pi < here["yaw"] <= math.pi
    assert poses[-1]["yaw"] == -2.5
    assert body["path"]["smoothed"]["poses"][-1]["yaw"] == -2.5


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_goal_without_yaw_faces_the_way_it_arrived(
    service: ServiceHandle, transport: Transport
) -> None:
    body = planned(service, transport, plan_body(start={"cell": [0, 0], "yaw": 3.0}))
    poses = body["path"]["poses"]
    last, before = poses[-1], poses[-2]
    arrival = math.atan2(last["y"] - before["y"], last["x"] - before["x"])
    assert math.cos(last["yaw"] - arrival) == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("payload", [b'"north"', b"Infinity", b"NaN", b"1e999"])
def test_a_yaw_that_is_not_a_finite_angle_is_refused(
    service: ServiceHandle, payload: bytes
) -> None:
    body = json.dumps(plan_body(goal={"cell": [5, 7], "yaw": 12345.0})).encode()
    answer = service.ask("http", "plan", body.replace(b"12345.0", payload))
    assert_error(answer, "VALIDATION_ERROR", 422)


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_yaw_outside_minus_pi_pi_is_answered_wrapped(
    service: ServiceHandle, transport: Transport
) -> None:
    body = planned(service, transport, plan_body(goal={"cell": [5, 7], "yaw": 7.0}))
    assert body["path"]["poses"][-1]["yaw"] == pytest.approx(7.0 - 2 * math.pi)


# -------------------------------------------------------------------- goal tolerance
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_blocked_goal_within_tolerance_ends_at_the_nearest_reachable_cell(
    service: ServiceHandle, transport: Transport
) -> None:
    wall = {"cell": [2, 3]}  # inside the wall of small_grid
    refused = service.ask(transport, "plan", plan_body(goal=wall))
    details = assert_error(refused, "GOAL_BLOCKED", 422)
    assert details["zone"] == "obstacle"
    body = planned(service, transport, plan_body(goal=wall, planner={"goal_tolerance_m": 0.15}))
    reached = body["path"]["goal_reached"]["cell"]
    assert reached in ([1, 3], [3, 3])  # the free cells 0.1 m from it, the cheaper first
    assert body["path"]["cells"][-1] == reached
    assert body["metrics"]["goal_offset_m"] == pytest.approx(0.1)
    expected = cpgm.plan(core_map(), (0, 0), (2, 3), cpgm.PlannerParams(goal_tolerance_m=0.15))
    assert body["path"]["cells"] == expected.cells.tolist()


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_tolerance_too_small_for_any_free_cell_gets_the_goals_own_error(
    service: ServiceHandle, transport: Transport
) -> None:
    answer = service.ask(
        transport, "plan", plan_body(goal={"cell": [2, 3]}, planner={"goal_tolerance_m": 0.05})
    )
    assert_error(answer, "GOAL_BLOCKED", 422)


# ------------------------------------------------------------- leaving the fatal zone
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_start_in_the_fatal_zone_may_step_out_when_allowed(
    service: ServiceHandle, transport: Transport
) -> None:
    robot = {"radius": 0.15}
    cpgm_map = core_map(0.15)
    fatal = np.argwhere(cpgm_map.zone == cpgm.Zone.FATAL)
    start = [int(v) for v in fatal[0]]
    body = plan_body(robot=robot, start={"cell": start}, goal={"cell": [5, 0]})
    assert_error(service.ask(transport, "plan", body), "START_BLOCKED", 422)
    allowed = planned(service, transport, {**body, "planner": {"allow_start_in_fatal": True}})
    steps = allowed["metrics"]["fatal_steps"]
    assert steps >= 1
    cells = allowed["path"]["cells"]
    assert all(cpgm_map.zone[tuple(cell)] == cpgm.Zone.FATAL for cell in cells[:steps])
    assert all(cpgm_map.zone[tuple(cell)] < cpgm.Zone.FATAL for cell in cells[steps:])


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_an_obstacle_start_stays_blocked_even_when_fatal_starts_are_allowed(
    service: ServiceHandle, transport: Transport
) -> None:
    body = plan_body(start={"cell": [2, 3]}, planner={"allow_start_in_fatal": True})
    details = assert_error(service.ask(transport, "plan", body), "START_BLOCKED", 422)
    assert details["zone"] == "obstacle"


# --------------------------------------------------------------------- partial paths
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_search_stopped_at_its_limit_answers_a_partial_path_when_asked(
    service: ServiceHandle, transport: Transport
) -> None:
    limited = {"max_expansions": 5}
    stopped = service.ask(transport, "plan", plan_body(planner=limited))
    assert_error(stopped, "EXPANSION_LIMIT", 422)
    body = planned(service, transport, plan_body(planner={**limited, "allow_partial": True}))
    path = body["path"]
    assert path["partial"] is True
    assert path["stopped_by"] == "EXPANSION_LIMIT"
    assert path["cells"][0] == [0, 0]
    assert path["cells"][-1] != [5, 7]
    assert body["metrics"]["goal_offset_m"] > 0
    complete = planned(service, transport, plan_body())
    assert complete["path"]["partial"] is False
    assert complete["path"]["stopped_by"] is None


# ------------------------------------------------------------------------- smoothing
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_the_smoothed_path_comes_with_its_own_metrics_unless_turned_off(
    service: ServiceHandle, transport: Transport
) -> None:
    body = planned(service, transport, plan_body())
    smoothed, metrics = body["path"]["smoothed"], body["metrics"]
    assert smoothed["poses"][0] == body["path"]["poses"][0] | {"yaw": smoothed["poses"][0]["yaw"]}
    assert metrics["smoothed"]["waypoints"] == len(smoothed["poses"])
    assert metrics["smoothed"]["length_m"] <= metrics["length_m"] + 1e-9
    assert metrics["smoothed"]["collision_integral_m"] <= metrics["collision_integral_m"] + 1e-9
    off = planned(service, transport, plan_body(planner={"smooth": False}))
    assert off["path"]["smoothed"] is None
    assert off["metrics"]["smoothed"] is None


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_point_robot_far_from_obstacles_still_gets_its_clearance(
    service: ServiceHandle, transport: Transport
) -> None:
    grid = np.zeros((40, 40), int)
    grid[39, 39] = 1  # one obstacle, far from the path along row 0
    body = planned(
        service,
        transport,
        plan_body({"grid": grid.tolist(), "resolution": 0.1}, goal={"cell": [0, 20]}),
    )
    expected = min(math.hypot(39 - 0, 39 - c) for c in range(21)) * 0.1
    # Clearance runs from cell centres to the nearest obstacle cell's centre.
    assert body["metrics"]["min_clearance_m"] == pytest.approx(expected, rel=1e-6)


# ------------------------------------------------------------------------ via points
@pytest.mark.parametrize("transport", TRANSPORTS)
def test_via_points_are_visited_in_order_with_metrics_per_leg(
    service: ServiceHandle, transport: Transport
) -> None:
    via = [{"cell": [0, 7]}, {"x": 0.05, "y": 0.45, "yaw": 1.0}]
    body = planned(service, transport, plan_body(via=via))
    path, metrics = body["path"], body["metrics"]
    assert [path["cells"][end] for end in path["leg_ends"]] == [[0, 7], [4, 0], [5, 7]]
    assert path["poses"][path["leg_ends"][1]]["yaw"] == 1.0
    assert len(metrics["legs"]) == 3
    assert sum(leg["cost"] for leg in metrics["legs"]) == pytest.approx(metrics["cost"])
    expected = cpgm.plan(core_map(), (0, 0), (5, 7), via=[(0, 7), (4, 0)])
    assert path["cells"] == expected.cells.tolist()


def test_a_blocked_via_point_names_itself(service: ServiceHandle) -> None:
    answer = service.ask("http", "plan", plan_body(via=[{"cell": [2, 3]}]))
    error = answer.body["error"]
    assert answer.status == 422, answer.body
    assert "via" in error["message"]


# --------------------------------------------------------------------------- batches
def batch_body(tasks: list[Json], **extra: Any) -> Json:
    body = plan_body(**extra)
    del body["start"], body["goal"]
    body["tasks"] = tasks
    return body


TASKS: list[Json] = [
    {"start": {"cell": [0, 0]}, "goal": {"cell": [5, 7]}},
    {"start": {"cell": [5, 0]}, "goal": {"cell": [2, 3]}},  # blocked goal: an error body
    {"start": {"cell": [0, 7]}, "goal": {"x": 0.05, "y": 0.55, "yaw": 0.5}},
    {"start": {"cell": [0, 0]}, "goal": {"cell": [5, 7]}, "via": [{"cell": [4, 3]}]},
    {"start": {"cell": [0, 0]}, "goal": {"cell": [60, 0]}},  # out of bounds
]


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_batch_answers_what_each_task_gets_alone_in_task_order(
    service: ServiceHandle, transport: Transport
) -> None:
    planner = {"mu1": 0.4, "mu2": 0.6}
    answer = service.ask(transport, "plan/batch", batch_body(TASKS, planner=planner))
    assert answer.status == 200, answer.body
    valid(models.BatchResponse, answer.body)
    results = answer.body["results"]
    assert len(results) == len(TASKS)
    for task, result in zip(TASKS, results, strict=True):
        alone = service.ask(transport, "plan", plan_body(**task, planner=planner))
        if alone.status == 200:
            assert without_timings(result) == without_timings(
                {"path": alone.body["path"], "metrics": alone.body["metrics"]}
            )
        else:
            assert result == {"error": alone.body["error"]}
    assert [("error" in r) for r in results] == [False, True, False, False, True]


def test_a_batch_over_the_task_limit_is_refused_whole(start_service: StartService) -> None:
    handle = start_service(max_batch_tasks=3)
    answer = handle.ask("http", "plan/batch", batch_body(TASKS))
    details = assert_error(answer, "PAYLOAD_TOO_LARGE", 413)
    assert details == {"tasks": 5, "max_tasks": 3}


def test_batches_under_overload_answer_every_task_or_are_refused_whole(
    start_service: StartService,
) -> None:
    handle = start_service(workers=2, queue_limit=1)
    grid = np.zeros((120, 120), int)
    grid[20:100, 60] = 1
    tasks = [
        {"start": {"cell": [r, 0]}, "goal": {"cell": [119 - r, 119]}} for r in range(0, 120, 4)
    ]
    body = batch_body(tasks, map_spec={"grid": grid.tolist(), "resolution": 0.05})
    first = handle.ask("http", "plan/batch", body)
    assert first.status == 200, first.body
    by_id = batch_body(tasks, map_id=first.body["map_id"])
    with concurrent.futures.ThreadPoolExecutor(8) as pool:
        answers = list(
            pool.map(lambda i: handle.ask(TRANSPORTS[i % 2], "plan/batch", by_id), range(16))
        )
    statuses = sorted(answer.status for answer in answers)
    assert set(statuses) <= {200, 503}, statuses
    assert statuses.count(200) >= 2
    for answer in answers:
        if answer.status == 503:
            assert_error(answer, "OVERLOADED", 503)
            continue
        assert without_timings(answer.body["results"]) == without_timings(first.body["results"])


# ---------------------------------------------------------------- README examples
README = Path(__file__).resolve().parents[2] / "README.md"


def readme_examples() -> list[tuple[str, Json]]:
    section = README.read_text().split("## Paths a robot can drive", 1)[1].split("\n## ", 1)[0]
    found = re.findall(r"curl -s http://127\.0\.0\.1:8000(/\S+) .*? -d '(\{.*?\})'", section, re.S)
    return [(route, json.loads(body)) for route, body in found]


def test_the_readme_has_one_example_per_navigation_feature() -> None:
    bodies = [json.dumps(body) for _, body in readme_examples()]
    for needle in ("yaw", "goal_tolerance_m", "allow_start_in_fatal", "allow_partial", "via"):
        assert any(needle in body for body in bodies), needle
    assert "/plan/batch" in [route for route, _ in readme_examples()]


@pytest.mark.parametrize(("route", "body"), readme_examples())
def test_each_readme_navigation_example_shows_what_it_says(
    service: ServiceHandle, route: str, body: Json
) -> None:
    answer = service.ask("http", "plan/batch" if route == "/plan/batch" else "plan", body)
    assert answer.status == 200, answer.body
    if route == "/plan/batch":
        results = answer.body["results"]
        assert ["error" in r for r in results] == [False, False, True]
        return
    path, metrics, planner = answer.body["path"], answer.body["metrics"], body.get("planner", {})
    if "goal_tolerance_m" in planner:
        assert metrics["goal_offset_m"] > 0
        assert path["poses"][-1]["yaw"] == body["goal"]["yaw"]
    if planner.get("allow_start_in_fatal"):
        assert metrics["fatal_steps"] >= 1
    if planner.get("allow_partial"):
        assert path["partial"] is True
        assert path["stopped_by"] == "EXPANSION_LIMIT"
    if "via" in body:
        assert [path["cells"][end] for end in path["leg_ends"][:-1]] == [
            point["cell"] for point in body["via"]
        ]
        assert len(metrics["legs"]) == len(body["via"]) + 1
