"""service.attachments: a zenoh query's attachment, read as untrusted input."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from service.attachments import MAX_ATTACHMENT_BYTES, Attachment, read_attachment
from service.errors import RequestValidationError, describe


def test_the_three_fields_are_read() -> None:
    raw = b'{"api_key": "k", "request_id": "robot-7:1", "timeout_ms": 250}'
    assert read_attachment(raw) == Attachment("k", "robot-7:1", 250.0)
    assert read_attachment(None) == Attachment()
    assert read_attachment(b"{}") == Attachment()
    assert read_attachment(b'{"timeout_ms": 0.5}').timeout_ms == 0.5


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        (b"[" * 5000, "nests brackets deeper"),
        (b'{"timeout_ms": 1' + b"0" * 400 + b"}", "timeout_ms must be a number"),
        (b'{"timeout_ms": 1' + b"0" * 20_000 + b"}", "over 16384 bytes"),
        (b'{"timeout_ms": 1' + b"0" * 5000 + b"}", "is not JSON"),  # past Python's 4300 digits
        (b'{"api_key": "\\ud800"}', "lone surrogate"),
        (b'{"request_id": "\\udfff"}', "lone surrogate"),
        (b'{"api_key": "\xff"}', "not UTF-8"),
        (b'{"timeout_ms": NaN}', "timeout_ms must be"),
        (b'{"timeout_ms": Infinity}', "timeout_ms must be"),
        (b'{"api_key": -Infinity}', "api_key must be text"),
        (b'{"timeout_ms": 1e400}', "timeout_ms must be"),
        (b'{"timeout_ms": true}', "timeout_ms must be"),
        (b'{"timeout_ms": -1}', "timeout_ms must be"),
        (b'{"timeout_ms": "250"}', "timeout_ms must be"),
        (b'{"api_key": 12}', "api_key must be text"),
        (b'{"request_id": ["x"]}', "request_id must be text"),
        (b'{"apikey": "k"}', "the field 'apikey'"),
        (b"[1, 2]", "must be a JSON object"),
        (b"", "not JSON"),
        (b" " * (MAX_ATTACHMENT_BYTES + 1), "over 16384 bytes"),
    ],
)
def test_every_malformed_attachment_is_a_validation_error(raw: bytes, message: str) -> None:
    with pytest.raises(RequestValidationError, match=message) as caught:
        read_attachment(raw)
    info = describe(caught.value)
    assert (info.code, info.status) == ("VALIDATION_ERROR", 422)
    assert len(info.json()) < 1024  # nothing of the attachment repeated at length


@settings(max_examples=300, deadline=None)
@given(raw=st.binary(max_size=600) | st.builds(
    lambda value: json.dumps(value).encode(),
    st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(),
                 lambda children: st.lists(children) | st.dictionaries(st.text(), children)),
))  # fmt: skip
def test_any_bytes_are_an_attachment_or_a_validation_error(raw: bytes) -> None:
    refused: RequestValidationError | None = None
    try:
        read_attachment(raw)
    except RequestValidationError as exc:  # anything else fails the test
        refused = exc
    if refused is not None:
        assert len(describe(refused).json()) < 1024
