"""Errors on the wire: one table maps every failure to its code and HTTP status.

Both transports answer every failure with :func:`error_reply`, so a failure
gets the same code, status and body over HTTP and over zenoh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import pydantic

import cpgm

__all__ = [
    "ERROR_TABLE",
    "ErrorInfo",
    "MapNotFound",
    "Overloaded",
    "PayloadTooLarge",
    "RequestValidationError",
    "ServiceError",
    "Unauthorized",
    "describe",
]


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


class Unauthorized(ServiceError):
    """An API key is configured and the request's is missing or wrong."""


class Overloaded(ServiceError):
    """Every worker is busy and the queue is full, or the service is shutting down."""

    retry_after_s = 1


class RequestValidationError(ServiceError):
    """The body is not JSON, or does not match the schema."""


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
    cpgm.ExpansionLimit: ("EXPANSION_LIMIT", 422),
    # A search is cancelled only when the service shuts down: retry elsewhere.
    cpgm.Cancelled: ("OVERLOADED", 503),
    MapNotFound: ("MAP_NOT_FOUND", 404),
    PayloadTooLarge: ("PAYLOAD_TOO_LARGE", 413),
    Unauthorized: ("UNAUTHORIZED", 401),
    Overloaded: ("OVERLOADED", 503),
}
"""Exception type -> (code, HTTP status). Looked up along the exception's MRO."""

INTERNAL_ERROR = ("INTERNAL_ERROR", 500)


@dataclass(frozen=True, slots=True)
class ErrorInfo:
    """A failure as both transports answer it."""

    code: str
    status: int
    message: str
    details: dict[str, Any] = field(default_factory=dict)
    headers: dict[str, str] = field(default_factory=dict)

    def body(self) -> dict[str, Any]:
        return {"error": {"code": self.code, "message": self.message, "details": self.details}}


def describe(exc: BaseException) -> ErrorInfo:
    """The code, status, message and details that ``exc`` is answered with."""
    code, status = next(
        (ERROR_TABLE[kind] for kind in type(exc).__mro__ if kind in ERROR_TABLE), INTERNAL_ERROR
    )
    headers: dict[str, str] = {}
    if isinstance(exc, pydantic.ValidationError):
        message = f"request does not match the schema ({exc.error_count()} errors)"
        details: dict[str, Any] = {"errors": _validation_errors(exc)}
    elif isinstance(exc, cpgm.CpgmError | ServiceError):
        message, details = exc.message, dict(exc.details)
    else:
        message, details = "internal error", {"type": type(exc).__name__}
    if status == 503:
        headers["Retry-After"] = str(Overloaded.retry_after_s)
        details.setdefault("retry_after_s", Overloaded.retry_after_s)
    return ErrorInfo(code, status, message, _json_safe(details), headers)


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


def _validation_errors(exc: pydantic.ValidationError) -> list[dict[str, Any]]:
    # Without "input": it may be a whole grid.
    return [
        {"loc": list(error["loc"]), "msg": error["msg"], "type": error["type"]}
        for error in exc.errors(include_url=False, include_input=False)
    ][:50]
