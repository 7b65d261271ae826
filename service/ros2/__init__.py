"""ROS 2 without a bridge: the service speaks rmw_zenoh as a Nav2 planner server.

- :mod:`service.ros2.types`: interface definitions, CDR (rosbags) and RIHS01 type hashes.
- :mod:`service.ros2.wire`: rmw_zenoh's key expressions, liveliness tokens and attachments.
- :mod:`service.ros2.node`: the node (actions, services, topics) on a zenoh session.

docs/ros2.md says where each format comes from.
"""
