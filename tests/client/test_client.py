"""Every method over both transports, against a real server: the same answer as the raw wire.

Each client result is checked two ways: its ``raw`` against the answer the
service gives the same request sent by hand (timings and cache aside), and its
typed fields against that JSON; layers against the core's own arrays.
"""

from __future__ import annotations

import asyncio
import inspect
from typing import Any

import numpy as np
import pytest
from cpgm_client import (
    AsyncClient,
    Cell,
    Client,
    GoalBlocked,
    InternalError,
    MapHandle,
    MapNotFound,
    OccupancyGrid,
    PlanResult,
    Point,
    Reached,
    ServiceError,
    Task,
    TaskLike,
    Unauthorized,
    ValidationError,
    VersionConflict,
)
from cpgm_client._results import Metrics, Path

import cpgm
from tests.client.conftest import Connect, Service, stable
from tests.support.bodies import small_grid
from tests.support.checks import Json, Transport, assert_error

GRID = small_grid()
RESOLUTION_M = 0.1
RADIUS_M = 0.05
WIRE_MAP: Json = {"grid": GRID, "resolution": RESOLUTION_M}
LAYERS: list[Any] = ["probability", "zone", "distance"]


def grid() -> OccupancyGrid:
    return OccupancyGrid(np.array(GRID), resolution_m=RESOLUTION_M)


def core_layers() -> dict[str, np.ndarray[Any, Any]]:
    occupancy = cpgm.OccupancyMap.from_grid(GRID, RESOLUTION_M)
    cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(RADIUS_M))
    return {
        "probability": cpgm_map.probability,
        "zone": cpgm_map.zone,
        "distance": cpgm_map.distance_m,
    }


def assert_layers(layers: Any) -> None:
    expected = core_layers()
    assert set(layers) == set(expected)
    for name, array in expected.items():
        assert layers[name].dtype == array.dtype, name
        np.testing.assert_array_equal(layers[name], array, err_msg=name)


def assert_path(path: Path, wire: Json) -> None:
    assert path.cells.tolist() == wire["cells"]
    assert path.cells.dtype == np.int64
    expected_poses = [[p["x"], p["y"], p["yaw"]] for p in wire["poses"]]
    np.testing.assert_array_equal(path.poses, expected_poses)
    reached = wire["goal_reached"]
    assert path.reached == Reached(tuple(reached["cell"]), reached["x"], reached["y"])
    assert path.leg_ends == tuple(wire["leg_ends"])
    assert path.partial is wire["partial"]
    assert path.stopped_by == wire["stopped_by"]
    smoothed = [[p["x"], p["y"], p["yaw"]] for p in wire["smoothed"]["poses"]]
    assert path.smoothed is not None
    np.testing.assert_array_equal(path.smoothed, smoothed)


def assert_metrics(metrics: Metrics, wire: Json) -> None:
    for name in ("cost", "length_m", "turns", "nodes", "dangerous_node_ratio", "optimal"):
        assert getattr(metrics, name) == wire[name], name
    assert metrics.zone_counts == wire["zone_counts"]
    assert [leg.nodes for leg in metrics.legs] == [leg["nodes"] for leg in wire["legs"]]


def test_plan_answers_what_the_service_answers(
    server: Service, connect: Connect, transport: Transport
) -> None:
    result = connect(server).plan(
        grid(), Cell(0, 0), Point(0.75, 0.55, yaw=1.0), robot=RADIUS_M, via=[(3, 0)], layers=LAYERS
    )
    raw = server.ask(
        transport,
        "plan",
        {
            "map": WIRE_MAP,
            "robot": {"radius": RADIUS_M},
            "start": {"cell": [0, 0]},
            "goal": {"x": 0.75, "y": 0.55, "yaw": 1.0},
            "via": [{"cell": [3, 0]}],
            "layers": LAYERS,
            "layer_encoding": "base64",
        },
    )
    assert raw.ok, raw.body
    assert stable(result.raw) == stable(raw.body)
    assert result.map_id == raw.body["map_id"] == cpgm.OccupancyMap.from_grid(GRID, 0.1).map_id
    assert result.cpgm_id == raw.body["cpgm_id"]
    assert result.cache.map in ("hit", "miss")
    assert_path(result.path, raw.body["path"])
    assert_metrics(result.metrics, raw.body["metrics"])
    assert_layers(result.layers)


def test_plan_batch_answers_each_task_or_its_error(
    server: Service, connect: Connect, transport: Transport
) -> None:
    tasks: list[TaskLike] = [
        ((0, 0), (5, 7)),
        Task(Cell(5, 0), Point(0.75, 0.05), via=[(0, 4)]),
        ((0, 0), (2, 3)),
    ]
    result = connect(server).plan_batch(grid(), tasks, robot=RADIUS_M, layers=["zone"])
    raw = server.ask(
        transport,
        "plan/batch",
        {
            "map": WIRE_MAP,
            "robot": {"radius": RADIUS_M},
            "layers": ["zone"],
            "tasks": [
                {"start": {"cell": [0, 0]}, "goal": {"cell": [5, 7]}},
                {
                    "start": {"cell": [5, 0]},
                    "goal": {"x": 0.75, "y": 0.05},
                    "via": [{"cell": [0, 4]}],
                },
                {"start": {"cell": [0, 0]}, "goal": {"cell": [2, 3]}},
            ],
        },
    )
    assert raw.ok, raw.body
    assert stable(result.raw) == stable(raw.body)
    assert len(result.results) == 3
    for task, wire in zip(result.results[:2], raw.body["results"][:2], strict=True):
        assert not isinstance(task, Exception)
        assert_path(task.path, wire["path"])
        assert_metrics(task.metrics, wire["metrics"])
    failed = result.results[2]
    assert isinstance(failed, GoalBlocked)
    assert failed.code == raw.body["results"][2]["error"]["code"] == "GOAL_BLOCKED"
    assert failed.message == raw.body["results"][2]["error"]["message"]
    assert failed.details == raw.body["results"][2]["error"]["details"]
    assert failed.status == 422
    np.testing.assert_array_equal(result.layers["zone"], core_layers()["zone"])


def test_upload_map_answers_a_handle_to_plan_on(
    server: Service, connect: Connect, transport: Transport
) -> None:
    client = connect(server)
    planner = {"heuristic": "landmarks", "landmarks": 2}
    handle = client.upload_map(grid(), robot=RADIUS_M, layers=LAYERS, planner=planner)
    raw = server.ask(
        transport,
        "maps",
        {
            "map": WIRE_MAP,
            "robot": {"radius": RADIUS_M},
            "layers": LAYERS,
            "planner": planner,
        },
    )
    assert raw.ok, raw.body
    assert stable(handle.raw) == stable(raw.body)
    assert (handle.map_id, handle.cpgm_id) == (raw.body["map_id"], raw.body["cpgm_id"])
    assert (handle.width, handle.height) == (8, 6)
    assert handle.zone_counts == raw.body["zone_counts"]
    assert handle.landmarks is not None
    assert handle.landmarks["cells"] == raw.body["landmarks"]["cells"]
    assert_layers(handle.layers)

    # The handle stands for the map, the robot and the CPGM parameters.
    on_handle = client.plan(handle, (0, 0), (5, 7), planner=planner)
    assert on_handle.cpgm_id == handle.cpgm_id
    assert on_handle.cache.landmarks == "hit"
    wider = client.plan(handle, (0, 0), (5, 7), robot=0.1)
    assert wider.map_id == handle.map_id
    assert wider.cpgm_id != handle.cpgm_id


def test_map_info_answers_what_the_service_knows(
    server: Service, connect: Connect, transport: Transport
) -> None:
    client = connect(server)
    handle = client.upload_map(grid(), robot=RADIUS_M)
    info = client.map_info(handle)
    raw = server.ask(transport, f"maps/{handle.map_id}")
    assert raw.ok, raw.body
    assert info.raw == raw.body
    assert info == client.map_info(handle.map_id)
    assert (info.map_id, info.width, info.height) == (handle.map_id, 8, 6)
    assert info.resolution_m == RESOLUTION_M
    assert info.origin == Point(0.0, 0.0, 0.0)
    assert info.cell_counts == {"free": 42, "occupied": 6, "unknown": 0}
    assert handle.cpgm_id in info.cpgm_ids

    with pytest.raises(MapNotFound) as raised:
        client.map_info("0" * 64)
    assert raised.value.details == {"map_id": "0" * 64}


def test_list_maps_answers_what_the_service_holds(
    server: Service, connect: Connect, transport: Transport
) -> None:
    client = connect(server)
    handle = client.upload_map(grid(), robot=RADIUS_M)
    listed = client.list_maps()
    raw = server.ask(transport, "maps_list" if transport == "zenoh" else "maps")
    assert raw.ok, raw.body
    assert listed.raw == raw.body
    [entry] = [entry for entry in listed.maps if entry.map_id == handle.map_id]
    assert (entry.width, entry.height, entry.resolution_m) == (8, 6, RESOLUTION_M)
    [summary] = [c for c in entry.cpgms if c.cpgm_id == handle.cpgm_id]
    assert summary.inscribed_radius_m == summary.circumscribed_radius_m == RADIUS_M
    assert summary.mode == "exponential"


@pytest.mark.parametrize(
    ("code", "change"),
    [
        ("START_OUT_OF_BOUNDS", {"start": (9, 9)}),
        ("GOAL_OUT_OF_BOUNDS", {"goal": Point(5.0, 5.0)}),
        ("START_BLOCKED", {"start": (2, 2)}),
        ("GOAL_BLOCKED", {"goal": (2, 4)}),
        ("EXPANSION_LIMIT", {"planner": {"max_expansions": 1}}),
        ("VALIDATION_ERROR", {"planner": {"mu1": 0.5}}),
    ],
)
def test_errors_are_raised_as_the_service_answers_them(
    server: Service, connect: Connect, transport: Transport, code: str, change: dict[str, Any]
) -> None:
    arguments: dict[str, Any] = {"start": (0, 0), "goal": (5, 7), **change}
    with pytest.raises(ServiceError) as raised:
        connect(server).plan(WIRE_MAP, robot=RADIUS_M, **arguments)
    exc = raised.value
    raw_body = {"map": WIRE_MAP, "robot": {"radius": RADIUS_M}}
    for name in ("start", "goal"):
        value = arguments[name]
        raw_body[name] = (
            {"x": value.x, "y": value.y} if isinstance(value, Point) else {"cell": list(value)}
        )
    if "planner" in arguments:
        raw_body["planner"] = arguments["planner"]
    raw = server.ask(transport, "plan", raw_body)
    details = assert_error(raw, code, raw.status)
    assert not isinstance(exc, InternalError)
    assert (exc.code, exc.status, exc.message, exc.details) == (
        code,
        raw.status,
        raw.body["error"]["message"],
        details,
    )


def test_validation_errors_say_where(server: Service, connect: Connect) -> None:
    with pytest.raises(ValidationError) as raised:
        connect(server).plan(WIRE_MAP, (0, 0), (5, 7), robot=RADIUS_M, planner={"mu": 1})
    assert raised.value.status == 422
    assert any(error["loc"][-1] == "mu" for error in raised.value.details["errors"])


def test_the_api_key_is_required_and_checked(server: Service, connect: Connect) -> None:
    for key in (None, "not-the-key"):
        with pytest.raises(Unauthorized) as raised:
            connect(server, api_key=key).plan(WIRE_MAP, (0, 0), (5, 7), robot=0.0)
        assert (raised.value.code, raised.value.status) == ("UNAUTHORIZED", 401)
    assert connect(server).plan(WIRE_MAP, (0, 0), (5, 7), robot=0.0).path.cells.size > 0


def test_the_async_client_answers_as_the_blocking_one(
    server: Service, connect: Connect, transport: Transport
) -> None:
    blocking = connect(server)
    expected_handle = blocking.upload_map(grid(), robot=RADIUS_M)
    expected_plan = blocking.plan(grid(), (0, 0), (5, 7), robot=RADIUS_M)
    expected_batch = blocking.plan_batch(grid(), [((0, 0), (5, 7))], robot=RADIUS_M)

    async def run() -> tuple[MapHandle, PlanResult, Any, Any]:
        async with (
            AsyncClient.http(server.url, api_key=server.api_key)
            if transport == "http"
            else AsyncClient.zenoh(server.endpoint, api_key=server.api_key, retries=10)
        ) as client:
            handle = await client.upload_map(grid(), robot=RADIUS_M)
            planned, batch, info = await asyncio.gather(
                client.plan(handle, (0, 0), (5, 7)),
                client.plan_batch(handle, [((0, 0), (5, 7))]),
                client.map_info(handle),
            )
            return handle, planned, batch, info

    handle, planned, batch, info = asyncio.run(run())
    assert stable(handle.raw) == stable(expected_handle.raw)
    assert stable(planned.raw) == stable(expected_plan.raw)
    assert stable(batch.raw) == stable(expected_batch.raw)
    assert info.map_id == handle.map_id


@pytest.mark.parametrize(
    "name",
    ["plan", "plan_batch", "upload_map", "map_info", "list_maps", "update_map", "validate_path"],
)
def test_both_clients_have_each_method_with_one_signature(name: str) -> None:
    blocking, awaiting = getattr(Client, name), getattr(AsyncClient, name)
    assert blocking.__doc__ == awaiting.__doc__
    assert blocking.__doc__
    assert inspect.iscoroutinefunction(awaiting)
    assert not inspect.iscoroutinefunction(blocking)
    sync_signature, async_signature = inspect.signature(blocking), inspect.signature(awaiting)
    assert sync_signature.parameters == async_signature.parameters
    assert async_signature.return_annotation == (
        f"Coroutine[Any, Any, {sync_signature.return_annotation}]"
    )


def test_a_named_map_is_uploaded_updated_planned_and_validated_by_name(
    server: Service, connect: Connect, transport: Transport
) -> None:
    client = connect(server)
    name = f"client-floor-{transport}"
    handle = client.upload_map(grid(), robot=RADIUS_M, name=name)
    assert (handle.name, handle.version) == (name, 1)
    before = client.plan(name, (0, 0), (5, 7), robot=RADIUS_M)
    assert (before.map_name, before.map_version, before.map_id) == (name, 1, handle.map_id)
    # A pallet where the path passed, as an int8 array (sent as base64).
    wall = {"x": 6, "y": 0, "width": 1, "height": 2, "data": np.full(2, 100, np.int8)}
    update = client.update_map(name, [wall], base_version=1)
    raw = server.ask(transport, f"maps/{name}")
    assert raw.ok, raw.body
    expected = np.array(GRID, np.int8)
    expected[0:2, 6] = 1
    fresh = cpgm.OccupancyMap.from_grid(expected, RESOLUTION_M)
    assert (update.version, update.map_id, update.parent_map_id) == (2, fresh.map_id, handle.map_id)
    assert raw.body["map_id"] == fresh.map_id
    assert update.cpgm_ids == {handle.cpgm_id: raw.body["cpgm_ids"][0]}
    info = client.map_info(name)
    assert (info.name, info.version, info.parent_map_id) == (name, 2, handle.map_id)
    with pytest.raises(VersionConflict) as conflict:
        client.update_map(name, [wall], base_version=1)
    assert conflict.value.latest_version == 2
    # The path planned on version 1 crosses the pallet: no longer valid there.
    validity = client.validate_path(name, robot=RADIUS_M, cells=before.path.cells)
    cpgm_map = cpgm.build_cpgm(fresh, cpgm.Robot.circle(RADIUS_M))
    truth = cpgm.validate_path(cpgm_map, cells=before.path.cells)
    assert validity.valid is truth.valid is False
    assert validity.invalid_indices.tolist() == truth.invalid_indices.tolist()
    assert validity.map_version == 2
    by_poses = client.validate_path(name, robot=RADIUS_M, poses=before.path.poses)
    assert by_poses.invalid_indices.tolist() == truth.invalid_indices.tolist()
    after = client.plan(name, (0, 0), (5, 7), robot=RADIUS_M)
    assert after.map_version == 2
    assert after.path.cells.tolist() == cpgm.plan(cpgm_map, (0, 0), (5, 7)).cells.tolist()
    # A person standing on the path's cell [3, 1], for this plan only.
    person = cpgm.CirclePatch(0.15, 0.35, 0.04)
    around = client.plan(
        name,
        (0, 0),
        (5, 7),
        robot=RADIUS_M,
        obstacles=[{"circle": {"x": 0.15, "y": 0.35, "radius": 0.04}}],
    )
    assert around.map_id == fresh.map_id
    expected_around = cpgm.plan(cpgm.with_obstacles(cpgm_map, [person]), (0, 0), (5, 7))
    assert around.path.cells.tolist() == expected_around.cells.tolist() != after.path.cells.tolist()
    with pytest.raises(MapNotFound):
        client.update_map("no-such-map", [wall])
