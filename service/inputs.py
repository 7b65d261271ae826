"""Request bodies in the forms robots send them: JSON, gzip-compressed, or map_server uploads.

Decoding runs on a worker thread, with every size bounded, and obeys the request's
bound (:mod:`service.work`: its cancel flag and deadline) between bounded steps:

- ``Content-Encoding: gzip`` (or, over zenoh, a payload that starts with the
  gzip magic bytes) is decompressed, and the decompressed size counts against
  the body limit: a small bomb is refused as soon as it would grow past it. One
  gzip stream: bytes after its end (a second member) are refused.
- ``multipart/form-data`` with the parts ``request`` (the route's JSON body),
  ``image`` (a map_server PGM, PNG or BMP) and ``yaml`` (its map_server YAML; without
  it, the request's ``map`` holds the image's settings); or ``request`` and
  ``movingai`` (a MovingAI ``.map``; the request's ``map`` gives its resolution).
  Map files are untrusted input: sizes come from headers and are checked against
  ``CPGM_MAX_CELLS`` before anything is decoded, the YAML is read by a loader that
  takes map_server's keys only (:func:`cpgm.parse_map_yaml`) and its numbers get the
  JSON bounds (:class:`~service.models.MapFileSettings`), and every decoder error is a
  ``VALIDATION_ERROR`` that names the part.
- Anything else is JSON (``application/json``, or no content type).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import pydantic
from python_multipart.exceptions import ParseError
from python_multipart.multipart import MultipartParser, parse_options_header

import cpgm
from cpgm.checkpoint import Checkpoint
from service import models, work
from service.convert import map_from_image, map_server_fields
from service.errors import (
    PayloadTooLarge,
    RequestValidationError,
    UnsupportedMediaType,
    validation_error_list,
)

__all__ = [
    "ACCEPTED",
    "MAX_QUERY_BYTES",
    "PARTS",
    "Decoded",
    "accepts_gzip",
    "check_query_size",
    "decode_body",
    "decode_query",
]

ACCEPTED = (
    "application/json, or multipart/form-data with the parts request (JSON), image "
    "(map_server PGM, PNG or BMP) and yaml (its map_server YAML), or request and movingai "
    "(a .map); gzip with Content-Encoding: gzip"
)
"""The body forms the routes take, for error messages."""

_GZIP_MAGIC = b"\x1f\x8b"
PARTS = frozenset({"request", "image", "yaml", "movingai"})
_MAX_PART_HEADERS = 8


@dataclass(frozen=True, slots=True)
class Decoded:
    """A body ready for its route: the JSON, and what a multipart upload carried besides."""

    json: bytes | bytearray
    upload: cpgm.OccupancyMap | None = None
    """The map of a ``yaml`` and ``image`` pair."""
    image: bytes | None = None
    """An ``image`` without ``yaml``: the JSON's ``map`` holds its settings."""
    movingai: str | None = None
    """A MovingAI ``.map`` document: the JSON's ``map`` holds its ``resolution``."""
    cells: npt.NDArray[np.int8] | None = None
    """The map's ``grid`` (2-D) or ``data`` (flat) list, read from the bytes
    (:mod:`service.json_lists`); the JSON holds a placeholder instead."""
    cells_form: Literal["grid", "data"] | None = None


def decode_body(
    body: bytes | bytearray,
    content_type: str | None,
    content_encoding: str | None,
    *,
    max_bytes: int,
    max_cells: int,
    max_yaml_bytes: int = cpgm.mapfiles.MAX_MAP_YAML_CHARS,
) -> Decoded:
    """The JSON (and upload) of a body, whatever its encoding and form."""
    check = work.checkpoint()
    body = _decompressed(body, content_encoding, max_bytes, check)
    media = (content_type or "application/json").split(";", 1)[0].strip().lower()
    if media == "multipart/form-data":
        return _from_multipart(body, content_type or "", max_cells, max_yaml_bytes, check)
    if media != "application/json" and not media.endswith("+json"):
        raise UnsupportedMediaType(
            f"a body of type {_shown(media)} is not taken here: send {ACCEPTED}",
            content_type=_shown(media),
        )
    return Decoded(body)


MAX_QUERY_BYTES = 16_384
"""Largest payload of an operation without a body (its query parameters as a JSON object:
``ImageRequest`` has five short fields), refused by its size before it is read."""


def check_query_size(size: int) -> None:
    """Refuse the payload of an operation without a body when it is over
    :data:`MAX_QUERY_BYTES` (a zenoh payload's size is known before it is copied)."""
    if size > MAX_QUERY_BYTES:
        raise PayloadTooLarge(
            f"a payload of {size} bytes is over the {MAX_QUERY_BYTES} the query parameters "
            "of this operation take (a JSON object of its few fields)",
            bytes=size,
            max_bytes=MAX_QUERY_BYTES,
        )


def decode_query(body: bytes | bytearray | None, max_bytes: int) -> bytes | bytearray:
    """The JSON object of a route without a body: its query parameters, or a zenoh payload
    (gzip-compressed or not, at most :data:`MAX_QUERY_BYTES` decompressed); nothing, or
    blanks, is ``{}``."""
    if body is None or not body.strip():
        return b"{}"
    limit = min(max_bytes, MAX_QUERY_BYTES)
    check_query_size(len(body))
    return _decompressed(body, None, limit, work.checkpoint())


def accepts_gzip(accept_encoding: str | None) -> bool:
    """Whether an ``Accept-Encoding`` header lets the answer come gzip-compressed.

    RFC 9110, 12.5.3: ``gzip`` (or ``x-gzip``) named with a ``q`` above 0, or
    ``*`` above 0 when gzip is not named; ``q=0`` means "not acceptable".

    >>> accepts_gzip("gzip, deflate"), accepts_gzip("gzip;q=0"), accepts_gzip("*;q=0.5")
    (True, False, True)
    """
    star: bool | None = None
    for item in (accept_encoding or "").split(",")[:_MAX_CODINGS]:
        coding, _, parameters = item.partition(";")
        weight = 1.0
        for parameter in parameters.split(";"):
            name, _, value = parameter.partition("=")
            if name.strip().lower() == "q":
                try:
                    weight = float(value.strip())
                except ValueError:
                    weight = 0.0
                weight = weight if math.isfinite(weight) and 0.0 <= weight <= 1.0 else 0.0
        coding = coding.strip().lower()
        if coding in ("gzip", "x-gzip"):
            return weight > 0.0
        if coding == "*":
            star = weight > 0.0
    return bool(star)


_MAX_CODINGS = 64
_INFLATE_STEP = 4 << 20  # bytes of output between two checkpoints
_SHOWN_CHARS = 64


def _shown(text: str) -> str:
    """``text`` cut to a few dozen characters, to repeat in an error."""
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def _decompressed(
    body: bytes | bytearray, content_encoding: str | None, max_bytes: int, check: Checkpoint
) -> bytes | bytearray:
    encoding = (content_encoding or "").strip().lower()
    if encoding in ("", "identity") and not body.startswith(_GZIP_MAGIC):
        return body
    if encoding not in ("", "identity", "gzip", "x-gzip"):
        raise UnsupportedMediaType(
            f"Content-Encoding {_shown(encoding)} is not taken here: send gzip or nothing",
            content_encoding=_shown(encoding),
        )
    inflater = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
    plain = bytearray()
    data: bytes | bytearray | memoryview = body
    try:
        while not inflater.eof:
            check()
            # One byte past the limit is enough to know the body is too large.
            piece = inflater.decompress(data, min(_INFLATE_STEP, max_bytes + 1 - len(plain)))
            plain += piece
            data = inflater.unconsumed_tail
            if len(plain) > max_bytes:
                raise PayloadTooLarge(
                    f"the body decompresses to more than the limit of {max_bytes} bytes",
                    max_bytes=max_bytes,
                )
            if not piece and not data:
                break
    except zlib.error as exc:
        raise RequestValidationError(f"the body is not valid gzip: {exc}") from None
    if not inflater.eof:
        raise RequestValidationError("the gzip body is truncated")
    if inflater.unused_data:
        raise RequestValidationError(
            "the gzip body goes on after its end (a second gzip member, or other bytes): "
            "send one gzip stream and nothing after it",
            trailing_bytes=len(inflater.unused_data),
        )
    return plain


def _from_multipart(
    body: bytes | bytearray,
    content_type: str,
    max_cells: int,
    max_yaml_bytes: int,
    check: Checkpoint,
) -> Decoded:
    parts = _parts(body, content_type, check)
    unknown = set(parts) - PARTS
    if unknown:
        raise RequestValidationError(
            f"unknown multipart parts {sorted(unknown)}: send request, image and yaml",
            parts=sorted(parts),
        )
    if "request" not in parts:
        raise RequestValidationError("a multipart body needs a request part (the JSON body)")
    image = parts.get("image")
    if "movingai" in parts:
        document = parts["movingai"]
        height, width = cpgm.movingai_size(document[:_MOVINGAI_HEAD_BYTES], "the movingai part")
        if height * width > max_cells:  # before the body is looked at
            raise PayloadTooLarge(
                f"map of {height * width} cells is over the limit of {max_cells}",
                cells=height * width,
                max_cells=max_cells,
            )
        return Decoded(parts["request"], movingai=_text(document, "movingai"))
    if "yaml" in parts:
        if image is None:
            raise RequestValidationError("a yaml part needs the image it describes (image part)")
        settings = _yaml_settings(parts["yaml"], max_yaml_bytes, check)
        upload = map_from_image(image, settings, max_cells, source="the image part")
        return Decoded(parts["request"], upload=upload)
    return Decoded(parts["request"], image=image)


_MOVINGAI_HEAD_BYTES = 4096  # the header's few lines


def _yaml_settings(part: bytes, max_bytes: int, check: Checkpoint) -> cpgm.MapServerSettings:
    """The map_server settings of a ``yaml`` part, within the bounds of the JSON form."""
    if len(part) > max_bytes:
        raise PayloadTooLarge(
            f"the yaml part is {len(part)} bytes, over the limit of {max_bytes} "
            "(CPGM_MAX_MAP_YAML_BYTES): a map_server YAML is a few lines",
            bytes=len(part),
            max_bytes=max_bytes,
        )
    text = _text(part, "yaml")
    _, settings = cpgm.parse_map_yaml(text, "the yaml part", max_chars=max_bytes, check=check)
    fields = map_server_fields(settings)
    try:
        models.MapFileSettings.model_validate(fields)
    except pydantic.ValidationError as exc:
        errors = exc.errors(include_url=False, include_input=False)
        where = ".".join(map(str, errors[0]["loc"]))
        raise RequestValidationError(
            f"the yaml part's {where} is out of bounds: {errors[0]['msg']} (the bounds of "
            "the JSON form, docs/api.md)",
            errors=validation_error_list(
                {**error, "loc": ("yaml", *error["loc"])} for error in errors
            ),
        ) from None
    return settings


def _text(part: bytes, name: str) -> str:
    try:
        return part.decode("utf-8")
    except UnicodeDecodeError:
        raise RequestValidationError(
            f"the {name} part is not text, it looks like an image: send the map's {name} "
            "file there, and a map_server PGM or PNG as the image part"
        ) from None


_FEED_BYTES = 1 << 20  # the parser gets the body in pieces: none holds the GIL long


def _parts(body: bytes | bytearray, content_type: str, check: Checkpoint) -> dict[str, bytes]:
    """The named parts of a ``multipart/form-data`` body."""
    _, options = parse_options_header(content_type)
    boundary = options.get(b"boundary")
    if not boundary:
        raise RequestValidationError("a multipart/form-data body needs its boundary parameter")
    parts: dict[str, bytes] = {}
    headers: dict[bytes, bytes] = {}
    field = value = b""
    data: list[bytes] = []

    def on_header_field(chunk: bytes, start: int, end: int) -> None:
        nonlocal field
        field += chunk[start:end]

    def on_header_value(chunk: bytes, start: int, end: int) -> None:
        nonlocal value
        value += chunk[start:end]

    def on_header_end() -> None:
        nonlocal field, value
        headers[field.lower()] = value
        field = value = b""

    def on_part_data(chunk: bytes, start: int, end: int) -> None:
        data.append(chunk[start:end])

    def on_part_end() -> None:
        _, disposition = parse_options_header(headers.get(b"content-disposition", b""))
        name = disposition.get(b"name", b"").decode("utf-8", "replace")
        if not name:
            raise RequestValidationError("every multipart part needs a name")
        if name in parts:
            raise RequestValidationError(f"the multipart part {name} is sent twice")
        parts[name] = b"".join(data)
        headers.clear()
        data.clear()

    parser = MultipartParser(
        boundary,
        {
            "on_header_field": on_header_field,
            "on_header_value": on_header_value,
            "on_header_end": on_header_end,
            "on_part_data": on_part_data,
            "on_part_end": on_part_end,
        },
        max_header_count=_MAX_PART_HEADERS,
    )
    try:
        view = memoryview(body)
        for start in range(0, len(body), _FEED_BYTES):
            check()
            parser.write(bytes(view[start : start + _FEED_BYTES]))
        parser.finalize()
    except ParseError as exc:
        raise RequestValidationError(f"the multipart body is malformed: {exc}") from None
    return parts
