"""What the client raises: the service's error codes as classes, and its own failures.

Every failure the service answers (``{"error": {"code", "message", "details"}}``,
over HTTP or as a zenoh ``reply_err``) is raised as the class of its code, with
the service's message. The tree::

    CpgmClientError                 anything this package raises
    ├── ServiceError                the service answered with an error (.code, .status, .details)
    │   ├── ValidationError         VALIDATION_ERROR: the request does not match the schema
    │   ├── PlanningError           a valid request with no path to answer
    │   │   ├── StartOutOfBounds    START_OUT_OF_BOUNDS
    │   │   ├── GoalOutOfBounds     GOAL_OUT_OF_BOUNDS
    │   │   ├── StartBlocked        START_BLOCKED (details.zone)
    │   │   ├── GoalBlocked         GOAL_BLOCKED (details.zone)
    │   │   ├── NoPath              NO_PATH
    │   │   └── SearchLimit         the search stopped at a limit first
    │   │       ├── SearchTimeout   TIMEOUT (planner.timeout_ms)
    │   │       └── ExpansionLimit  EXPANSION_LIMIT (planner.max_expansions)
    │   ├── MapNotFound             MAP_NOT_FOUND: unknown or evicted map_id, or unknown name
    │   ├── VersionConflict         VERSION_CONFLICT: an update's base_version is not the latest
    │   ├── PayloadTooLarge         PAYLOAD_TOO_LARGE: body or map over the service's limits
    │   ├── UnsupportedMediaType    UNSUPPORTED_MEDIA_TYPE: a body type or encoding not taken
    │   ├── Unauthorized            UNAUTHORIZED: API key missing or wrong
    │   ├── Overloaded              OVERLOADED: queue full or shutting down (.retry_after_s)
    │   │   └── StoreUnavailable    STORE_UNAVAILABLE: the service's shared store (Redis) is
    │   │                           away; an upload or update was not done (.retry_after_s)
    │   ├── BadRequest              NOT_FOUND, METHOD_NOT_ALLOWED, BAD_REQUEST,
    │   │                           REQUEST_TIMEOUT (HTTP: wrong URL? too slow a send?)
    │   └── InternalError           INTERNAL_ERROR, and codes this client does not know
    └── TransportError              no usable answer from the service
        ├── Unreachable             could not connect, or no replica replied
        ├── ProtocolError           an answer that is not the service's JSON
        └── DeadlineExceeded        the call's ``timeout_s`` passed first (also a TimeoutError)

The client retries :class:`Overloaded` and :class:`StoreUnavailable` (after their
``Retry-After``) and
:class:`Unreachable` on its own, and answers :class:`MapNotFound` by sending the
map again when it knows it; what it raises is what is left after that.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = [
    "BadRequest",
    "CpgmClientError",
    "DeadlineExceeded",
    "ExpansionLimit",
    "GoalBlocked",
    "GoalOutOfBounds",
    "InternalError",
    "MapNotFound",
    "NoPath",
    "Overloaded",
    "PayloadTooLarge",
    "PlanningError",
    "ProtocolError",
    "SearchLimit",
    "SearchTimeout",
    "ServiceError",
    "StartBlocked",
    "StartOutOfBounds",
    "StoreUnavailable",
    "TransportError",
    "Unauthorized",
    "Unreachable",
    "UnsupportedMediaType",
    "ValidationError",
    "error_from_wire",
]


class CpgmClientError(Exception):
    """Base of everything the client raises."""


class ServiceError(CpgmClientError):
    """The service answered with an error.

    Attributes
    ----------
    code : str
        The service's error code, e.g. ``"NO_PATH"``.
    status : int
        Its HTTP status (zenoh error replies carry the same number).
    message : str
        The service's explanation.
    details : dict
        What the service added (``zone``, ``map_id``, ``errors``...).
    request_id : str or None
        The request id the call was sent with, to find it in the service's logs.
    """

    def __init__(
        self,
        code: str,
        message: str,
        *,
        status: int,
        details: Mapping[str, Any] | None = None,
        request_id: str | None = None,
    ) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.status = status
        self.message = message
        self.details: dict[str, Any] = dict(details or {})
        self.request_id = request_id


class ValidationError(ServiceError):
    """The request is not valid JSON of the schema, or its values are inconsistent."""


class PlanningError(ServiceError):
    """A valid request that has no path to answer."""


class StartOutOfBounds(PlanningError):
    """The start is outside the map."""


class GoalOutOfBounds(PlanningError):
    """The goal (or a via point) is outside the map."""


class StartBlocked(PlanningError):
    """The start is in an obstacle or in the fatal zone (``details["zone"]``)."""


class GoalBlocked(PlanningError):
    """The goal (or a via point) is in an obstacle or in the fatal zone."""


class NoPath(PlanningError):
    """No passable path joins the start and the goal."""


class SearchLimit(PlanningError):
    """The search stopped at one of the planner's limits before it ended."""


class SearchTimeout(SearchLimit):
    """The search ran for ``planner.timeout_ms`` (the service's limit, not the client's)."""


class ExpansionLimit(SearchLimit):
    """The search expanded ``planner.max_expansions`` cells."""


class MapNotFound(ServiceError):
    """The service does not know this ``map_id`` (never sent to it, or evicted)."""


class VersionConflict(ServiceError):
    """An update was made for a version of a named map that is no longer the latest.

    ``latest_version`` is the latest one: read it again, then update on it.
    """

    @property
    def latest_version(self) -> int | None:
        value = self.details.get("latest_version")
        return value if isinstance(value, int) else None


class PayloadTooLarge(ServiceError):
    """The body is over the service's byte limit, or the map over its cell limit."""


class UnsupportedMediaType(ServiceError):
    """The body's content type or encoding is not one the route takes (``details`` says which)."""


class Unauthorized(ServiceError):
    """The service wants an API key and the client sent none, or another."""


class Overloaded(ServiceError):
    """Every worker is busy and the queue is full, or the service is shutting down.

    ``retry_after_s`` is how long the service asked to wait (its ``Retry-After``).
    """

    @property
    def retry_after_s(self) -> float | None:
        value = self.details.get("retry_after_s")
        return float(value) if isinstance(value, int | float) and value >= 0 else None


class StoreUnavailable(Overloaded):
    """The service's shared store (Redis, ``CPGM_STORE_URL``) is away: an upload or update
    was not done (plans on maps the replica holds still are). Retried like
    :class:`Overloaded`, after its ``Retry-After``.

    An update whose answer this was may still have been recorded (Redis applied it, its
    answer was lost): retried with its ``base_version`` it answers :class:`VersionConflict`
    whose ``latest_version`` is that update's.
    """


class BadRequest(ServiceError):
    """The HTTP server could not route or read the request: a wrong base URL, most likely."""


class InternalError(ServiceError):
    """The service failed (a bug), or answered a code this client does not know."""


class TransportError(CpgmClientError):
    """No usable answer came back from the service."""


class Unreachable(TransportError):
    """Could not connect, or the connection broke, or no replica replied (zenoh)."""


class ProtocolError(TransportError):
    """An answer that is not the service's JSON (a proxy's error page, say).

    ``status`` is the HTTP status it came with (``None`` over zenoh).
    """

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


class DeadlineExceeded(TransportError, TimeoutError):
    """The call's deadline (``timeout_s``) passed before an answer came."""


_BY_CODE: dict[str, tuple[type[ServiceError], int]] = {
    "VALIDATION_ERROR": (ValidationError, 422),
    "START_OUT_OF_BOUNDS": (StartOutOfBounds, 422),
    "GOAL_OUT_OF_BOUNDS": (GoalOutOfBounds, 422),
    "START_BLOCKED": (StartBlocked, 422),
    "GOAL_BLOCKED": (GoalBlocked, 422),
    "NO_PATH": (NoPath, 422),
    "TIMEOUT": (SearchTimeout, 422),
    "EXPANSION_LIMIT": (ExpansionLimit, 422),
    "MAP_NOT_FOUND": (MapNotFound, 404),
    "VERSION_CONFLICT": (VersionConflict, 409),
    "PAYLOAD_TOO_LARGE": (PayloadTooLarge, 413),
    "UNSUPPORTED_MEDIA_TYPE": (UnsupportedMediaType, 415),
    "UNAUTHORIZED": (Unauthorized, 401),
    "OVERLOADED": (Overloaded, 503),
    "STORE_UNAVAILABLE": (StoreUnavailable, 503),
    "NOT_FOUND": (BadRequest, 404),
    "METHOD_NOT_ALLOWED": (BadRequest, 405),
    "BAD_REQUEST": (BadRequest, 400),
    "REQUEST_TIMEOUT": (BadRequest, 408),
    "CLIENT_DISCONNECTED": (BadRequest, 499),
    "INTERNAL_ERROR": (InternalError, 500),
}
"""Error code -> (class, the HTTP status the service answers it with)."""


def error_from_wire(
    error: Mapping[str, Any], status: int | None = None, request_id: str | None = None
) -> ServiceError:
    """The exception for an ``error`` object of the wire (``{"code", "message", "details"}``).

    ``status`` is the answer's; a batch task's error has none, and gets its code's.

    Examples
    --------
    >>> exc = error_from_wire({"code": "NO_PATH", "message": "no path", "details": {}})
    >>> type(exc).__name__, exc.status, str(exc)
    ('NoPath', 422, 'NO_PATH: no path')
    >>> type(error_from_wire({"code": "SOMETHING_NEW", "message": "?"}, 500)).__name__
    'InternalError'
    """
    code = str(error.get("code", "INTERNAL_ERROR"))
    kind, usual_status = _BY_CODE.get(code, (InternalError, 500))
    details = error.get("details")
    return kind(
        code,
        str(error.get("message", "")),
        status=usual_status if status is None else status,
        details=details if isinstance(details, Mapping) else None,
        request_id=request_id,
    )
