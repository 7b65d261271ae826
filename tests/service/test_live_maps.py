"""Live maps over HTTP and zenoh: names, versions, updates, plans by name, obstacles, validation.

Expected grids, ids and CPGMs come from the core run on the grid the test writes
itself (a full build, never the update under test).
"""

from __future__ import annotations

import base64
import re
import threading
from typing import Any

import numpy as np
import pytest

import cpgm
from tests.support.app import ServiceHandle
from tests.support.checks import Json, Transport

TRANSPORTS: list[Transport] = ["http", "zenoh"]
ROBOT: Json = {"radius": 0.2}
EMPTY = [[0] * 30 for _ in range(20)]  # 20 x 30 cells of 0.1 m
WALL: Json = {"x": 15, "y": 0, "width": 1, "height": 14, "data": [100] * 14}
START, GOAL = [5, 5], [5, 25]


def keep(service: ServiceHandle, name: str, grid: list[list[int]] = EMPTY) -> Json:
    answer = service.ask(
        "http", "maps", {"map": {"grid": grid, "resolution": 0.1}, "name": name, "robot": ROBOT}
    )
    assert answer.status == 200, answer.body
    return answer.body


def ask(service: ServiceHandle, transport: Transport, route: str, body: Json) -> Any:
    return service.ask(transport, route, body)  # type: ignore[arg-type]


def walled() -> cpgm.OccupancyMap:
    grid = np.array(EMPTY, np.int8)
    grid[0:14, 15] = 1
    return cpgm.OccupancyMap.from_grid(grid, 0.1)


def plan_by_name(service: ServiceHandle, transport: Transport, name: str, **extra: Any) -> Any:
    body = {"map_name": name, "robot": ROBOT, "start": {"cell": START}, "goal": {"cell": GOAL}}
    return ask(service, transport, "plan", {**body, **extra})


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_an_update_is_the_next_version_with_the_map_id_of_its_grid_uploaded_afresh(
    service: ServiceHandle, transport: Transport
) -> None:
    name = f"floor-{transport}"
    first = keep(service, name)
    assert (first["name"], first["version"]) == (name, 1)
    answer = ask(service, transport, f"maps/{name}/updates", {"patches": [WALL], "base_version": 1})
    assert answer.status == 200, answer.body
    body, fresh = answer.body, walled()
    assert (body["name"], body["version"]) == (name, 2)
    assert body["map_id"] == fresh.map_id
    assert body["parent_map_id"] == first["map_id"]
    assert body["changed_cells"] == 14
    assert body["changed_bbox"] == {"x": 15, "y": 0, "width": 1, "height": 14}
    assert body["durable"] is False
    (carried,) = body["cpgms"]
    assert carried["parent_cpgm_id"] == first["cpgm_id"]
    assert carried["cpgm_id"] == cpgm.build_cpgm(fresh, cpgm.Robot.circle(0.2)).cpgm_id
    # A plan by name uses the new version: around the wall, as on the grid sent afresh.
    plan = plan_by_name(service, transport, name)
    assert plan.status == 200, plan.body
    assert (plan.body["map_name"], plan.body["map_version"]) == (name, 2)
    assert plan.body["map_id"] == fresh.map_id
    assert plan.body["cache"] == {"map": "hit", "cpgm": "hit"}  # the CPGM was carried over
    expected = cpgm.plan(
        cpgm.build_cpgm(fresh, cpgm.Robot.circle(0.2)), START, GOAL, cpgm.PlannerParams()
    )
    assert plan.body["path"]["cells"] == expected.cells.tolist()
    # GET /maps/{name}: the latest version; by its map_id: the same map.
    info = service.ask_get(f"maps/{name}")
    assert info.status == 200, info.body
    assert (info.body["version"], info.body["map_id"]) == (2, fresh.map_id)
    assert info.body["parent_map_id"] == first["map_id"]
    assert info.body["cell_counts"]["occupied"] == 14
    assert info.body["cpgm_ids"] == [carried["cpgm_id"]]
    by_id = service.ask_get(f"maps/{fresh.map_id}")
    assert (by_id.status, by_id.body["map_id"]) == (200, fresh.map_id)


def test_polygons_circles_and_base64_rectangles_make_the_grid_the_core_makes(
    service: ServiceHandle,
) -> None:
    keep(service, "shapes")
    data = np.array([100, -1, 0, 100], np.int8).tobytes()
    patches: list[Json] = [
        {"x": 2, "y": 3, "width": 2, "height": 2, "data": base64.b64encode(data).decode()},
        {"polygon": [[1.0, 1.0], [2.0, 1.0], [1.5, 1.8]], "value": "occupied"},
        {"circle": {"x": 2.0, "y": 1.5, "radius": 0.25}, "value": "unknown"},
    ]
    answer = ask(service, "http", "maps/shapes/updates", {"patches": patches})
    assert answer.status == 200, answer.body
    expected = cpgm.apply_patches(
        cpgm.OccupancyMap.from_grid(EMPTY, 0.1),
        [
            cpgm.CellPatch(2, 3, 2, 2, data),
            cpgm.PolygonPatch([(1.0, 1.0), (2.0, 1.0), (1.5, 1.8)], "occupied"),
            cpgm.CirclePatch(2.0, 1.5, 0.25, "unknown"),
        ],
    )
    assert answer.body["map_id"] == expected.map.map_id
    assert answer.body["changed_cells"] == expected.changed_cells


@pytest.mark.parametrize(
    ("patch", "status", "says"),
    [
        (
            {"x": 29, "y": 0, "width": 2, "height": 1, "data": [0, 0]},
            422,
            "outside the map, which is 30 x 20 cells",
        ),
        ({"x": 0, "y": 0, "width": 2, "height": 1, "data": [0]}, 422, "a 2 x 1 patch needs"),
        ({"x": 0, "y": 0, "width": 1, "height": 1, "data": [101]}, 422, "-1 \\(unknown\\)"),
        ({"polygon": [[0, 0], [1, 1], [1, 0], [0, 1]]}, 422, "crosses or touches itself"),
        ({"polygon": [[5.0, 5.0], [6.0, 5.0], [6.0, 6.0]]}, 422, "the polygon lies outside"),
        (
            {
                "polygon": [
                    [0.5 + np.cos(a), 1.0 + np.sin(a)]
                    for a in np.linspace(0, 6.28, 1001, endpoint=False).tolist()
                ]
            },
            422,
            "1001 points is over the limit of 1000",
        ),
        ({"polygon": [[0.0, 0.0]] * 200_000}, 413, "JSON values"),
        ({"rectangle": [0, 0, 1, 1]}, 422, "request does not match the schema"),
    ],
)
def test_bad_patches_are_refused_and_consume_no_version(
    service: ServiceHandle, patch: Json, status: int, says: str
) -> None:
    keep(service, "refusals")
    before = service.ask_get("maps/refusals").body
    answer = ask(service, "http", "maps/refusals/updates", {"patches": [WALL, patch]})
    assert answer.status == status, answer.body
    assert re.search(says, answer.body["error"]["message"]), answer.body
    after = service.ask_get("maps/refusals").body
    assert (after["version"], after["map_id"]) == (before["version"], before["map_id"])


def test_updates_are_counted_and_timed_in_the_metrics(start_service: Any) -> None:
    service = start_service(zenoh_enabled=False)
    keep(service, "counted")
    assert ask(service, "http", "maps/counted/updates", {"patches": [WALL]}).status == 200
    stale = {"patches": [WALL], "base_version": 1}
    assert ask(service, "http", "maps/counted/updates", stale).status == 409
    outside = {"patches": [{**WALL, "x": 40}]}
    assert ask(service, "http", "maps/counted/updates", outside).status == 422
    for outcome in ("applied", "conflict", "refused"):
        assert service.metric("cpgm_map_updates_total", outcome=outcome) == 1, outcome
    assert service.metric("cpgm_map_update_seconds_count") == 1
    assert service.metric("cpgm_map_update_changed_cells_sum") == 14
    assert service.metric("cpgm_named_maps") == 1


def test_too_many_patches_an_unknown_name_and_a_bad_name_are_refused(
    start_service: Any,
) -> None:
    service = start_service(max_patches=2, zenoh_enabled=False)
    keep(service, "few")
    cell: Json = {"x": 0, "y": 0, "width": 1, "height": 1, "data": [100]}
    too_many = ask(service, "http", "maps/few/updates", {"patches": [cell] * 3})
    assert too_many.status == 413
    assert (
        "3 patches is over the limit of 2 (CPGM_MAX_PATCHES)" in too_many.body["error"]["message"]
    )
    unknown = ask(service, "http", "maps/nowhere/updates", {"patches": [cell]})
    assert (unknown.status, unknown.body["error"]["code"]) == (404, "MAP_NOT_FOUND")
    assert "no map is named 'nowhere'" in unknown.body["error"]["message"]
    bad = ask(service, "http", "maps/bad%20name/updates", {"patches": [cell]})
    assert bad.status == 422
    assert service.ask_get("maps/few").body["version"] == 1


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_two_updates_on_one_base_version_give_one_version_and_one_409(
    service: ServiceHandle, transport: Transport
) -> None:
    name = f"race-{transport}"
    keep(service, name)
    start = threading.Barrier(2)
    answers: list[Any] = []

    def send(x: int) -> None:
        start.wait()
        patch = {"x": x, "y": 0, "width": 1, "height": 5, "data": [100] * 5}
        answers.append(
            ask(service, transport, f"maps/{name}/updates", {"patches": [patch], "base_version": 1})
        )

    threads = [threading.Thread(target=send, args=(x,)) for x in (3, 9)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(a.status for a in answers) == [200, 409]
    conflict = next(a for a in answers if a.status == 409).body["error"]
    assert conflict["code"] == "VERSION_CONFLICT"
    assert conflict["details"] == {"latest_version": 2, "base_version": 1, "name": name}
    assert service.ask_get(f"maps/{name}").body["version"] == 2


def test_a_plan_racing_updates_answers_on_a_whole_version(service: ServiceHandle) -> None:
    # Updates flip the wall on and off while plans by name run: each plan's path is the
    # one of the version it says it used, never of a half-applied one.
    keep(service, "flipping")
    paths: dict[str, list[list[int]]] = {}
    for map_id, grid in (
        (cpgm.OccupancyMap.from_grid(EMPTY, 0.1).map_id, EMPTY),
        (walled().map_id, walled().cells.tolist()),
    ):
        cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(grid, 0.1), cpgm.Robot.circle(0.2))
        paths[map_id] = cpgm.plan(cpgm_map, START, GOAL).cells.tolist()
    stop = threading.Event()

    def flip() -> None:
        on = {"patches": [WALL]}
        off = {"patches": [{**WALL, "data": [0] * 14}]}
        while not stop.is_set():
            for body in (on, off):
                assert ask(service, "http", "maps/flipping/updates", body).status == 200

    flipper = threading.Thread(target=flip)
    flipper.start()
    try:
        seen = set()
        for _ in range(30):
            plan = plan_by_name(service, "http", "flipping")
            assert plan.status == 200, plan.body
            assert plan.body["path"]["cells"] == paths[plan.body["map_id"]]
            seen.add(plan.body["map_id"])
    finally:
        stop.set()
        flipper.join()
    assert plan.body["map_version"] > 1


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_obstacles_are_for_one_plan_only(service: ServiceHandle, transport: Transport) -> None:
    name = f"robots-{transport}"
    first = keep(service, name)
    robot_in_the_way = {"circle": {"x": 1.55, "y": 0.55, "radius": 0.3}}
    plan = plan_by_name(service, transport, name, obstacles=[robot_in_the_way])
    assert plan.status == 200, plan.body
    assert plan.body["map_id"] == first["map_id"]  # the cached map's ids
    assert plan.body["cpgm_id"] == first["cpgm_id"]
    with_robot = cpgm.with_obstacles(
        cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(EMPTY, 0.1), cpgm.Robot.circle(0.2)),
        [cpgm.CirclePatch(1.55, 0.55, 0.3)],
    )
    assert plan.body["path"]["cells"] == cpgm.plan(with_robot, START, GOAL).cells.tolist()
    plain = plan_by_name(service, transport, name)
    assert plain.body["path"]["cells"] != plan.body["path"]["cells"]
    assert service.ask_get(f"maps/{name}").body["version"] == 1  # nothing was kept


@pytest.mark.parametrize("transport", TRANSPORTS)
def test_a_path_is_validated_against_the_latest_version(
    service: ServiceHandle, transport: Transport
) -> None:
    name = f"check-{transport}"
    keep(service, name)
    plan = plan_by_name(service, transport, name)
    poses = plan.body["path"]["poses"]
    body = {"map_name": name, "robot": ROBOT, "path": {"poses": poses}}
    fine = ask(service, transport, "paths/validate", body)
    assert fine.status == 200, fine.body
    assert fine.body["valid"] is True
    assert (fine.body["map_version"], fine.body["first_invalid_index"]) == (1, None)
    # A pallet is put down across the path: the path is no longer valid there.
    corners = [[1.4, 0.0], [1.7, 0.0], [1.7, 1.2], [1.4, 1.2]]
    pallet = {"polygon": corners, "value": "occupied"}
    assert ask(service, transport, f"maps/{name}/updates", {"patches": [pallet]}).status == 200
    stale = ask(service, transport, "paths/validate", body)
    assert stale.body["valid"] is False
    assert stale.body["map_version"] == 2
    cpgm_map = cpgm.with_obstacles(
        cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(EMPTY, 0.1), cpgm.Robot.circle(0.2)),
        [cpgm.PolygonPatch(corners)],
    )
    expected = cpgm.validate_path(cpgm_map, poses=[(p["x"], p["y"]) for p in poses])
    assert stale.body["invalid_indices"] == expected.invalid_indices.tolist()
    assert stale.body["first_invalid_index"] == expected.first_invalid
    assert stale.body["max_probability"] == 1.0
