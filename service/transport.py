"""Transports: the ways requests reach the one :class:`~service.handler.PlanningService`.

A transport turns what it receives into :class:`~service.handler.Call` objects
through :class:`~service.admission.Admission` (the request id, the deadline, the
API key and the body's size, then the worker pool), and encodes the
:class:`~service.handler.Reply` its own way. What it serves is
:data:`service.operations.OPERATIONS`. The runtime drives every transport through
the same life cycle: :meth:`Transport.open` when the service starts (fail fast: a
port taken, a bad config), :meth:`Transport.start` once the kernels are warm,
:meth:`Transport.close` when it stops; ``/readyz`` reports each optional one's
:attr:`Transport.serving`.

A new transport (a ROS 2 bridge, gRPC) is a class with this protocol, its
settings group in :mod:`service.settings`, and a :class:`Kind` in :data:`OPTIONAL`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from service.admission import Admission
    from service.settings import Settings

__all__ = ["OPTIONAL", "HttpTransport", "Kind", "Transport", "build_transports"]


class Transport(Protocol):
    """What the runtime needs of a transport."""

    name: str
    """Its label in metrics, logs and ``/readyz`` (``http``, ``zenoh``...)."""

    @property
    def serving(self) -> bool:
        """Whether requests reach the service through it now."""
        ...

    def open(self) -> None:
        """Acquire what it serves on; raise at once when it cannot."""
        ...

    def start(self) -> None:
        """Start serving; called once the kernels are warm."""
        ...

    def close(self) -> None:
        """Stop serving and release what ``open`` acquired."""
        ...


class HttpTransport:
    """HTTP: uvicorn serves the ASGI app of :mod:`service.api`, whose lifespan runs the runtime.

    Its sockets belong to uvicorn, so the life cycle here only records whether
    requests are being served.
    """

    name = "http"

    def __init__(self) -> None:
        self._serving = False

    @property
    def serving(self) -> bool:
        return self._serving

    def open(self) -> None:
        pass

    def start(self) -> None:
        self._serving = True

    def close(self) -> None:
        self._serving = False


@dataclass(frozen=True, slots=True)
class Kind:
    """A transport the settings may turn on besides HTTP (which is always on)."""

    name: str
    """The transport's :attr:`Transport.name`, and its field in ``/readyz``."""
    enabled: Callable[[Settings], bool]
    create: Callable[[Settings, Admission, Sequence[Transport]], Transport]
    """Builds it from the settings, the admission and the transports built before it."""


def _zenoh(settings: Settings, admission: Admission, built: Sequence[Transport]) -> Transport:
    from service.zenoh_transport import ZenohTransport  # noqa: PLC0415 - only when enabled

    return ZenohTransport(settings.zenoh, admission)


def _ros2(settings: Settings, admission: Admission, built: Sequence[Transport]) -> Transport:
    from service.ros2.transport import Ros2Transport  # noqa: PLC0415 - only when enabled
    from service.zenoh_transport import ZenohTransport  # noqa: PLC0415

    zenoh = next((t for t in built if isinstance(t, ZenohTransport)), None)
    if zenoh is None:
        raise ValueError(
            "CPGM_ROS2_ENABLED needs the zenoh transport (CPGM_ZENOH_ENABLED=true): "
            "the ROS 2 node runs on its session"
        )
    return Ros2Transport(settings.ros2, admission, zenoh)


OPTIONAL: tuple[Kind, ...] = (
    Kind("zenoh", lambda settings: settings.zenoh.enabled, _zenoh),
    Kind("ros2", lambda settings: settings.ros2.enabled, _ros2),  # after zenoh: on its session
)
"""The optional transports, each reported in ``/readyz`` (``null`` when turned off)."""


def build_transports(settings: Settings, admission: Admission) -> list[Transport]:
    """The transports these settings enable, HTTP first."""
    transports: list[Transport] = [HttpTransport()]
    for kind in OPTIONAL:
        if kind.enabled(settings):
            transports.append(kind.create(settings, admission, transports))
    return transports
