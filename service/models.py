"""Wire models: the JSON bodies of docs/api.md, shared by HTTP and zenoh.

Requests are strict (no coercion of ``false`` to 0 or of ``"1"`` to 1) and
reject unknown fields, so that a typo fails loudly instead of being ignored.
``schemas/*.json`` are generated from these models (``make schemas``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, NotRequired, TypeAlias

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    PlainSerializer,
    PlainValidator,
    Tag,
    ValidationInfo,
    model_validator,
    with_config,
)
from typing_extensions import TypedDict

import cpgm

__all__ = [
    "MAP_NAME_PATTERN",
    "BatchRequest",
    "BatchResponse",
    "CachePart",
    "CacheReport",
    "CellBox",
    "CellPatchSpec",
    "CellPoint",
    "Circle",
    "CircleObstacle",
    "CirclePatchSpec",
    "CircleRobot",
    "CpgmSpec",
    "CpgmSummary",
    "CpgmUpdated",
    "ErrorBody",
    "ErrorDetail",
    "FootprintRobot",
    "GoalCell",
    "GoalFieldInfo",
    "GoalPoint",
    "GoalSpec",
    "GridMap",
    "ImageRequest",
    "LandmarkInfo",
    "LayerName",
    "MapFileSettings",
    "MapInfo",
    "MapList",
    "MapListing",
    "MapSource",
    "MapsRequest",
    "MapsResponse",
    "NamedMapInfo",
    "Origin",
    "Path",
    "PathCells",
    "PathPoses",
    "PlanRequest",
    "PlanResponse",
    "PlannerSpec",
    "PolygonObstacle",
    "PolygonPatchSpec",
    "Pose",
    "RadiiRobot",
    "Reached",
    "RenderSpec",
    "RenderedImage",
    "RosMap",
    "RosPath",
    "RosPathSpec",
    "RosbridgeMap",
    "Task",
    "TaskError",
    "TaskPlan",
    "UpdateRequest",
    "UpdateResponse",
    "ValidateRequest",
    "ValidateResponse",
    "WorldPoint",
]

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
# Bounds that keep every answer finite (poses, lengths, costs) at any map size.
MAX_COORDINATE_M = 1e9
MAX_LENGTH_M = 1e4
MIN_RESOLUTION_M = 1e-4
MAX_RESOLUTION_M = 1e4
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M, allow_inf_nan=False)]
Resolution = Annotated[
    float,
    Field(
        ge=MIN_RESOLUTION_M,
        le=MAX_RESOLUTION_M,
        allow_inf_nan=False,
        description="Cell edge [m]",
    ),
]
RobotLength = Annotated[float, Field(ge=0.0, le=MAX_LENGTH_M, allow_inf_nan=False)]
FootprintCoordinate = Annotated[
    float, Field(ge=-MAX_LENGTH_M, le=MAX_LENGTH_M, allow_inf_nan=False)
]
HexId = Annotated[str, Field(pattern=r"^[0-9a-f]{64}$", description="SHA-256 hex")]
MAP_NAME_PATTERN = r"^[A-Za-z0-9._-]{1,64}$"


def _not_a_map_id(name: str) -> str:
    # GET /maps/{x} reads 64 hex digits as a map_id: a name cannot be one.
    if len(name) == 64 and all(c in "0123456789abcdef" for c in name):
        raise ValueError("a map name cannot be 64 lowercase hex digits (that is a map_id)")
    return name


MapName = Annotated[
    str,
    Field(
        pattern=MAP_NAME_PATTERN,
        description="A named map (1 to 64 letters, digits, '.', '_', '-'; not 64 hex digits, "
        "which is a map_id): points to its latest version",
    ),
    AfterValidator(_not_a_map_id),
]

LayerName: TypeAlias = Literal["probability", "zone", "distance"]


def _heuristic_by_name(value: object) -> cpgm.Heuristic:
    # A name, or (built in Python) the enum itself; never its integer code.
    if not isinstance(value, str | cpgm.Heuristic) or type(value) is int:
        raise ValueError("heuristic must be a name")
    return cpgm.Heuristic.parse(value)


HeuristicField = Annotated[
    cpgm.Heuristic,
    PlainValidator(
        _heuristic_by_name,
        json_schema_input_type=Literal[tuple(h.label for h in cpgm.Heuristic)],
    ),
    PlainSerializer(lambda heuristic: heuristic.label, return_type=str),
]
"""A :class:`cpgm.Heuristic` on the wire: its name, so a new heuristic needs no wire change."""
CachePart: TypeAlias = Literal["hit", "miss"]


class RequestModel(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


# ---------------------------------------------------------------------- requests
class Origin(RequestModel):
    """World pose of the outer corner of cell [0, 0] (ROS ``OccupancyGrid.info.origin``)."""

    x: Coordinate = Field(0.0, description="[m]")
    y: Coordinate = Field(0.0, description="[m]")
    yaw: FiniteFloat = Field(0.0, description="[rad], counter-clockwise")


Unknown = Annotated[Literal["obstacle", "free"], Field(description="How unknown cells (-1) count")]
OccupiedThreshold = Annotated[
    int, Field(ge=0, le=100, description="A ROS value at or above it is occupied")
]


class GridMap(RequestModel):
    """The paper's obstacle grid: ``grid[row][col]``, 0 free, 1 occupied, -1 unknown."""

    grid: list[list[int]] = Field(min_length=1)
    resolution: Resolution
    origin: Origin = Origin()
    unknown: Unknown = "obstacle"


class RosMap(RequestModel):
    """ROS ``nav_msgs/OccupancyGrid`` values, row-major, as a list or base64 of the int8 bytes.

    Row 0 is the bottom row (at ``origin.y``), as in ROS.
    """

    data: list[int] | str = Field(description="int8 values, or base64 of their raw bytes")
    width: int = Field(ge=1)
    height: int = Field(ge=1)
    resolution: Resolution
    origin: Origin = Origin()
    unknown: Unknown = "obstacle"
    occupied_threshold: OccupiedThreshold = 65


class RosTime(BaseModel):
    """A ROS time stamp (ROS 2 ``sec``/``nanosec``, or ROS 1 ``secs``/``nsecs``)."""

    model_config = ConfigDict(extra="allow", frozen=True)


class RosHeader(BaseModel):
    """``std_msgs/Header``: ``stamp``, ``frame_id`` (ROS 1 also ``seq``); not used."""

    model_config = ConfigDict(extra="allow", frozen=True)


class RosPoint(RequestModel):
    x: Coordinate = 0.0
    y: Coordinate = 0.0
    z: Coordinate = 0.0


class RosQuaternion(RequestModel):
    x: FiniteFloat = 0.0
    y: FiniteFloat = 0.0
    z: FiniteFloat = 0.0
    w: FiniteFloat = 1.0


class RosPose(RequestModel):
    position: RosPoint = RosPoint()
    orientation: RosQuaternion = RosQuaternion()


class RosMapInfo(RequestModel):
    """``nav_msgs/MapMetaData``."""

    map_load_time: RosTime | None = None
    resolution: Resolution
    width: int = Field(ge=1)
    height: int = Field(ge=1)
    origin: RosPose = RosPose()


class RosbridgeMap(RequestModel):
    """A ``nav_msgs/OccupancyGrid`` as rosbridge and foxglove write it in JSON.

    The origin's orientation must be a rotation about z alone (it becomes the
    map's yaw); ``unknown`` and ``occupied_threshold`` may be added to the message.
    """

    header: RosHeader | None = None
    info: RosMapInfo
    data: list[int] | str = Field(description="int8 values, or base64 of their raw bytes")
    unknown: Unknown = "obstacle"
    occupied_threshold: OccupiedThreshold = 65


class MapFileSettings(RequestModel):
    """The settings of a map sent as a file part of a multipart body: a map_server image
    (the ``image`` part without ``yaml``: the YAML's keys), or a MovingAI ``.map`` (the
    ``movingai`` part: resolution, origin, unknown)."""

    resolution: Resolution
    origin: Origin = Origin()
    negate: bool = False
    occupied_thresh: Probability = Field(
        0.65,
        description="map_server's occupied_thresh: a pixel whose occupancy (0..1, from its "
        "shade) is above it is occupied; occupied_threshold applies to ROS values",
    )
    free_thresh: Probability = Field(
        0.25, description="map_server's free_thresh: a pixel whose occupancy is below it is free"
    )
    mode: Literal["trinary", "scale", "raw"] = "trinary"
    unknown: Unknown = "obstacle"
    occupied_threshold: OccupiedThreshold = 65


def _map_form(value: object) -> str | None:
    if not isinstance(value, dict):
        return None
    for key, tag in (
        ("grid", "grid"),
        ("info", "rosbridge"),
        ("data", "data"),
        ("resolution", "map_server"),
    ):
        if key in value:
            return tag
    return None


MapSpec: TypeAlias = Annotated[
    Annotated[GridMap, Tag("grid")]
    | Annotated[RosMap, Tag("data")]
    | Annotated[RosbridgeMap, Tag("rosbridge")]
    | Annotated[MapFileSettings, Tag("map_server")],
    Discriminator(
        _map_form,
        custom_error_type="map_form",
        custom_error_message="map must be an object with grid, data or info (nav_msgs/"
        "OccupancyGrid), or map_server settings next to an image part",
    ),
]
"""A map in one of its forms, told apart by its keys (one error message per form)."""


class CircleRobot(RequestModel):
    radius: RobotLength = Field(description="Ri = Rw = radius [m]")


class RadiiRobot(RequestModel):
    inscribed_radius: RobotLength = Field(description="Ri [m]")
    circumscribed_radius: RobotLength = Field(description="Rw [m], >= Ri")


class FootprintRobot(RequestModel):
    footprint: list[tuple[FootprintCoordinate, FootprintCoordinate]] = Field(
        min_length=3, description="Polygon [[x, y], ...] in the robot frame [m]"
    )


def _robot_form(value: object) -> str | None:
    if not isinstance(value, dict):
        return None
    if "footprint" in value:
        return "footprint"
    if "inscribed_radius" in value or "circumscribed_radius" in value:
        return "radii"
    return "radius" if "radius" in value else None


RobotSpec: TypeAlias = Annotated[
    Annotated[CircleRobot, Tag("radius")]
    | Annotated[RadiiRobot, Tag("radii")]
    | Annotated[FootprintRobot, Tag("footprint")],
    Discriminator(
        _robot_form,
        custom_error_type="robot_form",
        custom_error_message="robot must be an object with radius, inscribed_radius and "
        "circumscribed_radius, or footprint",
    ),
]


class CpgmSpec(RequestModel):
    """How the collision probability grid map is built (docs/method.md)."""

    mode: Literal["exponential", "zoned"] = "exponential"
    danger_factor: FiniteFloat = Field(
        1.5, ge=1.0, le=1e3, description="The danger zone ends at it x Rw"
    )
    safe_factor: FiniteFloat = Field(
        2.0, ge=1.0, le=1e3, description="The caution zone ends at it x Rw"
    )
    decay: PositiveFloat | None = Field(None, le=1e9, description="[1/m]; null: 1 / resolution")
    zone_values: tuple[Probability, Probability, Probability] = Field(
        (0.8, 0.5, 0.3), description="Zoned mode: P of danger, caution, safe cells"
    )
    fatal_radius: Literal["circumscribed", "inscribed"] = Field(
        "circumscribed", description="The fatal zone ends at Rw, or at Ri"
    )
    collision_state: Literal[1, 2, 3] | None = Field(
        None,
        description="One of the paper's three collision states: sets fatal_radius, "
        "danger_factor and safe_factor (give one or the others)",
    )

    @model_validator(mode="after")
    def _state_or_factors(self) -> CpgmSpec:
        fixed = self.model_fields_set & {"fatal_radius", "danger_factor", "safe_factor"}
        if self.collision_state is not None and fixed:
            raise ValueError(
                f"collision_state sets {', '.join(sorted(fixed))}: give one or the other"
            )
        return self


class PlannerSpec(RequestModel):
    """The improved A* and the options around it (docs/method.md)."""

    mu1: NonNegativeFloat = Field(0.3, le=1.0, description="Weight of length; mu1 + mu2 = 1")
    mu2: NonNegativeFloat = Field(0.7, le=1.0, description="Weight of collision probability")
    gamma: NonNegativeFloat | None = Field(
        None, le=1e6, description="Weight of the heuristic's length; null: mu1 (admissible)"
    )
    heuristic: HeuristicField = Field(
        "model", validate_default=True, description="model, landmarks, octile or euclidean"
    )
    diagonal: bool = Field(True, description="8-connected (false: 4-connected)")
    corner_cutting: bool = Field(
        False, description="A diagonal step may pass between two blocked orthogonal cells"
    )
    max_expansions: int | None = Field(None, ge=1, le=2**62)
    timeout_ms: PositiveFloat | None = Field(
        5000.0, description="[ms]; null: the server's maximum (CPGM_MAX_TIMEOUT_MS)"
    )
    goal_tolerance_m: NonNegativeFloat = Field(
        0.0,
        le=MAX_LENGTH_M,
        description="[m] When the goal is blocked or unreachable, end at the reachable "
        "passable cell nearest to it within this distance",
    )
    allow_start_in_fatal: bool = Field(
        False, description="A start in the fatal zone may step through fatal cells to leave it"
    )
    fatal_step_cost: NonNegativeFloat = Field(
        1.0, le=1e6, description="Extra cost of each step into a fatal cell while leaving the zone"
    )
    allow_partial: bool = Field(
        False,
        description="On TIMEOUT or EXPANSION_LIMIT, answer the path to the expanded cell "
        "nearest the goal (path.partial)",
    )
    smooth: bool = Field(True, description="Also answer the smoothed any-angle path")
    landmarks: int = Field(8, ge=1, le=64, description='Landmarks of the "landmarks" heuristic')


Yaw = Annotated[float | None, Field(allow_inf_nan=False, description="[rad], counter-clockwise")]


class CellPoint(RequestModel):
    cell: tuple[int, int] = Field(description="[row, col]")
    yaw: Yaw = None


class WorldPoint(RequestModel):
    x: Coordinate = Field(description="[m]")
    y: Coordinate = Field(description="[m]")
    yaw: Yaw = None


def _point_form(value: object) -> str | None:
    if not isinstance(value, dict):
        return None
    if "cell" in value:
        return "cell"
    return "world" if "x" in value or "y" in value else None


PointSpec: TypeAlias = Annotated[
    Annotated[CellPoint, Tag("cell")] | Annotated[WorldPoint, Tag("world")],
    Discriminator(
        _point_form,
        custom_error_type="point_form",
        custom_error_message='a point must be {"cell": [row, col]} or {"x": .., "y": ..} '
        '(each with an optional "yaw")',
    ),
]


class GoalCell(RequestModel):
    """A goal field's goal, as a cell."""

    cell: tuple[int, int] = Field(description="[row, col]")


class GoalPoint(RequestModel):
    """A goal field's goal, as the world point in its cell."""

    x: Coordinate = Field(description="[m]")
    y: Coordinate = Field(description="[m]")


GoalSpec: TypeAlias = Annotated[
    Annotated[GoalCell, Tag("cell")] | Annotated[GoalPoint, Tag("world")],
    Discriminator(
        _point_form,
        custom_error_type="point_form",
        custom_error_message='a goal must be {"cell": [row, col]} or {"x": .., "y": ..}',
    ),
]


RenderLayer: TypeAlias = Literal["zone", "probability", "distance", "occupancy"]


class RosPathSpec(RequestModel):
    """Also answer the path as a ``nav_msgs/Path`` (rosbridge JSON), to publish as it is."""

    frame_id: str = Field("map", min_length=1, max_length=256, description="header.frame_id")


class RenderSpec(RequestModel):
    """A picture of the CPGM (and of the path), as a PNG (docs/method.md, Rendering)."""

    layer: RenderLayer = "zone"
    legend: bool = Field(True, description="A legend and a scale bar in a margin")
    max_size_px: int = Field(1024, ge=16, le=8192, description="Longest side of the map [px]")


PatchValue: TypeAlias = Literal["occupied", "free", "unknown"]
CellIndex = Annotated[int, Field(ge=0, le=2**31)]
CellExtent = Annotated[int, Field(ge=1, le=2**31)]
PatchLength = Annotated[float, Field(gt=0.0, le=MAX_COORDINATE_M, allow_inf_nan=False)]


class CellPatchSpec(RequestModel):
    """``map_msgs/OccupancyGridUpdate``: cells ``x .. x + width - 1`` (columns) and ``y .. y +
    height - 1`` (rows, ``y`` the patch's bottom row), ROS values row-major from that row."""

    x: CellIndex = Field(description="First column")
    y: CellIndex = Field(description="First (bottom) row")
    width: CellExtent
    height: CellExtent
    data: list[int] | str = Field(
        description="width * height ROS values (-1 unknown, 0..100), or base64 of their int8 bytes"
    )


class PolygonPatchSpec(RequestModel):
    """A simple polygon [m] in the map's world frame; the cells whose centres it covers."""

    polygon: list[tuple[Coordinate, Coordinate]] = Field(
        min_length=3, description="[[x, y], ...] [m], in order around it (no crossing)"
    )
    value: PatchValue = "occupied"


class Circle(RequestModel):
    x: Coordinate = Field(description="Centre [m]")
    y: Coordinate = Field(description="Centre [m]")
    radius: PatchLength = Field(description="[m], > 0")


class CirclePatchSpec(RequestModel):
    """A disc [m] in the map's world frame; the cells whose centres it covers."""

    circle: Circle
    value: PatchValue = "occupied"


def _patch_form(value: object) -> str | None:
    if not isinstance(value, dict):
        return None
    if "polygon" in value:
        return "polygon"
    if "circle" in value:
        return "circle"
    return "cells" if {"x", "y", "width", "height", "data"} & set(value) else None


PatchSpec: TypeAlias = Annotated[
    Annotated[CellPatchSpec, Tag("cells")]
    | Annotated[PolygonPatchSpec, Tag("polygon")]
    | Annotated[CirclePatchSpec, Tag("circle")],
    Discriminator(
        _patch_form,
        custom_error_type="patch_form",
        custom_error_message='a patch must be {"x", "y", "width", "height", "data"}, '
        '{"polygon": [[x, y], ...], "value"} or {"circle": {"x", "y", "radius"}, "value"}',
    ),
]


class PolygonObstacle(RequestModel):
    polygon: list[tuple[Coordinate, Coordinate]] = Field(
        min_length=3, description="[[x, y], ...] [m]"
    )


class CircleObstacle(RequestModel):
    circle: Circle


def _obstacle_form(value: object) -> str | None:
    if not isinstance(value, dict):
        return None
    if "polygon" in value:
        return "polygon"
    return "circle" if "circle" in value else None


ObstacleSpec: TypeAlias = Annotated[
    Annotated[PolygonObstacle, Tag("polygon")] | Annotated[CircleObstacle, Tag("circle")],
    Discriminator(
        _obstacle_form,
        custom_error_type="obstacle_form",
        custom_error_message='an obstacle must be {"circle": {"x", "y", "radius"}} or '
        '{"polygon": [[x, y], ...]}',
    ),
]


class UpdateRequest(RequestModel):
    """``POST /maps/{name}/updates`` and ``<prefix>/maps/<name>/updates``: the next version."""

    patches: list[PatchSpec] = Field(min_length=1, description="Applied in order")
    base_version: int | None = Field(
        None,
        ge=1,
        le=2**53,
        description="The version these patches were made for: 409 VERSION_CONFLICT when "
        "it is not the latest",
    )
    occupied_threshold: OccupiedThreshold = 65


class PathCells(RequestModel):
    cells: list[tuple[int, int]] = Field(min_length=1, description="[[row, col], ...]")


class PathPoses(RequestModel):
    poses: list[WorldPoint] = Field(
        min_length=1, description='[{"x", "y", "yaw"}, ...] [m]: a path as /plan answers it'
    )


def _path_form(value: object) -> str | None:
    if not isinstance(value, dict):
        return None
    if "cells" in value:
        return "cells"
    return "poses" if "poses" in value else None


PathSpec: TypeAlias = Annotated[
    Annotated[PathCells, Tag("cells")] | Annotated[PathPoses, Tag("poses")],
    Discriminator(
        _path_form,
        custom_error_type="path_form",
        custom_error_message='a path must be {"cells": [[row, col], ...]} or '
        '{"poses": [{"x", "y"}, ...]}',
    ),
]


class ValidateRequest(RequestModel):
    """``POST /paths/validate`` and ``<prefix>/paths/validate``: Nav2's IsPathValid."""

    map_id: HexId | None = None
    map_name: MapName | None = Field(None, description="A named map: its latest version")
    robot: RobotSpec
    cpgm: CpgmSpec = CpgmSpec()
    path: PathSpec
    max_probability: Probability | None = Field(
        None, description="A point on a cell of larger collision probability is invalid too"
    )

    @model_validator(mode="after")
    def _one_map(self) -> ValidateRequest:
        if (self.map_id is None) == (self.map_name is None):
            raise ValueError('give exactly one of "map_id" and "map_name"')
        return self


class MapSource(RequestModel):
    map: MapSpec | None = None
    map_id: HexId | None = None
    map_name: MapName | None = Field(
        None, description="A named map: plan on its latest version (in place of map, map_id)"
    )
    name: MapName | None = Field(
        None,
        description="Keep the map (inline, uploaded or by map_id) under this name: its first "
        "version, or the name's next one",
    )
    robot: RobotSpec
    cpgm: CpgmSpec = CpgmSpec()
    layers: list[LayerName] = Field(default_factory=list)
    layer_encoding: Literal["base64", "list"] = "base64"
    render: RenderSpec | bool = Field(
        False, description="true (or options): answer a PNG picture in render"
    )

    @model_validator(mode="after")
    def _one_map_source(self, info: ValidationInfo) -> MapSource:
        uploaded = bool(info.context and info.context.get("uploaded_map"))
        given = sum(part is not None for part in (self.map, self.map_id, self.map_name))
        if uploaded and given:
            raise ValueError(
                'the map comes from the yaml and image parts: no "map", "map_id" or "map_name"'
            )
        if not uploaded and given != 1:
            raise ValueError('give exactly one of "map", "map_id" and "map_name"')
        if self.name is not None and self.map_name is not None:
            raise ValueError(
                '"name" names the map sent (map, map_id or parts); "map_name" '
                "plans on a named map: give one of them"
            )
        return self


class MapsRequest(MapSource):
    """``POST /maps`` and ``<prefix>/maps``: build (or find) a CPGM."""

    planner: PlannerSpec | None = Field(
        None,
        description='The planner of the plans to serve: with heuristic "landmarks" its tables '
        "are built too; goal_fields are built for its weights, moves and fatal-zone exit",
    )
    goal_fields: list[GoalSpec] = Field(
        default_factory=list,
        description="Goals to build a field of exact costs for, kept with the CPGM: a plan to "
        "one with this robot, CPGM and planner is then answered without a search "
        "(at most CPGM_MAX_GOAL_FIELDS)",
    )


class PlanRequest(MapSource):
    """``POST /plan`` and ``<prefix>/plan``: plan a path on a CPGM."""

    planner: PlannerSpec = PlannerSpec()
    start: PointSpec
    goal: PointSpec
    via: list[PointSpec] = Field(
        default_factory=list, description="Points to pass through, in order, before the goal"
    )
    ros_path: RosPathSpec | None = Field(None, description="Also answer ros_path")
    obstacles: list[ObstacleSpec] = Field(
        default_factory=list,
        description="Circles and polygons [m] occupied for this plan only (other robots, "
        "people); the cached map is not changed",
    )


class Task(RequestModel):
    """One plan of a batch."""

    start: PointSpec
    goal: PointSpec
    via: list[PointSpec] = Field(default_factory=list)


class BatchRequest(MapSource):
    """``POST /plan/batch`` and ``<prefix>/plan/batch``: many plans on one CPGM."""

    planner: PlannerSpec = PlannerSpec()
    tasks: list[Task] = Field(min_length=1, description="Planned in parallel, answered in order")
    ros_path: RosPathSpec | None = Field(None, description="Also answer each task's ros_path")


# --------------------------------------------------------------------- responses
# Answers are TypedDicts: the handler builds them as plain dicts (a thousand
# poses as pydantic models cost most of a small plan's answer time), mypy checks
# their shape, and their JSON Schema comes from pydantic like the requests'.
class CacheReport(TypedDict):
    map: CachePart
    cpgm: CachePart
    landmarks: NotRequired[Annotated[CachePart, Field(description='With heuristic "landmarks"')]]


class Pose(TypedDict):
    x: Annotated[float, Field(description="[m]")]
    y: Annotated[float, Field(description="[m]")]
    yaw: Annotated[float, Field(description="[rad], counter-clockwise: heading of travel")]


class Reached(TypedDict):
    cell: Annotated[tuple[int, int], Field(description="[row, col]")]
    x: Annotated[float, Field(description="[m]")]
    y: Annotated[float, Field(description="[m]")]


class SmoothedPath(TypedDict):
    poses: Annotated[list[Pose], Field(description="Waypoints of the any-angle path")]


class Path(TypedDict):
    cells: Annotated[list[tuple[int, int]], Field(description="[row, col], start first")]
    poses: Annotated[
        list[Pose], Field(description="World poses of the cells' centres, facing the next")
    ]
    goal_reached: Annotated[
        Reached, Field(description="Where the path ends: the goal, or another cell near it")
    ]
    partial: Annotated[bool, Field(description="The search stopped at a limit (allow_partial)")]
    stopped_by: Annotated[
        str | None,
        Field(description="The code that stopped a partial path: TIMEOUT or EXPANSION_LIMIT"),
    ]
    leg_ends: Annotated[
        list[int], Field(description="Index in cells of the end of each leg (via points)")
    ]
    smoothed: Annotated[SmoothedPath | None, Field(description="null unless planner.smooth")]


class RosStamp(TypedDict):
    sec: int
    nanosec: int


class RosPathHeader(TypedDict):
    stamp: RosStamp
    frame_id: str


class RosPosition(TypedDict):
    x: float
    y: float
    z: float


class RosOrientation(TypedDict):
    x: float
    y: float
    z: float
    w: float


class RosPoseBody(TypedDict):
    position: RosPosition
    orientation: RosOrientation


class RosPoseStamped(TypedDict):
    header: RosPathHeader
    pose: RosPoseBody


class RosPath(TypedDict):
    """``nav_msgs/Path``: the path's poses, orientations as quaternions about z."""

    header: RosPathHeader
    poses: list[RosPoseStamped]


class ZoneCounts(TypedDict):
    safe: int
    caution: int
    danger: int
    fatal: int
    obstacle: int


class Base64Layer(TypedDict):
    dtype: Literal["float32", "uint8"]
    shape: tuple[int, int]
    data: Annotated[str, Field(description="base64 of the little-endian C-order bytes")]


# Zones are integers; probability and distance numbers, with null for an infinite distance.
ListLayer: TypeAlias = list[list[int]] | list[list[float | None]]
Layer: TypeAlias = Base64Layer | ListLayer


class ErrorDetail(TypedDict):
    code: str
    message: str
    details: NotRequired[dict[str, Any]]


class ErrorBody(TypedDict):
    """Every failure; zenoh error replies add ``status``, the HTTP code of the same failure."""

    error: ErrorDetail
    status: NotRequired[Annotated[int | None, Field(None, description="zenoh replies only")]]


class RenderedImage(TypedDict):
    """A PNG picture; the map's cell ``[r, c]`` at ``scale`` px per cell (y up)."""

    png: Annotated[str, Field(description="base64 of the PNG file")]
    layer: RenderLayer
    width: Annotated[int, Field(description="[px]")]
    height: Annotated[int, Field(description="[px]")]
    scale: Annotated[float, Field(description="Pixels per cell")]


@with_config(ConfigDict(use_attribute_docstrings=True))
class PlanResponse(TypedDict):
    map_id: HexId
    map_name: NotRequired[Annotated[MapName, Field(description="Planned by name: the name")]]
    map_version: NotRequired[
        Annotated[int, Field(description="Planned by name: the version it used (map_id's)")]
    ]
    cpgm_id: HexId
    cache: CacheReport
    path: Path
    metrics: cpgm.PathMetrics
    ros_path: NotRequired[RosPath]
    layers: NotRequired[dict[LayerName, Layer]]
    render: NotRequired[RenderedImage]


@with_config(ConfigDict(use_attribute_docstrings=True))
class TaskPlan(TypedDict):
    """A task of a batch that was planned."""

    path: Path
    metrics: cpgm.PathMetrics
    ros_path: NotRequired[RosPath]


class TaskError(TypedDict):
    """A task of a batch that failed: the error body it would get alone."""

    error: ErrorDetail


@with_config(ConfigDict(use_attribute_docstrings=True))
class BatchResponse(TypedDict):
    map_id: HexId
    map_name: NotRequired[Annotated[MapName, Field(description="Planned by name: the name")]]
    map_version: NotRequired[
        Annotated[int, Field(description="Planned by name: the version it used (map_id's)")]
    ]
    cpgm_id: HexId
    cache: CacheReport
    results: Annotated[list[TaskPlan | TaskError], Field(description="One per task, in order")]
    layers: NotRequired[dict[LayerName, Layer]]
    render: NotRequired[RenderedImage]


class LandmarkInfo(TypedDict):
    """The landmark tables kept with a CPGM for one planner's weights and moves."""

    cells: Annotated[list[tuple[int, int]], Field(description="[row, col] of the landmarks")]
    bytes: Annotated[int, Field(description="Memory they take in the cache")]
    build_ms: Annotated[float, Field(description="Time they took to build [ms]")]


class GoalFieldInfo(TypedDict):
    """A goal field kept with the CPGM (docs/method.md, 7.8)."""

    cell: Annotated[tuple[int, int], Field(description="[row, col] of the goal")]
    cache: CachePart
    build_ms: Annotated[
        float, Field(description="Time this request spent building it [ms] (0 when it was cached)")
    ]
    bytes: Annotated[int, Field(description="Memory it takes in the cache")]
    reachable_cells: Annotated[int, Field(description="Cells from which the goal can be reached")]


class MapsResponse(TypedDict):
    map_id: HexId
    name: NotRequired[Annotated[MapName, Field(description="The map's name, when it has one")]]
    version: NotRequired[Annotated[int, Field(description="Its version under that name")]]
    cpgm_id: HexId
    cache: CacheReport
    width: int
    height: int
    zone_counts: ZoneCounts
    build_ms: Annotated[
        float, Field(description="Time this request spent building the CPGM (0 on a hit)")
    ]
    landmarks: NotRequired[LandmarkInfo]
    goal_fields: NotRequired[
        Annotated[list[GoalFieldInfo], Field(description="One per goal asked, in order")]
    ]
    layers: NotRequired[dict[LayerName, Layer]]
    render: NotRequired[RenderedImage]


class CellCounts(TypedDict):
    free: int
    occupied: int
    unknown: int


class ImageRequest(BaseModel):
    """``GET /maps/{map_id}/image.png`` (query parameters) and ``<prefix>/maps/<id>/image``."""

    model_config = ConfigDict(extra="forbid", frozen=True)  # lax: query strings are text

    cpgm_id: HexId | None = Field(None, description="A cached CPGM of this map (not for occupancy)")
    layer: RenderLayer = "occupancy"
    legend: bool = False
    scale: float | None = Field(
        None, gt=0, le=64, description="Pixels per cell: n >= 1 or 1/k; null: fit max_size_px"
    )
    max_size_px: int = Field(1024, ge=16, le=8192)


class CpgmSummary(TypedDict):
    cpgm_id: HexId
    inscribed_radius: Annotated[float, Field(description="Ri [m]")]
    circumscribed_radius: Annotated[float, Field(description="Rw [m]")]
    mode: Literal["exponential", "zoned"]


class MapListing(TypedDict):
    map_id: HexId
    name: NotRequired[Annotated[MapName, Field(description="A named map's latest version")]]
    version: NotRequired[int]
    width: int
    height: int
    resolution: float
    cpgms: list[CpgmSummary]


class MapList(TypedDict):
    """``GET /maps``: the maps now cached, most recently used last."""

    maps: list[MapListing]


class MapInfo(TypedDict):
    """``GET /maps/{map_id}``: what the service knows of a cached map."""

    map_id: HexId
    width: int
    height: int
    resolution: float
    origin: Origin
    unknown: Literal["obstacle", "free"]
    cell_counts: CellCounts
    cpgm_ids: Annotated[list[HexId], Field(description="CPGMs of this map now in the cache")]


class CellBox(TypedDict):
    """A rectangle of cells, as ``map_msgs/OccupancyGridUpdate`` gives one."""

    x: Annotated[int, Field(description="First column")]
    y: Annotated[int, Field(description="First (bottom) row")]
    width: int
    height: int


class CpgmUpdated(TypedDict):
    """A CPGM of the parent version, carried to the new one incrementally."""

    cpgm_id: Annotated[HexId, Field(description="The new version's CPGM")]
    parent_cpgm_id: Annotated[HexId, Field(description="The parent version's")]
    update_ms: Annotated[float, Field(description="Its incremental update [ms]")]


@with_config(ConfigDict(use_attribute_docstrings=True))
class UpdateResponse(TypedDict):
    """``POST /maps/{name}/updates``: the version the patches made."""

    name: MapName
    version: Annotated[int, Field(description="The new version (the name's latest)")]
    map_id: Annotated[HexId, Field(description="Its grid's id: the id of uploading it afresh")]
    parent_map_id: Annotated[HexId, Field(description="The version it was made from")]
    changed_cells: Annotated[int, Field(description="Cells whose value changed")]
    changed_bbox: Annotated[
        CellBox | None, Field(description="Bounding box of the changed cells (null: none)")
    ]
    cpgms: Annotated[
        list[CpgmUpdated], Field(description="Every CPGM of the parent that was cached")
    ]
    update_ms: Annotated[float, Field(description="The whole update in the core [ms]")]
    durable: Annotated[
        bool, Field(description="Recorded on disk (CPGM_DATA_DIR) before this answer")
    ]


@with_config(ConfigDict(use_attribute_docstrings=True))
class ValidateResponse(TypedDict):
    """``POST /paths/validate``: Nav2's IsPathValid."""

    map_id: HexId
    map_name: NotRequired[MapName]
    map_version: NotRequired[int]
    cpgm_id: HexId
    valid: Annotated[bool, Field(description="No point of the path is invalid")]
    invalid_indices: Annotated[
        list[int], Field(description="Points outside the map, fatal or obstacle, or too likely")
    ]
    first_invalid_index: Annotated[int | None, Field(description="The first of them")]
    max_probability: Annotated[
        float, Field(description="Largest collision probability on the path (1 outside the map)")
    ]


class NamedMapInfo(TypedDict):
    """``GET /maps/{name}``: a named map's latest version."""

    name: MapName
    version: int
    map_id: HexId
    parent_map_id: Annotated[HexId | None, Field(description="The version before (null: first)")]
    updated_unix: Annotated[float, Field(description="When the latest version was made [s]")]
    width: int
    height: int
    resolution: float
    origin: Origin
    unknown: Literal["obstacle", "free"]
    cell_counts: CellCounts
    cpgm_ids: Annotated[list[HexId], Field(description="CPGMs of the latest version held")]
