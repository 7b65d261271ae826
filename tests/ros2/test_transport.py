"""``CPGM_ROS2_ENABLED=true``: the node is a transport on the service's own zenoh session.

The robot connects to the service's embedded zenoh peer, where its JSON
queryables are too; ``/readyz`` reports the transport; the action's path is the
HTTP API's.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from service.ros2.node import SUCCEEDED
from service.ros2.transport import Ros2Transport
from service.runtime import ServiceRuntime
from tests.ros2.conftest import WAIT_S, rosbridge_map
from tests.ros2.robot import ActionClient, Robot, robot
from tests.support.app import ServiceHandle, running_service
from tests.support.net import wait_until
from tests.support.settings import make_settings

GRID = np.zeros((30, 30), np.int8)
GRID[0:20, 15] = 100


@pytest.fixture(scope="module")
def service(messages: Path) -> Iterator[tuple[ServiceHandle, Robot]]:
    settings = make_settings(
        ros2_enabled=True, ros2_planners={"GridBased": {"robot": {"radius": 0.1}}}
    )
    with running_service(settings) as handle:
        port = int(settings.zenoh.listen[0].rsplit(":", 1)[1])
        with robot(port, messages) as the_robot:
            yield handle, the_robot


def node_of(runtime: ServiceRuntime) -> Ros2Transport:
    transport = runtime.transport("ros2")
    assert isinstance(transport, Ros2Transport)
    return transport


def test_readyz_reports_the_ros2_transport(service: tuple[ServiceHandle, Robot]) -> None:
    handle, _ = service
    ready = handle.client.get("/readyz").json()
    assert (ready["status"], ready["zenoh"], ready["ros2"]) == ("ready", True, True)


def test_a_goal_over_the_services_own_session(service: tuple[ServiceHandle, Robot]) -> None:
    handle, the_robot = service
    node = node_of(handle.runtime).node
    assert node is not None
    publisher = the_robot.publisher("/map", "nav_msgs/msg/OccupancyGrid")
    wait_until(
        lambda: publisher.publish(**the_robot.occupancy_grid(GRID, 0.1)) or node.map_version > 0,
        WAIT_S,
        "the map",
        interval_s=0.5,
    )
    client = ActionClient(the_robot, "compute_path_to_pose", "ComputePathToPose")
    goal_id, accepted = client.send_goal(
        goal=the_robot.pose_stamped(2.5, 0.5),
        start=the_robot.pose_stamped(0.5, 0.5),
        planner_id="",
        use_start=True,
    )
    assert accepted.accepted
    result = client.get_result(goal_id)
    assert result.status == SUCCEEDED
    body = {
        "map": rosbridge_map(GRID, 0.1),
        "robot": {"radius": 0.1},
        "start": {"x": 0.5, "y": 0.5, "yaw": 0.0},
        "goal": {"x": 2.5, "y": 0.5, "yaw": 0.0},
        "ros_path": {"frame_id": "map"},
    }
    answer = handle.client.post("/plan", json=body).json()
    expected = [
        (p["pose"]["position"]["x"], p["pose"]["position"]["y"])
        for p in answer["ros_path"]["poses"]
    ]
    ours = [(p.pose.position.x, p.pose.position.y) for p in result.result.path.poses]
    np.testing.assert_allclose(ours, expected, atol=1e-9)
    requests = handle.metric("cpgm_requests_total", transport="ros2", route="plan", code="OK")
    assert requests >= 1


def test_ros2_without_zenoh_fails_at_start() -> None:
    settings = make_settings(zenoh_enabled=False, ros2_enabled=True)
    with pytest.raises(ValueError, match="CPGM_ZENOH_ENABLED"):
        ServiceRuntime(settings)


def test_a_bad_planner_setting_fails_at_open() -> None:
    settings = make_settings(ros2_enabled=True, ros2_planners={"X": {"robot": {"radius": -1}}})
    runtime = ServiceRuntime(settings)
    try:
        with pytest.raises(ValueError, match="CPGM_ROS2_PLANNERS"):
            node_of(runtime).open()
    finally:
        runtime.close()
