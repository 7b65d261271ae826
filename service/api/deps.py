"""What every route shares, as dependency aliases, and the one way a route reaches the handler.

Routes that take a body read it raw and hand it to the worker pool, which
parses, validates and plans; the event loop only moves bytes. Everything else
about a request's way in (its id, the API key before the body, the body's size,
the worker pool) is :mod:`service.admission`'s.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
from concurrent.futures import Future
from typing import Annotated, Any

from fastapi import Depends, Header, Request, Response
from pydantic import BaseModel
from starlette.requests import ClientDisconnect
from starlette.types import Receive

from service import models
from service.admission import Admission
from service.api.examples import multipart
from service.cancel import CancelToken
from service.errors import ClientDisconnected, ServiceError, operation_codes
from service.handler import Call, Reply
from service.inputs import accepts_gzip
from service.operations import Operation
from service.runtime import ServiceRuntime

__all__ = [
    "ApiKey",
    "RequestId",
    "Runtime",
    "answer",
    "error_responses",
    "json_response",
    "request_body",
]

JSON = "application/json"


async def _runtime(request: Request) -> ServiceRuntime:
    # async: FastAPI runs a plain ``def`` dependency on its thread pool, a thread hop per request.
    runtime: ServiceRuntime = request.app.state.runtime
    return runtime


Runtime = Annotated[ServiceRuntime, Depends(_runtime)]
RequestId = Annotated[str | None, Header(alias="x-request-id")]
"""The caller's request id, as sent (the admission cleans it)."""
ApiKey = Annotated[str | None, Header(alias="x-api-key")]


async def answer(
    request: Request,
    runtime: ServiceRuntime,
    operation: Operation,
    api_key: str | None,
    request_id: str | None,
) -> Response:
    """Admit the request (:mod:`service.admission`), read its body when the operation
    takes one, and answer it on a worker.

    An operation without a body gets its query parameters as a JSON object
    instead (the handler validates them, after the API key).

    When the client disconnects before its answer, its work is cancelled: still
    queued, it never starts; running, its search stops (:mod:`service.cancel`).
    """
    admission = runtime.admission
    headers = request.headers
    call = admission.begin(
        operation.name, "http", request_id=request_id, api_key=api_key, path=request.path_params
    )
    try:
        if operation.takes_body:
            declared = headers.get("content-length")
            size = int(declared) if declared is not None and declared.isdigit() else None
            admission.check(call, size)
            call = dataclasses.replace(
                call,
                body=await _read_body(request, admission),
                content_type=headers.get("content-type"),
                content_encoding=headers.get("content-encoding"),
            )
        else:
            admission.check(call)
            call = dataclasses.replace(call, body=json.dumps(dict(request.query_params)).encode())
        call = dataclasses.replace(
            call,
            accept_gzip=accepts_gzip(headers.get("accept-encoding")),
            cancel=CancelToken(),
        )
        reply = await _unless_gone(request.receive, admission.submit(call), call)
    except ServiceError as exc:
        reply = admission.refuse(exc, call)
    return json_response(reply, call.request_id)


async def _unless_gone(receive: Receive, work: Future[Reply], call: Call) -> Reply:
    """The reply of ``work``; if the client goes first, the work is cancelled."""
    answer: asyncio.Future[Reply] = asyncio.wrap_future(work)
    gone: asyncio.Future[None] = asyncio.ensure_future(_disconnected(receive))
    await asyncio.wait((answer, gone), return_when=asyncio.FIRST_COMPLETED)
    if answer.done():
        gone.cancel()
        return answer.result()
    if work.cancel():
        raise ClientDisconnected("the caller disconnected while its request was queued")
    assert call.cancel is not None
    call.cancel.cancel()
    # Wait for the worker to stop, so its body's bytes stay counted until then.
    with contextlib.suppress(asyncio.CancelledError):
        return await answer
    raise ClientDisconnected("the caller disconnected")


async def _disconnected(receive: Receive) -> None:
    """Return once the client has gone (it returns: a task that raised and was not awaited
    would be logged as "Task exception was never retrieved" on every disconnect)."""
    while (await receive())["type"] != "http.disconnect":
        pass


async def _read_body(request: Request, admission: Admission) -> bytearray:
    """The body, refused with PAYLOAD_TOO_LARGE as soon as it is over the limit.

    Chunks are appended to one buffer as they come, so the event loop never
    copies a whole body at once.
    """
    body = bytearray()
    try:
        async for chunk in request.stream():
            admission.check_size(len(body) + len(chunk), declared=False)
            body += chunk
    except ClientDisconnect:
        raise ClientDisconnected("the caller disconnected while sending its body") from None
    return body


def json_response(reply: Reply, request_id: str) -> Response:
    """The HTTP response of a reply (JSON, or the PNG of an image route)."""
    return Response(
        reply.body,
        status_code=reply.status,
        media_type=reply.media_type,
        headers={**reply.headers, "X-Request-ID": request_id},
    )


def error_responses(ok: type[Any], *errors: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI responses: ``ok`` on 200, the error body on each status of ``errors``."""
    responses: dict[int | str, dict[str, Any]] = {200: {"model": ok}}
    for status in errors:
        codes = ", ".join(operation_codes(status))
        responses[status] = {
            "model": models.ErrorBody,
            "description": f"{codes} (docs/api.md, Errors)",
        }
    return responses


def request_body(
    model: type[BaseModel], examples: dict[str, dict[str, Any]], upload_example: dict[str, Any]
) -> dict[str, Any]:
    """``openapi_extra`` declaring the body the route reads itself: ``model`` as JSON (with
    ``examples``), or a map_server upload as multipart/form-data (``upload_example``: its
    ``request`` part)."""
    schema = {"$ref": f"#/components/schemas/{model.__name__}"}
    return {
        "requestBody": {
            "required": True,
            "content": {
                JSON: {"schema": schema, "examples": examples},
                "multipart/form-data": multipart(upload_example),
            },
        }
    }
