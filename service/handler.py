"""The one request handler behind every transport.

A transport turns what it received into a :class:`Call` (the operation's name,
raw body, path parameters, API key, request id) and hands it to
:meth:`PlanningService.handle` on a worker thread, never on the event loop or
on zenoh's callback thread (:mod:`service.admission` does both). Each operation
of :data:`service.operations.OPERATIONS` is answered by the method registered
for it with :func:`answers`. The handler authorises, validates, resolves the map
(inline or by ``map_id``), finds or builds the CPGM through the store, plans,
and returns a :class:`Reply`: the JSON answer, or the :class:`ErrorInfo` of
the failure for the transport to encode.

With a shared store (``CPGM_STORE_URL``) a ``map_id`` this replica does not hold
is fetched from Redis (checked against its id) before ``MAP_NOT_FOUND``, and a map
sent inline is written to Redis: on ``POST /maps`` before the answer that gives its
``map_id`` (``STORE_UNAVAILABLE`` when Redis is away); on a plan in the background
when Redis answers, skipped when not (the plan never waits for Redis).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import dataclasses
import gzip
import hmac
import logging
import re
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, TypeAlias, TypeVar

import pydantic

import cpgm
import cpgm.fields
from service import convert, json_answers, models, operations, work
from service.cache import Outcome
from service.cancel import CancelToken, DeadlineWatch
from service.errors import (
    DeadlinePassed,
    ErrorInfo,
    MapNotFound,
    PayloadTooLarge,
    RequestValidationError,
    StoreUnavailable,
    Unauthorized,
    describe,
)
from service.inputs import ACCEPTED, Decoded, decode_body, decode_query
from service.json_lists import scan_body
from service.logs import request_logger
from service.metrics import ServiceMetrics
from service.named import NamedMaps
from service.pool import WorkerPool
from service.settings import Settings
from service.shared_store import SharedStore, StoreCorrupt
from service.store import MapStore
from service.versions import MemoryLog

__all__ = ["Call", "PlanningService", "Reply", "Route", "Trace", "answers"]

R = TypeVar("R")

Route: TypeAlias = str
"""An operation's name (:attr:`service.operations.Operation.name`)."""
UNMATCHED = "unmatched"
"""The route label of a request that matched no route (it is counted too)."""

_HEX_ID = re.compile(r"[0-9a-f]{64}")
_PLAN = pydantic.TypeAdapter(models.PlanRequest)
_BATCH = pydantic.TypeAdapter(models.BatchRequest)
_MAPS = pydantic.TypeAdapter(models.MapsRequest)
_IMAGE = pydantic.TypeAdapter(models.ImageRequest)
_UPDATE = pydantic.TypeAdapter(models.UpdateRequest)
_VALIDATE = pydantic.TypeAdapter(models.ValidateRequest)
_NAME = re.compile(models.MAP_NAME_PATTERN)
_STORED_IDS = 65_536
"""map_ids remembered as written to (or read from) the shared store, not written again."""
_PENDING_WRITES = 8
"""Writes of maps sent inline in plans under way at once; more are skipped (sent again later)."""
store_log = logging.getLogger("cpgm.store")
JSON = "application/json"
PNG = "image/png"


@dataclass(frozen=True, slots=True)
class Call:
    """One request, as a transport hands it to the handler."""

    route: Route
    """The operation's name (:data:`service.operations.OPERATIONS`)."""
    transport: str
    request_id: str
    api_key: str | None = None
    body: bytes | bytearray | None = None
    content_type: str | None = None
    """The body's media type (HTTP's Content-Type); JSON when not given."""
    content_encoding: str | None = None
    """HTTP's Content-Encoding (``gzip``); a gzip payload is recognised without it."""
    path: Mapping[str, str] = field(default_factory=dict)
    """Path parameters: ``map_id`` of ``GET /maps/{map_id}``, ``<prefix>/maps/<id>``."""
    upload: cpgm.OccupancyMap | None = None
    """The request's map, already read by an in-process caller (``cpgm plan`` reads map
    files itself); its body then has no ``map`` or ``map_id``, as with a yaml upload."""
    accept_gzip: bool = False
    """The caller takes a gzip-compressed answer (HTTP's ``Accept-Encoding: gzip``)."""
    deadline: float | None = None
    """``time.monotonic()`` past which the caller no longer waits (zenoh's ``timeout_ms``):
    work that has not begun by then is not done, and a search running then is stopped."""
    cancel: CancelToken | None = None
    """Cancelled by the transport when the caller goes away (an HTTP disconnect); the
    handler makes one for a call with a deadline."""


@dataclass(frozen=True, slots=True)
class Reply:
    """What to answer: an HTTP status, a JSON body, headers; ``error`` for a failure.

    A transport encodes a failure itself (:meth:`ErrorInfo.json`), so that it
    can add its own fields (zenoh adds ``status``); ``body`` is the plain error body.
    """

    status: int
    body: bytes
    headers: Mapping[str, str] = field(default_factory=dict)
    error: ErrorInfo | None = None
    media_type: str = JSON

    @property
    def ok(self) -> bool:
        return self.error is None

    @classmethod
    def failure(cls, info: ErrorInfo) -> Reply:
        return cls(info.status, info.json(), info.headers, info)


def _compressed(reply: Reply) -> Reply:
    """``reply`` gzip-compressed (here, on the worker) when that is worth it."""
    if len(reply.body) < _GZIP_FROM_BYTES:
        return reply
    body = gzip.compress(reply.body, compresslevel=_GZIP_LEVEL, mtime=0)
    headers = {**reply.headers, "Content-Encoding": "gzip", "Vary": "Accept-Encoding"}
    return dataclasses.replace(reply, body=body, headers=headers)


_GZIP_FROM_BYTES = 1024
# Level 5 compresses layers and poses nearly as well as 9, several times faster.
_GZIP_LEVEL = 5


@dataclass(slots=True)
class Trace:
    """What one request did, for its log line."""

    map_id: str | None = None
    cpgm_id: str | None = None
    cache_map: Outcome | None = None
    cache_cpgm: Outcome | None = None
    cache_landmarks: Outcome | None = None
    build_ms: float = 0.0
    search_ms: float | None = None
    expanded: int | None = None

    def cache_report(self) -> models.CacheReport:
        report: models.CacheReport = {
            "map": self.cache_map or "miss",
            "cpgm": self.cache_cpgm or "miss",
        }
        if self.cache_landmarks is not None:
            report["landmarks"] = self.cache_landmarks
        return report

    def searched(self, metrics: cpgm.PathMetrics) -> None:
        self.search_ms = (self.search_ms or 0.0) + metrics.search_ms
        self.expanded = (self.expanded or 0) + metrics.expanded


Answer: TypeAlias = Callable[["PlanningService", Call, Trace], Any]
"""How the handler answers an operation: its JSON answer (a TypedDict), or PNG bytes."""
_ANSWERS: dict[str, Answer] = {}
A = TypeVar("A", bound=Answer)


def answers(operation: operations.Operation) -> Callable[[A], A]:
    """Register the method it decorates as what answers ``operation``."""

    def register(method: A) -> A:
        _ANSWERS[operation.name] = method
        return method

    return register


class PlanningService:
    """One planning core and one store, shared by every transport."""

    def __init__(
        self,
        settings: Settings,
        store: MapStore,
        metrics: ServiceMetrics,
        pool: WorkerPool | None = None,
        named: NamedMaps | None = None,
        shared: SharedStore | None = None,
    ) -> None:
        self.settings = settings
        self.store = store
        self.metrics = metrics
        self.shared = shared
        """The shared store (Redis), when ``CPGM_STORE_URL`` is set."""
        self._stored: OrderedDict[str, None] = OrderedDict()
        self._stored_lock = threading.Lock()
        self._pending: set[str] = set()
        self.named = named or NamedMaps(
            MemoryLog(),
            max_cells=settings.max_cells,
            max_vertices=settings.max_polygon_points,
            snapshot_every=settings.snapshot_every,
        )
        self._pool = pool  # where a batch finds idle workers to share its tasks with
        unanswered = {op.name for op in operations.OPERATIONS} - set(_ANSWERS)
        if unanswered:
            raise TypeError(f"no method answers the operations {sorted(unanswered)}: @answers")
        self._deadlines = DeadlineWatch()
        self._hot: OrderedDict[str, int] = OrderedDict()  # plans per goal field key
        self._hot_building: set[str] = set()
        self._hot_lock = threading.Lock()
        self._workspaces = threading.local()
        self._every_workspace: list[cpgm.SearchWorkspace] = []
        self._workspace_lock = threading.Lock()
        self._closing = False
        self._api_key = (
            settings.api_key.get_secret_value().encode() if settings.api_key is not None else None
        )

    # ------------------------------------------------------------------ entry
    def handle(self, call: Call) -> Reply:
        """Answer one call; every failure becomes an error reply, never an exception."""
        started = time.perf_counter()
        trace = Trace()
        try:
            self.authorize(call.api_key)
            _check_deadline(call.deadline)  # queued past the caller's deadline: do nothing
            if call.cancel is not None:
                call.cancel.check()  # gone while queued: never started
            # The whole call stops at its deadline, however many searches it runs: the
            # caller's, or CPGM_MAX_TIMEOUT_MS after its work began at the latest.
            deadline = work.deadline_of(call.deadline, self.settings.max_timeout_ms)
            token = call.cancel or CancelToken()
            call = dataclasses.replace(call, cancel=token, deadline=deadline)
            with (
                self._deadlines.watching(token, deadline),
                work.bound(token, deadline, self.settings.max_response_bytes),
            ):
                answer = _ANSWERS[call.route](self, call, trace)
            if isinstance(answer, bytes):
                reply = Reply(200, answer, media_type=PNG)
            else:
                body = json_answers.to_json(answer)
                convert.check_answer_size(len(body), self.settings.max_response_bytes)
                reply = _compressed(Reply(200, body)) if call.accept_gzip else Reply(200, body)
        except cpgm.Cancelled as cancelled:
            reply = self._failure(_stopped(cancelled, call.cancel), call.request_id)
        except Exception as exc:
            reply = self._failure(exc, call.request_id)
        self._record(call.route, call.transport, call.request_id, reply, started, trace)
        return reply

    def reject(self, exc: Exception, call: Call) -> Reply:
        """Answer a call refused before it reached :meth:`handle` (overload, oversize...)."""
        reply = self._failure(exc, call.request_id)
        self._record(call.route, call.transport, call.request_id, reply, time.perf_counter())
        return reply

    def reject_unmatched(self, exc: Exception, *, transport: str, request_id: str) -> Reply:
        """Answer a request that matched no route; it is counted as route ``unmatched``."""
        reply = self._failure(exc, request_id)
        self._record(UNMATCHED, transport, request_id, reply, time.perf_counter())
        return reply

    def authorize(self, api_key: str | None) -> None:
        """Raise :class:`Unauthorized` unless no key is configured or ``api_key`` is it."""
        if self._api_key is None:
            return
        if api_key is None or not hmac.compare_digest(api_key.encode(), self._api_key):
            raise Unauthorized("missing or wrong API key (header X-API-Key)")

    def shutdown(self) -> None:
        """Cancel running searches and refuse new ones, so the process can stop promptly."""
        with self._workspace_lock:
            self._closing = True
            for workspace in self._every_workspace:
                workspace.cancel()
        self._deadlines.close()

    # ---------------------------------------------------------------- routes
    @answers(operations.PLAN)
    def _plan(self, call: Call, trace: Trace) -> models.PlanResponse:
        request, body = self._request(_PLAN, call)
        self._check_via(request)
        planner = convert.planner_params_from_wire(request.planner, self.settings.max_timeout_ms)
        obstacles = self._obstacles(request, planner)
        with self._resolved(request, body, trace) as (cpgm_map, named):
            landmarks = self._landmarks(cpgm_map, planner, trace, call.cancel)
            # Obstacles make a CPGM of this plan only, in this thread's space.
            planned_on = (
                self._obstacle_space().apply(cpgm_map, obstacles, self.settings.max_polygon_points)
                if obstacles
                else cpgm_map
            )
            # A goal field holds the costs of the CPGM it was built on: not with obstacles.
            field_key = None if obstacles else self._field_key(cpgm_map, request, planner)
            try:
                with self._search_space(call.cancel) as workspace:
                    result = convert.plan_from_wire(
                        planned_on, request, planner, workspace, landmarks,
                        self._cached_fields(field_key),
                    )  # fmt: skip
            except (cpgm.NoPath, cpgm.SearchLimit, cpgm.Cancelled) as exc:
                trace.expanded = exc.expanded
                raise
            self._searched(result.metrics, trace)
            self._count_goal(cpgm_map, planner, field_key, result)
            answer = convert.plan_to_wire(
                planned_on, request, result, trace.cache_report(), trace.build_ms
            )
            answer["map_id"], answer["cpgm_id"] = cpgm_map.map.map_id, cpgm_map.cpgm_id
            if named is not None:
                answer["map_name"], answer["map_version"] = named
            return answer

    @answers(operations.PLAN_BATCH)
    def _plan_batch(self, call: Call, trace: Trace) -> models.BatchResponse:
        request, body = self._request(_BATCH, call)
        limit = self.settings.max_batch_tasks
        if len(request.tasks) > limit:
            raise PayloadTooLarge(
                f"a batch of {len(request.tasks)} tasks is over the limit of {limit}: "
                "send several batches",
                tasks=len(request.tasks),
                max_tasks=limit,
            )
        for task in request.tasks:
            self._check_via(task)
        planner = convert.planner_params_from_wire(request.planner, self.settings.max_timeout_ms)
        with self._resolved(request, body, trace) as (cpgm_map, named):
            answer = self._batch_on(cpgm_map, request, planner, trace, call)
            if named is not None:
                answer["map_name"], answer["map_version"] = named
            return answer

    def _batch_on(
        self,
        cpgm_map: cpgm.Cpgm,
        request: models.BatchRequest,
        planner: cpgm.PlannerParams,
        trace: Trace,
        call: Call,
    ) -> models.BatchResponse:
        """A batch's tasks planned on ``cpgm_map``, this thread and idle workers sharing them."""
        landmarks = self._landmarks(cpgm_map, planner, trace, call.cancel)
        results: list[models.TaskPlan | models.TaskError | None] = [None] * len(request.tasks)
        tasks = iter(range(len(request.tasks)))
        lock = threading.Lock()

        def work() -> None:
            # Pull tasks until none is left; this thread and any idle worker share them.
            with self._search_space(call.cancel) as workspace:
                while True:
                    with lock:
                        index = next(tasks, None)
                    if index is None:
                        return
                    results[index] = self._task(
                        cpgm_map, request, index, planner, workspace, landmarks, trace, lock, call
                    )

        helpers = (
            []
            if self._pool is None
            else [self._pool.try_submit(work) for _ in range(self._pool.workers - 1)]
        )
        work()
        for helper in helpers:
            if helper is not None:
                helper.result()
        if call.cancel is not None:
            call.cancel.check()
        answer: models.BatchResponse = {
            "map_id": cpgm_map.map.map_id,
            "cpgm_id": cpgm_map.cpgm_id,
            "cache": trace.cache_report(),
            "results": [result for result in results if result is not None],
            "layers": convert.layers_to_wire(cpgm_map, request.layers, request.layer_encoding),
        }
        render = convert.render_to_wire(cpgm_map, request.render)
        if render is not None:
            answer["render"] = render
        return answer

    def _task(
        self,
        cpgm_map: cpgm.Cpgm,
        request: models.BatchRequest,
        index: int,
        planner: cpgm.PlannerParams,
        workspace: cpgm.SearchWorkspace,
        landmarks: cpgm.Landmarks | None,
        trace: Trace,
        lock: threading.Lock,
        call: Call,
    ) -> models.TaskPlan | models.TaskError:
        """One task of a batch: its plan, or the error body it would get alone."""
        task = request.tasks[index]
        field_key = None
        try:
            _check_deadline(call.deadline)  # not begun by the deadline: not done
            field_key = self._field_key(cpgm_map, task, planner)
            result = convert.plan_from_wire(
                cpgm_map, task, planner, workspace, landmarks, self._cached_fields(field_key)
            )
        except Exception as exc:
            info = describe(_stopped(exc, call.cancel))
            if info.internal:
                request_logger.exception("a batch task failed")
            return {"error": info.body()["error"]}
        with lock:
            self._searched(result.metrics, trace)
        self._count_goal(cpgm_map, planner, field_key, result)
        answer: models.TaskPlan = {
            "path": convert.path_to_wire(result, cpgm_map.map),
            "metrics": convert.metrics_to_wire(result.metrics, 0.0),
        }
        if request.ros_path is not None:
            answer["ros_path"] = convert.ros_path_to_wire(result.poses, request.ros_path.frame_id)
        return answer

    @answers(operations.MAPS)
    def _maps(self, call: Call, trace: Trace) -> models.MapsResponse:
        request, body = self._request(_MAPS, call)
        limit = self.settings.max_goal_fields
        if len(request.goal_fields) > limit:
            raise PayloadTooLarge(
                f"{len(request.goal_fields)} goal_fields are over the limit of {limit} "
                "(CPGM_MAX_GOAL_FIELDS): send several requests",
                goal_fields=len(request.goal_fields),
                max_goal_fields=limit,
            )
        if request.name is not None or request.map is not None or body.upload is not None:
            self._check_store("an upload")  # before any work: it must be written there
        with self._resolved(request, body, trace) as (cpgm_map, named):
            planner = convert.planner_params_from_wire(
                request.planner or models.PlannerSpec(), self.settings.max_timeout_ms
            )
            landmarks = None
            if request.planner is not None:
                landmarks = self._landmarks(cpgm_map, planner, trace, call.cancel)
            fields = []
            for goal in request.goal_fields:
                if call.cancel is not None:
                    call.cancel.check()
                cell = convert.goal_cell_from_wire(goal, cpgm_map.map)
                fields.append(self._goal_field(cpgm_map, cell, planner))
            answer = convert.maps_to_wire(
                cpgm_map, request, trace.cache_report(), trace.build_ms, landmarks, fields
            )
            if named is not None:
                answer["name"], answer["version"] = named
            return answer

    @answers(operations.MAPS_LIST)
    def _maps_list(self, call: Call, trace: Trace) -> models.MapList:
        if call.body and call.body.strip() not in (b"", b"{}"):
            raise RequestValidationError("the list of maps takes no parameters")
        cpgms = self.store.cpgms()
        listed = [convert.map_listing_to_wire(occupancy, cpgms) for occupancy in self.store.maps()]
        for name in self.named.names():
            with self.named.acquire(name) as held:
                listing = convert.map_listing_to_wire(held.map, held.cpgms())
            listing["name"], listing["version"] = name, held.version
            listed.append(listing)
        return {"maps": listed}

    @answers(operations.MAP_IMAGE)
    def _map_image(self, call: Call, trace: Trace) -> bytes:
        map_id = _path_map_id(call.path.get("map_id", ""))
        # Strict but over HTTP, whose query parameters are text: a zenoh payload is JSON.
        query = decode_query(call.body, self.settings.max_body_bytes)
        options = _IMAGE.validate_json(query, strict=call.transport != "http")
        found = self.named.find(map_id) if self.store.map(map_id) is None else None
        if found is None:
            return self._image(self._map_of(call, trace), self.store.cpgms(), options)
        with self.named.acquire(*found) as held:  # a named version: drawn while held
            trace.map_id, trace.cache_map = map_id, "hit"
            return self._image(held.map, held.cpgms(), options)

    def _image(
        self,
        occupancy: cpgm.OccupancyMap,
        cpgms: list[cpgm.Cpgm],
        options: models.ImageRequest,
    ) -> bytes:
        source: cpgm.Cpgm | cpgm.OccupancyMap = occupancy
        if options.cpgm_id is not None:
            cpgm_map = next((c for c in cpgms if c.cpgm_id == options.cpgm_id), None)
            if cpgm_map is None or cpgm_map.map.map_id != occupancy.map_id:
                raise MapNotFound(
                    f"CPGM {options.cpgm_id} of map {occupancy.map_id} is not cached here: "
                    "build it with POST /maps",
                    cpgm_id=options.cpgm_id,
                )
            source = cpgm_map
        elif options.layer != "occupancy":
            raise RequestValidationError(
                f"the {options.layer} layer is a CPGM's: give its cpgm_id", layer=options.layer
            )
        scale = options.scale or cpgm.fit_scale(occupancy.shape, options.max_size_px)
        return cpgm.render(
            source,
            layer=options.layer,
            legend=options.legend,
            scale=scale,
            max_bytes=self.settings.max_response_bytes,
            check=work.checkpoint(),
        )

    @answers(operations.MAP_INFO)
    def _map_info(self, call: Call, trace: Trace) -> models.MapInfo | models.NamedMapInfo:
        key = call.path.get("name") or call.path.get("map_id", "")  # the CLI names it map_id
        if _HEX_ID.fullmatch(key) is None:  # a name: its latest version
            name = _path_name(key)
            with self.named.acquire(name) as held:
                trace.map_id, trace.cache_map = held.map_id, "hit"
                info = self.named.info(name)
                cpgm_ids = [cpgm_map.cpgm_id for cpgm_map in held.cpgms()]
                return convert.named_info_to_wire(info, held.map, cpgm_ids)
        found = self.named.find(key) if self.store.map(key) is None else None
        if found is not None:
            with self.named.acquire(*found) as held:
                trace.map_id, trace.cache_map = key, "hit"
                return convert.map_info_to_wire(held.map, [c.cpgm_id for c in held.cpgms()])
        occupancy = self._cached_map(key)
        trace.map_id, trace.cache_map = key, "hit"
        return convert.map_info_to_wire(occupancy, self.store.cpgm_ids(occupancy.map_id))

    @answers(operations.MAP_UPDATE)
    def _map_update(self, call: Call, trace: Trace) -> models.UpdateResponse:
        name = _path_name(call.path.get("name", ""))
        request, _ = self._request(_UPDATE, call)
        self._check_store("an update")
        try:
            patches = convert.patches_from_wire(
                request.patches, self.settings.max_cells, self.settings.max_patches
            )
            update = self.named.update(
                name,
                patches,
                base_version=request.base_version,
                occupied_threshold=request.occupied_threshold,
            )
        except cpgm.VersionConflict:
            self.metrics.map_updates.labels("conflict").inc()
            raise
        except (cpgm.InvalidInput, PayloadTooLarge, RequestValidationError, MapNotFound):
            self.metrics.map_updates.labels("refused").inc()
            raise
        except StoreUnavailable:
            self.metrics.map_updates.labels("unavailable").inc()
            raise
        self.metrics.map_updates.labels("applied").inc()
        self.metrics.map_update_seconds.observe(update.update_ms / 1e3)
        self.metrics.map_update_cells.observe(update.change.changed_cells)
        trace.map_id = update.version.map_id
        self.named_changed()
        return convert.update_to_wire(name, update, self.named.log.durable)

    @answers(operations.PATH_VALIDATE)
    def _path_validate(self, call: Call, trace: Trace) -> models.ValidateResponse:
        request, body = self._request(_VALIDATE, call)
        with self._resolved(request, body, trace) as (cpgm_map, named):
            validity = convert.validate_from_wire(cpgm_map, request)
            answer = convert.validity_to_wire(cpgm_map, validity)
            if named is not None:
                answer["map_name"], answer["map_version"] = named
            return answer

    def _map_of(self, call: Call, trace: Trace) -> cpgm.OccupancyMap:
        """The cached map a route names in its path (``map_id``)."""
        map_id = _path_map_id(call.path.get("map_id", ""))
        occupancy = self._cached_map(map_id)
        trace.map_id = map_id
        trace.cache_map = "hit"
        return occupancy

    # --------------------------------------------------------------- the work
    def _request(self, adapter: pydantic.TypeAdapter[R], call: Call) -> tuple[R, Decoded]:
        """The validated request of a call's body, in whichever form it came."""
        body = call.body or b""  # a bytearray from HTTP: never copied whole, GIL held
        limit = self.settings.max_body_bytes
        # The size first: a large body of blanks is too large, not empty.
        if len(body) > limit:
            raise PayloadTooLarge.body(len(body), limit)
        if not body[:4096].strip() and not body.strip():
            raise RequestValidationError(f"the request has no body: send {ACCEPTED}")
        decoded = decode_body(
            body,
            call.content_type,
            call.content_encoding,
            max_bytes=limit,
            max_cells=self.settings.max_cells,
            max_yaml_bytes=self.settings.max_map_yaml_bytes,
        )
        scanned = scan_body(
            decoded.json,
            max_cells=self.settings.max_cells,
            max_values=self.settings.max_json_values,
        )
        decoded = dataclasses.replace(
            decoded, json=scanned.json, cells=scanned.cells, cells_form=scanned.form
        )
        if call.upload is not None:
            decoded = dataclasses.replace(decoded, upload=call.upload)
        if call.cancel is not None:
            call.cancel.check()
        context = {"uploaded_map": decoded.upload is not None}
        try:
            return adapter.validate_json(decoded.json, context=context), decoded
        except pydantic.ValidationError as exc:
            if exc.errors()[0]["type"] == "json_invalid":
                raise RequestValidationError(
                    f"the body is not JSON ({exc.errors()[0]['msg']}): send {ACCEPTED}"
                ) from None
            raise

    @contextlib.contextmanager
    def _resolved(
        self, request: _Source, body: Decoded, trace: Trace
    ) -> Iterator[tuple[cpgm.Cpgm, tuple[str, int] | None]]:
        """The request's CPGM, and ``(name, version)`` when it is a named map's.

        A named version is held until the block ends: whatever the block reads of it
        stays whole, even when an update of the name is applied meanwhile.
        """
        robot = convert.robot_from_wire(request.robot)
        params = convert.cpgm_params_from_wire(request.cpgm)
        with self._named_source(request, body, trace) as source:
            if source is None:
                yield (
                    self._costmap(
                        self._occupancy(request, body, trace), request, robot, params, trace
                    ),
                    None,
                )
                return
            name, held = source
            trace.map_id, trace.cache_map = held.map_id, "hit"
            self._check_layers(held.map, request)
            known = held.find_cpgm(robot, params)
            cpgm_map = known or self.named.costmap(name, held, robot, params)
            trace.cpgm_id, trace.cache_cpgm = cpgm_map.cpgm_id, "hit" if known else "miss"
            if known is None:
                self._built(cpgm_map, trace)
                self.named_changed()
            yield cpgm_map, (name, held.version)

    @contextlib.contextmanager
    def _named_source(
        self, request: _Source, body: Decoded, trace: Trace
    ) -> Iterator[tuple[str, cpgm.LiveVersion] | None]:
        """The named version a request reads, held: by ``map_name``, by ``name`` (the map
        sent, kept under it first), or by a ``map_id`` that is a named version's."""
        map_name: str | None = getattr(request, "map_name", None)
        name: str | None = getattr(request, "name", None)
        map_id: str | None = getattr(request, "map_id", None)
        version: int | None = None
        if map_name is None and map_id is not None and self.store.map(map_id) is None:
            found = self.named.find(map_id)
            if found is not None:
                if name is not None:  # another name for a named version: a copy of it
                    with self.named.acquire(*found) as held:
                        name, version = self._keep(name, held.map)
                    map_name = name
                else:
                    map_name, version = found
        elif name is not None:
            name, version = self._keep(name, self._occupancy(request, body, trace))
            map_name = name
        if map_name is None:
            yield None
            return
        with self.named.acquire(map_name, version) as held:
            yield map_name, held

    def _keep(self, name: str, occupancy: cpgm.OccupancyMap) -> tuple[str, int]:
        """``occupancy`` kept under ``name``: the name and the version it is."""
        put = self.named.put(name, occupancy)
        self.named_changed()
        return put.name, put.version

    def _occupancy(self, request: _Source, body: Decoded, trace: Trace) -> cpgm.OccupancyMap:
        """The map a request sent (inline, as multipart parts) or names by ``map_id``."""
        spec: models.MapSpec | None = getattr(request, "map", None)
        if body.upload is not None:
            occupancy, trace.cache_map = self.store.remember(body.upload)
        elif spec is None:
            occupancy = self._cached_map(getattr(request, "map_id", None) or "")
            trace.cache_map = "hit"
        else:
            occupancy, trace.cache_map = self.store.remember(
                convert.occupancy_from_wire(
                    spec, self.settings.max_cells, body.image, body.movingai, body.cells
                )
            )
        if body.upload is not None or spec is not None:
            self._write_through(occupancy, required=isinstance(request, models.MapsRequest))
        trace.map_id = occupancy.map_id
        return occupancy

    # ------------------------------------------------------------ shared store
    def _check_store(self, what: str) -> None:
        """Refuse at once, before any work, what must be written to a store known away."""
        shared = self.shared
        if shared is not None and not shared.available:
            status = shared.status()
            raise StoreUnavailable(
                f"{what} must be written to the shared store, which is unavailable "
                f"({status.error}): retry after Retry-After; plans on maps held here go on",
                shared.settings.retry_after_s,
            )

    def _known_stored(self, map_id: str) -> bool:
        with self._stored_lock:
            if map_id in self._stored:
                self._stored.move_to_end(map_id)
                return True
            return False

    def _mark_stored(self, map_id: str) -> None:
        with self._stored_lock:
            self._stored[map_id] = None
            self._stored.move_to_end(map_id)
            while len(self._stored) > _STORED_IDS:
                self._stored.popitem(last=False)

    def _write_through(self, occupancy: cpgm.OccupancyMap, *, required: bool) -> None:
        """Write a map sent here to the shared store (once), so that every replica finds it by
        its ``map_id``. ``required`` (an upload): written before the answer,
        :class:`StoreUnavailable` when it cannot be. Else (a plan) written in the background
        when Redis answers, at most :data:`_PENDING_WRITES` at once; skipped otherwise, and
        tried again the next time the map is sent."""
        shared = self.shared
        if shared is None or self._known_stored(occupancy.map_id):
            return
        if not required:
            self._write_behind(shared, occupancy)
            return
        shared.put_grid(occupancy.map_id, cpgm.encode_grid(occupancy))
        self.metrics.store_write_through.labels("written").inc()
        self._mark_stored(occupancy.map_id)

    def _write_behind(self, shared: SharedStore, occupancy: cpgm.OccupancyMap) -> None:
        map_id = occupancy.map_id
        with self._stored_lock:
            skip = not shared.available or len(self._pending) >= _PENDING_WRITES
            skip = skip or map_id in self._pending
            if not skip:
                self._pending.add(map_id)
        if skip:
            self.metrics.store_write_through.labels("skipped").inc()
            return

        async def write() -> None:
            blob = await asyncio.to_thread(cpgm.encode_grid, occupancy)
            await shared.aput_grid(map_id, blob)

        def done(future: concurrent.futures.Future[None]) -> None:
            with self._stored_lock:
                self._pending.discard(map_id)
            failed = future.cancelled() or future.exception() is not None
            self.metrics.store_write_through.labels("skipped" if failed else "written").inc()
            if not failed:
                self._mark_stored(map_id)

        shared.submit(write()).add_done_callback(done)

    def _fetch(self, map_id: str) -> cpgm.OccupancyMap | None:
        """The map ``map_id`` from the shared store (its grid, or a named version rebuilt from
        the log), checked against its id and now cached here; ``None`` when it is not there.

        A store away, or a value there refused, is :class:`MapNotFound` that says so: the
        client sends the map inline then, as it would to a replica without a store.
        """
        shared = self.shared
        if shared is None:
            return None
        started = time.perf_counter()
        try:
            occupancy = shared.load_map(map_id)
            if occupancy is None:
                where = shared.locate(map_id)
                if where is not None:
                    occupancy = self.named.rebuild(*where)
        except StoreUnavailable as exc:
            raise MapNotFound(
                f"map {map_id} is not held here, and the shared store is unavailable "
                f"({exc.message}): send it inline",
                map_id=map_id,
                store="unavailable",
            ) from None
        except (StoreCorrupt, ValueError, KeyError, cpgm.InvalidInput) as exc:
            store_log.error(
                "store: a stored map was refused", extra={"map_id": map_id, "error": str(exc)}
            )
            raise MapNotFound(
                f"map {map_id} is not held here, and its value in the shared store was "
                f"refused ({exc}): send it inline (that stores it again)",
                map_id=map_id,
                store="refused",
            ) from None
        if occupancy is None:
            return None
        elapsed = time.perf_counter() - started
        self.metrics.store_seconds.labels("fetch_map").observe(elapsed)
        store_log.info(
            "store: map fetched",
            extra={"map_id": map_id, "cells": occupancy.cells.size, "ms": round(elapsed * 1e3, 3)},
        )
        self._mark_stored(map_id)
        kept, _ = self.store.remember(occupancy)
        return kept

    def _costmap(
        self,
        occupancy: cpgm.OccupancyMap,
        request: _Source,
        robot: cpgm.Robot,
        params: cpgm.CpgmParams,
        trace: Trace,
    ) -> cpgm.Cpgm:
        """Find or build, in the cache, the CPGM of an unnamed map."""
        self._check_layers(occupancy, request)
        cpgm_id = cpgm.make_cpgm_id(occupancy.map_id, occupancy.resolution, robot, params)
        trace.cpgm_id = cpgm_id

        def build() -> cpgm.Cpgm:
            cpgm_map = cpgm.build_cpgm(occupancy, robot, params)
            self._built(cpgm_map, trace)
            return cpgm_map

        cpgm_map, trace.cache_cpgm = self.store.find_or_build(cpgm_id, occupancy, build)
        return cpgm_map

    def _built(self, cpgm_map: cpgm.Cpgm, trace: Trace) -> None:
        self.metrics.builds.inc()
        self.metrics.build_seconds.observe(cpgm_map.build_ms / 1e3)
        trace.build_ms = cpgm_map.build_ms

    def named_changed(self) -> None:
        """Keep the named maps within the cache budget, and the cache within what they leave."""
        held = self.named.trim(self.settings.cache_bytes)
        self.store.reserve(held)
        self.metrics.named_maps.set(len(self.named.names()))

    def _obstacles(
        self, request: models.PlanRequest, planner: cpgm.PlannerParams
    ) -> list[cpgm.PolygonPatch | cpgm.CirclePatch]:
        if not request.obstacles:
            return []
        limit = self.settings.max_patches
        if len(request.obstacles) > limit:
            raise PayloadTooLarge(
                f"{len(request.obstacles)} obstacles are over the limit of {limit} "
                "(CPGM_MAX_PATCHES)",
                obstacles=len(request.obstacles),
                max_obstacles=limit,
            )
        if planner.heuristic is cpgm.Heuristic.LANDMARKS:
            raise RequestValidationError(
                'obstacles for one plan are not taken with the "landmarks" heuristic (its '
                'tables are the cached CPGM\'s): use "model"'
            )
        return convert.obstacles_from_wire(request.obstacles)

    def _obstacle_space(self) -> cpgm.ObstacleSpace:
        """This worker thread's arrays for plans with obstacles."""
        space: cpgm.ObstacleSpace | None = getattr(self._workspaces, "obstacles", None)
        if space is None:
            space = self._workspaces.obstacles = cpgm.ObstacleSpace()
        return space

    def _landmarks(
        self,
        cpgm_map: cpgm.Cpgm,
        params: cpgm.PlannerParams,
        trace: Trace,
        cancel: CancelToken | None,
    ) -> cpgm.Landmarks | None:
        """The landmark tables the heuristic needs, from the store or built once; else None."""
        if params.heuristic is not cpgm.Heuristic.LANDMARKS:
            return None

        def build() -> cpgm.Landmarks:
            with self._search_space(cancel) as workspace:
                return cpgm.build_landmarks(cpgm_map, params, workspace=workspace)

        tables, trace.cache_landmarks = self.store.find_or_build_landmarks(cpgm_map, params, build)
        return tables

    def _goal_field(
        self, cpgm_map: cpgm.Cpgm, goal: tuple[int, int], planner: cpgm.PlannerParams
    ) -> tuple[cpgm.GoalField, Outcome]:
        """The goal field of ``goal`` for ``planner``, from the store or built once."""
        key = cpgm.GoalField.key(cpgm_map, goal, planner)
        return self.store.find_or_build_goal_field(
            key, lambda: cpgm.build_goal_field(cpgm_map, goal, planner)
        )

    def _field_key(
        self,
        cpgm_map: cpgm.Cpgm,
        task: models.PlanRequest | models.Task,
        planner: cpgm.PlannerParams,
    ) -> cpgm.fields.FieldKey | None:
        """What a goal field must be built for to answer ``task`` (None: the goal is not a
        cell of the map; the plan says so in its own order)."""
        try:
            goal = convert.goal_cell_from_wire(task.goal, cpgm_map.map)
        except cpgm.PlanningError:
            return None
        if not cpgm_map.map.contains(*goal):
            return None
        return cpgm.GoalField.key(cpgm_map, goal, planner)

    def _cached_fields(self, key: cpgm.fields.FieldKey | None) -> list[cpgm.GoalField]:
        field = None if key is None else self.store.goal_field(key)
        return [] if field is None else [field]

    def _count_goal(
        self,
        cpgm_map: cpgm.Cpgm,
        planner: cpgm.PlannerParams,
        key: cpgm.fields.FieldKey | None,
        result: cpgm.PlanResult,
    ) -> None:
        """Count a searched plan to its goal; once a goal has had ``goal_field_after`` plans,
        an idle worker builds its field (never a busy one: the plans come first)."""
        if result.metrics.goal_field:
            self.metrics.goal_field_plans.inc()
            return
        after = self.settings.goal_field_after
        if key is None or after == 0 or self._pool is None:
            return
        if 9 * cpgm_map.search_costs.size > self.settings.goal_field_auto_max_bytes:
            return
        joined = ":".join(str(part) for part in key)
        with self._hot_lock:
            count = self._hot.pop(joined, 0) + 1
            self._hot[joined] = count  # now the most recently planned
            while len(self._hot) > self.settings.hot_goals_tracked:
                self._hot.popitem(last=False)
            if count < after or joined in self._hot_building:
                return
            self._hot_building.add(joined)
        goal = key[1]

        def build() -> None:
            try:
                self._goal_field(cpgm_map, goal, planner)
            except Exception:
                request_logger.exception("a goal field built on its own failed")
            finally:
                with self._hot_lock:
                    self._hot_building.discard(joined)
                    self._hot.pop(joined, None)

        if self._pool.try_submit(build) is None:  # no idle worker: the next plan tries again
            with self._hot_lock:
                self._hot_building.discard(joined)

    def _check_layers(self, occupancy: cpgm.OccupancyMap, request: _Source) -> None:
        """Refuse, before anything is built, layers that would make the answer too large."""
        if isinstance(request, models.MapSource):
            convert.check_layers_size(
                occupancy, request.layers, request.layer_encoding, self.settings.max_response_bytes
            )

    def _check_via(self, request: models.PlanRequest | models.Task) -> None:
        limit = self.settings.max_via_points
        if len(request.via) > limit:
            raise RequestValidationError(
                f"{len(request.via)} via points are over the limit of {limit}",
                via=len(request.via),
                max_via_points=limit,
            )

    def _searched(self, metrics: cpgm.PathMetrics, trace: Trace) -> None:
        trace.searched(metrics)
        self.metrics.search_seconds.observe(metrics.search_ms / 1e3)
        self.metrics.expanded.inc(metrics.expanded)

    def _cached_map(self, map_id: str) -> cpgm.OccupancyMap:
        occupancy = self.store.map(map_id) or self._fetch(map_id)
        if occupancy is None:
            raise MapNotFound(
                f"map {map_id} is not known here (never sent, or evicted): send it inline",
                map_id=map_id,
            )
        return occupancy

    @contextlib.contextmanager
    def _search_space(self, cancel: CancelToken | None) -> Iterator[cpgm.SearchWorkspace]:
        """This thread's workspace, bound to ``cancel`` while the block runs."""
        workspace = self._workspace()
        if cancel is None:
            yield workspace
            return
        cancel.bind(workspace)
        try:
            yield workspace
        finally:
            if cancel.unbind(workspace):
                with self._workspace_lock:
                    if not self._closing:
                        workspace.resume()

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
    @staticmethod
    def _failure(exc: Exception, request_id: str) -> Reply:
        info = describe(exc)
        if info.internal:
            request_logger.exception("request failed", extra={"request_id": request_id})
        return Reply.failure(info)

    def _record(
        self,
        route: str,
        transport: str,
        request_id: str,
        reply: Reply,
        started: float,
        trace: Trace | None = None,
    ) -> None:
        """Count the request and write its log line."""
        trace = trace or Trace()
        code = "OK" if reply.error is None else reply.error.code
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
                "status": reply.status,
                "duration_ms": round(elapsed * 1e3, 3),
            },
        )


_Source: TypeAlias = models.MapSource | models.ValidateRequest
"""A request that names its map (and robot and CPGM)."""


def _path_map_id(map_id: str) -> str:
    if _HEX_ID.fullmatch(map_id) is None:
        raise RequestValidationError(
            "map_id must be 64 lowercase hex digits (a SHA-256)", map_id=map_id[:80]
        )
    return map_id


def _path_name(name: str) -> str:
    if _NAME.fullmatch(name) is None:
        raise RequestValidationError(
            "a map name is 1 to 64 letters, digits, '.', '_' or '-'", name=name[:80]
        )
    return name


def _check_deadline(deadline: float | None) -> None:
    """Raise :class:`DeadlinePassed` when the caller's deadline has passed."""
    if deadline is None:
        return
    late_ms = (time.monotonic() - deadline) * 1e3
    if late_ms >= 0:
        raise DeadlinePassed(
            f"the request's deadline passed {late_ms:.0f} ms before this work could begin "
            "(the querier's timeout_ms, or CPGM_MAX_TIMEOUT_MS for one request): give a "
            "longer timeout_ms, or retry when the service is less busy",
            late_ms=round(late_ms, 3),
        )


def _stopped(exc: Exception, cancel: CancelToken | None) -> Exception:
    """The error of ``exc``: a search stopped by the call's token is answered as its cause."""
    if isinstance(exc, cpgm.Cancelled) and cancel is not None and cancel.stopped:
        return cancel.error(exc.expanded)
    return exc
