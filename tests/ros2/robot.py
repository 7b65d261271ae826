"""The robot of the ROS 2 tests: ROBOTIS's zenoh-ros2-sdk, an rmw_zenoh of its own.

The SDK's message registry would clone the interface repositories from git; here
it reads a directory made once per test session: the standard messages written
out from rosbags' Kilted store, and the definitions the service ships in
``service/ros2/interfaces/kilted``. The SDK computes the type hashes of topics
and plain services itself (its own REP-2016 code). For an action's services it
would hash the wrong names (it assumes ``pkg/srv/...``), so those hashes are
passed in: :data:`UPSTREAM_HASHES`, the ones rosidl generated upstream.
"""

from __future__ import annotations

import contextlib
import itertools
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import zenoh
from rosbags.typesys import Stores, get_typestore
from zenoh_ros2_sdk import ROS2Publisher, ROS2ServiceClient, ROS2Subscriber
from zenoh_ros2_sdk import message_registry as sdk_registry
from zenoh_ros2_sdk.session import ZenohSession

from service.ros2.types import INTERFACES_DIR

__all__ = ["UPSTREAM_HASHES", "ActionClient", "Robot", "robot", "robot_messages"]

UPSTREAM_HASHES = {
    # thomasankara/hive_ws2 @ a983b6c8e23eae4b246b0cc093a2077cdaa8acec,
    # build/nav2_msgs/rosidl_generator_c/nav2_msgs/action/detail/compute_path_to_pose__description.c
    "nav2_msgs/action/ComputePathToPose": (
        "RIHS01_b11d50c914791956069419b8f4ad441e3c66fcfbd9461f8e87110b77dc6febe9"
    ),
    "nav2_msgs/action/ComputePathToPose_SendGoal": (
        "RIHS01_e800806a220935f225495784663dfdd78b509335309a5127ed1112f6ce6b9dbc"
    ),
    "nav2_msgs/action/ComputePathToPose_GetResult": (
        "RIHS01_386ab12c2f62a441596ef1140b3beca654a957eaac87e769c10de01b0e28208f"
    ),
    "nav2_msgs/action/ComputePathToPose_FeedbackMessage": (
        "RIHS01_a086c8f040554ab5883b433bded128a1d1a732d21ca57596b7fdbe7ad2d0b64a"
    ),
    # thomasankara/hive_ws2 @ bb4ae947b7c2b6b0fa86dbb7a934f95b4ef751d8,
    # the same directory, compute_path_through_poses__description.c
    "nav2_msgs/action/ComputePathThroughPoses": (
        "RIHS01_938bb3fbebc5dc9fde6be247d2700763eedccfd0f49d3f21fafee418ec9213e9"
    ),
    "nav2_msgs/action/ComputePathThroughPoses_SendGoal": (
        "RIHS01_3f2cf643185466c2bb1b22002d55d2607c4312ac3d23d6206ee430ba5a35ecec"
    ),
    "nav2_msgs/action/ComputePathThroughPoses_GetResult": (
        "RIHS01_86b86db67d57ff222084ff1ac42e5357fdf8597973b36000e15e01ad43a9fdf7"
    ),
    # thomasankara/hive_ws2 @ a983b6c8..., .../nav2_msgs/srv/detail/is_path_valid__description.c
    "nav2_msgs/srv/IsPathValid": (
        "RIHS01_2401d5bf42a039352d891bd166423067a5a3860e33b01e278855b98b346b544b"
    ),
    # hpmicro/hpm_sdk @ a52d08d1e9d28026c61f497eceb81f53a6786c35, middleware/microros/kilted/
    # include/action_msgs/action_msgs/srv/detail/cancel_goal__description.c
    "action_msgs/srv/CancelGoal": (
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"
    ),
    # hpmicro/hpm_sdk @ a52d08d1..., .../kilted/include/nav_msgs/nav_msgs/msg/detail/
    # occupancy_grid__description.c
    "nav_msgs/msg/OccupancyGrid": (
        "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"
    ),
    # The "expected hash" tables of the hive_ws2 files above.
    "nav_msgs/msg/Path": "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
    "service_msgs/msg/ServiceEventInfo": (
        "RIHS01_41bcbbe07a75c9b52bc96bfd5c24d7f0fc0a08c0cb7921b3373c5732345a6f45"
    ),
    # A generated map_msgs/msg/detail/occupancy_grid_update__description.c (the search
    # index did not name its repository).
    "map_msgs/msg/OccupancyGridUpdate": (
        "RIHS01_c4095b0be2e4363f8978a1570e0293ee093436f1e1c61d99b48502ac317025e8"
    ),
}
"""Kilted type hashes as rosidl generated them in public builds (file and commit above)."""

_STANDARD = [
    "builtin_interfaces/msg/Time",
    "builtin_interfaces/msg/Duration",
    "std_msgs/msg/Header",
    "geometry_msgs/msg/Point",
    "geometry_msgs/msg/Quaternion",
    "geometry_msgs/msg/Pose",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovariance",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/MapMetaData",
    "nav_msgs/msg/OccupancyGrid",
    "nav_msgs/msg/Path",
    "nav_msgs/msg/Goals",
    "unique_identifier_msgs/msg/UUID",
    "action_msgs/msg/GoalInfo",
    "action_msgs/msg/GoalStatus",
    "action_msgs/msg/GoalStatusArray",
]


def _no_repository(package: str) -> None:
    return None


def robot_messages(root: Path) -> Path:
    """A message directory for the SDK's registry (``<pkg>/msg/<Name>.msg``...)."""
    store = get_typestore(Stores.ROS2_KILTED)
    for name in _STANDARD:
        package, kind, short = name.split("/")
        text, _ = store.gendefhash(name, {}, ros_version=2)
        target = root / package / kind / f"{short}.{kind}"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text)
    for path in (INTERFACES_DIR / "kilted").glob("*/*/*"):
        target = root / path.relative_to(INTERFACES_DIR / "kilted")
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, target)
    return root


class Robot:
    """The SDK's session, connected to the node's zenoh endpoint (``tcp/127.0.0.1:<port>``)."""

    def __init__(self, port: int, messages: Path) -> None:
        self.port = port
        self.messages = messages
        ZenohSession._instance = None  # the SDK keeps one session per process
        # Never clone a repository for a definition missing here: fail instead.
        sdk_registry.get_repository_for_package = _no_repository
        sdk_registry._registry = None
        sdk_registry.get_registry(str(messages))
        self.sdk = ZenohSession.get_instance("127.0.0.1", port)
        registry = sdk_registry.get_registry()
        for name in _STANDARD:  # into the SDK's (empty) store, dependencies first
            assert registry.load_message_type(name), f"the SDK could not load {name}"
        self._closing: list[Any] = []

    @property
    def session(self) -> zenoh.Session:
        session: zenoh.Session = self.sdk.session
        return session

    def types(self, name: str) -> Any:
        """The SDK's class of message ``name`` (loaded from the directory on first use)."""
        registry = sdk_registry.get_registry()
        found = registry.get_message_class(name)
        assert found is not None, f"the SDK could not load {name}"
        return found

    def action_text(self, short: str) -> list[str]:
        text = (self.messages / "nav2_msgs" / "action" / f"{short}.action").read_text()
        return [part.strip("\n") + "\n" for part in text.split("\n---\n")]

    def publisher(self, topic: str, msg_type: str, **kwargs: Any) -> ROS2Publisher:
        publisher = ROS2Publisher(topic, msg_type, router_port=self.port, **kwargs)
        self._closing.append(publisher)
        return publisher

    def subscriber(self, topic: str, msg_type: str, callback: Any, **kwargs: Any) -> ROS2Subscriber:
        subscriber = ROS2Subscriber(topic, msg_type, callback, router_port=self.port, **kwargs)
        self._closing.append(subscriber)
        return subscriber

    def client(self, service: str, srv_type: str, **kwargs: Any) -> ROS2ServiceClient:
        if "request_definition" not in kwargs:  # a .srv of the directory
            package, _, short = srv_type.split("/")
            text = (self.messages / package / "srv" / f"{short}.srv").read_text()
            request, response = text.split("\n---\n")
            kwargs.update(request_definition=request + "\n", response_definition=response)
        client = ROS2ServiceClient(service, srv_type, router_port=self.port, **kwargs)
        self._closing.append(client)
        return client

    def pose_stamped(self, x: float, y: float, yaw: float = 0.0, frame_id: str = "map") -> Any:
        """A ``geometry_msgs/PoseStamped`` of the SDK's classes."""
        return self.types("geometry_msgs/msg/PoseStamped")(
            header=self.header(frame_id), pose=self.pose(x, y, yaw)
        )

    def pose(self, x: float, y: float, yaw: float = 0.0) -> Any:
        return self.types("geometry_msgs/msg/Pose")(
            position=self.types("geometry_msgs/msg/Point")(x=x, y=y, z=0.0),
            orientation=self.types("geometry_msgs/msg/Quaternion")(
                x=0.0, y=0.0, z=float(np.sin(yaw / 2)), w=float(np.cos(yaw / 2))
            ),
        )

    def header(self, frame_id: str = "map") -> Any:
        time_ = self.types("builtin_interfaces/msg/Time")(sec=0, nanosec=0)
        return self.types("std_msgs/msg/Header")(stamp=time_, frame_id=frame_id)

    def occupancy_grid(self, grid: npt.ArrayLike, resolution: float) -> dict[str, Any]:
        """``ROS2Publisher.publish`` arguments of a ``nav_msgs/OccupancyGrid`` (row 0 at y = 0)."""
        cells = np.asarray(grid, dtype=np.int8)
        info = self.types("nav_msgs/msg/MapMetaData")(
            map_load_time=self.types("builtin_interfaces/msg/Time")(sec=0, nanosec=0),
            resolution=resolution,
            width=cells.shape[1],
            height=cells.shape[0],
            origin=self.pose(0.0, 0.0),
        )
        return {"header": self.header(), "info": info, "data": cells.ravel()}

    def close(self) -> None:
        for entity in reversed(self._closing):
            with contextlib.suppress(Exception):
                entity.close()
        self.sdk.close()
        ZenohSession._instance = None


@contextlib.contextmanager
def robot(port: int, messages: Path) -> Iterator[Robot]:
    handle = Robot(port, messages)
    try:
        yield handle
    finally:
        handle.close()


_GOAL_IDS = itertools.count(1)


class ActionClient:
    """rcl_action's client side of one Nav2 planner action, made of the SDK's service clients."""

    def __init__(self, robot: Robot, name: str, short: str, timeout_s: float = 60.0) -> None:
        self.robot = robot
        goal, result, _ = robot.action_text(short)
        sdk = robot.sdk
        self.goal_type = sdk.register_message_type(goal, f"nav2_msgs/msg/{short}_Goal")
        sdk.register_message_type(result, f"nav2_msgs/msg/{short}_Result")
        uuid = "unique_identifier_msgs/UUID goal_id\n"
        prefix = f"/{name}/_action"
        self.send = robot.client(
            f"{prefix}/send_goal",
            f"nav2_msgs/action/{short}_SendGoal",
            request_definition=f"{uuid}nav2_msgs/{short}_Goal goal\n",
            response_definition="bool accepted\nbuiltin_interfaces/Time stamp\n",
            type_hash=UPSTREAM_HASHES[f"nav2_msgs/action/{short}_SendGoal"],
            timeout=timeout_s,
        )
        self.result = robot.client(
            f"{prefix}/get_result",
            f"nav2_msgs/action/{short}_GetResult",
            request_definition=uuid,
            response_definition=f"int8 status\nnav2_msgs/{short}_Result result\n",
            type_hash=UPSTREAM_HASHES[f"nav2_msgs/action/{short}_GetResult"],
            timeout=timeout_s,
        )
        self.cancel = robot.client(
            f"{prefix}/cancel_goal", "action_msgs/srv/CancelGoal", timeout=timeout_s
        )

    def goal_id(self) -> Any:
        raw = next(_GOAL_IDS).to_bytes(16, "big")
        return self.robot.types("unique_identifier_msgs/msg/UUID")(
            uuid=np.frombuffer(raw, np.uint8).copy()
        )

    def send_goal(self, **goal: Any) -> tuple[Any, Any]:
        """(goal_id, the send_goal response)."""
        goal_id = self.goal_id()
        return goal_id, self.send.call(goal_id=goal_id, goal=self.goal_type(**goal))

    def get_result(self, goal_id: Any) -> Any:
        return self.result.call(goal_id=goal_id)

    def cancel_goal(self, goal_id: Any) -> Any:
        info = self.robot.types("action_msgs/msg/GoalInfo")(
            goal_id=goal_id, stamp=self.robot.types("builtin_interfaces/msg/Time")(sec=0, nanosec=0)
        )
        return self.cancel.call(goal_info=info)
