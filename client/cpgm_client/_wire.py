"""Python values to the service's JSON, and its arrays back to numpy.

What a robot has (a numpy grid, ``(row, col)`` cells, a radius) becomes the
JSON of the service's requests here; the layers of its answers become arrays.
Nothing here does any I/O.
"""

from __future__ import annotations

import base64
import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, TypeAlias

import numpy as np
import numpy.typing as npt

__all__ = [
    "Cell",
    "LayerName",
    "MapLike",
    "OccupancyGrid",
    "Point",
    "PointLike",
    "RobotLike",
    "Task",
    "TaskLike",
    "decode_layer",
    "decode_layers",
    "goal_to_wire",
    "map_to_wire",
    "point_to_wire",
    "robot_to_wire",
    "task_to_wire",
]

Json: TypeAlias = dict[str, Any]
LayerName: TypeAlias = Literal["probability", "zone", "distance"]

_ROS_OCCUPIED = 100  # what map_server writes for an occupied cell; >= the default threshold 65
_ROS_UNKNOWN = -1


@dataclass(frozen=True, slots=True)
class Cell:
    """A grid cell ``[row, col]``, with an optional heading ``yaw`` [rad]."""

    row: int
    col: int
    yaw: float | None = None


@dataclass(frozen=True, slots=True)
class Point:
    """A world point ``x, y`` [m] in the map's frame, with an optional heading ``yaw`` [rad]."""

    x: float
    y: float
    yaw: float | None = None


PointLike: TypeAlias = Cell | Point | tuple[int, int] | Mapping[str, Any]
"""A :class:`Cell`, a :class:`Point`, a ``(row, col)`` pair of integers, or the wire's own dict."""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A map as the paper draws it: ``cells[row, col]`` 0 free, 1 occupied, -1 unknown.

    Parameters
    ----------
    cells : array_like of int or bool, shape (H, W)
        0 free, 1 occupied, -1 unknown; booleans are ``True`` for occupied.
    resolution_m : float
        Cell edge [m].
    origin : Point or (x, y[, yaw])
        World pose of the outer corner of cell ``[0, 0]`` [m, rad], as in ROS.
    unknown : {"obstacle", "free"}
        How the service treats unknown cells.

    Examples
    --------
    The service receives it as ROS ``data`` (base64 of int8, 100 for occupied),
    the smallest of its map forms:

    >>> wire = OccupancyGrid([[0, 1], [-1, 0]], resolution_m=0.1).to_wire()
    >>> wire["width"], wire["height"], wire["data"]
    (2, 2, 'AGT/AA==')
    >>> np.frombuffer(base64.b64decode(wire["data"]), np.int8).tolist()
    [0, 100, -1, 0]
    """

    cells: npt.ArrayLike
    resolution_m: float = 0.05
    origin: Point | Sequence[float] = field(default=(0.0, 0.0, 0.0))
    unknown: Literal["obstacle", "free"] = "obstacle"

    def to_wire(self) -> Json:
        """The ``map`` object of a request, in the ROS ``data`` form."""
        cells = np.asarray(self.cells)
        if cells.ndim != 2 or 0 in cells.shape:
            raise ValueError(f"a map is a 2-D array with cells, not of shape {cells.shape}")
        if cells.dtype == np.bool_:
            values = np.where(cells, _ROS_OCCUPIED, 0)
        else:
            if cells.dtype.kind not in "iu":
                raise ValueError(f"map cells must be integers or booleans, not {cells.dtype}")
            if not np.isin(cells, (0, 1, -1)).all():
                raise ValueError("map cells must be 0 (free), 1 (occupied) or -1 (unknown)")
            values = np.where(cells == 1, _ROS_OCCUPIED, np.where(cells == -1, _ROS_UNKNOWN, 0))
        data = np.ascontiguousarray(values, dtype=np.int8).tobytes()
        height, width = cells.shape
        return {
            "data": base64.b64encode(data).decode("ascii"),
            "width": int(width),
            "height": int(height),
            "resolution": float(self.resolution_m),
            "origin": _origin(self.origin),
            "unknown": self.unknown,
        }


MapLike: TypeAlias = OccupancyGrid | npt.NDArray[Any] | Mapping[str, Any]
"""An :class:`OccupancyGrid`; a numpy array (an :class:`OccupancyGrid` at 0.05 m, origin 0);
or the wire's ``map`` object, whose ROS ``data`` may also be bytes or an int8 array."""


def _origin(origin: Point | Sequence[float]) -> Json:
    if isinstance(origin, Point):
        x, y, yaw = origin.x, origin.y, origin.yaw or 0.0
    else:
        values = [float(v) for v in origin]
        if len(values) not in (2, 3):
            raise ValueError(f"an origin is (x, y) or (x, y, yaw), not {origin!r}")
        x, y, yaw = (*values, 0.0)[:3]
    return {"x": x, "y": y, "yaw": yaw}


def map_to_wire(value: MapLike) -> Json:
    """The ``map`` object of a request.

    Examples
    --------
    >>> map_to_wire({"grid": [[0, 1]], "resolution": 0.1})
    {'grid': [[0, 1]], 'resolution': 0.1}
    >>> map_to_wire({"data": bytes([0, 100]), "width": 2, "height": 1})["data"]
    'AGQ='
    """
    if isinstance(value, OccupancyGrid):
        return value.to_wire()
    if isinstance(value, np.ndarray):
        return OccupancyGrid(value).to_wire()
    if isinstance(value, Mapping):
        wire = dict(value)
        data = wire.get("data")
        if isinstance(data, bytes | bytearray | memoryview):
            wire["data"] = base64.b64encode(bytes(data)).decode("ascii")
        elif isinstance(data, np.ndarray):
            raw = np.ascontiguousarray(data, dtype=np.int8).tobytes()
            wire["data"] = base64.b64encode(raw).decode("ascii")
        return wire
    raise TypeError(
        f"a map is an OccupancyGrid, a numpy array or the wire's dict, not {type(value).__name__}"
    )


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_pair(value: object) -> bool:
    return isinstance(value, Sequence) and len(value) == 2 and all(_is_number(v) for v in value)


def _yaw(point: Json, yaw: float | None) -> Json:
    if yaw is not None:
        point["yaw"] = float(yaw)
    return point


def goal_to_wire(value: PointLike) -> Json:
    """A goal of ``upload_map``'s ``goal_fields``: a point without its yaw.

    >>> goal_to_wire(Cell(2, 3, yaw=1.5)), goal_to_wire(Point(0.35, 0.45))
    ({'cell': [2, 3]}, {'x': 0.35, 'y': 0.45})
    """
    wire = point_to_wire(value)
    wire.pop("yaw", None)
    return wire


def point_to_wire(value: PointLike) -> Json:
    """A start, goal or via point of a request.

    Examples
    --------
    >>> point_to_wire((2, 3)), point_to_wire(Cell(2, 3, yaw=1.5))
    ({'cell': [2, 3]}, {'cell': [2, 3], 'yaw': 1.5})
    >>> point_to_wire(Point(0.35, 0.45))
    {'x': 0.35, 'y': 0.45}
    """
    if isinstance(value, Cell):
        return _yaw({"cell": [int(value.row), int(value.col)]}, value.yaw)
    if isinstance(value, Point):
        return _yaw({"x": float(value.x), "y": float(value.y)}, value.yaw)
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, tuple | list) and len(value) == 2 and all(_is_int(v) for v in value):
        return {"cell": [int(value[0]), int(value[1])]}
    # A pair of floats could be a cell or metres: make the caller say which.
    raise TypeError(f"a point is Cell(row, col), Point(x, y) or a (row, col) of ints: {value!r}")


RobotLike: TypeAlias = float | tuple[float, float] | Sequence[Sequence[float]] | Mapping[str, Any]
"""A radius [m]; ``(inscribed, circumscribed)`` radii [m]; a footprint polygon
``[(x, y), ...]`` of at least 3 vertices in the robot's frame [m]; or the wire's dict."""


def robot_to_wire(value: RobotLike) -> Json:
    """The ``robot`` object of a request.

    Examples
    --------
    >>> robot_to_wire(0.3), robot_to_wire((0.2, 0.3))
    ({'radius': 0.3}, {'inscribed_radius': 0.2, 'circumscribed_radius': 0.3})
    >>> robot_to_wire([(0.3, 0.2), (-0.3, 0.2), (-0.3, -0.2), (0.3, -0.2)])["footprint"][0]
    [0.3, 0.2]
    """
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return {"radius": float(value)}
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    items: list[Any] = list(value) if isinstance(value, Sequence) else []
    if len(items) == 2 and all(_is_number(v) for v in items):
        return {"inscribed_radius": float(items[0]), "circumscribed_radius": float(items[1])}
    if len(items) >= 3 and all(_is_pair(v) for v in items):
        return {"footprint": [[float(v[0]), float(v[1])] for v in items]}
    raise TypeError(
        f"a robot is a radius, (inscribed, circumscribed) radii or a footprint: {value!r}"
    )


@dataclass(frozen=True, slots=True)
class Task:
    """One plan of a batch: from ``start`` through ``via`` to ``goal``."""

    start: PointLike
    goal: PointLike
    via: Sequence[PointLike] = ()


TaskLike: TypeAlias = (
    Task | tuple[PointLike, PointLike] | tuple[PointLike, PointLike, Sequence[PointLike]]
)
"""A :class:`Task`, ``(start, goal)`` or ``(start, goal, via)``."""


def task_to_wire(value: TaskLike) -> Json:
    """A task of a batch request.

    Examples
    --------
    >>> task_to_wire(((0, 0), (5, 7)))
    {'start': {'cell': [0, 0]}, 'goal': {'cell': [5, 7]}}
    """
    task = value if isinstance(value, Task) else Task(*value)
    wire: Json = {"start": point_to_wire(task.start), "goal": point_to_wire(task.goal)}
    if task.via:
        wire["via"] = [point_to_wire(point) for point in task.via]
    return wire


_LAYER_DTYPES: dict[str, type[np.generic]] = {"uint8": np.uint8, "float32": np.float32}


def decode_layer(name: str, layer: Any) -> npt.NDArray[Any]:
    """A layer of an answer as an array: ``zone`` uint8, ``probability`` and ``distance`` float32.

    Base64 layers are the service's bytes exactly; in list form a ``null`` (a
    distance beyond the look radius from every obstacle) is ``inf``.

    Examples
    --------
    >>> decode_layer("zone", {"dtype": "uint8", "shape": [1, 2], "data": "AAQ="})
    array([[0, 4]], dtype=uint8)
    >>> decode_layer("distance", [[0.5, None]])
    array([[0.5, inf]], dtype=float32)
    """
    if isinstance(layer, Mapping):
        dtype = np.dtype(_LAYER_DTYPES[str(layer["dtype"])]).newbyteorder("<")
        height, width = (int(n) for n in layer["shape"])
        raw = base64.b64decode(layer["data"], validate=True)
        array = np.frombuffer(raw, dtype=dtype).reshape(height, width)
        return array.astype(dtype.newbyteorder("="), copy=False)
    if name == "zone":
        return np.array(layer, dtype=np.uint8)
    rows = [[math.inf if v is None else v for v in row] for row in layer]
    return np.array(rows, dtype=np.float32)


def decode_layers(layers: Mapping[str, Any] | None) -> dict[str, npt.NDArray[Any]]:
    """Every layer of an answer (none when it has no ``layers``)."""
    return {name: decode_layer(name, layer) for name, layer in (layers or {}).items()}


def layer_fields(layers: Iterable[LayerName]) -> Json:
    """The request's ``layers``: always base64, the exact and compact encoding."""
    names = list(dict.fromkeys(layers))
    return {"layers": names, "layer_encoding": "base64"} if names else {}
