"""The ASGI app: routers, the lifespan that runs the service, errors and the OpenAPI document.

Bodies are validated by the same strict models as zenoh payloads, on the
workers, so the OpenAPI request schemas are attached by hand rather than by
FastAPI's own (lax) body parsing.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable
from typing import Any

from fastapi import FastAPI, Request, Response
from fastapi.exceptions import RequestValidationError as FastAPIValidationError
from fastapi.openapi.utils import get_openapi
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

import cpgm
from service.api import docs, ops, routes, viewer
from service.api.deps import json_response
from service.api.limits import BodyAdmission
from service.errors import (
    BadRequest,
    MethodNotAllowed,
    RequestValidationError,
    RouteNotFound,
    ServiceError,
    validation_error_list,
)
from service.operations import OPERATIONS
from service.runtime import ServiceRuntime
from service.settings import Settings

__all__ = ["create_app"]

_REQUEST_MODELS: tuple[type[BaseModel], ...] = tuple(
    operation.request
    for operation in OPERATIONS
    if operation.takes_body and operation.request is not None
)
"""The body models, whose schemas the routes refer to (they read their bodies themselves)."""


def create_app(settings: Settings | None = None) -> FastAPI:
    """The ASGI app. Its runtime (store, pool, transports) lives from startup to shutdown."""
    settings = settings or Settings()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        runtime = ServiceRuntime(settings)
        runtime.open()
        app.state.runtime = runtime
        # Warm up in the background: /healthz answers and /readyz says 503 meanwhile.
        warming = asyncio.create_task(asyncio.to_thread(runtime.warm_up))
        watching = asyncio.create_task(_watch_loop_lag(runtime))
        try:
            yield
        finally:
            watching.cancel()
            runtime.close()
            with contextlib.suppress(BaseException):
                await asyncio.wait_for(warming, timeout=30)

    app = FastAPI(
        title="CPGM planning service",
        version=cpgm.__version__,
        description="Collision probability grid maps and improved A* paths for mobile robots. "
        "The same requests go over Eclipse Zenoh (`<prefix>/plan`, ...). The whole contract, "
        "with units, coordinates (row 0 at the bottom, y up) and error codes, is docs/api.md "
        "in the service's repository.",
        lifespan=lifespan,
        docs_url=None,  # served by service.api.docs, with local assets
        redoc_url=None,
        # Starlette would redirect /plan/ to http://<the Host header>/plan: an open redirect.
        redirect_slashes=False,
    )
    for router in (routes.router, ops.router, docs.router, viewer.router):
        app.include_router(router)
    app.add_middleware(BodyAdmission)
    app.add_exception_handler(StarletteHTTPException, _unmatched)
    app.add_exception_handler(FastAPIValidationError, _invalid)
    app.openapi = _openapi_with_request_models(app)  # type: ignore[method-assign]
    return app


_LAG_PERIOD_S = 0.1


async def _watch_loop_lag(runtime: ServiceRuntime) -> None:
    """Record how late the loop wakes for a 100 ms timer (``cpgm_event_loop_lag_seconds``)."""
    loop = asyncio.get_running_loop()
    while True:
        due = loop.time() + _LAG_PERIOD_S
        await asyncio.sleep(_LAG_PERIOD_S)
        runtime.metrics.loop_lag_seconds.observe(max(0.0, loop.time() - due))


async def _unmatched(request: Request, exc: Exception) -> Response:
    """Unknown routes and methods answer the error shape too, and are counted."""
    status = exc.status_code if isinstance(exc, StarletteHTTPException) else 400
    error: ServiceError
    if status == 404:
        error = RouteNotFound(f"no route {request.method} {request.url.path}")
    elif status == 405:
        error = MethodNotAllowed(f"{request.method} is not allowed on {request.url.path}")
    else:
        detail = exc.detail if isinstance(exc, StarletteHTTPException) else str(exc)
        error = BadRequest(f"the request could not be read: {detail}")
    return _refuse(request, error)


async def _invalid(request: Request, exc: Exception) -> Response:
    errors = exc.errors() if isinstance(exc, FastAPIValidationError) else []
    error = RequestValidationError(
        "request does not match the schema", errors=validation_error_list(errors)
    )
    return _refuse(request, error)


def _refuse(request: Request, error: ServiceError) -> Response:
    runtime: ServiceRuntime = request.app.state.runtime
    request_id = runtime.admission.request_id(request.headers.get("x-request-id"))
    reply = runtime.service.reject_unmatched(error, transport="http", request_id=request_id)
    return json_response(reply, request_id)


def _openapi_with_request_models(app: FastAPI) -> Callable[[], dict[str, Any]]:
    """``app.openapi`` with the request models' schemas added to the components."""

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = get_openapi(
                title=app.title,
                version=app.version,
                description=app.description,
                routes=app.routes,
            )
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            for model in _REQUEST_MODELS:
                model_schema = model.model_json_schema(
                    ref_template="#/components/schemas/{model}", mode="validation"
                )
                components.update(model_schema.pop("$defs", {}))
                components[model.__name__] = model_schema
            app.openapi_schema = schema
        return app.openapi_schema

    return openapi
