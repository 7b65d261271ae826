"""Occupancy maps: cell values, world/cell coordinates and the canonical ``map_id``.

Cells are ``[row, col]`` with row 0 first; ``origin`` is the world pose of the
outer corner of cell ``[0, 0]``, as in ROS ``nav_msgs/OccupancyGrid``. Row ``r``
therefore spans ``y`` in ``[origin.y + r * res, origin.y + (r + 1) * res)`` in
the map frame: row 0 is the bottom row when the map is drawn with y up.
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from cpgm._kernels.path import block_counts
from cpgm._validate import number
from cpgm.errors import InvalidInput

__all__ = [
    "FREE",
    "OCCUPIED",
    "TILE",
    "UNKNOWN",
    "OccupancyMap",
    "Pose2D",
    "UnknownPolicy",
]

FREE = 0
OCCUPIED = 1
UNKNOWN = -1

UnknownPolicy: TypeAlias = Literal["obstacle", "free"]
OriginLike: TypeAlias = "Pose2D | Sequence[float]"

_UNKNOWN_CODES: dict[str, int] = {"obstacle": 1, "free": 0}
_MAP_ID_MAGIC = b"cpgm.map.v2\x00"
TILE = 128
"""Edge [cells] of the tiles whose digests ``map_id`` hashes (edge tiles may be smaller)."""
# A world coordinate within this many cells of a cell edge is snapped onto the
# edge, so that 0.15 m at 0.05 m/cell lands in cell 3 as the exact value does.
_EDGE_SNAP_CELLS = 1e-9
_FAR_CELLS = float(2**62)
_MAX_PADDED_CELLS = 2**31


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose: position [m] and heading ``yaw`` [rad], counter-clockwise."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    @classmethod
    def coerce(cls, value: OriginLike) -> Pose2D:
        """Accept a ``Pose2D`` or an ``(x, y)`` / ``(x, y, yaw)`` sequence."""
        if isinstance(value, Pose2D):
            pose = value
        else:
            numbers = [number("origin", v) for v in value]
            if len(numbers) not in (2, 3):
                raise InvalidInput("origin must be (x, y) or (x, y, yaw)", origin=numbers)
            pose = cls(*numbers)
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise InvalidInput("origin must be finite", origin=[pose.x, pose.y, pose.yaw])
        # Adding 0.0 turns -0.0 into 0.0, so the two spellings hash alike.
        return cls(pose.x + 0.0, pose.y + 0.0, pose.yaw + 0.0)


def _check_resolution(resolution: float) -> float:
    resolution = number("resolution", resolution)
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise InvalidInput("resolution must be a finite number > 0 [m]", resolution=resolution)
    return resolution


def _check_unknown(unknown: str) -> UnknownPolicy:
    if unknown not in _UNKNOWN_CODES:
        raise InvalidInput('unknown must be "obstacle" or "free"', unknown=unknown)
    return "obstacle" if unknown == "obstacle" else "free"


def _snap_floor(value: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    # Far-away points stay far away (and out of bounds) without overflowing int64.
    value = np.clip(value, -_FAR_CELLS, _FAR_CELLS)
    nearest = np.round(value)
    snapped = np.where(np.abs(value - nearest) <= _EDGE_SNAP_CELLS, nearest, value)
    return np.floor(snapped).astype(np.int64)


class OccupancyMap:
    """An occupancy grid with its resolution and origin.

    Parameters
    ----------
    cells : ndarray of int8, shape (H, W)
        0 free, 1 occupied, -1 unknown. The array is copied and made read-only.
    resolution : float
        Cell edge [m].
    origin : Pose2D or (x, y[, yaw])
        World pose of the outer corner of cell ``[0, 0]``.
    unknown : {"obstacle", "free"}
        How unknown cells are treated.

    Use :meth:`from_grid` or :meth:`from_ros` rather than the constructor: they
    validate values given in the two wire conventions.

    Examples
    --------
    >>> m = OccupancyMap.from_grid([[0, 0, 1], [0, 0, 0]], resolution=0.05)
    >>> m.shape
    (2, 3)
    >>> m.cell_center(1, 2)
    (0.125, 0.07500000000000001)
    >>> m.world_to_cell(0.125, 0.075)
    (1, 2)
    """

    def __init__(
        self,
        cells: npt.NDArray[np.int8],
        resolution: float = 1.0,
        origin: OriginLike = (0.0, 0.0, 0.0),
        unknown: UnknownPolicy = "obstacle",
    ) -> None:
        cells = np.array(cells, dtype=np.int8, order="C", copy=True)
        if cells.ndim != 2 or cells.shape[0] == 0 or cells.shape[1] == 0:
            raise InvalidInput("a map needs at least one row and one column", shape=cells.shape)
        if (cells.shape[0] + 2) * (cells.shape[1] + 2) >= _MAX_PADDED_CELLS:
            # The search packs cell indices, border included, into 31 bits.
            raise InvalidInput("map has too many cells", shape=list(cells.shape))
        cells.setflags(write=False)
        self.cells: npt.NDArray[np.int8] = cells
        self.resolution: float = _check_resolution(resolution)
        self.origin: Pose2D = Pose2D.coerce(origin)
        self.unknown: UnknownPolicy = _check_unknown(unknown)

    # ----------------------------------------------------------------- factories
    @classmethod
    def from_grid(
        cls,
        grid: npt.ArrayLike,
        resolution: float = 1.0,
        origin: OriginLike = (0.0, 0.0, 0.0),
        unknown: UnknownPolicy = "obstacle",
    ) -> OccupancyMap:
        """Build a map from the paper's obstacle grid: 0 free, 1 occupied, -1 unknown.

        ``grid[row][col]``; any other value, a ragged grid or a non-integer value
        raises :class:`~cpgm.errors.InvalidInput`.
        """
        try:
            array = np.asarray(grid)
        except ValueError as exc:
            raise InvalidInput("grid rows must all have the same length") from exc
        if array.dtype == object:
            raise InvalidInput("grid rows must all have the same length")
        if array.ndim != 2:
            raise InvalidInput("grid must be a 2-D array of rows", ndim=array.ndim)
        if array.dtype.kind not in "biuf":
            raise InvalidInput("grid values must be numbers", dtype=str(array.dtype))
        valid = (array == FREE) | (array == OCCUPIED) | (array == UNKNOWN)
        if not bool(np.all(valid)):
            row, col = np.argwhere(~valid)[0]
            raise InvalidInput(
                "grid values must be 0 (free), 1 (occupied) or -1 (unknown)",
                cell=[int(row), int(col)],
                value=array[row, col].item(),
            )
        return cls(array.astype(np.int8), resolution, origin, unknown)

    @classmethod
    def from_ros(
        cls,
        data: bytes | bytearray | memoryview | npt.ArrayLike,
        width: int,
        height: int,
        resolution: float,
        origin: OriginLike = (0.0, 0.0, 0.0),
        occupied_threshold: int = 65,
        unknown: UnknownPolicy = "obstacle",
    ) -> OccupancyMap:
        """Build a map from ROS ``nav_msgs/OccupancyGrid`` values.

        ``data`` is row-major int8 (a sequence, an array or the raw bytes): -1
        unknown, a value ``>= occupied_threshold`` occupied, anything else in
        ``[0, 100]`` free. Values outside ``[-1, 100]`` are rejected.
        """
        if not all(
            isinstance(v, int | np.integer) and not isinstance(v, bool) for v in (width, height)
        ):
            raise InvalidInput(
                "width and height must be integers", width=repr(width), height=repr(height)
            )
        width, height = int(width), int(height)
        if width <= 0 or height <= 0:
            raise InvalidInput("width and height must be > 0", width=width, height=height)
        if not 0 <= int(occupied_threshold) <= 100:
            raise InvalidInput(
                "occupied_threshold must be in [0, 100]", occupied_threshold=occupied_threshold
            )
        if isinstance(data, bytes | bytearray | memoryview):
            values = np.frombuffer(data, dtype=np.int8).astype(np.int16)
        else:
            values = np.asarray(data)
            if values.dtype.kind not in "iub":
                raise InvalidInput("data values must be integers", dtype=str(values.dtype))
            # int8 maps (the usual case) widen to int16 only: the checks below need -128..127.
            wide = (
                np.int16 if values.dtype.kind in "ib" and values.dtype.itemsize == 1 else np.int64
            )
            values = values.reshape(-1).astype(wide)
        if values.size != width * height:
            raise InvalidInput(
                "data length must equal width * height",
                length=int(values.size),
                width=width,
                height=height,
            )
        bad = (values < -1) | (values > 100)
        if bool(np.any(bad)):
            index = int(np.argmax(bad))
            raise InvalidInput(
                "data values must be -1 (unknown) or in [0, 100]",
                index=index,
                value=int(values[index]),
            )
        # In place on an int8 array: np.where would make int64 temporaries, 16 bytes a cell.
        cells = np.full(values.shape, FREE, np.int8)
        cells[values >= occupied_threshold] = OCCUPIED
        cells[values < 0] = UNKNOWN
        return cls(cells.reshape(height, width), resolution, origin, unknown)

    @classmethod
    def derived(
        cls,
        like: OccupancyMap,
        cells: npt.NDArray[np.int8],
        *,
        blocked: npt.NDArray[np.bool_],
        block_counts: npt.NDArray[np.int32],
        tile_digests: npt.NDArray[np.uint8],
    ) -> OccupancyMap:
        """A map with ``like``'s geometry over ``cells``, taken as they are (not copied).

        For :mod:`cpgm.patches`, which keeps the derived arrays exact as it changes
        a few cells: ``blocked``, ``block_counts`` and ``tile_digests`` must equal
        what this map would compute from ``cells``, and no array may change while
        the map is in use. Every array is handed out read-only.
        """
        if cells.shape != like.cells.shape or cells.dtype != np.int8:
            raise InvalidInput("derived cells must have the shape and type of the map's")
        occupancy = cls.__new__(cls)
        occupancy.cells = _readonly(cells)
        occupancy.resolution = like.resolution
        occupancy.origin = like.origin
        occupancy.unknown = like.unknown
        # Filled in as cached_property would have, so that nothing is recomputed.
        occupancy.__dict__["blocked"] = _readonly(blocked)
        occupancy.__dict__["block_counts"] = _readonly(block_counts)
        occupancy.__dict__["tile_digests"] = _readonly(tile_digests)
        return occupancy

    # ---------------------------------------------------------------- properties
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``: rows, columns."""
        return (int(self.cells.shape[0]), int(self.cells.shape[1]))

    @property
    def height(self) -> int:
        return self.shape[0]

    @property
    def width(self) -> int:
        return self.shape[1]

    @property
    def nbytes(self) -> int:
        """Bytes held by this map's arrays: the cells and the blocked mask, one byte each."""
        return 2 * int(self.cells.nbytes)

    @cached_property
    def blocked(self) -> npt.NDArray[np.bool_]:
        """Cells treated as obstacles: occupied, and unknown when ``unknown == "obstacle"``."""
        blocked: npt.NDArray[np.bool_] = np.equal(self.cells, OCCUPIED)
        if self.unknown == "obstacle":
            blocked |= np.equal(self.cells, UNKNOWN)
        blocked.setflags(write=False)
        return blocked

    @cached_property
    def map_id(self) -> str:
        """SHA-256 hex of the canonical encoding of the interpreted map.

        The encoding is ``b"cpgm.map.v2\\0"``, then the header: little-endian
        uint32 H, W, float64 resolution, origin x, y, yaw, one byte for the
        unknown policy (1 obstacle, 0 free); then uint32 :data:`TILE` and the
        SHA-256 digests of the map's tiles (:attr:`tile_digests`) in row-major
        tile order. The same map given as a grid or as ROS data therefore gets
        the same id, and a map changed in a few tiles is rehashed in those only.
        """
        return _map_id(self.header, self.tile_digests)

    @property
    def header(self) -> bytes:
        """The 41 bytes that say what the cells mean: shape, resolution, origin, unknown policy."""
        return struct.pack(
            "<IIddddB",
            self.height,
            self.width,
            self.resolution,
            self.origin.x,
            self.origin.y,
            self.origin.yaw,
            _UNKNOWN_CODES[self.unknown],
        )

    @cached_property
    def tile_digests(self) -> npt.NDArray[np.uint8]:
        """``(ceil(H / TILE), ceil(W / TILE), 32)``: the SHA-256 of each tile's int8 cells,
        row-major within the tile."""
        digests = tile_digests(self.cells, 0, self.height, 0, self.width)
        digests.setflags(write=False)
        return digests

    @cached_property
    def block_counts(self) -> npt.NDArray[np.int32]:
        """Blocked cells per 16 x 16 block: lets clearance queries skip empty blocks."""
        return block_counts(self.blocked)

    def counts(self) -> dict[str, int]:
        """Number of free, occupied and unknown cells."""
        values, counts = np.unique(self.cells, return_counts=True)
        found = dict(zip(values.tolist(), counts.tolist(), strict=True))
        return {
            "free": found.get(FREE, 0),
            "occupied": found.get(OCCUPIED, 0),
            "unknown": found.get(UNKNOWN, 0),
        }

    # --------------------------------------------------------------- coordinates
    def contains(self, row: int, col: int) -> bool:
        """Whether ``[row, col]`` is a cell of this map."""
        return 0 <= row < self.height and 0 <= col < self.width

    def cells_to_world(self, cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """World ``(x, y)`` [m] of the centres of ``cells`` (an ``(N, 2)`` array of row, col)."""
        rc = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        local_x = (rc[:, 1] + 0.5) * self.resolution
        local_y = (rc[:, 0] + 0.5) * self.resolution
        yaw = self.origin.yaw
        if yaw == 0.0:
            world_x, world_y = local_x, local_y
        else:
            cos, sin = math.cos(yaw), math.sin(yaw)
            world_x = cos * local_x - sin * local_y
            world_y = sin * local_x + cos * local_y
        return np.stack([self.origin.x + world_x, self.origin.y + world_y], axis=1)

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """World ``(x, y)`` [m] of the centre of cell ``[row, col]``."""
        x, y = self.cells_to_world([[row, col]])[0]
        return (float(x), float(y))

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The ``(row, col)`` of the cell holding world point ``(x, y)`` [m].

        The result may lie outside the grid; check it with :meth:`contains`.
        """
        if not (math.isfinite(x) and math.isfinite(y)):
            raise InvalidInput("world coordinates must be finite", x=x, y=y)
        dx, dy = x - self.origin.x, y - self.origin.y
        yaw = self.origin.yaw
        if yaw != 0.0:
            cos, sin = math.cos(yaw), math.sin(yaw)
            dx, dy = cos * dx + sin * dy, -sin * dx + cos * dy
        with np.errstate(over="ignore"):
            rc = _snap_floor(np.array([dy, dx]) / self.resolution)
        return (int(rc[0]), int(rc[1]))

    def world_to_cells(self, points: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """``(N, 2)`` ``(row, col)`` of the cells holding world points ``(N, 2)`` ``(x, y)`` [m].

        The vector form of :meth:`world_to_cell` (same rule, same snapping); the
        cells may lie outside the grid.
        """
        xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if not bool(np.all(np.isfinite(xy))):
            raise InvalidInput("world coordinates must be finite")
        dx, dy = xy[:, 0] - self.origin.x, xy[:, 1] - self.origin.y
        yaw = self.origin.yaw
        if yaw != 0.0:
            cos, sin = math.cos(yaw), math.sin(yaw)
            dx, dy = cos * dx + sin * dy, -sin * dx + cos * dy
        with np.errstate(over="ignore"):
            return _snap_floor(np.stack([dy, dx], axis=1) / self.resolution)

    def __repr__(self) -> str:
        return (
            f"OccupancyMap(shape={self.shape}, resolution={self.resolution}, "
            f"origin={self.origin}, unknown={self.unknown!r})"
        )


def _readonly(array: npt.NDArray[Any]) -> npt.NDArray[Any]:
    view = array.view()
    view.setflags(write=False)
    return view


def tile_digests(
    cells: npt.NDArray[np.int8],
    row0: int,
    row1: int,
    col0: int,
    col1: int,
    out: npt.NDArray[np.uint8] | None = None,
) -> npt.NDArray[np.uint8]:
    """The digests of the tiles meeting rows ``[row0, row1)`` and columns ``[col0, col1)``.

    Written into ``out`` (the whole map's digest array) when given, else into a new
    array for the whole map (every tile, whatever the bounds).
    """
    height, width = cells.shape
    if out is None:
        out = np.empty(((height + TILE - 1) // TILE, (width + TILE - 1) // TILE, 32), np.uint8)
        row0, row1, col0, col1 = 0, height, 0, width
    for tile_row in range(row0 // TILE, (row1 + TILE - 1) // TILE):
        r0 = tile_row * TILE
        band = cells[r0 : min(r0 + TILE, height)]
        for tile_col in range(col0 // TILE, (col1 + TILE - 1) // TILE):
            c0 = tile_col * TILE
            tile = np.ascontiguousarray(band[:, c0 : min(c0 + TILE, width)])
            out[tile_row, tile_col] = np.frombuffer(hashlib.sha256(tile.data).digest(), np.uint8)
    return out


def _map_id(header: bytes, digests: npt.NDArray[np.uint8]) -> str:
    digest = hashlib.sha256(_MAP_ID_MAGIC)
    digest.update(header)
    digest.update(struct.pack("<I", TILE))
    digest.update(np.ascontiguousarray(digests).data)
    return digest.hexdigest()
