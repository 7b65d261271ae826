"""The node against an independent rmw_zenoh: ROBOTIS's zenoh-ros2-sdk plays the robot.

Its publisher sends the map and map updates, its service clients call the
actions' send_goal / get_result / cancel_goal and is_path_valid, its subscriber
receives ``plan``, its discovery lists what the node declared. Paths are
compared with the HTTP API's for the same map and goal.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import zenoh
import zenoh.ext
from zenoh_ros2_sdk import get_service_names_and_types, get_topic_names_and_types

from service.ros2 import wire
from service.ros2.node import ABORTED, SUCCEEDED
from service.ros2.types import dds_type_name
from service.settings import Ros2Settings
from tests.ros2.conftest import WAIT_S, Stack, publish_map, ros_stack, rosbridge_map
from tests.ros2.robot import UPSTREAM_HASHES, ActionClient
from tests.support.net import wait_until

RESOLUTION = 0.1
ROBOT = {"radius": 0.1}
PLANNERS = {
    "GridBased": {"robot": ROBOT},
    "Straight": {"robot": ROBOT, "planner": {"smooth": False}},
}


def walled_map() -> npt.NDArray[np.int8]:
    """40 rows x 60 columns (6 m x 4 m): a wall at x = 3 m from y = 0 to y = 3 m."""
    grid = np.zeros((40, 60), dtype=np.int8)
    grid[0:30, 30] = 100
    return grid


@pytest.fixture(scope="module")
def stack(messages: Path) -> Iterator[Stack]:
    with ros_stack(messages, Ros2Settings(enabled=True, planners=PLANNERS)) as the_stack:
        publish_map(the_stack, walled_map(), RESOLUTION)
        yield the_stack


@pytest.fixture(scope="module")
def to_pose(stack: Stack) -> ActionClient:
    return ActionClient(stack.robot, "compute_path_to_pose", "ComputePathToPose")


Point = tuple[float, float]


def http_path(
    stack: Stack,
    grid: npt.ArrayLike,
    start: Point,
    goal: Point,
    via: list[Point] | None = None,
    **extra: Any,
) -> list[tuple[float, ...]]:
    """The poses (x, y, qz, qw) of the HTTP API's plan for the same map and goal."""
    body = {
        "map": rosbridge_map(grid, RESOLUTION),
        "robot": ROBOT,
        "start": {"x": start[0], "y": start[1], "yaw": 0.0},
        "goal": {"x": goal[0], "y": goal[1], "yaw": 0.0},
        "via": [{"x": x, "y": y, "yaw": 0.0} for x, y in via or []],
        "ros_path": {"frame_id": "map"},
        **extra,
    }
    response = stack.service.client.post("/plan", json=body)
    assert response.status_code == 200, response.text
    return [_pose(p) for p in response.json()["ros_path"]["poses"]]


def _pose(stamped: Any) -> tuple[float, ...]:
    if isinstance(stamped, dict):
        pose = stamped["pose"]
        position, orientation = pose["position"], pose["orientation"]
        return (position["x"], position["y"], orientation["z"], orientation["w"])
    pose = stamped.pose
    return (pose.position.x, pose.position.y, pose.orientation.z, pose.orientation.w)


def plan(client: ActionClient, robot: Any, start: tuple[float, float], goal: tuple[float, float],
         planner_id: str = "", use_start: bool = True, frame_id: str = "map") -> Any:  # fmt: skip
    goal_id, accepted = client.send_goal(
        goal=robot.pose_stamped(*goal, frame_id=frame_id),
        start=robot.pose_stamped(*start),
        planner_id=planner_id,
        use_start=use_start,
    )
    assert accepted is not None
    assert accepted.accepted
    result = client.get_result(goal_id)
    assert result is not None, "get_result timed out"
    return result


# --------------------------------------------------------------------- discovery
def test_discovery_lists_the_node_its_services_and_topics(stack: Stack) -> None:
    port = stack.robot.port
    services = dict(get_service_names_and_types(router_port=port, timeout=2.0))
    for action, short in (
        ("compute_path_to_pose", "ComputePathToPose"),
        ("compute_path_through_poses", "ComputePathThroughPoses"),
    ):
        prefix = f"/{action}/_action"
        assert services[f"{prefix}/send_goal"] == [f"nav2_msgs/action/{short}_SendGoal"]
        assert services[f"{prefix}/get_result"] == [f"nav2_msgs/action/{short}_GetResult"]
        assert services[f"{prefix}/cancel_goal"] == ["action_msgs/srv/CancelGoal"]
    assert services["/is_path_valid"] == ["nav2_msgs/srv/IsPathValid"]
    topics = dict(get_topic_names_and_types(router_port=port, timeout=2.0))
    assert topics["/plan"] == ["nav_msgs/msg/Path"]
    assert topics["/map"] == ["nav_msgs/msg/OccupancyGrid"]
    assert topics["/map_updates"] == ["map_msgs/msg/OccupancyGridUpdate"]
    assert topics["/amcl_pose"] == ["geometry_msgs/msg/PoseWithCovarianceStamped"]
    assert topics["/compute_path_to_pose/_action/status"] == ["action_msgs/msg/GoalStatusArray"]
    assert topics["/compute_path_to_pose/_action/feedback"] == [
        "nav2_msgs/action/ComputePathToPose_FeedbackMessage"
    ]
    nodes = [
        str(reply.ok.key_expr)
        for reply in stack.robot.session.liveliness().get("@ros2_lv/0/*/*/*/NN/**", timeout=2.0)
        if reply.ok is not None
    ]
    zid = str(stack.session.zid())
    assert f"@ros2_lv/0/{zid}/0/0/NN/%/%/cpgm_planner" in nodes


def test_the_tokens_carry_upstreams_hashes_and_rcl_actions_qos(stack: Stack) -> None:
    tokens = [
        str(reply.ok.key_expr)
        for reply in stack.robot.session.liveliness().get(
            f"@ros2_lv/0/{stack.session.zid()}/**", timeout=2.0
        )
        if reply.ok is not None
    ]
    status = [t for t in tokens if "/MP/" in t and "%compute_path_to_pose%_action%status/" in t]
    assert len(status) == 1
    assert status[0].endswith("/:1:,1:,:,:,,")  # transient local, depth 1
    send = [t for t in tokens if "%compute_path_to_pose%_action%send_goal/" in t]
    assert len(send) == 1
    assert send[0].endswith(
        f"/SS/%/%/cpgm_planner/%compute_path_to_pose%_action%send_goal/"
        f"nav2_msgs::action::dds_::ComputePathToPose_SendGoal_/"
        f"{UPSTREAM_HASHES['nav2_msgs/action/ComputePathToPose_SendGoal']}/::,10:,:,:,,"
    )
    maps = [t for t in tokens if "/MS/" in t and "/%map/" in t]
    assert maps == [
        f"@ros2_lv/0/{stack.session.zid()}/0/{maps[0].split('/')[4]}/MS/%/%/cpgm_planner/%map/"
        f"nav_msgs::msg::dds_::OccupancyGrid_/{UPSTREAM_HASHES['nav_msgs/msg/OccupancyGrid']}/"
        ":1:,1:,:,:,,"
    ]


# ------------------------------------------------------------------------ goals
def test_a_goal_plans_the_path_the_http_api_plans(stack: Stack, to_pose: ActionClient) -> None:
    result = plan(to_pose, stack.robot, (1.0, 1.0), (5.0, 1.0))
    assert result.status == SUCCEEDED
    assert (result.result.error_code, result.result.error_msg) == (0, "")
    assert result.result.path.header.frame_id == "map"
    ours = [_pose(p) for p in result.result.path.poses]
    expected = http_path(stack, walled_map(), (1.0, 1.0), (5.0, 1.0))
    assert len(ours) == len(expected) > 2
    np.testing.assert_allclose(ours, expected, atol=1e-9)
    # around the wall's top end (y = 3 m)
    assert max(y for _, y, _, _ in ours) > 3.0


def test_a_named_planner_uses_its_parameters(stack: Stack, to_pose: ActionClient) -> None:
    result = plan(to_pose, stack.robot, (1.0, 1.0), (5.0, 1.0), planner_id="Straight")
    assert result.status == SUCCEEDED
    expected = http_path(stack, walled_map(), (1.0, 1.0), (5.0, 1.0), planner={"smooth": False})
    np.testing.assert_allclose([_pose(p) for p in result.result.path.poses], expected, atol=1e-9)


def test_the_plan_is_published_on_plan(stack: Stack, to_pose: ActionClient) -> None:
    received: list[Any] = []
    arrived = threading.Event()

    def on_path(message: Any) -> None:
        received.append(message)
        arrived.set()

    stack.robot.subscriber("/plan", "nav_msgs/msg/Path", on_path)
    for _ in range(10):  # a fresh subscription may miss the first
        result = plan(to_pose, stack.robot, (1.0, 3.5), (5.0, 3.5))
        if arrived.wait(2.0):
            break
    assert received, "no path arrived on plan"
    published = [_pose(p) for p in received[-1].poses]
    np.testing.assert_allclose(published, [_pose(p) for p in result.result.path.poses])


def test_through_poses_plans_via_the_poses(stack: Stack, messages: Path) -> None:
    client = ActionClient(stack.robot, "compute_path_through_poses", "ComputePathThroughPoses")
    goals = stack.robot.types("nav_msgs/msg/Goals")(
        header=stack.robot.header(),
        goals=[stack.robot.pose_stamped(2.0, 3.5), stack.robot.pose_stamped(5.0, 1.0)],
    )
    goal_id, accepted = client.send_goal(
        goals=goals, start=stack.robot.pose_stamped(1.0, 1.0), planner_id="", use_start=True
    )
    assert accepted.accepted
    result = client.get_result(goal_id)
    assert result.status == SUCCEEDED
    expected = http_path(stack, walled_map(), (1.0, 1.0), (5.0, 1.0), via=[(2.0, 3.5)])
    np.testing.assert_allclose([_pose(p) for p in result.result.path.poses], expected, atol=1e-9)
    empty = stack.robot.types("nav_msgs/msg/Goals")(header=stack.robot.header(), goals=[])
    goal_id, _ = client.send_goal(
        goals=empty, start=stack.robot.pose_stamped(1.0, 1.0), planner_id="", use_start=True
    )
    result = client.get_result(goal_id)
    assert (result.status, result.result.error_code) == (ABORTED, 309)  # NO_VIAPOINTS_GIVEN


@pytest.mark.parametrize(
    ("start", "goal", "options", "code"),
    [
        ((1.0, 1.0), (3.05, 1.0), {}, 206),  # GOAL_OCCUPIED: on the wall
        ((3.05, 1.5), (5.0, 1.0), {}, 205),  # START_OCCUPIED
        ((-1.0, 1.0), (5.0, 1.0), {}, 203),  # START_OUTSIDE_MAP
        ((1.0, 1.0), (9.0, 1.0), {}, 204),  # GOAL_OUTSIDE_MAP
        ((1.0, 1.0), (5.0, 1.0), {"planner_id": "Nope"}, 201),  # INVALID_PLANNER
        ((1.0, 1.0), (5.0, 1.0), {"frame_id": "odom"}, 202),  # TF_ERROR: no transforms here
    ],
)
def test_failures_are_nav2_error_codes(
    stack: Stack,
    to_pose: ActionClient,
    start: tuple[float, float],
    goal: tuple[float, float],
    options: dict[str, Any],
    code: int,
) -> None:
    result = plan(to_pose, stack.robot, start, goal, **options)
    assert result.status == ABORTED
    assert result.result.error_code == code, result.result.error_msg
    assert result.result.error_msg
    assert list(result.result.path.poses) == []


def test_use_start_false_plans_from_the_pose_topic(stack: Stack, to_pose: ActionClient) -> None:
    robot = stack.robot
    if stack.node._pose is None:
        result = plan(to_pose, robot, (0.0, 0.0), (5.0, 1.0), use_start=False)
        assert (result.status, result.result.error_code) == (ABORTED, 202)
        assert "amcl_pose" in result.result.error_msg
    publisher = robot.publisher("/amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped")
    covariance = robot.types("geometry_msgs/msg/PoseWithCovariance")(
        pose=robot.pose(1.0, 3.5), covariance=np.zeros(36)
    )
    wait_until(
        lambda: (
            publisher.publish(header=robot.header(), pose=covariance)
            or stack.node._pose is not None
        ),
        WAIT_S,
        "the pose on amcl_pose",
        interval_s=0.2,
    )
    result = plan(to_pose, robot, (0.0, 0.0), (5.0, 3.5), use_start=False)
    assert result.status == SUCCEEDED
    expected = http_path(stack, walled_map(), (1.0, 3.5), (5.0, 3.5))
    np.testing.assert_allclose([_pose(p) for p in result.result.path.poses], expected, atol=1e-9)


def test_malformed_cdr_is_an_error_reply_and_the_node_goes_on(
    stack: Stack, to_pose: ActionClient
) -> None:
    key = to_pose.send.keyexpr
    attachment = wire.Attachment(1, 0, bytes(16)).encode()
    for payload, attach in (
        (b"\x00\x01\x00\x00\xff\xff", attachment),  # truncated
        (b"not cdr at all", attachment),
        (b"\x00\x01\x00\x00" + bytes(64), None),  # no attachment
    ):
        replies = list(stack.robot.session.get(key, payload=payload, attachment=attach, timeout=10))
        assert len(replies) == 1
        assert replies[0].err is not None
        assert replies[0].err.payload.to_bytes()
    assert plan(to_pose, stack.robot, (1.0, 1.0), (5.0, 1.0)).status == SUCCEEDED


def test_cancel_of_an_unknown_goal(stack: Stack, to_pose: ActionClient) -> None:
    assert to_pose.cancel.type_hash == UPSTREAM_HASHES["action_msgs/srv/CancelGoal"]
    response = to_pose.cancel_goal(to_pose.goal_id())
    assert response.return_code == 2  # ERROR_UNKNOWN_GOAL_ID
    assert list(response.goals_canceling) == []


def test_get_result_of_an_unknown_goal_is_status_unknown(to_pose: ActionClient) -> None:
    response = to_pose.get_result(to_pose.goal_id())
    assert response.status == 0


# -------------------------------------------------------------- is_path_valid
def test_is_path_valid_marks_the_poses_on_the_wall(stack: Stack) -> None:
    client = stack.robot.client("/is_path_valid", "nav2_msgs/srv/IsPathValid", timeout=10.0)
    assert client.type_hash == UPSTREAM_HASHES["nav2_msgs/srv/IsPathValid"]  # the SDK's own hash
    robot = stack.robot
    through = robot.types("nav_msgs/msg/Path")(
        header=robot.header(),
        poses=[robot.pose_stamped(x, 1.0) for x in (2.0, 2.7, 3.05, 3.5, 7.0)],
    )
    response = client.call(path=through, max_cost=254, consider_unknown_as_obstacle=False)
    assert response is not None
    assert not response.is_valid
    assert list(response.invalid_pose_indices) == [2, 4]  # on the wall; off the map
    around = robot.types("nav_msgs/msg/Path")(
        header=robot.header(), poses=[robot.pose_stamped(x, 3.5) for x in (1.0, 3.0, 5.0)]
    )
    response = client.call(path=around, max_cost=254, consider_unknown_as_obstacle=False)
    assert response.is_valid
    assert list(response.invalid_pose_indices) == []


# ------------------------------------------------------------------- map_updates
def test_map_updates_change_the_plan(stack: Stack, to_pose: ActionClient) -> None:
    before = plan(to_pose, stack.robot, (1.0, 1.0), (5.0, 1.0))
    # close the gap above the wall: x = 3 m, y from 3 m to the top
    grid = walled_map()
    grid[30:40, 30] = 100
    grid[35:40, 30] = 0  # ... but for a last opening at the top
    publisher = stack.robot.publisher("/map_updates", "map_msgs/msg/OccupancyGridUpdate")
    version = stack.node.map_version
    named = stack.service.client.get("/maps/map").json()
    wait_until(
        lambda: publisher.publish(
            header=stack.robot.header(), x=30, y=30, width=1, height=10,
            data=grid[30:40, 30:31].ravel(),
        ) or stack.node.map_version != version,
        WAIT_S, "the map update", interval_s=0.5,
    )  # fmt: skip
    after = plan(to_pose, stack.robot, (1.0, 1.0), (5.0, 1.0))
    assert after.status == SUCCEEDED
    ours = [_pose(p) for p in after.result.path.poses]
    np.testing.assert_allclose(ours, http_path(stack, grid, (1.0, 1.0), (5.0, 1.0)), atol=1e-9)
    assert len(ours) != len(before.result.path.poses)
    assert max(y for _, y, _, _ in ours) > 3.5
    # the named map's next version, the update applied exactly: the map_id of that grid
    updated = stack.service.client.get("/maps/map").json()
    assert updated["version"] > named["version"]  # (the update may have been sent twice)
    fresh = stack.service.client.post(
        "/maps", json={"map": rosbridge_map(grid, RESOLUTION), "robot": ROBOT}
    ).json()
    assert updated["map_id"] == fresh["map_id"] != named["map_id"]


# ------------------------------------------------------------------ map sources
def test_a_map_published_before_the_node_started_arrives(messages: Path) -> None:
    with ros_stack(messages, start=False) as late:
        robot = late.robot
        # rmw_zenoh's map_server publisher: transient local, reliable, depth 1
        # (rmw_publisher_data.cpp: an advanced publisher with a cache and publisher detection).
        name = "nav_msgs/msg/OccupancyGrid"
        key = wire.topic_key(0, "/map", dds_type_name(name), UPSTREAM_HASHES[name])
        publisher = zenoh.ext.declare_advanced_publisher(
            robot.session,
            key,
            cache=zenoh.ext.CacheConfig(max_samples=1),
            sample_miss_detection=zenoh.ext.MissDetectionConfig(
                heartbeat=None, sporadic_heartbeat=1.0
            ),
            publisher_detection=True,
        )
        grid = walled_map()
        sdk_class = robot.types(name)
        payload = bytes(
            robot.sdk.store.serialize_cdr(sdk_class(**robot.occupancy_grid(grid, 0.1)), name)
        )
        publisher.put(payload, attachment=wire.Attachment(1, 0, bytes(16)).encode())
        assert late.node.map_version == 0
        late.node.start()
        wait_until(lambda: late.node.map_version == 1, WAIT_S, "the latched map")
        client = ActionClient(robot, "compute_path_to_pose", "ComputePathToPose")
        assert plan(client, robot, (1.0, 1.0), (5.0, 1.0)).status == SUCCEEDED


def test_a_map_over_max_cells_is_refused_with_a_reason(messages: Path) -> None:
    with ros_stack(messages, max_cells=2000) as small:
        publisher = small.robot.publisher("/map", "nav_msgs/msg/OccupancyGrid")
        wait_until(
            lambda: (
                publisher.publish(**small.robot.occupancy_grid(walled_map(), 0.1))
                or "CPGM_MAX_CELLS" in small.node._map_problem
            ),
            WAIT_S,
            "the map to be refused",
            interval_s=0.5,
        )
        client = ActionClient(small.robot, "compute_path_to_pose", "ComputePathToPose")
        result = plan(client, small.robot, (1.0, 1.0), (5.0, 1.0))
        assert (result.status, result.result.error_code) == (ABORTED, 200)
        assert "60 x 40 = 2400 cells, over CPGM_MAX_CELLS (2000)" in result.result.error_msg


@pytest.mark.parametrize(
    ("planners", "says"),
    [
        ({}, "is empty"),
        ({"X": {"cpgm": {}}}, "robot (required)"),
        ({"X": {"robot": {"radius": 0.1}, "colour": "red"}}, "takes robot"),
        ({"X": {"robot": {"radius": -1.0}}}, "is not valid"),
    ],
)
def test_bad_planner_settings_fail_at_start(
    stack: Stack, planners: dict[str, Any], says: str
) -> None:
    from service.ros2.node import Ros2Node

    runtime = stack.service.runtime
    with pytest.raises(ValueError, match=re.escape(says)):
        Ros2Node(stack.session, runtime.admission, Ros2Settings(planners=planners))


def test_every_map_is_taken_with_info_logging_on(
    messages: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """`cpgm serve` logs at INFO: the map thread logs each map it takes and goes on."""
    caplog.set_level(logging.INFO, logger="cpgm.ros2")
    with ros_stack(messages) as stack:
        grid = walled_map()
        publish_map(stack, grid, 0.1)
        grid[0, 0] = 100
        publish_map(stack, grid, 0.1)  # the thread is still there to take it
    taken = [r for r in caplog.records if r.getMessage() == "ros2: map taken"]
    assert len(taken) >= 2
    assert all(getattr(r, "map_name", None) == "map" for r in taken)
