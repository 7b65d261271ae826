"""The one place where wire models become core objects and core results become answers.

Answers are the TypedDicts of :mod:`service.models`, so mypy checks every
field built here; the service and the CLI both answer through these functions.
"""

from __future__ import annotations

import base64
import binascii
import dataclasses
import math
import time
from collections.abc import Iterable, Sequence
from typing import Any, Literal, cast

import numpy as np
import numpy.typing as npt

import cpgm
from service import json_answers, models, work
from service.errors import PayloadTooLarge, RequestValidationError, describe
from service.named import NameInfo

__all__ = [
    "cell_from_wire",
    "check_answer_size",
    "check_layers_size",
    "cpgm_params_from_wire",
    "landmarks_to_wire",
    "layer_bytes",
    "layers_to_wire",
    "map_from_image",
    "map_info_to_wire",
    "map_listing_to_wire",
    "map_server_fields",
    "maps_to_wire",
    "metrics_to_wire",
    "named_info_to_wire",
    "obstacles_from_wire",
    "occupancy_from_wire",
    "patches_from_wire",
    "path_to_wire",
    "plan_from_wire",
    "plan_to_wire",
    "planner_params_from_wire",
    "png_size",
    "render_to_wire",
    "robot_from_wire",
    "ros_path_to_wire",
    "update_to_wire",
    "validate_from_wire",
    "validity_to_wire",
    "zone_counts_to_wire",
]


def _origin(origin: models.Origin) -> cpgm.Pose2D:
    return cpgm.Pose2D(origin.x, origin.y, origin.yaw)


def map_server_fields(settings: cpgm.MapServerSettings) -> dict[str, Any]:
    """A map_server YAML's settings as the fields of ``models.MapFileSettings``."""
    x, y, yaw = settings.origin
    return {
        "resolution": settings.resolution,
        "origin": {"x": x, "y": y, "yaw": yaw},
        "negate": settings.negate,
        "occupied_thresh": settings.occupied_thresh,
        "free_thresh": settings.free_thresh,
        "mode": settings.mode,
    }


def occupancy_from_wire(
    spec: models.MapSpec,
    max_cells: int,
    image: bytes | None = None,
    movingai: str | None = None,
    cells: npt.NDArray[np.int8] | None = None,
) -> cpgm.OccupancyMap:
    """The :class:`cpgm.OccupancyMap` of a ``map`` in any of its forms, after the cell limit.

    ``image`` is the map_server image (``movingai`` the MovingAI ``.map`` text) that
    a multipart request sent, ``spec`` then holding its settings. ``cells`` is the
    ``grid`` or ``data`` list already read from the body's bytes (the spec then
    holds a placeholder).
    """
    if isinstance(spec, models.GridMap):
        grid: npt.ArrayLike = spec.grid if cells is None else cells
        count = len(spec.grid) * max(len(row) for row in spec.grid) if cells is None else cells.size
        _check_cells(count, max_cells)
        return cpgm.OccupancyMap.from_grid(
            grid, spec.resolution, _origin(spec.origin), spec.unknown
        )
    if isinstance(spec, models.MapFileSettings) and movingai is not None:
        height, width = cpgm.movingai_size(movingai[:4096], "the movingai part")
        _check_cells(height * width, max_cells)  # from the header, before the body is read
        parsed = cpgm.parse_movingai(
            movingai, spec.resolution, "the movingai part", check=work.checkpoint()
        )
        return cpgm.OccupancyMap(parsed.cells, spec.resolution, _origin(spec.origin), spec.unknown)
    if isinstance(spec, models.MapFileSettings):
        if image is None:
            raise RequestValidationError(
                "map_server settings need their image: send multipart/form-data with an "
                "image part (and this JSON as the request part)"
            )
        settings = cpgm.MapServerSettings(
            resolution=spec.resolution,
            origin=(spec.origin.x, spec.origin.y, spec.origin.yaw),
            negate=spec.negate,
            occupied_thresh=spec.occupied_thresh,
            free_thresh=spec.free_thresh,
            mode=spec.mode,
        )
        return map_from_image(
            image,
            settings,
            max_cells,
            spec.occupied_threshold,
            spec.unknown,
            source="the image part",
        )
    if isinstance(spec, models.RosbridgeMap):
        info = spec.info
        width, height, resolution = info.width, info.height, info.resolution
        position = info.origin.position
        origin = cpgm.Pose2D(position.x, position.y, _yaw_of(info.origin.orientation))
    else:
        width, height, resolution = spec.width, spec.height, spec.resolution
        origin = _origin(spec.origin)
    _check_cells(width * height, max_cells)
    data: bytes | bytearray | memoryview | list[int]
    if cells is not None:
        data = cells.data  # int8, read from the body: the bytes form
    elif isinstance(spec.data, str):
        data = _b64decode(spec.data)
    else:
        data = spec.data
    return cpgm.OccupancyMap.from_ros(
        data, width, height, resolution, origin, spec.occupied_threshold, spec.unknown
    )


_B64_BLOCK = 4 << 20  # characters, a multiple of 4


def _b64decode(text: str, field: str = "map.data") -> bytearray:
    """base64 decoded in blocks: each holds the GIL for a few ms, not the whole decode."""
    data = bytearray()
    try:
        for start in range(0, len(text), _B64_BLOCK):
            data += base64.b64decode(text[start : start + _B64_BLOCK], validate=True)
    except (binascii.Error, ValueError) as exc:
        raise RequestValidationError(f"{field} is not valid base64", field=field) from exc
    return data


def map_from_image(
    image: bytes,
    settings: cpgm.MapServerSettings,
    max_cells: int,
    occupied_threshold: int = 65,
    unknown: cpgm.UnknownPolicy = "obstacle",
    *,
    source: str = "the map image",
) -> cpgm.OccupancyMap:
    """A map_server image's map; its size (from its header) is checked against the limit
    before it is decoded, and decoding obeys the request's bound (:mod:`service.work`)."""
    width, height = cpgm.image_size(image, source)
    _check_cells(width * height, max_cells)
    return cpgm.map_from_image(
        image, settings, occupied_threshold, unknown, source=source, check=work.checkpoint()
    )


def _yaw_of(quaternion: models.RosQuaternion) -> float:
    """The yaw [rad] of a rotation about z; anything else cannot orient a 2-D map."""
    x, y, z, w = quaternion.x, quaternion.y, quaternion.z, quaternion.w
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < 1e-9 or math.hypot(x, y) > 1e-6 * norm:
        raise RequestValidationError(
            "map.info.origin.orientation must be a rotation about z alone (x = y = 0): "
            "a 2-D map cannot be tilted",
            orientation={"x": x, "y": y, "z": z, "w": w},
        )
    return 2.0 * math.atan2(z, w)


def _check_cells(cells: int, max_cells: int) -> None:
    if cells > max_cells:
        raise PayloadTooLarge(
            f"map of {cells} cells is over the limit of {max_cells}",
            cells=cells,
            max_cells=max_cells,
        )


def robot_from_wire(spec: models.RobotSpec) -> cpgm.Robot:
    if isinstance(spec, models.CircleRobot):
        return cpgm.Robot.circle(spec.radius)
    if isinstance(spec, models.RadiiRobot):
        return cpgm.Robot(spec.inscribed_radius, spec.circumscribed_radius)
    return cpgm.Robot.from_footprint(spec.footprint)


def cpgm_params_from_wire(spec: models.CpgmSpec) -> cpgm.CpgmParams:
    if spec.collision_state is not None:
        return cpgm.CpgmParams.collision_state(
            spec.collision_state, mode=spec.mode, decay=spec.decay, zone_values=spec.zone_values
        )
    return cpgm.CpgmParams(
        mode=spec.mode,
        danger_factor=spec.danger_factor,
        safe_factor=spec.safe_factor,
        decay=spec.decay,
        zone_values=spec.zone_values,
        fatal_radius=spec.fatal_radius,
    )


def planner_params_from_wire(spec: models.PlannerSpec, max_timeout_ms: float) -> cpgm.PlannerParams:
    """Planner parameters; ``timeout_ms`` is capped at the server's maximum (null means it)."""
    timeout_ms = max_timeout_ms if spec.timeout_ms is None else min(spec.timeout_ms, max_timeout_ms)
    return cpgm.PlannerParams(
        mu1=spec.mu1,
        mu2=spec.mu2,
        gamma=spec.gamma,
        heuristic=spec.heuristic,
        diagonal=spec.diagonal,
        corner_cutting=spec.corner_cutting,
        max_expansions=spec.max_expansions,
        timeout_ms=timeout_ms,
        goal_tolerance_m=spec.goal_tolerance_m,
        allow_start_in_fatal=spec.allow_start_in_fatal,
        fatal_step_cost=spec.fatal_step_cost,
        allow_partial=spec.allow_partial,
        smooth=spec.smooth,
        landmarks=spec.landmarks,
    )


def cell_from_wire(
    point: models.PointSpec, occupancy: cpgm.OccupancyMap, which: Literal["start", "goal", "via"]
) -> tuple[int, int]:
    """A ``(row, col)``; world points outside the map raise the core's out-of-bounds error."""
    if isinstance(point, models.CellPoint):
        return point.cell
    return cpgm.cell_at_point(occupancy, (point.x, point.y), which)


def goal_cell_from_wire(
    point: models.GoalSpec | models.PointSpec, occupancy: cpgm.OccupancyMap
) -> tuple[int, int]:
    """The cell of a goal (a goal field's, or a plan's); outside the map: GoalOutOfBounds."""
    if isinstance(point, models.GoalCell | models.CellPoint):
        return point.cell
    return cpgm.cell_at_point(occupancy, (point.x, point.y), "goal")


def plan_from_wire(
    cpgm_map: cpgm.Cpgm,
    task: models.PlanRequest | models.Task,
    params: cpgm.PlannerParams,
    workspace: cpgm.SearchWorkspace,
    landmarks: cpgm.Landmarks | None,
    goal_fields: Sequence[cpgm.GoalField] = (),
) -> cpgm.PlanResult:
    """The core's plan of a request's (or a batch task's) start, via points and goal."""
    occupancy = cpgm_map.map
    return cpgm.plan(
        cpgm_map,
        cell_from_wire(task.start, occupancy, "start"),
        cell_from_wire(task.goal, occupancy, "goal"),
        params,
        via=[cell_from_wire(point, occupancy, "via") for point in task.via],
        start_yaw=task.start.yaw,
        goal_yaw=task.goal.yaw,
        via_yaws=[point.yaw for point in task.via],
        workspace=workspace,
        landmarks=landmarks,
        goal_fields=goal_fields,
    )


_LAYER_ARRAYS = {
    "probability": lambda c: c.probability,
    "zone": lambda c: c.zone,
    "distance": lambda c: c.distance_m,
}


_B64_ENCODE_BLOCK = 3 << 20  # bytes, a multiple of 3: each piece holds the GIL ~2 ms


def _b64encode(array: npt.NDArray[np.generic]) -> str:
    """base64 of a C-contiguous array's bytes, encoded in pieces (see ``_b64decode``)."""
    view = array.data.cast("B")
    pieces = [
        base64.b64encode(view[start : start + _B64_ENCODE_BLOCK])
        for start in range(0, len(view), _B64_ENCODE_BLOCK)
    ]
    return b"".join(pieces).decode("ascii")


def layers_to_wire(
    cpgm_map: cpgm.Cpgm, names: Iterable[models.LayerName], encoding: Literal["base64", "list"]
) -> dict[models.LayerName, models.Layer]:
    """The requested layers; in ``list`` encoding an infinite distance is null."""
    layers: dict[models.LayerName, models.Layer] = {}
    for name in dict.fromkeys(names):
        array: npt.NDArray[np.generic] = _LAYER_ARRAYS[name](cpgm_map)
        if encoding == "base64":
            little_endian = array.astype(array.dtype.newbyteorder("<"), copy=False)
            layers[name] = {
                "dtype": "uint8" if array.dtype == np.uint8 else "float32",
                "shape": (int(array.shape[0]), int(array.shape[1])),
                "data": _b64encode(np.ascontiguousarray(little_endian)),
            }
        elif array.dtype == np.uint8:
            layers[name] = array.tolist()
        else:
            rows: list[list[float | None]] = array.astype(np.float64).tolist()
            if not np.isfinite(array).all():
                rows = [[v if v != float("inf") else None for v in row] for row in rows]
            layers[name] = rows
    return layers


# Bytes a cell takes in a list-encoded layer, at most: "1," for zones, and for
# float32 values widened to float64 up to ~20 characters ("0.30000001192092896,").
_LIST_BYTES_PER_CELL = {"zone": 4, "probability": 24, "distance": 24}
_ITEM_BYTES = {"zone": 1, "probability": 4, "distance": 4}


def layer_bytes(name: models.LayerName, cells: int, encoding: Literal["base64", "list"]) -> int:
    """The most bytes one layer of ``cells`` cells takes in an answer."""
    if encoding == "list":
        return cells * _LIST_BYTES_PER_CELL[name]
    return 4 * ((cells * _ITEM_BYTES[name] + 2) // 3)


def check_layers_size(
    occupancy: cpgm.OccupancyMap,
    names: Iterable[models.LayerName],
    encoding: Literal["base64", "list"],
    max_bytes: int,
) -> None:
    """Refuse layers whose encoding would put the answer over ``max_bytes``; say what fits."""
    names = list(dict.fromkeys(names))
    cells = occupancy.width * occupancy.height
    size = sum(layer_bytes(name, cells, encoding) for name in names)
    if size <= max_bytes:
        return
    fitting = {
        option: [n for n in names if layer_bytes(n, cells, option) <= max_bytes]
        for option in ("base64", "list")
    }
    base64_size = sum(layer_bytes(name, cells, "base64") for name in names)
    hints = []
    if encoding == "list" and base64_size <= max_bytes:
        hints.append(f'layer_encoding "base64" (about {base64_size >> 20} MiB)')
    if fitting["base64"]:
        hints.append(f"fewer layers (each alone fits in base64: {', '.join(fitting['base64'])})")
    hints.append(f"GET /maps/{occupancy.map_id}/image.png?cpgm_id=... for a picture")
    raise PayloadTooLarge(
        f"the answer would be about {size >> 20} MiB ({', '.join(names)} as {encoding} on "
        f"{cells} cells), over the limit of {max_bytes >> 20} MiB (CPGM_MAX_RESPONSE_BYTES): "
        f"ask for {'; or '.join(hints)}",
        answer_bytes=size,
        max_response_bytes=max_bytes,
        layers=names,
        layer_encoding=encoding,
    )


def check_answer_size(size: int, max_bytes: int) -> None:
    """Refuse an answer (say, a very long path) that came out over ``max_bytes``."""
    if size > max_bytes:
        raise PayloadTooLarge(
            f"the answer is {size} bytes, over the limit of {max_bytes} "
            "(CPGM_MAX_RESPONSE_BYTES): ask for fewer layers, smooth: false or no ros_path, "
            "or a smaller batch",
            answer_bytes=size,
            max_response_bytes=max_bytes,
        )


def metrics_to_wire(metrics: cpgm.PathMetrics, build_ms: float) -> cpgm.PathMetrics:
    """The metrics of a plan, with ``build_ms`` what this request spent building."""
    return dataclasses.replace(metrics, build_ms=build_ms)


def _poses(poses: npt.NDArray[np.float64]) -> list[models.Pose]:
    # Written by a compiled pass, put in place by json_answers.to_json (a dict per
    # pose was most of what the service added to a long plan).
    return cast("list[models.Pose]", json_answers.poses_json(poses))


def path_to_wire(result: cpgm.PlanResult, occupancy: cpgm.OccupancyMap) -> models.Path:
    x, y = occupancy.cell_center(*result.reached)
    stopped = result.stopped_by
    return {
        "cells": cast("list[tuple[int, int]]", json_answers.cells_json(result.cells)),
        "poses": _poses(result.poses),
        "goal_reached": {"cell": result.reached, "x": x, "y": y},
        "partial": result.partial,
        "stopped_by": None if stopped is None else describe(stopped).code,
        "leg_ends": list(result.leg_ends),
        "smoothed": None if result.smoothed is None else {"poses": _poses(result.smoothed.poses)},
    }


def plan_to_wire(
    cpgm_map: cpgm.Cpgm,
    request: models.PlanRequest,
    result: cpgm.PlanResult,
    cache: models.CacheReport,
    build_ms: float,
) -> models.PlanResponse:
    """The answer to ``POST /plan`` (and the CLI's ``--format json``)."""
    answer: models.PlanResponse = {
        "map_id": cpgm_map.map.map_id,
        "cpgm_id": cpgm_map.cpgm_id,
        "cache": cache,
        "path": path_to_wire(result, cpgm_map.map),
        "metrics": metrics_to_wire(result.metrics, build_ms),
        "layers": layers_to_wire(cpgm_map, request.layers, request.layer_encoding),
    }
    if request.ros_path is not None:
        answer["ros_path"] = ros_path_to_wire(result.poses, request.ros_path.frame_id)
    render = render_to_wire(cpgm_map, request.render, result)
    if render is not None:
        answer["render"] = render
    return answer


def maps_to_wire(
    cpgm_map: cpgm.Cpgm,
    request: models.MapsRequest,
    cache: models.CacheReport,
    build_ms: float,
    landmarks: cpgm.Landmarks | None = None,
    goal_fields: Sequence[tuple[cpgm.GoalField, models.CachePart]] = (),
) -> models.MapsResponse:
    """The answer to ``POST /maps`` (and the CLI's ``render --format json``)."""
    answer: models.MapsResponse = {
        "map_id": cpgm_map.map.map_id,
        "cpgm_id": cpgm_map.cpgm_id,
        "cache": cache,
        "width": cpgm_map.map.width,
        "height": cpgm_map.map.height,
        "zone_counts": zone_counts_to_wire(cpgm_map),
        "build_ms": build_ms,
        "layers": layers_to_wire(cpgm_map, request.layers, request.layer_encoding),
    }
    if landmarks is not None:
        answer["landmarks"] = landmarks_to_wire(landmarks)
    if request.goal_fields:
        answer["goal_fields"] = [goal_field_to_wire(f, cache) for f, cache in goal_fields]
    render = render_to_wire(cpgm_map, request.render)
    if render is not None:
        answer["render"] = render
    return answer


def render_to_wire(
    cpgm_map: cpgm.Cpgm, spec: models.RenderSpec | bool, path: cpgm.PlanResult | None = None
) -> models.RenderedImage | None:
    """The PNG a request asked for in ``render`` (``None`` when it did not)."""
    if spec is False:
        return None
    options = models.RenderSpec() if spec is True else spec
    scale = cpgm.fit_scale(cpgm_map.shape, options.max_size_px)
    limit = work.output_bytes()
    png = cpgm.render(
        cpgm_map,
        path,
        layer=options.layer,
        legend=options.legend,
        scale=scale,
        max_size_px=options.max_size_px,
        # base64 in the JSON answer: 4 bytes for every 3 of the PNG
        max_bytes=None if limit is None else limit * 3 // 4,
        check=work.checkpoint(),
    )
    width, height = png_size(png)
    return {
        "png": base64.b64encode(png).decode("ascii"),
        "layer": options.layer,
        "width": width,
        "height": height,
        "scale": scale,
    }


def png_size(png: bytes) -> tuple[int, int]:
    """``(width, height)`` [px] of a PNG, from its header."""
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")


def ros_path_to_wire(poses: npt.NDArray[np.float64], frame_id: str) -> models.RosPath:
    """The path as a ``nav_msgs/Path``: each pose a ``PoseStamped``, yaw as a quaternion."""
    now = time.time_ns()
    header: models.RosPathHeader = {
        "stamp": {"sec": now // 1_000_000_000, "nanosec": now % 1_000_000_000},
        "frame_id": frame_id,
    }
    stamped: list[models.RosPoseStamped] = [
        {
            "header": header,
            "pose": {
                "position": {"x": x, "y": y, "z": 0.0},
                "orientation": {
                    "x": 0.0,
                    "y": 0.0,
                    "z": math.sin(yaw / 2.0),
                    "w": math.cos(yaw / 2.0),
                },
            },
        }
        for x, y, yaw in poses.tolist()
    ]
    return {"header": header, "poses": stamped}


def landmarks_to_wire(landmarks: cpgm.Landmarks) -> models.LandmarkInfo:
    return {
        "cells": [(int(r), int(c)) for r, c in landmarks.cells.tolist()],
        "bytes": landmarks.nbytes,
        "build_ms": landmarks.build_ms,
    }


def goal_field_to_wire(field: cpgm.GoalField, cache: models.CachePart) -> models.GoalFieldInfo:
    return {
        "cell": field.goal,
        "cache": cache,
        "build_ms": field.build_ms if cache == "miss" else 0.0,
        "bytes": field.nbytes,
        "reachable_cells": field.reached,
    }


def zone_counts_to_wire(cpgm_map: cpgm.Cpgm) -> models.ZoneCounts:
    counts = cpgm_map.zone_counts()
    return {
        "safe": counts["safe"],
        "caution": counts["caution"],
        "danger": counts["danger"],
        "fatal": counts["fatal"],
        "obstacle": counts["obstacle"],
    }


def map_listing_to_wire(occupancy: cpgm.OccupancyMap, cpgms: list[cpgm.Cpgm]) -> models.MapListing:
    return {
        "map_id": occupancy.map_id,
        "width": occupancy.width,
        "height": occupancy.height,
        "resolution": occupancy.resolution,
        "cpgms": [
            {
                "cpgm_id": cpgm_map.cpgm_id,
                "inscribed_radius": cpgm_map.robot.inscribed_radius,
                "circumscribed_radius": cpgm_map.robot.circumscribed_radius,
                "mode": cpgm_map.params.mode,
            }
            for cpgm_map in cpgms
            if cpgm_map.map.map_id == occupancy.map_id
        ],
    }


def map_info_to_wire(occupancy: cpgm.OccupancyMap, cpgm_ids: list[str]) -> models.MapInfo:
    counts = occupancy.counts()
    return {
        "map_id": occupancy.map_id,
        "width": occupancy.width,
        "height": occupancy.height,
        "resolution": occupancy.resolution,
        "origin": models.Origin(
            x=occupancy.origin.x, y=occupancy.origin.y, yaw=occupancy.origin.yaw
        ),
        "unknown": occupancy.unknown,
        "cell_counts": {
            "free": counts["free"],
            "occupied": counts["occupied"],
            "unknown": counts["unknown"],
        },
        "cpgm_ids": cpgm_ids,
    }


# ------------------------------------------------------------------------ live maps
def patches_from_wire(
    specs: Iterable[models.PatchSpec], max_cells: int, max_patches: int
) -> list[cpgm.Patch]:
    """The core patches of an update; a rectangle over ``max_cells`` cells, or more than
    ``max_patches`` patches, is refused before anything is decoded."""
    specs = list(specs)
    if len(specs) > max_patches:
        raise PayloadTooLarge(
            f"an update of {len(specs)} patches is over the limit of {max_patches} "
            "(CPGM_MAX_PATCHES): send several updates, or one rectangle over them",
            patches=len(specs),
            max_patches=max_patches,
        )
    patches: list[cpgm.Patch] = []
    for index, spec in enumerate(specs):
        try:
            if isinstance(spec, models.CellPatchSpec):
                _check_cells(spec.width * spec.height, max_cells)
                data: bytes | bytearray | list[int] = (
                    _b64decode(spec.data, f"patches[{index}].data")
                    if isinstance(spec.data, str)
                    else spec.data
                )
                patches.append(cpgm.CellPatch(spec.x, spec.y, spec.width, spec.height, data))
            elif isinstance(spec, models.PolygonPatchSpec):
                patches.append(cpgm.PolygonPatch(spec.polygon, spec.value))
            else:
                circle = spec.circle
                patches.append(cpgm.CirclePatch(circle.x, circle.y, circle.radius, spec.value))
        except cpgm.InvalidInput as exc:
            raise cpgm.InvalidInput(
                f"patch {index}: {exc.message}", patch=index, **exc.details
            ) from None
    return patches


def obstacles_from_wire(
    specs: Iterable[models.ObstacleSpec],
) -> list[cpgm.PolygonPatch | cpgm.CirclePatch]:
    """The obstacles of one plan, each occupied."""
    obstacles: list[cpgm.PolygonPatch | cpgm.CirclePatch] = []
    for index, spec in enumerate(specs):
        try:
            if isinstance(spec, models.PolygonObstacle):
                obstacles.append(cpgm.PolygonPatch(spec.polygon, "occupied"))
            else:
                circle = spec.circle
                obstacles.append(cpgm.CirclePatch(circle.x, circle.y, circle.radius))
        except cpgm.InvalidInput as exc:
            raise cpgm.InvalidInput(
                f"obstacle {index}: {exc.message}", obstacle=index, **exc.details
            ) from None
    return obstacles


def _cell_box(box: tuple[int, int, int, int] | None) -> models.CellBox | None:
    if box is None:
        return None
    row0, row1, col0, col1 = box
    return {"x": col0, "y": row0, "width": col1 - col0, "height": row1 - row0}


def update_to_wire(name: str, update: cpgm.LiveUpdate, durable: bool) -> models.UpdateResponse:
    """The answer to ``POST /maps/{name}/updates``."""
    change = update.change
    return {
        "name": name,
        "version": update.version.version,
        "map_id": change.map.map_id,
        "parent_map_id": change.parent.map_id,
        "changed_cells": change.changed_cells,
        "changed_bbox": _cell_box(change.changed_bbox),
        "cpgms": [
            {
                "cpgm_id": carried.cpgm.cpgm_id,
                "parent_cpgm_id": carried.parent.cpgm_id,
                "update_ms": carried.update_ms,
            }
            for carried in update.cpgms
        ],
        "update_ms": update.update_ms,
        "durable": durable,
    }


def validity_to_wire(cpgm_map: cpgm.Cpgm, validity: cpgm.PathValidity) -> models.ValidateResponse:
    """The answer to ``POST /paths/validate`` (``map_name``/``map_version`` added by name)."""
    return {
        "map_id": cpgm_map.map.map_id,
        "cpgm_id": cpgm_map.cpgm_id,
        "valid": validity.valid,
        "invalid_indices": validity.invalid_indices.tolist(),
        "first_invalid_index": validity.first_invalid,
        "max_probability": validity.max_probability,
    }


def validate_from_wire(cpgm_map: cpgm.Cpgm, request: models.ValidateRequest) -> cpgm.PathValidity:
    """:func:`cpgm.validate_path` of a request's path."""
    path = request.path
    if isinstance(path, models.PathCells):
        return cpgm.validate_path(
            cpgm_map, cells=path.cells, max_probability=request.max_probability
        )
    poses = np.array([(pose.x, pose.y) for pose in path.poses], np.float64)
    return cpgm.validate_path(cpgm_map, poses=poses, max_probability=request.max_probability)


def named_info_to_wire(
    info: NameInfo, occupancy: cpgm.OccupancyMap, cpgm_ids: list[str]
) -> models.NamedMapInfo:
    """The answer to ``GET /maps/{name}``."""
    described = map_info_to_wire(occupancy, cpgm_ids)
    return {
        "name": info.name,
        "version": info.version,
        "map_id": info.map_id,
        "parent_map_id": info.parent_map_id,
        "updated_unix": info.updated_unix,
        "width": described["width"],
        "height": described["height"],
        "resolution": described["resolution"],
        "origin": described["origin"],
        "unknown": described["unknown"],
        "cell_counts": described["cell_counts"],
        "cpgm_ids": described["cpgm_ids"],
    }
