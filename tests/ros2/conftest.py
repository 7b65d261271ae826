"""A service, the ROS 2 node on a zenoh session of its own, and the SDK robot connected to it.

Phase 1: the node is not yet a transport of the runtime, so the test opens the
session it runs on (a peer listening on a free loopback port) and hands it the
running service's :class:`PlanningService` and worker pool.
"""

from __future__ import annotations

import base64
import contextlib
import json
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import zenoh

from service.ros2.node import Ros2Node
from service.settings import Ros2Settings
from tests.ros2.robot import Robot, robot, robot_messages
from tests.support.app import ServiceHandle, running_service
from tests.support.net import free_port, wait_until
from tests.support.settings import make_settings

WAIT_S = 30.0
"""Bound on waiting for discovery or a map to be taken."""


@pytest.fixture(scope="session")
def messages(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return robot_messages(tmp_path_factory.mktemp("ros2-messages"))


def node_config(port: int) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("connect/endpoints", "[]")
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


@dataclass
class Stack:
    service: ServiceHandle
    session: zenoh.Session
    node: Ros2Node
    robot: Robot
    map_publisher: Any = None


@contextlib.contextmanager
def ros_stack(
    messages: Path, ros2: Ros2Settings | None = None, *, start: bool = True, **settings: Any
) -> Iterator[Stack]:
    """The three, the node started unless ``start`` is false (then the test starts it)."""
    port = free_port()
    ros2 = ros2 or Ros2Settings(enabled=True)
    with (
        running_service(make_settings(zenoh_enabled=False, **settings)) as service,
        zenoh.open(node_config(port)) as session,
    ):
        node = Ros2Node(session, service.runtime.admission, ros2)
        try:
            if start:
                node.start()
            with robot(port, messages) as the_robot:
                yield Stack(service, session, node, the_robot)
        finally:
            node.close()


def publish_map(stack: Stack, grid: npt.ArrayLike, resolution: float) -> None:
    """Publish ``grid`` on ``map`` until the node has taken it (a new subscription can miss one)."""
    if stack.map_publisher is None:
        stack.map_publisher = stack.robot.publisher("/map", "nav_msgs/msg/OccupancyGrid")
    publisher = stack.map_publisher
    before = stack.node.map_version
    deadline = time.monotonic() + WAIT_S
    while stack.node.map_version == before:
        assert time.monotonic() < deadline, "the node never took the map"
        publisher.publish(**stack.robot.occupancy_grid(grid, resolution))
        with contextlib.suppress(AssertionError):
            wait_until(lambda: stack.node.map_version != before, 1.0, "the map")


def rosbridge_map(grid: npt.ArrayLike, resolution: float) -> dict[str, Any]:
    """The same map as the HTTP API takes it (``nav_msgs/OccupancyGrid`` in rosbridge JSON).

    The message's resolution is a float32: the same value here.
    """
    cells = np.asarray(grid, dtype=np.int8)
    return {
        "info": {
            "resolution": float(np.float32(resolution)),
            "width": int(cells.shape[1]),
            "height": int(cells.shape[0]),
            "origin": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}},
        },
        "data": base64.b64encode(cells.tobytes()).decode(),
    }
