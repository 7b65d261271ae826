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
    """Versions are fsynced to ``data_dir`` (or kept by a Redis that fsyncs every write,
    ``store``) before they are acknowledged; false: memory only, lost on restart (or a
    Redis that may lose its last writes)."""
    data_dir: str | None
    names: int
    unrecovered: list[str]
    """Names whose versions could not be replayed at start (see the log)."""


class StoreReadiness(BaseModel):
    """The shared store (``CPGM_STORE_URL``): whether Redis answers, how durable it is, and
    whether this replica's named maps are at its newest versions."""

    url: str
    """The store's URL, without its password."""
    available: bool
    """Redis answers. While it does not, the replica stays ready: plans on maps it holds
    (and inline) go on, uploads and updates answer ``STORE_UNAVAILABLE``."""
    since_s: float
    """Seconds since ``available`` last changed."""
    error: str | None = None
    """Why Redis is unavailable (the last failure)."""
    durable: bool
    """Redis said ``appendonly yes`` and ``appendfsync always``: an acknowledged version is
    on its disk before the answer."""
    durability: str
    """What Redis said of its append-only file, or why it is not known."""
    caught_up: bool
    """The first catch-up after start is done: the replica is not ready before."""
    catching_up: list[str]
    """Names being brought to the store's newest version (after Redis came back)."""
    unapplied: dict[str, str]
    """Names whose newest version could not be applied here, and why: reads of them
    answer ``STORE_UNAVAILABLE`` until it can."""


_TRANSPORT_FIELDS: dict[str, Any] = {kind.name: (bool | None, ...) for kind in OPTIONAL}
Readiness = create_model(
    "Readiness",
    status=(str, ...),
    kernels=(bool, ...),
    named_maps=(NamedMapsReadiness, ...),
    store=(StoreReadiness | None, ...),
    **_TRANSPORT_FIELDS,
    stuck_worker=(bool, ...),
)
"""``status``, ``kernels``, the named maps' keeping, the shared store (``null``: none),
whether each optional transport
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
    store = runtime.store_details()
    body = Readiness(
        status="ready" if ready else ("stuck" if stuck else "starting"),
        kernels=runtime.kernels_warm,
        named_maps=NamedMapsReadiness.model_validate(runtime.named_maps()),
        store=None if store is None else StoreReadiness.model_validate(store),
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
