"""Errors on the wire: one table maps every failure to its code and HTTP status.

Every failure, whichever transport carried the request and whichever layer
detected it, is answered through :func:`describe` and :meth:`ErrorInfo.json`,
so it gets the same code, status and body everywhere. The tree::

    Exception
    ├── cpgm.CpgmError            the core's own (InvalidInput, StartBlocked, NoPath,
    │                             VersionConflict...)
    ├── pydantic.ValidationError  a body that does not match its model
    └── ServiceError              what the service itself detects
        ├── RequestValidationError  not JSON, no body, a malformed attachment...
        ├── MapNotFound             unknown or evicted map_id
        ├── PayloadTooLarge         over the byte or cell limit
        ├── Unauthorized            missing or wrong API key
        ├── Overloaded              queue full, or shutting down (Retry-After)
        ├── StoreUnavailable        the shared store (Redis) is away: a write, or a
        │                           catch-up, cannot be done now (Retry-After)
        ├── DeadlinePassed          the caller's own deadline passed before the work began
        ├── RouteNotFound           no such route (HTTP)
        ├── MethodNotAllowed        the route exists, not with this method (HTTP)
        ├── UnsupportedMediaType    a body in a form the route does not take
        ├── BadRequest              a request the HTTP server could not read
        ├── RequestTimeout          headers or body not sent in time (HTTP)
        └── ClientDisconnected      the caller went away; its work was cancelled

Anything else is an ``INTERNAL_ERROR`` (500), logged with its traceback.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import pydantic

import cpgm
from service.models import ErrorBody

__all__ = [
    "ERROR_TABLE",
    "UNROUTED",
    "BadRequest",
    "ClientDisconnected",
    "DeadlinePassed",
    "ErrorInfo",
    "MapNotFound",
    "MethodNotAllowed",
    "Overloaded",
    "PayloadTooLarge",
    "RequestTimeout",
    "RequestValidationError",
    "RouteNotFound",
    "ServiceError",
    "StoreUnavailable",
    "Unauthorized",
    "UnsupportedMediaType",
    "describe",
    "operation_codes",
    "validation_error_list",
]

MAX_LISTED_ERRORS = 50
"""Validation errors listed in ``details.errors``; the message counts them all."""


class ServiceError(Exception):
    """A failure the service itself detects (not the planning core)."""

    def __init__(self, message: str, **details: Any) -> None:
        super().__init__(message)
        self.message = message
        self.details = details


class MapNotFound(ServiceError):
    """The ``map_id`` is unknown here, or was evicted from the cache."""


class PayloadTooLarge(ServiceError):
    """The body is over the byte limit, or the map over the cell limit."""

    @classmethod
    def body(cls, size: int | None, limit: int) -> PayloadTooLarge:
        """A body of ``size`` bytes over ``limit`` (``None``: not declared, and already over
        it as it is read)."""
        if size is None:
            return cls(
                f"body is over the limit of {limit} bytes (CPGM_MAX_BODY_BYTES)", max_bytes=limit
            )
        return cls(
            f"body of {size} bytes is over the limit of {limit} (CPGM_MAX_BODY_BYTES)",
            bytes=size,
            max_bytes=limit,
        )


class Unauthorized(ServiceError):
    """An API key is configured and the request's is missing or wrong."""


class Overloaded(ServiceError):
    """Every worker is busy and the queue is full, or the service is shutting down."""

    retry_after_s = 1


class StoreUnavailable(ServiceError):
    """The shared store (``CPGM_STORE_URL``) did not answer in time, refused the command, or
    is known to be away: what needs it (an upload, an update, a catch-up) is not done.

    Nothing was published here; an update whose append Redis did apply but whose answer
    was lost is applied by every replica when it catches up (the log has it).
    """

    def __init__(self, message: str, retry_after_s: int, **details: Any) -> None:
        super().__init__(message, retry_after_s=retry_after_s, **details)
        self.retry_after_s = retry_after_s


class DeadlinePassed(ServiceError):
    """The caller's deadline (zenoh attachment ``timeout_ms``) passed before the work began.

    Answered ``TIMEOUT``, like a search that ran out of time; nothing is planned for it.
    """


class RequestValidationError(ServiceError):
    """The body is not JSON, or does not match the schema."""


class RouteNotFound(ServiceError):
    """No route has this path."""


class MethodNotAllowed(ServiceError):
    """The route exists, but not for this method."""


class UnsupportedMediaType(ServiceError):
    """The body's content type or encoding is not one the route takes."""


class BadRequest(ServiceError):
    """The HTTP request could not be read (malformed headers, a URL too long...)."""


class RequestTimeout(ServiceError):
    """The client did not send the request's headers, or its body, in time."""


class ClientDisconnected(ServiceError):
    """The caller disconnected before its answer: queued work is dropped, a search stopped.

    Nobody receives this answer; it is the code its request is counted and logged with.
    """


ERROR_TABLE: dict[type[Exception], tuple[str, int]] = {
    RequestValidationError: ("VALIDATION_ERROR", 422),
    pydantic.ValidationError: ("VALIDATION_ERROR", 422),
    cpgm.InvalidInput: ("VALIDATION_ERROR", 422),
    cpgm.StartOutOfBounds: ("START_OUT_OF_BOUNDS", 422),
    cpgm.GoalOutOfBounds: ("GOAL_OUT_OF_BOUNDS", 422),
    cpgm.StartBlocked: ("START_BLOCKED", 422),
    cpgm.GoalBlocked: ("GOAL_BLOCKED", 422),
    cpgm.NoPath: ("NO_PATH", 422),
    cpgm.Timeout: ("TIMEOUT", 422),
    DeadlinePassed: ("TIMEOUT", 422),
    cpgm.ExpansionLimit: ("EXPANSION_LIMIT", 422),
    # A search is cancelled only when the service shuts down: retry elsewhere.
    cpgm.Cancelled: ("OVERLOADED", 503),
    MapNotFound: ("MAP_NOT_FOUND", 404),
    cpgm.VersionConflict: ("VERSION_CONFLICT", 409),
    PayloadTooLarge: ("PAYLOAD_TOO_LARGE", 413),
    Unauthorized: ("UNAUTHORIZED", 401),
    Overloaded: ("OVERLOADED", 503),
    StoreUnavailable: ("STORE_UNAVAILABLE", 503),
    RouteNotFound: ("NOT_FOUND", 404),
    MethodNotAllowed: ("METHOD_NOT_ALLOWED", 405),
    BadRequest: ("BAD_REQUEST", 400),
    UnsupportedMediaType: ("UNSUPPORTED_MEDIA_TYPE", 415),
    RequestTimeout: ("REQUEST_TIMEOUT", 408),
    ClientDisconnected: ("CLIENT_DISCONNECTED", 499),
}
"""Exception type -> (code, HTTP status). Looked up along the exception's MRO."""

INTERNAL_ERROR = ("INTERNAL_ERROR", 500)
_EXPECTED_503 = frozenset({"OVERLOADED", "STORE_UNAVAILABLE"})
"""503s that are a state of the service or its store, not a bug: no traceback."""

UNROUTED: frozenset[type[Exception]] = frozenset(
    {RouteNotFound, MethodNotAllowed, BadRequest, RequestTimeout}
)
"""What the HTTP server answers before any operation is reached (no route, an unreadable
or late request)."""


def operation_codes(status: int) -> list[str]:
    """The codes an operation may answer with ``status``, in :data:`ERROR_TABLE`'s order.

    >>> operation_codes(404)
    ['MAP_NOT_FOUND']
    """
    codes = [
        code for kind, (code, got) in ERROR_TABLE.items() if got == status and kind not in UNROUTED
    ]
    return list(dict.fromkeys(codes))


@dataclass(frozen=True, slots=True)
class ErrorInfo:
    """A failure as every transport answers it."""

    code: str
    status: int
    message: str
    details: dict[str, Any] = field(default_factory=dict)
    headers: dict[str, str] = field(default_factory=dict)

    @property
    def internal(self) -> bool:
        """A failure of the service itself, not of the request (worth a traceback)."""
        return self.status >= 500 and self.code not in _EXPECTED_503

    def body(self) -> ErrorBody:
        return {"error": {"code": self.code, "message": self.message, "details": self.details}}

    def json(self, **extra: Any) -> bytes:
        """The error body as JSON; a transport adds its own fields through ``extra``."""
        body: dict[str, Any] = {**self.body(), **extra}
        return json.dumps(body, allow_nan=False).encode()


def describe(exc: BaseException) -> ErrorInfo:
    """The code, status, message and details that ``exc`` is answered with."""
    code, status = next(
        (ERROR_TABLE[kind] for kind in type(exc).__mro__ if kind in ERROR_TABLE), INTERNAL_ERROR
    )
    headers: dict[str, str] = {}
    if isinstance(exc, pydantic.ValidationError):
        count = exc.error_count()
        message = f"request does not match the schema ({count} error{'' if count == 1 else 's'})"
        details: dict[str, Any] = {
            "errors": validation_error_list(exc.errors(include_url=False, include_input=False))
        }
    elif isinstance(exc, cpgm.CpgmError | ServiceError):
        message, details = exc.message, dict(exc.details)
    else:
        message, details = "internal error", {"type": type(exc).__name__}
    if status == 503:
        retry_after_s = details.setdefault("retry_after_s", Overloaded.retry_after_s)
        headers["Retry-After"] = str(retry_after_s)
    return ErrorInfo(code, status, message, _json_safe(details), headers)


def validation_error_list(errors: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """``details.errors``: where and what, at most :data:`MAX_LISTED_ERRORS` of them.

    Without ``input``: it may be a whole grid.
    """
    listed: list[dict[str, Any]] = []
    for error in errors:
        if len(listed) == MAX_LISTED_ERRORS:
            break
        listed.append({"loc": list(error["loc"]), "msg": error["msg"], "type": error["type"]})
    return listed


def _json_safe(value: Any) -> Any:
    """``value`` with non-finite floats as ``None``: JSON has no NaN or infinity.

    Details echo the inputs that failed (say, a radius that overflowed to NaN);
    ``json.dumps`` would write them as ``NaN``, which JSON parsers reject.
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(item) for item in value]
    return value
