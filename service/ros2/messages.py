"""Between ROS messages (rosbags objects) and the service's wire bodies.

Pure functions: a goal's poses become a ``POST /plan`` body, a ``POST /plan``
answer becomes a ``nav_msgs/Path``, an ``OccupancyGrid`` becomes the map of a
``POST /maps`` upload, and the service's error codes become Nav2's.
"""

from __future__ import annotations

import base64
import math
import time
from typing import Any

import numpy as np

from service.ros2.types import Interfaces

__all__ = [
    "NAV2_ERROR_OFFSETS",
    "duration",
    "nav2_error_code",
    "path_message",
    "pose_point",
    "rosbridge_map",
    "stamp_now",
    "yaw_of",
]

NAV2_ERROR_OFFSETS = {
    "UNKNOWN": 0,
    "INVALID_PLANNER": 1,
    "TF_ERROR": 2,
    "START_OUTSIDE_MAP": 3,
    "GOAL_OUTSIDE_MAP": 4,
    "START_OCCUPIED": 5,
    "GOAL_OCCUPIED": 6,
    "TIMEOUT": 7,
    "NO_VALID_PATH": 8,
    "NO_VIAPOINTS_GIVEN": 9,
}
"""Nav2's result codes less the action's base (200 to a pose, 300 through poses)."""

_FROM_SERVICE = {
    "START_OUT_OF_BOUNDS": "START_OUTSIDE_MAP",
    "GOAL_OUT_OF_BOUNDS": "GOAL_OUTSIDE_MAP",
    "START_BLOCKED": "START_OCCUPIED",
    "GOAL_BLOCKED": "GOAL_OCCUPIED",
    "TIMEOUT": "TIMEOUT",
    "EXPANSION_LIMIT": "TIMEOUT",
    "NO_PATH": "NO_VALID_PATH",
}


def nav2_error_code(base: int, code: str) -> int:
    """The Nav2 result code for a service error code (or a Nav2 name), UNKNOWN otherwise.

    >>> nav2_error_code(200, "GOAL_BLOCKED"), nav2_error_code(300, "NO_PATH")
    (206, 308)
    >>> nav2_error_code(200, "OVERLOADED")
    200
    """
    name = _FROM_SERVICE.get(code, code)
    return base + NAV2_ERROR_OFFSETS.get(name, 0)


def yaw_of(orientation: Any) -> float:
    """The rotation about z [rad] of a ``geometry_msgs/Quaternion``.

    >>> from types import SimpleNamespace as Q
    >>> round(yaw_of(Q(x=0.0, y=0.0, z=math.sin(0.5), w=math.cos(0.5))), 6)
    1.0
    """
    x, y, z, w = orientation.x, orientation.y, orientation.z, orientation.w
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_point(pose: Any) -> dict[str, float]:
    """A ``geometry_msgs/Pose`` as the wire's world point ``{x, y, yaw}`` [m, rad]."""
    return {
        "x": float(pose.position.x),
        "y": float(pose.position.y),
        "yaw": yaw_of(pose.orientation),
    }


def stamp_now(types: Interfaces) -> Any:
    """A ``builtin_interfaces/Time`` of now."""
    now = time.time_ns()
    return types.new(
        "builtin_interfaces/msg/Time", sec=now // 1_000_000_000, nanosec=now % 1_000_000_000
    )


def duration(types: Interfaces, seconds: float) -> Any:
    """A ``builtin_interfaces/Duration`` of ``seconds``."""
    nanoseconds = max(0, round(seconds * 1e9))
    return types.new(
        "builtin_interfaces/msg/Duration",
        sec=nanoseconds // 1_000_000_000,
        nanosec=nanoseconds % 1_000_000_000,
    )


def path_message(types: Interfaces, ros_path: dict[str, Any] | None, frame_id: str) -> Any:
    """A ``nav_msgs/Path`` from the wire's ``ros_path`` (``None``: an empty path)."""
    stamp = stamp_now(types)
    header = types.new("std_msgs/msg/Header", stamp=stamp, frame_id=frame_id)
    poses = []
    for stamped in (ros_path or {}).get("poses", []):
        pose = stamped["pose"]
        poses.append(
            types.new(
                "geometry_msgs/msg/PoseStamped",
                header=header,
                pose=types.new(
                    "geometry_msgs/msg/Pose",
                    position=types.new("geometry_msgs/msg/Point", **pose["position"]),
                    orientation=types.new("geometry_msgs/msg/Quaternion", **pose["orientation"]),
                ),
            )
        )
    return types.new("nav_msgs/msg/Path", header=header, poses=poses)


def rosbridge_map(message: Any) -> dict[str, Any]:
    """A ``nav_msgs/OccupancyGrid`` as the ``map`` of a ``POST /maps`` body (rosbridge form)."""
    info = message.info
    position, orientation = info.origin.position, info.origin.orientation
    return {
        "header": {"frame_id": message.header.frame_id or "map"},
        "info": {
            "resolution": float(info.resolution),
            "width": int(info.width),
            "height": int(info.height),
            "origin": {
                "position": {"x": position.x, "y": position.y, "z": position.z},
                "orientation": {
                    "x": orientation.x,
                    "y": orientation.y,
                    "z": orientation.z,
                    "w": orientation.w,
                },
            },
        },
        "data": base64.b64encode(np.asarray(message.data, np.int8).tobytes()).decode(),
    }
