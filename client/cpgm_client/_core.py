"""The operations, written once as exchanges, and what the client remembers between calls.

Each operation turns its arguments into a :class:`~cpgm_client._protocol.Request`,
delegates to :func:`~cpgm_client._protocol.exchange` and reads the answer into
a typed result. :class:`~cpgm_client.Client` and :class:`~cpgm_client.AsyncClient`
expose these same methods, driven with blocking calls or with awaits.

Maps are remembered by the digest of their JSON: a map planned on (or uploaded)
once is sent by ``map_id`` afterwards, and inline again if the service lost it.
"""

from __future__ import annotations

import base64
import hashlib
import json
import re
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, TypeAlias, TypedDict

import numpy as np

from cpgm_client._protocol import Exchange, Request, Retry, Route, exchange
from cpgm_client._results import (
    BatchResult,
    MapHandle,
    MapInfo,
    MapList,
    MapUpdate,
    PathValidity,
    PlanResult,
    batch_result,
    map_handle,
    map_info,
    map_list,
    map_update,
    path_validity,
    plan_result,
)
from cpgm_client._wire import (
    Json,
    LayerName,
    MapLike,
    PointLike,
    RobotLike,
    TaskLike,
    goal_to_wire,
    layer_fields,
    map_to_wire,
    point_to_wire,
    robot_to_wire,
    task_to_wire,
)

__all__ = ["ClientOptions", "Core", "MapRef"]

MapRef: TypeAlias = MapHandle | str | MapLike
"""Where to plan: a :class:`MapHandle`, a ``map_id``, a named map's name (its latest
version), or a map (see :data:`MapLike`)."""

_MAP_ID = re.compile(r"[0-9a-f]{64}")
_MAP_NAME = re.compile(r"[A-Za-z0-9._-]{1,64}")


class ClientOptions(TypedDict, total=False):
    """The options of :class:`~cpgm_client.Client` and :class:`~cpgm_client.AsyncClient`."""

    api_key: str | None
    """Sent as ``X-API-Key`` (HTTP) or in the query attachment (zenoh)."""
    timeout_s: float
    """Deadline of one call, retries and waits included [s]; 30 by default."""
    retries: int | Retry
    """Attempts after the first (3 by default), or a :class:`Retry`."""
    remember_maps: int
    """Maps remembered to send by ``map_id`` and again on ``MAP_NOT_FOUND`` (8 by default)."""


@dataclass(frozen=True, slots=True)
class _Source:
    """Where a request's map comes from."""

    fields: Json
    """``map`` or ``map_id``, ``robot`` and ``cpgm``, as the request carries them."""
    inline: Json | None
    """The map, when known: to send again on ``MAP_NOT_FOUND``."""
    digest: str | None


class _KnownMaps:
    """The ``map_id`` and JSON of the maps sent lately, least recently used dropped first."""

    def __init__(self, size: int) -> None:
        self._size = size
        self._by_digest: OrderedDict[str, tuple[str, Json]] = OrderedDict()
        self._by_id: dict[str, str] = {}
        self._lock = threading.Lock()

    @staticmethod
    def digest(map_wire: Json) -> str:
        canonical = json.dumps(map_wire, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()

    def map_id(self, digest: str) -> str | None:
        with self._lock:
            known = self._by_digest.get(digest)
            if known is None:
                return None
            self._by_digest.move_to_end(digest)
            return known[0]

    def body(self, map_id: str) -> Json | None:
        with self._lock:
            digest = self._by_id.get(map_id)
            return None if digest is None else self._by_digest[digest][1]

    def learn(self, digest: str, map_id: str, map_wire: Json) -> None:
        if self._size <= 0:
            return
        with self._lock:
            self._by_digest[digest] = (map_id, map_wire)
            self._by_digest.move_to_end(digest)
            self._by_id[map_id] = digest
            while len(self._by_digest) > self._size:
                _, (old_id, _) = self._by_digest.popitem(last=False)
                if self._by_id.get(old_id) not in self._by_digest:
                    del self._by_id[old_id]


class Core:
    """What a client is, apart from how it waits: its options, its maps and its operations."""

    def __init__(
        self,
        endpoints: int = 1,
        *,
        api_key: str | None = None,
        timeout_s: float = 30.0,
        retries: int | Retry = 3,
        remember_maps: int = 8,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not timeout_s > 0:
            raise ValueError(f"timeout_s must be > 0, not {timeout_s!r}")
        self.endpoints = endpoints
        self.api_key = api_key
        self.timeout_s = float(timeout_s)
        self.retry = retries if isinstance(retries, Retry) else Retry(retries=retries)
        self._maps = _KnownMaps(remember_maps)
        self._clock = clock

    # ---------------------------------------------------------------- operations
    def plan(
        self,
        map: MapRef,
        start: PointLike,
        goal: PointLike,
        *,
        robot: RobotLike | None = None,
        via: Iterable[PointLike] = (),
        planner: Mapping[str, Any] | None = None,
        cpgm: Mapping[str, Any] | None = None,
        layers: Iterable[LayerName] = (),
        obstacles: Iterable[Mapping[str, Any]] = (),
        timeout_s: float | None = None,
        request_id: str | None = None,
    ) -> Exchange[PlanResult]:
        """Plan a path from ``start`` through ``via`` to ``goal``.

        Parameters
        ----------
        map : MapHandle, str or map
            A :class:`MapHandle` (sent by ``map_id``), a ``map_id``, a named map's
            name (planned on its latest version: :attr:`PlanResult.map_version`),
            or the map itself: an :class:`OccupancyGrid`, a numpy array or the
            wire's dict. A map sent once is sent by ``map_id`` afterwards.
        start, goal : Cell, Point, (row, col) or dict
            Cells ``(row, col)``, or world points ``Point(x, y)`` [m]; both may
            carry a ``yaw`` [rad].
        robot : float, (float, float), footprint or dict
            Radius [m], ``(inscribed, circumscribed)`` radii [m] or a footprint;
            by default a :class:`MapHandle`'s.
        via : sequence of points
            Points to pass through, in order.
        planner, cpgm : dict, optional
            The request's ``planner`` and ``cpgm`` objects (see the service's
            schemas: ``mu1``, ``timeout_ms``, ``smooth``...); unknown fields are refused.
        layers : sequence of {"probability", "zone", "distance"}
            CPGM layers to answer, as arrays in :attr:`PlanResult.layers`.
        obstacles : sequence of dict
            Circles ``{"circle": {"x", "y", "radius"}}`` and polygons
            ``{"polygon": [[x, y], ...]}`` [m] occupied for this plan only.
        timeout_s : float, optional
            This call's deadline [s], instead of the client's.
        request_id : str, optional
            Sent with every attempt of this call (generated when not given).

        Returns
        -------
        PlanResult

        Raises
        ------
        PlanningError
            No path: :class:`NoPath`, :class:`StartBlocked`, :class:`SearchTimeout`...
        ServiceError, TransportError
            See :mod:`cpgm_client` for the whole tree.
        """
        source = self._source(map, robot, cpgm, layers)
        body: Json = {**source.fields, "start": point_to_wire(start), "goal": point_to_wire(goal)}
        via_points = [point_to_wire(point) for point in via]
        if via_points:
            body["via"] = via_points
        if planner is not None:
            body["planner"] = dict(planner)
        obstacle_list = [dict(obstacle) for obstacle in obstacles]
        if obstacle_list:
            body["obstacles"] = obstacle_list
        request = self._request("plan", body, request_id)
        raw = yield from self._exchange(request, source, timeout_s)
        return plan_result(raw)

    def plan_batch(
        self,
        map: MapRef,
        tasks: Iterable[TaskLike],
        *,
        robot: RobotLike | None = None,
        planner: Mapping[str, Any] | None = None,
        cpgm: Mapping[str, Any] | None = None,
        layers: Iterable[LayerName] = (),
        timeout_s: float | None = None,
        request_id: str | None = None,
    ) -> Exchange[BatchResult]:
        """Plan many paths on one map, in parallel on the service; answered in order.

        ``tasks`` are :class:`Task` objects or ``(start, goal)`` / ``(start, goal,
        via)`` tuples; the other parameters are :meth:`plan`'s. A task that fails
        is an exception in :attr:`BatchResult.results`, not raised.
        """
        source = self._source(map, robot, cpgm, layers)
        body: Json = {**source.fields, "tasks": [task_to_wire(task) for task in tasks]}
        if planner is not None:
            body["planner"] = dict(planner)
        request_id = request_id or uuid.uuid4().hex
        request = self._request("plan_batch", body, request_id)
        raw = yield from self._exchange(request, source, timeout_s)
        return batch_result(raw, request_id)

    def upload_map(
        self,
        map: MapLike,
        *,
        robot: RobotLike,
        cpgm: Mapping[str, Any] | None = None,
        layers: Iterable[LayerName] = (),
        planner: Mapping[str, Any] | None = None,
        goal_fields: Iterable[PointLike] = (),
        name: str | None = None,
        timeout_s: float | None = None,
        request_id: str | None = None,
    ) -> Exchange[MapHandle]:
        """Send a map and build its CPGM for ``robot``: plan on the handle afterwards.

        ``planner`` with the ``landmarks`` heuristic also builds its tables now.
        ``layers`` come back as arrays in :attr:`MapHandle.layers`. With ``name``, the
        map is kept under it (its next version: :attr:`MapHandle.version`): plan by
        the name, and change it with :meth:`update_map`.
        ``goal_fields`` (cells or points): goals the fleet plans to often; the service
        builds a field of exact costs to each, for ``planner``, and answers plans to them
        without a search (:attr:`MapHandle.goal_fields`, ``metrics.goal_field``).
        """
        map_wire = map_to_wire(map)
        robot_wire = robot_to_wire(robot)
        cpgm_wire = None if cpgm is None else dict(cpgm)
        body: Json = {"map": map_wire, "robot": robot_wire, **layer_fields(layers)}
        if cpgm_wire is not None:
            body["cpgm"] = cpgm_wire
        if planner is not None:
            body["planner"] = dict(planner)
        goals = [goal_to_wire(goal) for goal in goal_fields]
        if goals:
            body["goal_fields"] = goals
        if name is not None:
            body["name"] = _map_name(name)
        source = _Source(body, map_wire, _KnownMaps.digest(map_wire))
        request = self._request("maps", body, request_id)
        raw = yield from self._exchange(request, source, timeout_s)
        return map_handle(raw, map_wire, robot_wire, cpgm_wire)

    def map_info(
        self, map: MapHandle | str, *, timeout_s: float | None = None, request_id: str | None = None
    ) -> Exchange[MapInfo]:
        """What the service knows of a map it holds (by ``map_id``), or a named map's latest
        version (by name); :class:`MapNotFound` when it holds none."""
        key = map.map_id if isinstance(map, MapHandle) else map
        if _MAP_ID.fullmatch(key) is None:
            key = _map_name(key)
        request = self._request("map_info", None, request_id, map_id=key)
        raw = yield from self._exchange(request, None, timeout_s)
        return map_info(raw)

    def list_maps(
        self, *, timeout_s: float | None = None, request_id: str | None = None
    ) -> Exchange[MapList]:
        """The maps the service holds now, with their CPGMs (most recently used last)."""
        request = self._request("maps_list", None, request_id)
        raw = yield from self._exchange(request, None, timeout_s)
        return map_list(raw)

    def update_map(
        self,
        name: str,
        patches: Iterable[Mapping[str, Any]],
        *,
        base_version: int | None = None,
        occupied_threshold: int | None = None,
        timeout_s: float | None = None,
        request_id: str | None = None,
    ) -> Exchange[MapUpdate]:
        """Patch the named map ``name``: its next version, its CPGMs updated in place.

        ``patches`` are the wire's: ``{"x", "y", "width", "height", "data"}``
        (``map_msgs/OccupancyGridUpdate``, ROS values; ``data`` a list, base64, or an
        int8-compatible numpy array), ``{"polygon": [[x, y], ...], "value"}`` and
        ``{"circle": {"x", "y", "radius"}, "value"}`` [m], ``value`` one of
        ``"occupied"``, ``"free"``, ``"unknown"``. With ``base_version`` (the version
        they were made for), :class:`VersionConflict` when it is no longer the latest.
        """
        body: Json = {"patches": [patch_to_wire(patch) for patch in patches]}
        if base_version is not None:
            body["base_version"] = base_version
        if occupied_threshold is not None:
            body["occupied_threshold"] = occupied_threshold
        request = self._request("map_update", body, request_id, map_id=_map_name(name))
        raw = yield from self._exchange(request, None, timeout_s)
        return map_update(raw)

    def validate_path(
        self,
        map: MapHandle | str,
        *,
        robot: RobotLike | None = None,
        cells: Any = None,
        poses: Any = None,
        max_probability: float | None = None,
        cpgm: Mapping[str, Any] | None = None,
        timeout_s: float | None = None,
        request_id: str | None = None,
    ) -> Exchange[PathValidity]:
        """Is a path still valid on ``map`` (a named map's latest version, a ``map_id``, a
        :class:`MapHandle`)? Nav2's IsPathValid.

        Give the path as ``cells`` (``(N, 2)`` row, col: :attr:`Path.cells`) or ``poses``
        (``(N, 2)`` or ``(N, 3)`` x, y[, yaw] [m]: :attr:`Path.poses`). A point is invalid
        outside the map, in zone fatal or obstacle, or above ``max_probability``.
        """
        if (cells is None) == (poses is None):
            raise TypeError("give the path as cells or as poses")
        source = self._source(map, robot, cpgm, ())
        fields = {
            k: v for k, v in source.fields.items() if k in ("map_id", "map_name", "robot", "cpgm")
        }
        if "map_id" not in fields and "map_name" not in fields:
            raise TypeError("validate_path takes a named map, a map_id or a MapHandle")
        if cells is not None:
            path: Json = {"cells": [[int(r), int(c)] for r, c in _rows(cells, 2)]}
        else:
            path = {"poses": [{"x": float(p[0]), "y": float(p[1])} for p in _rows(poses, 2)]}
        body: Json = {**fields, "path": path}
        if max_probability is not None:
            body["max_probability"] = float(max_probability)
        request = self._request("path_validate", body, request_id)
        raw = yield from self._exchange(request, None, timeout_s)
        return path_validity(raw)

    # -------------------------------------------------------------------- helpers
    def _source(
        self,
        map: MapRef,
        robot: RobotLike | None,
        cpgm: Mapping[str, Any] | None,
        layers: Iterable[LayerName],
    ) -> _Source:
        inline: Json | None
        if isinstance(map, MapHandle):
            map_id: str | None = map.map_id
            inline, digest = map.map, _KnownMaps.digest(map.map)
            robot_wire = map.robot if robot is None else robot_to_wire(robot)
            cpgm_wire = map.cpgm if cpgm is None else dict(cpgm)
        else:
            if robot is None:
                raise TypeError("robot is required, unless the map is a MapHandle")
            robot_wire = robot_to_wire(robot)
            cpgm_wire = None if cpgm is None else dict(cpgm)
            if isinstance(map, str) and _MAP_ID.fullmatch(map) is None:
                fields: Json = {"map_name": _map_name(map), "robot": robot_wire}
                if cpgm_wire is not None:
                    fields["cpgm"] = cpgm_wire
                fields.update(layer_fields(layers))
                return _Source(fields, None, None)
            if isinstance(map, str):
                map_id = _map_id(map)
                inline, digest = self._maps.body(map_id), None
            else:
                inline = map_to_wire(map)
                digest = _KnownMaps.digest(inline)
                map_id = self._maps.map_id(digest)
        fields = {"map_id": map_id} if map_id is not None else {"map": inline}
        fields["robot"] = robot_wire
        if cpgm_wire is not None:
            fields["cpgm"] = cpgm_wire
        fields.update(layer_fields(layers))
        return _Source(fields, inline, digest)

    def _request(
        self, route: Route, body: Json | None, request_id: str | None, map_id: str | None = None
    ) -> Request:
        return Request(route, body, map_id, request_id or uuid.uuid4().hex, self.api_key)

    def _exchange(
        self, request: Request, source: _Source | None, timeout_s: float | None
    ) -> Exchange[Json]:
        """Exchange ``request``; remember its map under the ``map_id`` the answer gave it."""
        inline = None if source is None else source.inline
        raw = yield from exchange(
            request,
            self.retry,
            self._clock() + (self.timeout_s if timeout_s is None else float(timeout_s)),
            endpoints=self.endpoints,
            inline_map=inline,
            clock=self._clock,
        )
        if source is not None and source.digest is not None and source.inline is not None:
            self._maps.learn(source.digest, raw["map_id"], source.inline)
        return raw


def _map_id(value: str) -> str:
    if _MAP_ID.fullmatch(value) is None:
        raise ValueError(f"a map_id is 64 lowercase hex digits (a SHA-256), not {value[:80]!r}")
    return value


def _map_name(value: str) -> str:
    if _MAP_NAME.fullmatch(value) is None:
        raise ValueError(
            f"a map name is 1 to 64 letters, digits, '.', '_' or '-', not {value[:80]!r}"
        )
    return value


def _rows(points: Any, columns: int) -> list[Any]:
    """The first ``columns`` values of each point of ``points`` (a list or an array)."""
    return [tuple(point)[:columns] for point in points]


def patch_to_wire(patch: Mapping[str, Any]) -> Json:
    """A patch as the wire takes it: a numpy ``data`` becomes base64 of its int8 bytes."""
    wire = dict(patch)
    data = wire.get("data")
    if data is not None and not isinstance(data, str | list):
        wire["data"] = base64.b64encode(np.asarray(data).astype(np.int8).tobytes()).decode()
    return wire
