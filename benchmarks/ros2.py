"""A Nav2 planner action's round trip over rmw_zenoh, next to the JSON ``cpgm/plan`` query.

A real ``cpgm serve`` (``CPGM_ROS2_ENABLED=true``, 2 workers) holds one map: the
robot's ``map`` topic gave it to the ROS 2 node, and the same grid sent by
``cpgm/maps`` has the same ``map_id``. From one client session connected to the
service's embedded zenoh peer, interleaved call by call:

- the JSON query ``cpgm/plan`` by ``map_id`` (one round trip);
- ``compute_path_to_pose`` as rcl_action calls it: the ``send_goal`` service
  (CDR request with rmw_zenoh's attachment), then ``get_result``, which answers
  when the goal has ended (two round trips; the node also publishes the status
  and ``plan`` topics).

Both plan the same start and goal with the same robot and ``gamma = 1`` (a short
search): what differs is the protocol. The client side of the action is written
here with :mod:`service.ros2` (key expressions, attachment, CDR through rosbags).
"""

from __future__ import annotations

import base64
import contextlib
import functools
import itertools
import json
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import zenoh
from cpgm_client import zenoh_config

from benchmarks.common import (
    Config,
    Contender,
    Section,
    Table,
    fmt_ms,
    fmt_ratio,
    interleave,
    paired_ratio,
    stat,
)
from benchmarks.serving import ServeProcess, wait_until
from service.ros2 import wire
from service.ros2.types import Interfaces, dds_type_name, interfaces

__all__ = ["run"]

RESOLUTION = float(np.float32(0.05))
"""The map message's resolution is a float32: the JSON upload sends the same value."""
ROBOT = {"radius": 0.1}
PLANNER = {"gamma": 1.0}
ACTION = "nav2_msgs/action/ComputePathToPose"


@contextlib.contextmanager
def _serving() -> Iterator[ServeProcess]:
    planners = {"GridBased": {"robot": ROBOT, "planner": PLANNER}}
    env = {"CPGM_ROS2_ENABLED": "true", "CPGM_ROS2_PLANNERS": json.dumps(planners)}
    with tempfile.TemporaryDirectory(prefix="cpgm-bench-ros2-") as logs:
        server = ServeProcess(Path(logs), env=env)
        try:
            server.wait_ready()
            yield server
        finally:
            server.stop()


def _grid(size: int) -> np.ndarray[Any, np.dtype[np.int8]]:
    """An open ``size`` x ``size`` map with a wall across two thirds of it."""
    grid = np.zeros((size, size), dtype=np.int8)
    grid[: 2 * size // 3, size // 2] = 100
    return grid


class _Robot:
    """The client side of rmw_zenoh for one action, on a plain zenoh session."""

    def __init__(self, session: zenoh.Session, types: Interfaces) -> None:
        self.session = session
        self.types = types
        self.parts = types.actions[ACTION]
        self.gid = bytes(range(16))
        self.sequence = itertools.count(1)
        self.goals = itertools.count(1)

    @functools.cache  # noqa: B019 - one robot per run
    def key(self, name: str, type_name: str) -> str:
        return wire.topic_key(0, name, dds_type_name(type_name), self.types.type_hash(type_name))

    def call(self, name: str, type_name: str, request: Any) -> bytes:
        """The CDR reply of one service call (decoding it is the client's business)."""
        attachment = wire.Attachment.now(next(self.sequence), self.gid).encode()
        payload = self.types.encode(request, f"{type_name}_Request")
        replies = list(
            self.session.get(
                self.key(name, type_name), payload=payload, attachment=attachment, timeout=60.0
            )
        )
        assert len(replies) == 1, replies
        assert replies[0].ok is not None, replies[0].err
        raw: bytes = replies[0].ok.payload.to_bytes()
        return raw

    def pose(self, x: float, y: float) -> Any:
        new = self.types.new
        time_ = new("builtin_interfaces/msg/Time", sec=0, nanosec=0)
        return new(
            "geometry_msgs/msg/PoseStamped",
            header=new("std_msgs/msg/Header", stamp=time_, frame_id="map"),
            pose=new(
                "geometry_msgs/msg/Pose",
                position=new("geometry_msgs/msg/Point", x=x, y=y, z=0.0),
                orientation=new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )

    def plan(self, start: tuple[float, float], goal: tuple[float, float]) -> bytes:
        """send_goal, then get_result: the CDR of the goal's result (its status at byte 4)."""
        new = self.types.new
        uuid = new(
            "unique_identifier_msgs/msg/UUID",
            uuid=np.frombuffer(next(self.goals).to_bytes(16, "big"), np.uint8).copy(),
        )
        goal_message = new(
            self.parts.goal,
            goal=self.pose(*goal),
            start=self.pose(*start),
            planner_id="",
            use_start=True,
        )
        accepted = self.call(
            "/compute_path_to_pose/_action/send_goal",
            self.parts.send_goal,
            new(self.parts.send_goal_request, goal_id=uuid, goal=goal_message),
        )
        assert accepted[4] == 1, "the goal was not accepted"  # bool accepted, after the header
        return self.call(
            "/compute_path_to_pose/_action/get_result",
            self.parts.get_result,
            new(self.parts.get_result_request, goal_id=uuid),
        )

    def result(self, start: tuple[float, float], goal: tuple[float, float]) -> Any:
        """The goal's decoded ``GetResult`` response."""
        return self.types.decode(self.plan(start, goal), self.parts.get_result_response)

    def publish_map(self, grid: np.ndarray[Any, np.dtype[np.int8]]) -> None:
        new = self.types.new
        name = "nav_msgs/msg/OccupancyGrid"
        time_ = new("builtin_interfaces/msg/Time", sec=0, nanosec=0)
        message = new(
            name,
            header=new("std_msgs/msg/Header", stamp=time_, frame_id="map"),
            info=new(
                "nav_msgs/msg/MapMetaData",
                map_load_time=time_,
                resolution=RESOLUTION,
                width=grid.shape[1],
                height=grid.shape[0],
                origin=self.pose(0.0, 0.0).pose,
            ),
            data=grid.ravel(),
        )
        attachment = wire.Attachment.now(next(self.sequence), self.gid).encode()
        self.session.put(
            self.key("/map", name), self.types.encode(message, name), attachment=attachment
        )


def _succeeded(robot: _Robot, start: tuple[float, float], goal: tuple[float, float]) -> None:
    status = robot.plan(start, goal)[4]  # int8, after the CDR header
    if status != 4:
        raise RuntimeError(f"the goal ended with status {status}, not SUCCEEDED")


def _json(session: zenoh.Session, key: str, body: dict[str, Any]) -> Any:
    replies = list(session.get(key, payload=json.dumps(body).encode(), timeout=60.0))
    assert len(replies) == 1, replies
    assert replies[0].ok is not None, replies[0].err
    return json.loads(replies[0].ok.payload.to_bytes())


def run(config: Config) -> Section:
    started = time.perf_counter()
    size = 100 if config.quick else 400
    grid = _grid(size)
    far = (size - 0.5) * RESOLUTION
    start, goal = (0.5 * RESOLUTION, 0.5 * RESOLUTION), (far, 0.5 * RESOLUTION)
    section = Section(
        "ros2",
        "ROS 2: a Nav2 action over rmw_zenoh",
        " ".join(__doc__.split("\n\n", 1)[1].split())
        + f" A {size}x{size} map at {RESOLUTION:.2f} m, a path around the wall. Times in ms, "
        f"median [min..max] of {config.repeats} interleaved rounds after {config.warmup} "
        "warm-up; client and server share the machine's cores.",
    )
    with _serving() as server, zenoh.open(zenoh_config(server.endpoint)) as session:
        robot = _Robot(session, interfaces("kilted"))
        upload = {
            "map": {
                "info": {"resolution": RESOLUTION, "width": size, "height": size},
                "data": base64.b64encode(grid.tobytes()).decode(),
            },
            "robot": ROBOT,
        }
        map_id = _json(session, "cpgm/maps", upload)["map_id"]

        def action_planned() -> bool:
            robot.publish_map(grid)
            return int(robot.result(start, goal).status) == 4

        wait_until(action_planned, 60.0, "the node to plan on the robot's map", interval_s=0.5)
        body = {
            "map_id": map_id,
            "robot": ROBOT,
            "planner": PLANNER,
            "start": {"x": start[0], "y": start[1], "yaw": 0.0},
            "goal": {"x": goal[0], "y": goal[1], "yaw": 0.0},
        }
        json_answer = _json(session, "cpgm/plan", body)
        action_answer = robot.result(start, goal)
        same = len(action_answer.result.path.poses) == len(json_answer["path"]["poses"])
        samples = interleave(
            [
                Contender("JSON query cpgm/plan", lambda: _json(session, "cpgm/plan", body)),
                Contender("action send_goal + get_result", lambda: _succeeded(robot, start, goal)),
            ],
            config.repeats,
            config.warmup,
        )
    table = Table("Round trip from a client session", ["call", "ms", "/ JSON query"])
    reference = samples["JSON query cpgm/plan"]
    for name, values in samples.items():
        table.rows.append(
            [name, fmt_ms(stat(values)), fmt_ratio(paired_ratio(values, reference), 2)]
        )
    section.tables.append(table)
    ratio = paired_ratio(samples["action send_goal + get_result"], reference)
    action_ms = stat(samples["action send_goal + get_result"]).median * 1e3
    json_ms = stat(reference).median * 1e3
    section.target(
        "ros2.action-round-trip",
        f"action {action_ms:.2f} ms, JSON query {json_ms:.2f} ms: {fmt_ratio(ratio, 2)}"
        + ("" if same else " (the two paths differ: see the raw samples)"),
        None if config.quick else (ratio.median <= 3.0 and same),
    )
    section.raw = {"seconds": samples, "same_path": same}
    section.seconds = time.perf_counter() - started
    return section
