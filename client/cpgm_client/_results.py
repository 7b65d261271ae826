"""Typed answers: the service's JSON as frozen dataclasses with numpy arrays.

Each result keeps the answer it was read from in ``raw``, so a field this
client does not type yet is still there. Metrics are views over their JSON
object: each typed attribute is declared once, by name, and reads the wire.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar, overload

import numpy as np
import numpy.typing as npt

from cpgm_client._errors import ServiceError, error_from_wire
from cpgm_client._wire import Json, Point, decode_layers

__all__ = [
    "BatchResult",
    "Cache",
    "CellBox",
    "CpgmSummary",
    "LegMetrics",
    "MapHandle",
    "MapInfo",
    "MapList",
    "MapListing",
    "MapUpdate",
    "Metrics",
    "Path",
    "PathValidity",
    "PlanResult",
    "Reached",
    "SmoothedMetrics",
    "TaskPlan",
    "batch_result",
    "map_handle",
    "map_info",
    "map_list",
    "map_update",
    "path_validity",
    "plan_result",
]

V = TypeVar("V")
Layers = Mapping[str, npt.NDArray[Any]]


def _number(value: Any) -> float:
    # The service writes a non-finite float as null, and its only non-finite
    # values are distances too far to measure.
    return math.inf if value is None else float(value)


class _Wire(Generic[V]):
    """An attribute of a :class:`_View` that reads the JSON field of its own name."""

    def __init__(self, convert: Callable[[Any], V]) -> None:
        self._convert = convert
        self._name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self._name = name

    @overload
    def __get__(self, view: None, owner: type) -> _Wire[V]: ...
    @overload
    def __get__(self, view: _View, owner: type) -> V: ...
    def __get__(self, view: _View | None, owner: type) -> _Wire[V] | V:
        if view is None:
            return self
        return self._convert(view.raw[self._name])


class _View:
    """A JSON object of an answer, with typed attributes for its fields."""

    __slots__ = ("raw",)

    def __init__(self, raw: Mapping[str, Any]) -> None:
        self.raw: Mapping[str, Any] = raw

    def __getitem__(self, name: str) -> Any:
        return self.raw[name]

    _summary: tuple[str, ...] = ()
    """The fields ``repr`` shows."""

    def __repr__(self) -> str:
        shown = ", ".join(f"{name}={getattr(self, name)!r}" for name in self._summary)
        return f"{type(self).__name__}({shown})"


class SmoothedMetrics(_View):
    """Metrics of the smoothed path (the fields of ``cpgm.SmoothedMetrics``)."""

    __slots__ = ()
    _summary = ("length_m", "waypoints")
    length_cells = _Wire(_number)
    length_m = _Wire(_number)
    waypoints = _Wire(int)
    turns = _Wire(int)
    min_clearance_m = _Wire(_number)
    max_probability = _Wire(_number)
    collision_integral_m = _Wire(_number)


class LegMetrics(_View):
    """Metrics of one leg of a path through via points (the fields of ``cpgm.LegMetrics``)."""

    __slots__ = ()
    _summary = ("cost", "length_m", "nodes")
    cost = _Wire(_number)
    length_m = _Wire(_number)
    turns = _Wire(int)
    nodes = _Wire(int)
    expanded = _Wire(int)
    search_ms = _Wire(_number)
    goal_offset_m = _Wire(_number)
    goal_field = _Wire(bool)


class Metrics(_View):
    """A path's metrics: the fields of the core's ``cpgm.PathMetrics``.

    Meanings and units are the service's (``schemas/plan_response.json``).

    Examples
    --------
    >>> metrics = Metrics({"cost": 2.5, "length_m": 0.3, "nodes": 4, "legs": []})
    >>> metrics.cost, metrics.nodes, metrics["length_m"]
    (2.5, 4, 0.3)
    """

    __slots__ = ()
    _summary = ("cost", "length_m", "nodes", "expanded")
    cost = _Wire(_number)
    length_cells = _Wire(_number)
    length_m = _Wire(_number)
    turns = _Wire(int)
    nodes = _Wire(int)
    dangerous_nodes = _Wire(int)
    dangerous_node_ratio = _Wire(_number)
    danger_or_caution_nodes = _Wire(int)
    danger_or_caution_ratio = _Wire(_number)
    fatal_steps = _Wire(int)
    min_clearance_m = _Wire(_number)
    max_probability = _Wire(_number)
    mean_probability = _Wire(_number)
    collision_integral_m = _Wire(_number)
    expanded = _Wire(int)
    optimal = _Wire(bool)
    build_ms = _Wire(_number)
    search_ms = _Wire(_number)
    goal_offset_m = _Wire(_number)
    goal_field = _Wire(bool)

    @property
    def zone_counts(self) -> dict[str, int]:
        """Path cells per passable zone: ``safe``, ``caution``, ``danger``."""
        return {name: int(count) for name, count in self.raw["zone_counts"].items()}

    @property
    def smoothed(self) -> SmoothedMetrics | None:
        raw = self.raw.get("smoothed")
        return None if raw is None else SmoothedMetrics(raw)

    @property
    def legs(self) -> tuple[LegMetrics, ...]:
        return tuple(LegMetrics(leg) for leg in self.raw["legs"])


@dataclass(frozen=True, slots=True)
class Cache:
    """Whether the service found the map and the CPGM in its cache (``hit``) or not (``miss``)."""

    map: str
    cpgm: str
    landmarks: str | None = None
    """With the ``landmarks`` heuristic: whether its tables were cached."""


@dataclass(frozen=True, slots=True)
class Reached:
    """Where a path ends: the goal, or (tolerance, partial path) a cell near it."""

    cell: tuple[int, int]
    x: float
    """[m]"""
    y: float
    """[m]"""


def _poses(poses: list[Mapping[str, float]]) -> npt.NDArray[np.float64]:
    array = np.array([(p["x"], p["y"], p["yaw"]) for p in poses], dtype=np.float64)
    return array.reshape(-1, 3)


@dataclass(frozen=True, eq=False, slots=True)
class Path:
    """A planned path.

    ``cells`` is ``(N, 2)`` ``[row, col]`` from start to end; ``poses`` ``(N, 3)``
    world ``x, y`` [m] of their centres and ``yaw`` [rad] of travel;
    ``smoothed`` ``(M, 3)`` poses of the any-angle path, when the planner made one.
    """

    cells: npt.NDArray[np.int64]
    poses: npt.NDArray[np.float64]
    reached: Reached
    partial: bool
    """The search stopped at a limit (``planner.allow_partial``); ``stopped_by`` says which."""
    stopped_by: str | None
    leg_ends: tuple[int, ...]
    """Index in ``cells`` of the end of each leg (one per via point, then the goal)."""
    smoothed: npt.NDArray[np.float64] | None

    def __repr__(self) -> str:
        return f"Path(<{len(self.cells)} cells>, reached={self.reached!r}, partial={self.partial})"

    @classmethod
    def from_wire(cls, raw: Mapping[str, Any]) -> Path:
        reached = raw["goal_reached"]
        smoothed = raw.get("smoothed")
        return cls(
            cells=np.array(raw["cells"], dtype=np.int64).reshape(-1, 2),
            poses=_poses(raw["poses"]),
            reached=Reached(
                (int(reached["cell"][0]), int(reached["cell"][1])),
                float(reached["x"]),
                float(reached["y"]),
            ),
            partial=bool(raw["partial"]),
            stopped_by=raw.get("stopped_by"),
            leg_ends=tuple(int(i) for i in raw["leg_ends"]),
            smoothed=None if smoothed is None else _poses(smoothed["poses"]),
        )


def _cache(raw: Mapping[str, Any]) -> Cache:
    return Cache(raw["map"], raw["cpgm"], raw.get("landmarks"))


@dataclass(frozen=True, eq=False, slots=True)
class TaskPlan:
    """A planned path and its metrics: one task of a batch."""

    path: Path
    metrics: Metrics
    raw: Json = field(repr=False)


@dataclass(frozen=True, eq=False, slots=True)
class PlanResult:
    """``plan``'s answer: a path on map ``map_id``, planned on the CPGM ``cpgm_id``."""

    map_id: str
    cpgm_id: str
    cache: Cache
    path: Path
    metrics: Metrics
    layers: Layers = field(repr=False)
    """The requested layers, as ``(H, W)`` arrays (``zone`` uint8, the others float32)."""
    raw: Json = field(repr=False)
    """The service's answer, as it came."""
    map_name: str | None = None
    """Planned on a named map: its name."""
    map_version: int | None = None
    """Planned on a named map: the version it used (``map_id`` is that version's)."""


@dataclass(frozen=True, eq=False, slots=True)
class BatchResult:
    """``plan_batch``'s answer: one :class:`TaskPlan` or error per task, in order.

    A task that failed is the exception it would have raised alone (say
    :class:`NoPath`), not raised; ``raise result.results[i]`` if need be.
    """

    map_id: str
    cpgm_id: str
    cache: Cache
    results: tuple[TaskPlan | ServiceError, ...]
    layers: Layers = field(repr=False)
    raw: Json = field(repr=False)


@dataclass(frozen=True, eq=False, slots=True)
class MapHandle:
    """``upload_map``'s answer, and a map to plan on by ``map_id``.

    Pass it where a map goes: the client sends ``map_id`` only, and the map
    itself again should the service have lost it. Its ``robot`` and ``cpgm``
    are the defaults of plans on it.
    """

    map_id: str
    cpgm_id: str
    cache: Cache
    width: int
    height: int
    zone_counts: Mapping[str, int]
    """Cells per zone: ``safe``, ``caution``, ``danger``, ``fatal``, ``obstacle``."""
    build_ms: float
    """Time this upload spent building the CPGM [ms] (0 when it was cached)."""
    landmarks: Json | None
    """With a ``landmarks`` planner: the landmark cells, bytes and build time."""
    goal_fields: tuple[Json, ...]
    """One per goal asked in ``goal_fields``: its ``cell``, ``cache``, ``build_ms``,
    ``bytes`` and ``reachable_cells``."""
    layers: Layers = field(repr=False)
    raw: Json = field(repr=False)
    map: Json = field(repr=False)
    """The ``map`` object it was uploaded with (what is sent again on ``MAP_NOT_FOUND``)."""
    robot: Json = field(repr=False)
    cpgm: Json | None = field(repr=False)
    name: str | None = None
    """Uploaded under a name: the name (plan on it by name, its latest version)."""
    version: int | None = None
    """Its version under that name."""


@dataclass(frozen=True, slots=True)
class MapInfo:
    """``map_info``'s answer: what the service knows of a cached map."""

    map_id: str
    width: int
    height: int
    resolution_m: float
    origin: Point
    unknown: str
    cell_counts: Mapping[str, int]
    """``free``, ``occupied`` and ``unknown`` cells."""
    cpgm_ids: tuple[str, ...]
    """The CPGMs of this map (one per robot and parameters) in the service's cache now."""
    raw: Json = field(repr=False, compare=False)
    name: str | None = None
    """Asked by name: the name, whose latest version this is."""
    version: int | None = None
    parent_map_id: str | None = None
    """Asked by name: the version before this one (``None``: the first)."""


@dataclass(frozen=True, slots=True)
class CellBox:
    """A rectangle of cells: columns ``x .. x + width - 1``, rows ``y .. y + height - 1``."""

    x: int
    y: int
    width: int
    height: int


@dataclass(frozen=True, eq=False, slots=True)
class MapUpdate:
    """``update_map``'s answer: the version a named map's patches made."""

    name: str
    version: int
    """The new version, now the name's latest."""
    map_id: str
    """Its grid's id (what uploading that grid afresh gives)."""
    parent_map_id: str
    changed_cells: int
    changed_bbox: CellBox | None
    cpgm_ids: Mapping[str, str]
    """Each CPGM carried over: parent ``cpgm_id`` -> the new version's."""
    update_ms: float
    durable: bool
    """The service had it on disk before answering (``CPGM_DATA_DIR``)."""
    raw: Json = field(repr=False)


@dataclass(frozen=True, eq=False, slots=True)
class PathValidity:
    """``validate_path``'s answer (Nav2's IsPathValid)."""

    valid: bool
    invalid_indices: npt.NDArray[np.int64]
    first_invalid_index: int | None
    max_probability: float
    map_id: str
    map_version: int | None
    """Validated on a named map: the version it used."""
    raw: Json = field(repr=False)


@dataclass(frozen=True, slots=True)
class CpgmSummary:
    """A CPGM the service holds for a map: its id, robot and mode."""

    cpgm_id: str
    inscribed_radius_m: float
    circumscribed_radius_m: float
    mode: str


@dataclass(frozen=True, slots=True)
class MapListing:
    """A map the service holds, with its CPGMs."""

    map_id: str
    width: int
    height: int
    resolution_m: float
    cpgms: tuple[CpgmSummary, ...]


@dataclass(frozen=True, slots=True)
class MapList:
    """``list_maps``'s answer: the maps the service holds now, most recently used last."""

    maps: tuple[MapListing, ...]
    raw: Json = field(repr=False, compare=False)


def plan_result(raw: Json) -> PlanResult:
    """Read ``plan``'s answer."""
    return PlanResult(
        map_id=raw["map_id"],
        cpgm_id=raw["cpgm_id"],
        cache=_cache(raw["cache"]),
        path=Path.from_wire(raw["path"]),
        metrics=Metrics(raw["metrics"]),
        layers=decode_layers(raw.get("layers")),
        raw=raw,
        map_name=raw.get("map_name"),
        map_version=raw.get("map_version"),
    )


def _task(raw: Json, request_id: str | None) -> TaskPlan | ServiceError:
    if "error" in raw:
        return error_from_wire(raw["error"], request_id=request_id)
    return TaskPlan(Path.from_wire(raw["path"]), Metrics(raw["metrics"]), raw)


def batch_result(raw: Json, request_id: str | None = None) -> BatchResult:
    """Read ``plan_batch``'s answer."""
    return BatchResult(
        map_id=raw["map_id"],
        cpgm_id=raw["cpgm_id"],
        cache=_cache(raw["cache"]),
        results=tuple(_task(task, request_id) for task in raw["results"]),
        layers=decode_layers(raw.get("layers")),
        raw=raw,
    )


def map_handle(raw: Json, map_wire: Json, robot: Json, cpgm: Json | None) -> MapHandle:
    """Read ``upload_map``'s answer; ``map_wire``, ``robot`` and ``cpgm`` are what was sent."""
    return MapHandle(
        map_id=raw["map_id"],
        cpgm_id=raw["cpgm_id"],
        cache=_cache(raw["cache"]),
        width=int(raw["width"]),
        height=int(raw["height"]),
        zone_counts={name: int(count) for name, count in raw["zone_counts"].items()},
        build_ms=float(raw["build_ms"]),
        landmarks=raw.get("landmarks"),
        goal_fields=tuple(raw.get("goal_fields", ())),
        layers=decode_layers(raw.get("layers")),
        raw=raw,
        map=map_wire,
        robot=robot,
        cpgm=cpgm,
        name=raw.get("name"),
        version=raw.get("version"),
    )


def map_info(raw: Json) -> MapInfo:
    """Read ``map_info``'s answer."""
    origin = raw["origin"]
    return MapInfo(
        map_id=raw["map_id"],
        width=int(raw["width"]),
        height=int(raw["height"]),
        resolution_m=float(raw["resolution"]),
        origin=Point(float(origin["x"]), float(origin["y"]), float(origin["yaw"])),
        unknown=raw["unknown"],
        cell_counts={name: int(count) for name, count in raw["cell_counts"].items()},
        cpgm_ids=tuple(raw["cpgm_ids"]),
        raw=raw,
        name=raw.get("name"),
        version=raw.get("version"),
        parent_map_id=raw.get("parent_map_id"),
    )


def map_list(raw: Json) -> MapList:
    """Read ``list_maps``'s answer."""
    return MapList(
        maps=tuple(
            MapListing(
                map_id=entry["map_id"],
                width=int(entry["width"]),
                height=int(entry["height"]),
                resolution_m=float(entry["resolution"]),
                cpgms=tuple(
                    CpgmSummary(
                        cpgm_id=summary["cpgm_id"],
                        inscribed_radius_m=float(summary["inscribed_radius"]),
                        circumscribed_radius_m=float(summary["circumscribed_radius"]),
                        mode=summary["mode"],
                    )
                    for summary in entry["cpgms"]
                ),
            )
            for entry in raw["maps"]
        ),
        raw=raw,
    )


def map_update(raw: Json) -> MapUpdate:
    """Read ``update_map``'s answer."""
    box = raw.get("changed_bbox")
    return MapUpdate(
        name=raw["name"],
        version=int(raw["version"]),
        map_id=raw["map_id"],
        parent_map_id=raw["parent_map_id"],
        changed_cells=int(raw["changed_cells"]),
        changed_bbox=None
        if box is None
        else CellBox(**{k: int(box[k]) for k in ("x", "y", "width", "height")}),
        cpgm_ids={entry["parent_cpgm_id"]: entry["cpgm_id"] for entry in raw["cpgms"]},
        update_ms=float(raw["update_ms"]),
        durable=bool(raw["durable"]),
        raw=raw,
    )


def path_validity(raw: Json) -> PathValidity:
    """Read ``validate_path``'s answer."""
    return PathValidity(
        valid=bool(raw["valid"]),
        invalid_indices=np.asarray(raw["invalid_indices"], dtype=np.int64),
        first_invalid_index=raw["first_invalid_index"],
        max_probability=float(raw["max_probability"]),
        map_id=raw["map_id"],
        map_version=raw.get("map_version"),
        raw=raw,
    )
