"""The one request handler behind both transports.

``PlanningService.handle`` takes a route, the raw JSON body and the caller's
API key, and returns the status and JSON body to answer: it validates, resolves
the map (inline or by ``map_id``), finds or builds the CPGM through the cache,
plans, and encodes the response. It runs on a worker thread, never on the
event loop or on zenoh's callback thread.
"""

from __future__ import annotations

import hmac
import json
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Literal, cast

import pydantic
import pydantic_core

import cpgm
from service import convert, models
from service.cache import ByteLRUCache, Outcome
from service.errors import (
    ErrorInfo,
    MapNotFound,
    PayloadTooLarge,
    RequestValidationError,
    Unauthorized,
    describe,
)
from service.logs import request_logger
from service.metrics import ServiceMetrics
from service.settings import Settings

__all__ = ["PlanningService", "Reply", "Route", "Transport"]

Route = Literal["plan", "maps"]
Transport = Literal["http", "zenoh"]

_ADAPTERS: dict[Route, pydantic.TypeAdapter[Any]] = {
    "plan": pydantic.TypeAdapter(models.PlanRequest),
    "maps": pydantic.TypeAdapter(models.MapsRequest),
}


@dataclass(frozen=True, slots=True)
class Reply:
    """What to answer: HTTP status (zenoh: ok when 200), JSON body, extra HTTP headers."""

    status: int
    body: bytes
    headers: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == 200


@dataclass(slots=True)
class _Trace:
    """What one request did, for its log line."""

    map_id: str | None = None
    cpgm_id: str | None = None
    cache_map: Outcome | None = None
    cache_cpgm: Outcome | None = None
    build_ms: float = 0.0
    search_ms: float | None = None
    expanded: int | None = None

    def cache_report(self) -> dict[str, Outcome]:
        """A ``CacheReport`` body."""
        return {"map": self.cache_map or "miss", "cpgm": self.cache_cpgm or "miss"}


class PlanningService:
    """One planning core, one cache, shared by every transport."""

    def __init__(self, settings: Settings, cache: ByteLRUCache, metrics: ServiceMetrics) -> None:
        self.settings = settings
        self.cache = cache
        self.metrics = metrics
        self._workspaces = threading.local()
        self._every_workspace: list[cpgm.SearchWorkspace] = []
        self._workspace_lock = threading.Lock()
        self._closing = False
        self._api_key = (
            settings.api_key.get_secret_value().encode() if settings.api_key is not None else None
        )

    # ------------------------------------------------------------------ entry
    def handle(
        self,
        route: Route,
        body: bytes | None,
        *,
        transport: Transport,
        api_key: str | None,
        request_id: str,
    ) -> Reply:
        """Answer one request; every failure becomes an error reply, never an exception."""
        started = time.perf_counter()
        trace = _Trace()
        try:
            self.authorize(api_key)
            payload = self._check_body(body)
            response = self._plan(payload, trace) if route == "plan" else self._maps(payload, trace)
            reply = Reply(200, pydantic_core.to_json(response, inf_nan_mode="null"))
            code = "OK"
        except Exception as exc:
            info = describe(exc)
            reply = self.error_reply(info, transport)
            code = info.code
            if info.status >= 500 and code != "OVERLOADED":
                request_logger.exception("request failed", extra={"request_id": request_id})
        self._finish(route, transport, request_id, code, reply.status, started, trace)
        return reply

    def reject(
        self, exc: Exception, route: Route, *, transport: Transport, request_id: str
    ) -> Reply:
        """Answer a request refused before it reached :meth:`handle` (overload, oversize...)."""
        info = describe(exc)
        reply = self.error_reply(info, transport)
        self._finish(
            route, transport, request_id, info.code, reply.status, time.perf_counter(), _Trace()
        )
        return reply

    def authorize(self, api_key: str | None) -> None:
        """Raise :class:`Unauthorized` unless no key is configured or ``api_key`` is it."""
        if self._api_key is None:
            return
        if api_key is None or not hmac.compare_digest(api_key.encode(), self._api_key):
            raise Unauthorized("missing or wrong API key (header X-API-Key)")

    @staticmethod
    def error_reply(info: ErrorInfo, transport: Transport) -> Reply:
        """The error body; zenoh replies carry the HTTP status in the body too."""
        body = info.body()
        if transport == "zenoh":
            body["status"] = info.status
        return Reply(info.status, json.dumps(body).encode(), info.headers)

    def map_info(self, map_id: str) -> models.MapInfo:
        """Metadata of a cached map (``GET /maps/{map_id}``)."""
        occupancy = self._cached_map(map_id)
        cpgm_ids = [
            costmap.cpgm_id
            for costmap in cast(list[cpgm.Cpgm], self.cache.values("cpgm"))
            if costmap.map.map_id == map_id
        ]
        return convert.map_info_to_wire(occupancy, cpgm_ids)

    # --------------------------------------------------------------- the work
    def _check_body(self, body: bytes | None) -> bytes:
        if body is None or not body.strip():
            raise RequestValidationError("the request has no body: send the JSON request")
        if len(body) > self.settings.max_body_bytes:
            raise PayloadTooLarge(
                f"body of {len(body)} bytes is over the limit of {self.settings.max_body_bytes}",
                bytes=len(body),
                max_bytes=self.settings.max_body_bytes,
            )
        return body

    def _plan(self, body: bytes, trace: _Trace) -> dict[str, Any]:
        request: models.PlanRequest = _ADAPTERS["plan"].validate_json(body)
        planner = convert.planner_params_from_wire(request.planner, self.settings.max_timeout_ms)
        costmap = self._costmap(request, trace)
        occupancy = costmap.map
        start = convert.cell_from_wire(request.start, occupancy, "start")
        goal = convert.cell_from_wire(request.goal, occupancy, "goal")
        try:
            result = cpgm.plan(costmap, start, goal, planner, workspace=self._workspace())
        except (cpgm.NoPath, cpgm.SearchLimit, cpgm.Cancelled) as exc:
            trace.expanded = exc.expanded
            raise
        trace.search_ms = result.metrics.search_ms
        trace.expanded = result.metrics.expanded
        self.metrics.search_seconds.observe(result.metrics.search_ms / 1e3)
        self.metrics.expanded.inc(result.metrics.expanded)
        # A PlanResponse body.
        return {
            "map_id": occupancy.map_id,
            "cpgm_id": costmap.cpgm_id,
            "cache": trace.cache_report(),
            "path": convert.path_to_wire(result),
            "metrics": convert.metrics_to_wire(result.metrics, trace.build_ms),
            "layers": convert.layers_to_wire(costmap, request.layers, request.layer_encoding),
        }

    def _maps(self, body: bytes, trace: _Trace) -> dict[str, Any]:
        request: models.MapsRequest = _ADAPTERS["maps"].validate_json(body)
        costmap = self._costmap(request, trace)
        # A MapsResponse body.
        return {
            "map_id": costmap.map.map_id,
            "cpgm_id": costmap.cpgm_id,
            "cache": trace.cache_report(),
            "width": costmap.map.width,
            "height": costmap.map.height,
            "zone_counts": convert.zone_counts_to_wire(costmap),
            "build_ms": trace.build_ms,
            "layers": convert.layers_to_wire(costmap, request.layers, request.layer_encoding),
        }

    def _costmap(
        self, request: models.MapsRequest | models.PlanRequest, trace: _Trace
    ) -> cpgm.Cpgm:
        """Resolve the map, then find or build its CPGM for this robot and these parameters."""
        robot = convert.robot_from_wire(request.robot)
        params = convert.cpgm_params_from_wire(request.cpgm)
        if request.map_id is not None:
            occupancy = self._cached_map(request.map_id)
            trace.cache_map = "hit"
        else:
            assert request.map is not None
            occupancy, trace.cache_map = self._remember_map(
                convert.occupancy_from_wire(request.map, self.settings.max_cells)
            )
        trace.map_id = occupancy.map_id
        cpgm_id = cpgm.make_cpgm_id(occupancy.map_id, occupancy.resolution, robot, params)
        trace.cpgm_id = cpgm_id

        def build() -> tuple[cpgm.Cpgm, int]:
            costmap = cpgm.build_cpgm(occupancy, robot, params)
            self.metrics.builds.inc()
            self.metrics.build_seconds.observe(costmap.build_ms / 1e3)
            return costmap, costmap.nbytes

        value, trace.cache_cpgm = self.cache.get_or_build(("cpgm", cpgm_id), build)
        costmap = cast(cpgm.Cpgm, value)
        if trace.cache_cpgm == "miss":
            trace.build_ms = costmap.build_ms
        # Keep the map at least as fresh as its CPGMs, so that a cached CPGM's
        # map_id always resolves: the LRU evicts the CPGM first. (put, not touch:
        # inserting the CPGM may just have evicted the map.)
        self.cache.put(("map", occupancy.map_id), occupancy, occupancy.nbytes)
        return costmap

    def _cached_map(self, map_id: str) -> cpgm.OccupancyMap:
        occupancy = self.cache.get(("map", map_id))
        if occupancy is None:
            raise MapNotFound(
                f"map {map_id} is not known here (never sent, or evicted): send it inline",
                map_id=map_id,
            )
        return cast(cpgm.OccupancyMap, occupancy)

    def _remember_map(self, occupancy: cpgm.OccupancyMap) -> tuple[cpgm.OccupancyMap, Outcome]:
        key = ("map", occupancy.map_id)
        known = self.cache.get(key)
        if known is not None:
            return cast(cpgm.OccupancyMap, known), "hit"
        return cast(cpgm.OccupancyMap, self.cache.put(key, occupancy, occupancy.nbytes)), "miss"

    def shutdown(self) -> None:
        """Cancel running searches and refuse new ones, so the process can stop promptly."""
        with self._workspace_lock:
            self._closing = True
            for workspace in self._every_workspace:
                workspace.cancel()

    def _workspace(self) -> cpgm.SearchWorkspace:
        """This worker thread's workspace (one per thread, reused by every search)."""
        workspace: cpgm.SearchWorkspace | None = getattr(self._workspaces, "workspace", None)
        if workspace is None:
            workspace = self._workspaces.workspace = cpgm.SearchWorkspace()
            with self._workspace_lock:
                self._every_workspace.append(workspace)
                if self._closing:
                    workspace.cancel()
        return workspace

    # ------------------------------------------------------------------ record
    def _finish(
        self,
        route: Route,
        transport: Transport,
        request_id: str,
        code: str,
        status: int,
        started: float,
        trace: _Trace,
    ) -> None:
        elapsed = time.perf_counter() - started
        self.metrics.requests.labels(transport, route, code).inc()
        self.metrics.request_seconds.labels(transport, route).observe(elapsed)
        request_logger.info(
            "%s %s %s",
            transport,
            route,
            code,
            extra={
                "request_id": request_id,
                "transport": transport,
                "route": route,
                "map_id": trace.map_id,
                "cpgm_id": trace.cpgm_id,
                "cache_map": trace.cache_map,
                "cache_cpgm": trace.cache_cpgm,
                "build_ms": round(trace.build_ms, 3),
                "search_ms": None if trace.search_ms is None else round(trace.search_ms, 3),
                "expanded": trace.expanded,
                "code": code,
                "status": status,
                "duration_ms": round(elapsed * 1e3, 3),
            },
        )
