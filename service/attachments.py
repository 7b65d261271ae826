"""A zenoh query's attachment, read as untrusted input.

The attachment is a JSON object, every field optional::

    {"api_key": "...", "request_id": "...", "timeout_ms": 10000}

It comes from anyone who reaches the zenoh network, before the API key is known
to be right, so it is read with every size bounded, and every failure is a
:class:`~service.errors.RequestValidationError` (``VALIDATION_ERROR``, 422) that the
transport answers and counts like any refused query:

- over :data:`MAX_ATTACHMENT_BYTES` (checked before the bytes are copied);
- not UTF-8, or not JSON (nesting deeper than :data:`_MAX_DEPTH`, whose parse would
  overflow the stack, is not even tried);
- not an object, an unknown field, a field of the wrong type (``NaN`` and
  ``Infinity`` are refused as their field's value), text with a lone surrogate
  (``"\\ud800"``: it can be neither compared with the key nor logged);
- ``timeout_ms`` not a finite number in ``(0, MAX_TIMEOUT_MS]`` (an integer of a
  thousand digits is refused without being made a float).

No value is repeated in an error at more than a few dozen characters.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Protocol

from service.errors import RequestValidationError

__all__ = ["MAX_ATTACHMENT_BYTES", "MAX_TIMEOUT_MS", "Attachment", "read_attachment"]

MAX_ATTACHMENT_BYTES = 16_384
"""An attachment holds three short fields: anything longer is not one."""
MAX_TIMEOUT_MS = 1e9
"""The longest deadline taken [ms] (11.6 days; a longer one says "no deadline" wrongly)."""
_MAX_DEPTH = 8
"""Brackets open at once: an attachment has one level; 5000 made Python's parser overflow."""
_FIELDS = ("api_key", "request_id", "timeout_ms")
_SHOWN_CHARS = 40
_SHAPE = '{"api_key": "...", "request_id": "...", "timeout_ms": ...}'


class Received(Protocol):
    """What a transport received: its size first, then its bytes (zenoh's ``ZBytes``)."""

    def __len__(self) -> int: ...

    def to_bytes(self) -> bytes: ...


@dataclass(frozen=True, slots=True)
class Attachment:
    """The fields of an attachment (each ``None`` when not sent)."""

    api_key: str | None = None
    request_id: str | None = None
    timeout_ms: float | None = None


def read_attachment(raw: bytes | Received | None) -> Attachment:
    """The attachment of a query (``None``: there was none), its size checked before its
    bytes are copied (``raw.to_bytes()``, for what a transport received).

    >>> read_attachment(b'{"request_id": "r1", "timeout_ms": 250}')
    Attachment(api_key=None, request_id='r1', timeout_ms=250.0)
    >>> read_attachment(b"[" * 5000).timeout_ms
    Traceback (most recent call last):
    ...
    service.errors.RequestValidationError: the query attachment nests brackets deeper than 8...
    """
    if raw is None:
        return Attachment()
    if len(raw) > MAX_ATTACHMENT_BYTES:
        raise RequestValidationError(
            f"the query attachment is over {MAX_ATTACHMENT_BYTES} bytes: it holds only {_SHAPE}",
            bytes=len(raw),
            max_bytes=MAX_ATTACHMENT_BYTES,
        )
    data = raw if isinstance(raw, bytes) else raw.to_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RequestValidationError(
            f"the query attachment is not UTF-8 (byte {exc.start}): it must be {_SHAPE}"
        ) from None
    if _depth(text) > _MAX_DEPTH:
        raise RequestValidationError(
            f"the query attachment nests brackets deeper than {_MAX_DEPTH}: it must be {_SHAPE}"
        )
    try:
        # NaN and Infinity are read (as floats) only so that the field they are in is named.
        fields = json.loads(text, parse_constant=float)
    except ValueError as exc:
        raise RequestValidationError(
            f"the query attachment is not JSON ({_cut(str(exc))}): it must be {_SHAPE}"
        ) from None
    if not isinstance(fields, dict):
        raise RequestValidationError(f"the query attachment must be a JSON object {_SHAPE}")
    unknown = sorted(set(fields) - set(_FIELDS))
    if unknown:
        raise RequestValidationError(
            f"the query attachment has the field {_shown(unknown[0])}: it takes "
            f"{', '.join(_FIELDS)}",
            field=_cut(unknown[0]),
        )
    return Attachment(
        api_key=_text(fields, "api_key"),
        request_id=_text(fields, "request_id"),
        timeout_ms=_timeout_ms(fields.get("timeout_ms")),
    )


def _depth(text: str) -> int:
    """The most brackets open at once in ``text`` (over-counting those inside strings)."""
    deepest = depth = 0
    for char in text:
        if char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _text(fields: dict[str, Any], name: str) -> str | None:
    value = fields.get(name)
    if value is None:
        return None
    if not isinstance(value, str):
        raise RequestValidationError(
            f"the attachment's {name} must be text, not {type(value).__name__}",
            field=name,
        )
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise RequestValidationError(
            f"the attachment's {name} holds a lone surrogate (an escape such as \\ud800 "
            "that is no character): send it as text",
            field=name,
        ) from None
    return value


def _timeout_ms(value: object) -> float | None:
    if value is None:
        return None
    # An int first: a thousand digits would overflow a float conversion.
    number = value if isinstance(value, float) else None
    if isinstance(value, int) and not isinstance(value, bool) and 0 < value <= MAX_TIMEOUT_MS:
        number = float(value)
    if number is None or not (math.isfinite(number) and 0.0 < number <= MAX_TIMEOUT_MS):
        raise RequestValidationError(
            "the attachment's timeout_ms must be a number of milliseconds > 0 and at most "
            f"{MAX_TIMEOUT_MS:g} (the time the querier waits for the reply)",
            timeout_ms=_cut(str(value) if not isinstance(value, int) else _int_text(value)),
        )
    return number


def _int_text(value: int) -> str:
    """``str(value)``, or its digit count: ``str`` of a very long int raises (Python 3.11)."""
    return (
        str(value)
        if abs(value) < 10**_SHOWN_CHARS
        else f"an integer of more than {_SHOWN_CHARS} digits"
    )


def _cut(text: str) -> str:
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def _shown(text: str) -> str:
    return repr(_cut(text))
