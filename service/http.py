"""The HTTP side: a FastAPI app over the shared :class:`~service.handler.PlanningService`.

Routes that plan read the raw body and hand it to the worker pool, which parses,
validates and plans; the event loop only moves bytes. Bodies are validated by
the same strict models as zenoh payloads, so the OpenAPI request schemas are
attached by hand rather than by FastAPI's own (lax) body parsing.
"""

from __future__ import annotations

import asyncio
import contextlib
import uuid
from collections.abc import AsyncIterator, Callable
from typing import Annotated, Any

from fastapi import FastAPI, Request, Response
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError as FastAPIValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

import cpgm
from service import models
from service.errors import PayloadTooLarge, ServiceError, describe
from service.handler import Reply, Route
from service.runtime import ServiceRuntime
from service.settings import Settings

__all__ = ["create_app"]

_JSON = "application/json"
_HEX_ID = "^[0-9a-f]{64}$"

_ERRORS = {
    401: "API key missing or wrong (when CPGM_API_KEY is set)",
    404: "MAP_NOT_FOUND: unknown map_id",
    413: "PAYLOAD_TOO_LARGE: body over the byte limit, or map over the cell limit",
    422: "VALIDATION_ERROR, or a planning failure (START_/GOAL_OUT_OF_BOUNDS, "
    "START_/GOAL_BLOCKED, NO_PATH, TIMEOUT, EXPANSION_LIMIT)",
    503: "OVERLOADED: work queue full (see Retry-After)",
}


def _responses(ok: type[BaseModel], *errors: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI responses: ``ok`` on 200, the error body on each status of ``errors``."""
    responses: dict[int | str, dict[str, Any]] = {200: {"model": ok}}
    for status in errors:
        responses[status] = {"model": models.ErrorBody, "description": _ERRORS[status]}
    return responses


class Health(BaseModel):
    status: str


class Readiness(BaseModel):
    status: str
    kernels: bool
    zenoh: bool | None


def create_app(settings: Settings | None = None) -> FastAPI:
    """The ASGI app. Its state (cache, pool, zenoh session) lives from startup to shutdown."""
    settings = settings or Settings()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        runtime = ServiceRuntime(settings)
        runtime.open()
        app.state.runtime = runtime
        # Warm up in the background: /healthz answers and /readyz says 503 meanwhile.
        warming = asyncio.create_task(asyncio.to_thread(runtime.warm_up))
        try:
            yield
        finally:
            runtime.close()
            with contextlib.suppress(BaseException):
                await asyncio.wait_for(warming, timeout=30)

    app = FastAPI(
        title="CPGM planning service",
        version=cpgm.__version__,
        description="Collision probability grid maps and improved A* paths for mobile robots.",
        lifespan=lifespan,
    )

    def runtime_of(request: Request) -> ServiceRuntime:
        runtime: ServiceRuntime = request.app.state.runtime
        return runtime

    async def serve(request: Request, route: Route) -> Response:
        runtime = runtime_of(request)
        service = runtime.service
        request_id = request.headers.get("x-request-id") or uuid.uuid4().hex
        api_key = request.headers.get("x-api-key")
        try:
            # Refuse a wrong key before reading a large body; handle() checks it again.
            service.authorize(api_key)
            body = await _read_body(request, settings.max_body_bytes)
            reply = await runtime.pool.run(
                service.handle,
                route,
                body,
                transport="http",
                api_key=api_key,
                request_id=request_id,
            )
        except ServiceError as exc:
            reply = service.reject(exc, route, transport="http", request_id=request_id)
        return _response(reply, request_id)

    @app.post(
        "/plan",
        summary="Plan a path on a collision probability grid map",
        response_model=None,
        responses=_responses(models.PlanResponse, 401, 404, 413, 422, 503),
        openapi_extra=_request_body("PlanRequest"),
    )
    async def plan(request: Request) -> Response:
        return await serve(request, "plan")

    @app.post(
        "/maps",
        summary="Build (or find in the cache) a collision probability grid map",
        response_model=None,
        responses=_responses(models.MapsResponse, 401, 404, 413, 422, 503),
        openapi_extra=_request_body("MapsRequest"),
    )
    async def maps(request: Request) -> Response:
        return await serve(request, "maps")

    @app.get(
        "/maps/{map_id}",
        summary="Metadata of a cached map",
        response_model=None,
        responses=_responses(models.MapInfo, 401, 404, 422, 503),
    )
    async def map_info(
        request: Request, map_id: Annotated[str, PathParam(pattern=_HEX_ID)]
    ) -> Response:
        runtime = runtime_of(request)
        request_id = request.headers.get("x-request-id") or uuid.uuid4().hex
        try:
            runtime.service.authorize(request.headers.get("x-api-key"))
            info = await runtime.pool.run(runtime.service.map_info, map_id)
        except ServiceError as exc:
            return _response(runtime.service.error_reply(describe(exc), "http"), request_id)
        return _response(Reply(200, info.model_dump_json().encode()), request_id)

    @app.get("/healthz", summary="Liveness", response_model=Health)
    async def healthz() -> Health:
        return Health(status="ok")

    @app.get(
        "/readyz",
        summary="Readiness: 200 once the kernels are compiled and the queryables declared",
        response_model=Readiness,
        responses={503: {"model": Readiness, "description": "Still starting"}},
    )
    async def readyz(request: Request) -> JSONResponse:
        runtime = runtime_of(request)
        body = Readiness(
            status="ready" if runtime.ready else "starting",
            kernels=runtime.kernels_warm,
            zenoh=None if runtime.zenoh is None else runtime.zenoh.declared,
        )
        return JSONResponse(body.model_dump(), status_code=200 if runtime.ready else 503)

    @app.get(
        "/metrics",
        summary="Prometheus metrics",
        response_class=Response,
        responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
    )
    async def metrics(request: Request) -> Response:
        return Response(
            runtime_of(request).metrics.render(),
            media_type="text/plain; version=0.0.4; charset=utf-8",
        )

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = {404: "NOT_FOUND", 405: "METHOD_NOT_ALLOWED"}.get(exc.status_code, "HTTP_ERROR")
        body = {"error": {"code": code, "message": str(exc.detail), "details": {}}}
        return JSONResponse(body, status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(FastAPIValidationError)
    async def validation_error(request: Request, exc: FastAPIValidationError) -> JSONResponse:
        errors = [{"loc": list(e["loc"]), "msg": e["msg"], "type": e["type"]} for e in exc.errors()]
        body = {
            "error": {
                "code": "VALIDATION_ERROR",
                "message": "request does not match the schema",
                "details": {"errors": errors},
            }
        }
        return JSONResponse(body, status_code=422)

    app.openapi = _openapi_with_request_models(app)  # type: ignore[method-assign]
    return app


async def _read_body(request: Request, limit: int) -> bytes:
    """The body, refused with PAYLOAD_TOO_LARGE as soon as it is known to exceed ``limit``."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise PayloadTooLarge(
            f"body of {declared} bytes is over the limit of {limit}",
            bytes=int(declared),
            max_bytes=limit,
        )
    chunks: list[bytes] = []
    size = 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise PayloadTooLarge(f"body is over the limit of {limit} bytes", max_bytes=limit)
        chunks.append(chunk)
    return b"".join(chunks)


def _response(reply: Reply, request_id: str) -> Response:
    return Response(
        reply.body,
        status_code=reply.status,
        media_type=_JSON,
        headers={**reply.headers, "X-Request-ID": request_id},
    )


def _request_body(model_name: str) -> dict[str, Any]:
    return {
        "requestBody": {
            "required": True,
            "content": {_JSON: {"schema": {"$ref": f"#/components/schemas/{model_name}"}}},
        }
    }


_REQUEST_MODELS: tuple[type[BaseModel], ...] = (models.PlanRequest, models.MapsRequest)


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
