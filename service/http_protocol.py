"""uvicorn's httptools protocol with the timeouts and limits it lacks, and JSON errors.

uvicorn times out an idle keep-alive connection only after a first response:
a connection that never sends a request, sends half its headers, or stops in
the middle of its body is held forever (a slowloris holds every socket it
opens). This protocol adds

- a header timeout (``CPGM_HTTP_HEADER_TIMEOUT_S``): from the connection's first
  byte, or the next request's, to the end of its headers;
- a body timeout (``CPGM_HTTP_BODY_TIMEOUT_S``): the longest pause between two
  pieces of a body, while the app is waiting for it;
- a bound on the request line and headers (``CPGM_HTTP_MAX_HEADER_BYTES``);

and answers what the HTTP parser refuses (a malformed ``Content-Length``, a
broken request line) with the service's JSON error body instead of plain text.
Every such answer is counted in ``cpgm_requests_total`` (route ``unmatched``).

uvicorn has no supported way to do any of this: the class subclasses its private
``HttpToolsProtocol``, copies its ``data_received`` and reads its private fields
(:data:`UVICORN_SURFACE`). So the uvicorn versions taken are bounded in
``pyproject.toml``, and ``tests/service/test_http_protocol.py`` fails, naming what
changed, when a uvicorn release changes any of that surface.
"""

from __future__ import annotations

import asyncio
import http
from collections.abc import Callable
from typing import Any

import httptools
from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from service.errors import BadRequest, RequestTimeout, ServiceError, describe
from service.settings import HttpSettings

__all__ = ["UVICORN_SURFACE", "Refuse", "protocol_class"]

UVICORN_SURFACE = (
    "__init__",
    "connection_made",
    "connection_lost",
    "data_received",
    "on_message_begin",
    "on_url",
    "on_header",
    "on_headers_complete",
    "on_body",
    "on_message_complete",
    "send_400_response",
    "_unset_keepalive_if_required",
    "_should_upgrade",
    "handle_websocket_upgrade",
    "_unsupported_upgrade_warning",
)
"""The methods of uvicorn's ``HttpToolsProtocol`` this protocol overrides, copies or calls
(and, through them, the fields it reads: ``parser``, ``flow``, ``cycle``, ``transport``,
``loop``, ``headers``)."""

Refuse = Callable[[ServiceError], bytes]
"""Count a refusal and return its JSON error body."""


class _HeadersTooLarge(Exception):
    pass


def _describe_only(error: ServiceError) -> bytes:
    return describe(error).json()


def protocol_class(settings: HttpSettings, refuse: Refuse = _describe_only) -> type[Any]:
    """The protocol class for ``uvicorn.Config(http=...)``."""
    header_timeout_s = settings.header_timeout_s
    body_timeout_s = settings.body_timeout_s
    max_header_bytes = settings.max_header_bytes

    class TimedHttpToolsProtocol(HttpToolsProtocol):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self._timer: asyncio.TimerHandle | None = None
            self._header_bytes = 0

        # ------------------------------------------------------------ timers
        def _arm(self, delay_s: float, waiting_for: str) -> None:
            self._disarm()
            self._timer = self.loop.call_later(delay_s, self._expired, waiting_for)

        def _disarm(self) -> None:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None

        def _expired(self, waiting_for: str) -> None:
            self._timer = None
            if self.transport.is_closing():
                return
            if waiting_for == "body" and self.flow.read_paused:
                # The app is not reading: a pause that is not the client's.
                self._arm(body_timeout_s, waiting_for)
                return
            limit = header_timeout_s if waiting_for == "headers" else body_timeout_s
            self._send_error(
                RequestTimeout(
                    f"the request's {waiting_for} did not arrive within {limit:g} s "
                    f"(CPGM_HTTP_{waiting_for.upper()}_TIMEOUT_S): send it at once",
                    timeout_s=limit,
                )
            )

        # ------------------------------------------------------- connection
        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            self._arm(header_timeout_s, "headers")

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            super().connection_lost(exc)

        def data_received(self, data: bytes) -> None:
            self._unset_keepalive_if_required()
            try:
                self.parser.feed_data(data)
            except httptools.HttpParserUpgrade:
                if self._should_upgrade():
                    self.handle_websocket_upgrade()
                else:
                    self._unsupported_upgrade_warning()
            except httptools.HttpParserError as exc:
                if isinstance(exc.__context__, _HeadersTooLarge):
                    message = (
                        f"the request line and headers are over {max_header_bytes} bytes "
                        "(CPGM_HTTP_MAX_HEADER_BYTES): send a shorter URL (parameters in "
                        "the body) and fewer headers"
                    )
                else:
                    message = (
                        f"the HTTP request could not be read ({exc}): check the request "
                        "line, the headers and Content-Length (a decimal byte count)"
                    )
                self._send_error(BadRequest(message))

        # ---------------------------------------------------- parser events
        def on_message_begin(self) -> None:
            super().on_message_begin()
            self._header_bytes = 0
            if self._timer is None:
                self._arm(header_timeout_s, "headers")

        def on_url(self, url: bytes) -> None:
            self._count_header_bytes(len(url))
            super().on_url(url)

        def on_header(self, name: bytes, value: bytes) -> None:
            self._count_header_bytes(len(name) + len(value) + 4)
            super().on_header(name, value)

        def _count_header_bytes(self, size: int) -> None:
            self._header_bytes += size
            if self._header_bytes > max_header_bytes:
                raise _HeadersTooLarge

        def on_headers_complete(self) -> None:
            self._disarm()
            super().on_headers_complete()
            headers = dict(self.headers)
            declared = headers.get(b"content-length", b"0")
            if (declared.isdigit() and int(declared) > 0) or b"transfer-encoding" in headers:
                self._arm(body_timeout_s, "body")

        def on_body(self, body: bytes) -> None:
            super().on_body(body)
            if self._timer is not None:
                self._arm(body_timeout_s, "body")

        def on_message_complete(self) -> None:
            self._disarm()
            super().on_message_complete()

        # ------------------------------------------------------------ errors
        def send_400_response(self, msg: str) -> None:
            self._send_error(BadRequest(f"the HTTP request could not be read: {msg}"))

        def _send_error(self, error: ServiceError) -> None:
            """Answer ``error`` as JSON and close, unless the app already answers."""
            self._disarm()
            answering = self.cycle is not None and not self.cycle.response_complete
            if answering and self.cycle.response_started:
                self.transport.close()  # mid-answer: a status line now would corrupt it
                return
            info = describe(error)
            body = refuse(error)
            phrase = http.HTTPStatus(info.status).phrase
            head = (
                f"HTTP/1.1 {info.status} {phrase}\r\n"
                "content-type: application/json\r\n"
                f"content-length: {len(body)}\r\n"
                "connection: close\r\n\r\n"
            )
            self.transport.write(head.encode("latin-1") + body)
            if self.cycle is not None:
                self.cycle.disconnected = True  # the app's own answer goes nowhere
            self.transport.close()

    return TimedHttpToolsProtocol
