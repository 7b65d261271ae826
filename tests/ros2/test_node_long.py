"""Goals whose search is long by construction: cancel stops it, a timeout ends it.

Dijkstra (``gamma`` 0: no heuristic) between the far corners of an open
1500 x 1500 map expands every cell on every leg (2.25 M); a goal through 60
corners needs 135 M expansions, seconds of search whatever the machine. The
timeout is 1 ms a leg (``planner.timeout_ms`` bounds each leg's search): no
machine expands 2.25 M cells in a millisecond.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from service.ros2.node import ABORTED, CANCELED, EXECUTING
from service.settings import Ros2Settings
from tests.ros2.conftest import WAIT_S, Stack, publish_map, ros_stack
from tests.ros2.robot import ActionClient

pytestmark = pytest.mark.slow

SIZE = 1500
RESOLUTION = 0.05
LEGS = 60
DIJKSTRA = {"robot": {"radius": 0.05}, "planner": {"gamma": 0.0, "smooth": False}}
PLANNERS = {
    "Dijkstra": DIJKSTRA,
    "Hurried": {**DIJKSTRA, "planner": {**DIJKSTRA["planner"], "timeout_ms": 1.0}},
}


@pytest.fixture(scope="module")
def stack(messages: Path) -> Iterator[Stack]:
    settings = Ros2Settings(enabled=True, planners=PLANNERS)
    with ros_stack(messages, settings, max_via_points=64) as the_stack:
        publish_map(the_stack, np.zeros((SIZE, SIZE), np.int8), RESOLUTION)
        yield the_stack


@pytest.fixture(scope="module")
def through(stack: Stack) -> ActionClient:
    return ActionClient(
        stack.robot, "compute_path_through_poses", "ComputePathThroughPoses", timeout_s=120.0
    )


def corners(stack: Stack) -> Any:
    """A ``nav_msgs/Goals`` bouncing between the map's far corners, LEGS legs from (0, 0)."""
    far = (SIZE - 0.5) * RESOLUTION
    near = 0.5 * RESOLUTION
    points = [(far, far) if leg % 2 == 0 else (near, near) for leg in range(LEGS)]
    return stack.robot.types("nav_msgs/msg/Goals")(
        header=stack.robot.header(), goals=[stack.robot.pose_stamped(x, y) for x, y in points]
    )


def send(stack: Stack, client: ActionClient, planner_id: str) -> Any:
    start = stack.robot.pose_stamped(0.5 * RESOLUTION, 0.5 * RESOLUTION)
    goal_id, accepted = client.send_goal(
        goals=corners(stack), start=start, planner_id=planner_id, use_start=True
    )
    assert accepted is not None
    assert accepted.accepted
    return goal_id


def test_cancel_stops_the_search(stack: Stack, through: ActionClient) -> None:
    executing = threading.Event()

    def on_status(message: Any) -> None:
        if any(status.status == EXECUTING for status in message.status_list):
            executing.set()

    stack.robot.subscriber(
        "/compute_path_through_poses/_action/status", "action_msgs/msg/GoalStatusArray", on_status
    )
    goal_id = send(stack, through, "Dijkstra")
    assert executing.wait(WAIT_S), "the goal never reported EXECUTING on the status topic"
    response = through.cancel_goal(goal_id)
    assert response.return_code == 0  # ERROR_NONE
    assert [bytes(g.goal_id.uuid) for g in response.goals_canceling] == [bytes(goal_id.uuid)]
    result = through.get_result(goal_id)
    assert result is not None, "the canceled goal never ended"
    assert result.status == CANCELED
    assert "canceled" in result.result.error_msg
    assert list(result.result.path.poses) == []
    # canceling it again: it has ended
    assert through.cancel_goal(goal_id).return_code == 3  # ERROR_GOAL_TERMINATED


def test_a_search_over_its_timeout_is_nav2s_timeout(stack: Stack, through: ActionClient) -> None:
    goal_id = send(stack, through, "Hurried")
    result = through.get_result(goal_id)
    assert result is not None
    assert result.status == ABORTED
    assert result.result.error_code == 307, result.result.error_msg  # TIMEOUT
