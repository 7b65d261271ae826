"""The ROS 2 transport: the node of :mod:`service.ros2.node` on the zenoh transport's session.

It has no session of its own: rmw_zenoh robots reach the service where its
zenoh queryables are (its embedded peer, or the router it is a client of), and
the node's liveliness tokens, queryables and subscriptions live on that same
session. So it starts after the zenoh transport has its session and closes
before the session does (the runtime starts transports in order and closes them
in reverse). Its calls go through :class:`~service.admission.Admission` with
``transport="ros2"``.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from service.ros2.node import Ros2Node, validated_profiles
from service.ros2.types import interfaces

if TYPE_CHECKING:
    from service.admission import Admission
    from service.settings import Ros2Settings
    from service.zenoh_transport import ZenohTransport

__all__ = ["Ros2Transport"]

log = logging.getLogger("cpgm.ros2")


class Ros2Transport:
    """Nav2's planner server over rmw_zenoh (``CPGM_ROS2_ENABLED``)."""

    name = "ros2"

    def __init__(self, settings: Ros2Settings, admission: Admission, zenoh: ZenohTransport) -> None:
        self.settings = settings
        self._admission = admission
        self._zenoh = zenoh
        self._node: Ros2Node | None = None

    @property
    def serving(self) -> bool:
        return self._node is not None

    @property
    def node(self) -> Ros2Node | None:
        """The node, once started."""
        return self._node

    def open(self) -> None:
        """Check what can be checked before the session: the planner profiles, the types."""
        validated_profiles(self.settings.planners)
        interfaces(self.settings.distro)

    def start(self) -> None:
        """Declare the node on the zenoh session (the zenoh transport has started first)."""
        session = self._zenoh.session
        if session is None or session.is_closed():
            log.warning("ros2: the zenoh session is not open: the node is not declared")
            return
        node = Ros2Node(session, self._admission, self.settings)
        node.start()
        self._node = node

    def close(self) -> None:
        node, self._node = self._node, None
        if node is not None:
            node.close()
