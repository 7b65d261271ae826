"""Type hashes against the ones rosidl generated upstream; CDR and its encapsulation.

The expected hashes are :data:`tests.ros2.robot.UPSTREAM_HASHES` (Kilted builds:
each with its repository, file and commit). The CDR header is the one
``TypeSupport::serialize_ros_message`` writes (ros2/rmw_zenoh
``rmw_zenoh_cpp/src/detail/type_support.cpp`` @ 16ff4d06af2d891562c70924e19aa63fee37bffb:
``ser.serialize_encapsulation()`` of a little-endian DDS_CDR ``Cdr``: 00 01 00 00).
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from service.ros2.types import MalformedMessage, dds_type_name, interfaces, ros_name
from tests.ros2.robot import UPSTREAM_HASHES

KILTED = interfaces("kilted")


def _rosbags_name(name: str) -> str:
    return name.replace("/srv/", "/srv/msg/")


@pytest.mark.parametrize("name", sorted(UPSTREAM_HASHES))
def test_kilted_hashes_are_upstreams(name: str) -> None:
    assert KILTED.type_hash(_rosbags_name(name)) == UPSTREAM_HASHES[name]


def test_jazzy_differs_where_its_definitions_do() -> None:
    jazzy = interfaces("jazzy")
    same = "nav2_msgs/action/ComputePathToPose"  # one definition on both branches
    assert jazzy.type_hash(same) == UPSTREAM_HASHES[same]
    for changed in ("nav2_msgs/action/ComputePathThroughPoses", "nav2_msgs/srv/IsPathValid"):
        assert jazzy.type_hash(_rosbags_name(changed)) != UPSTREAM_HASHES[changed]


def test_rosbags_hash_differs_only_by_msg_char() -> None:
    # rosbags hashes msg 'char' as IDL char (13); rosidl maps it to uint8, as the
    # upstream ServiceEventInfo hash shows.
    name = "service_msgs/msg/ServiceEventInfo"
    assert KILTED.store.hash_rihs01(name) != UPSTREAM_HASHES[name]
    assert KILTED.store.hash_rihs01("nav_msgs/msg/Path") == UPSTREAM_HASHES["nav_msgs/msg/Path"]


def test_names() -> None:
    assert ros_name("nav2_msgs/srv/msg/IsPathValid") == "nav2_msgs/srv/IsPathValid"
    assert dds_type_name("nav2_msgs/srv/msg/IsPathValid") == "nav2_msgs::srv::dds_::IsPathValid_"
    assert dds_type_name("action_msgs/msg/GoalStatusArray") == (
        "action_msgs::msg::dds_::GoalStatusArray_"
    )


def test_cdr_has_the_little_endian_encapsulation_and_plain_layout() -> None:
    uuid = KILTED.new("unique_identifier_msgs/msg/UUID", uuid=np.arange(16, dtype=np.uint8))
    request = KILTED.new("nav2_msgs/action/ComputePathToPose_GetResult_Request", goal_id=uuid)
    payload = KILTED.encode(request, "nav2_msgs/action/ComputePathToPose_GetResult_Request")
    assert payload == b"\x00\x01\x00\x00" + bytes(range(16))
    # A string: uint32 length with its NUL, the bytes, NUL (CDR 1.0).
    header = KILTED.new(
        "std_msgs/msg/Header",
        stamp=KILTED.new("builtin_interfaces/msg/Time", sec=1, nanosec=2),
        frame_id="map",
    )
    assert KILTED.encode(header, "std_msgs/msg/Header") == (
        b"\x00\x01\x00\x00" + struct.pack("<iI", 1, 2) + struct.pack("<I", 4) + b"map\x00"
    )


def test_a_round_trip_through_an_action_type() -> None:
    name = "nav2_msgs/action/ComputePathToPose_GetResult_Response"
    result = KILTED.new(
        "nav2_msgs/action/ComputePathToPose_Result",
        path=KILTED.new(
            "nav_msgs/msg/Path",
            header=KILTED.new(
                "std_msgs/msg/Header",
                stamp=KILTED.new("builtin_interfaces/msg/Time", sec=0, nanosec=0),
                frame_id="map",
            ),
            poses=[],
        ),
        planning_time=KILTED.new("builtin_interfaces/msg/Duration", sec=1, nanosec=5),
        error_code=207,
        error_msg="took too long",
    )
    message = KILTED.new(name, status=6, result=result)
    back = KILTED.decode(KILTED.encode(message, name), name)
    assert (back.status, back.result.error_code, back.result.error_msg) == (6, 207, "took too long")


@pytest.mark.parametrize(
    "payload",
    [
        b"",
        b"\x00\x01",
        b"\x01\x00\x00\x00" + bytes(16),  # not a CDR encapsulation (first byte 01)
        b"\x00\x01\x00\x00",  # header only: no UUID
        b"\x00\x01\x00\x00" + bytes(8),  # a truncated UUID
        b"{}",
    ],
)
def test_malformed_cdr_is_refused(payload: bytes) -> None:
    name = "nav2_msgs/action/ComputePathToPose_SendGoal_Request"
    with pytest.raises(MalformedMessage):
        KILTED.decode(payload, name)


def test_a_sequence_longer_than_its_payload_is_refused_without_allocating_it() -> None:
    # An OccupancyGrid whose data claims 2**31 cells in a 100-byte payload.
    grid = KILTED.new(
        "nav_msgs/msg/OccupancyGrid",
        header=KILTED.new(
            "std_msgs/msg/Header",
            stamp=KILTED.new("builtin_interfaces/msg/Time", sec=0, nanosec=0),
            frame_id="map",
        ),
        info=KILTED.new(
            "nav_msgs/msg/MapMetaData",
            map_load_time=KILTED.new("builtin_interfaces/msg/Time", sec=0, nanosec=0),
            resolution=0.05,
            width=2,
            height=2,
            origin=KILTED.new(
                "geometry_msgs/msg/Pose",
                position=KILTED.new("geometry_msgs/msg/Point", x=0.0, y=0.0, z=0.0),
                orientation=KILTED.new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        ),
        data=np.zeros(4, np.int8),
    )
    payload = bytearray(KILTED.encode(grid, "nav_msgs/msg/OccupancyGrid"))
    payload[-8:-4] = struct.pack("<I", 2**31)
    with pytest.raises(MalformedMessage):
        KILTED.decode(bytes(payload), "nav_msgs/msg/OccupancyGrid")
