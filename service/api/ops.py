"""Operations: ``GET /healthz``, ``GET /readyz``, ``GET /metrics`` (open, no API key)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, create_model

from service.api.deps import Runtime
from service.runtime import ServiceRuntime
from service.transport import OPTIONAL

router = APIRouter(tags=["operations"])


class Health(BaseModel):
    status: str


class NamedMapsReadiness(BaseModel):
    durable: bool
    """Versions are fsynced to ``data_dir`` before they are acknowledged; false: memory only,
    lost on restart."""
    data_dir: str | None
    names: int
    unrecovered: list[str]
    """Names whose versions could not be replayed at start (see the log)."""


_TRANSPORT_FIELDS: dict[str, Any] = {kind.name: (bool | None, ...) for kind in OPTIONAL}
Readiness = create_model(
    "Readiness",
    status=(str, ...),
    kernels=(bool, ...),
    named_maps=(NamedMapsReadiness, ...),
    **_TRANSPORT_FIELDS,
    stuck_worker=(bool, ...),
)
"""``status``, ``kernels``, the named maps' keeping, whether each optional transport
serves (``null``: off), and whether a worker has been busy with one request past
``CPGM_STUCK_WORKER_S``."""


@router.get("/healthz", summary="Liveness", response_model=Health)
async def healthz(runtime: Runtime) -> Health:
    _count(runtime, "healthz", "OK")
    return Health(status="ok")


def _count(runtime: ServiceRuntime, route: str, code: str) -> None:
    # Counted like every route, but not logged: probes would flood the log.
    runtime.metrics.requests.labels("http", route, code).inc()


@router.get(
    "/readyz",
    summary="Readiness: 200 once the kernels are compiled and the queryables declared",
    response_model=Readiness,
    responses={503: {"model": Readiness, "description": "Still starting"}},
)
async def readyz(runtime: Runtime) -> JSONResponse:
    ready, stuck = runtime.ready, runtime.stuck
    body = Readiness(
        status="ready" if ready else ("stuck" if stuck else "starting"),
        kernels=runtime.kernels_warm,
        named_maps=NamedMapsReadiness.model_validate(runtime.named_maps()),
        **runtime.readiness(),
        stuck_worker=stuck,
    )
    _count(runtime, "readyz", "OK" if ready else ("STUCK" if stuck else "STARTING"))
    return JSONResponse(body.model_dump(), status_code=200 if ready else 503)


@router.get(
    "/metrics",
    summary="Prometheus metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
)
async def metrics(runtime: Runtime) -> Response:
    _count(runtime, "metrics", "OK")
    return Response(runtime.metrics.render(), media_type="text/plain; version=0.0.4; charset=utf-8")
