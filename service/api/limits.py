"""ASGI middleware: admit request bodies by their bytes before a byte of them is read.

See :mod:`service.admission`. A refused request is answered ``OVERLOADED`` (503,
``Retry-After``) with ``Connection: close``: its body stays unread, so the
connection cannot carry another request.
"""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.errors import Overloaded
from service.handler import UNMATCHED
from service.operations import on_http
from service.runtime import ServiceRuntime

__all__ = ["BodyAdmission", "route_of"]


def route_of(method: str, path: str) -> str:
    """The metrics label of a request: its operation's name, or ``unmatched``."""
    operation = on_http(method, path)
    return UNMATCHED if operation is None else operation.name


class BodyAdmission:
    """Reserve each body's declared bytes in the runtime's :class:`BodyBudget` first."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        runtime: ServiceRuntime | None = None
        if scope["type"] == "http":
            runtime = getattr(scope["app"].state, "runtime", None)
        if runtime is None:
            await self.app(scope, receive, send)
            return
        headers = dict(scope["headers"])
        declared = headers.get(b"content-length", b"")
        reserved = int(declared) if declared.isdigit() else 0
        if reserved > runtime.settings.max_body_bytes:
            reserved = 0  # the route refuses it (413) without reading it
        budget = runtime.bodies
        try:
            budget.reserve(reserved)
        except Overloaded as exc:
            await _refuse(runtime, scope, headers, exc, send)
            return
        has_body = (declared.isdigit() and int(declared) > 0) or b"transfer-encoding" in headers
        body_done = not has_body

        async def counted_receive() -> Message:
            nonlocal reserved, body_done
            message = await receive()
            if message["type"] == "http.request":
                body_done = not message.get("more_body", False)
                size = len(message.get("body", b""))
                # Chunked bodies reserve as they come; declared ones reserved it all.
                if not declared.isdigit() and size:
                    budget.reserve(size)
                    reserved += size
            return message

        async def closing_send(message: Message) -> None:
            if message["type"] == "http.response.start" and not body_done:
                message["headers"] = [*message.get("headers", []), (b"connection", b"close")]
            await send(message)

        try:
            await self.app(scope, counted_receive, closing_send)
        finally:
            budget.release(reserved)


async def _refuse(
    runtime: ServiceRuntime,
    scope: Scope,
    headers: dict[bytes, bytes],
    exc: Overloaded,
    send: Send,
) -> None:
    request_id = headers.get(b"x-request-id", b"").decode("latin-1")
    call = runtime.admission.begin(route_of(scope["method"], scope["path"]), "http",
                                   request_id=request_id)  # fmt: skip
    reply = runtime.admission.refuse(exc, call)
    response_headers = [
        (b"content-type", reply.media_type.encode()),
        (b"content-length", str(len(reply.body)).encode()),
        (b"x-request-id", call.request_id.encode()),
        (b"connection", b"close"),
        *((name.lower().encode(), value.encode()) for name, value in reply.headers.items()),
    ]
    await send({"type": "http.response.start", "status": reply.status, "headers": response_headers})
    await send({"type": "http.response.body", "body": reply.body})
