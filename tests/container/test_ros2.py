"""The image with ``CPGM_ROS2_ENABLED=true``: a robot of zenoh-ros2-sdk plans through the action.

The container's zenoh peer is where the robot connects; the map comes from the
robot's ``map`` topic and the path equals the container's own HTTP plan.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

from tests.container.podman import API_KEY, Container
from tests.ros2.conftest import WAIT_S, rosbridge_map
from tests.ros2.robot import ActionClient, Robot, robot, robot_messages
from tests.support.net import wait_until

GRID = np.zeros((30, 30), np.int8)
GRID[0:20, 15] = 100
TIMEOUT_S = 30.0


@pytest.fixture(scope="module")
def the_robot(service: Container, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Robot]:
    messages = robot_messages(Path(tmp_path_factory.mktemp("ros2-messages")))
    port = int(service.zenoh_endpoint.rsplit(":", 1)[1])
    with robot(port, messages) as handle:
        yield handle


def test_readyz_says_ros2_serves(service: Container) -> None:
    assert httpx.get(f"{service.base_url}/readyz", timeout=TIMEOUT_S).json()["ros2"] is True


def test_a_goal_from_the_robots_map(service: Container, the_robot: Robot) -> None:
    client = ActionClient(the_robot, "compute_path_to_pose", "ComputePathToPose")
    publisher = the_robot.publisher("/map", "nav_msgs/msg/OccupancyGrid")
    start, goal = the_robot.pose_stamped(0.5, 0.5), the_robot.pose_stamped(2.5, 0.5)
    result = None

    def planned() -> bool:
        nonlocal result
        publisher.publish(**the_robot.occupancy_grid(GRID, 0.1))
        goal_id, accepted = client.send_goal(goal=goal, start=start, planner_id="", use_start=True)
        assert accepted is not None
        result = client.get_result(goal_id)
        return result is not None and result.status == 4  # SUCCEEDED, once the map is in

    wait_until(planned, WAIT_S, "a plan on the robot's map", interval_s=1.0)
    assert result is not None
    body = {
        "map": rosbridge_map(GRID, 0.1),
        "robot": {"radius": 0.1},
        "start": {"x": 0.5, "y": 0.5, "yaw": 0.0},
        "goal": {"x": 2.5, "y": 0.5, "yaw": 0.0},
        "ros_path": {"frame_id": "map"},
    }
    answer = httpx.post(
        f"{service.base_url}/plan", json=body, headers={"X-API-Key": API_KEY}, timeout=TIMEOUT_S
    ).json()
    positions = [p["pose"]["position"] for p in answer["ros_path"]["poses"]]
    ours = [(p.pose.position.x, p.pose.position.y) for p in result.result.path.poses]
    np.testing.assert_allclose(ours, [(p["x"], p["y"]) for p in positions], atol=1e-9)
