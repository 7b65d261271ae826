"""Patches of an occupancy map: rectangles of ROS values, polygons and circles in metres.

A patch is one of

- :class:`CellPatch`: ``map_msgs/OccupancyGridUpdate``: a rectangle of cells
  (``x`` its first column, ``y`` its first row, the bottom one) and its ROS values
  (-1 unknown, 0..100), row-major from the rectangle's bottom row;
- :class:`PolygonPatch`: a simple polygon in world coordinates [m] and the value
  (``"occupied"``, ``"free"`` or ``"unknown"``) of every cell it covers;
- :class:`CirclePatch`: a disc in world coordinates [m] and a value.

:func:`apply_patches` checks every patch against the map, rasterises them (a cell
is covered when its centre is: docs/method.md, "Patches", gives the exact rules),
writes them in order and returns a :class:`MapChange`: the new map (whose
``map_id`` equals that of uploading it afresh, rehashing only the tiles that
changed), the number of cells whose value changed, their bounding box, and the
rectangles the CPGM update needs. Nothing is written unless every patch is valid.

>>> m = OccupancyMap.from_grid([[0, 0, 0], [0, 0, 0]], resolution=1.0)
>>> change = apply_patches(m, [CellPatch(1, 0, 2, 1, [100, 0])])
>>> change.map.cells.tolist(), change.changed_cells, change.changed_bbox
([[0, 1, 0], [0, 0, 0]], 1, (0, 1, 1, 2))
>>> apply_patches(m, [CirclePatch(0.5, 1.5, 0.5, "occupied")]).map.cells.tolist()
[[0, 0, 0], [1, 0, 0]]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple, TypeAlias

import numpy as np
import numpy.typing as npt

from cpgm._kernels import raster
from cpgm._kernels.path import BLOCK as BLOCK_COUNT_EDGE
from cpgm._validate import number
from cpgm.errors import InvalidInput
from cpgm.grid import FREE, OCCUPIED, UNKNOWN, OccupancyMap, tile_digests

__all__ = [
    "DEFAULT_MAX_VERTICES",
    "Box",
    "CellPatch",
    "CirclePatch",
    "GridBuffers",
    "MapChange",
    "Patch",
    "PatchValue",
    "PolygonPatch",
    "Rasterised",
    "apply_patches",
    "covered_cells",
    "rasterise",
    "write",
]

PatchValue: TypeAlias = Literal["occupied", "free", "unknown"]
Box: TypeAlias = tuple[int, int, int, int]
"""``(row0, row1, col0, col1)``: rows ``row0 .. row1 - 1``, columns ``col0 .. col1 - 1``."""

DEFAULT_MAX_VERTICES = 1000
"""The default bound on a polygon's vertices (the check for self-intersection is
quadratic in them)."""
_VALUE_CODES: dict[str, int] = {"occupied": OCCUPIED, "free": FREE, "unknown": UNKNOWN}
# A coordinate within this many cells of a multiple of half a cell (a cell edge or
# centre) is snapped onto it, as world points are onto cell edges: 0.15 m at 0.05 m
# per cell is the edge 3, although 0.15 / 0.05 is 2.9999999999999996.
_SNAP_CELLS = 1e-9
_RADIUS_TOLERANCE = 1e-9
_LIMIT_M = 1e9


def _value(value: object) -> PatchValue:
    if value not in _VALUE_CODES:
        raise InvalidInput(
            'a patch value must be "occupied", "free" or "unknown"', value=repr(value)[:40]
        )
    return value  # type: ignore[return-value]


def _integer(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InvalidInput(f"{name} must be an integer", **{name: repr(value)[:40]})
    return int(value)


def _coordinate(name: str, value: object) -> float:
    result = number(name, value)
    if not (math.isfinite(result) and abs(result) <= _LIMIT_M):
        raise InvalidInput(f"{name} must be a finite number within 1e9 m", **{name: result})
    return result + 0.0


@dataclass(frozen=True, slots=True)
class CellPatch:
    """``map_msgs/OccupancyGridUpdate``: cells ``[y, x]`` to ``[y + height - 1, x + width - 1]``.

    ``data`` holds ``width * height`` ROS values (-1 unknown, 0..100; at or above the
    map's occupied threshold occupied), row-major from the patch's bottom row: as a
    sequence, an integer array or the raw int8 bytes.
    """

    x: int
    y: int
    width: int
    height: int
    data: npt.NDArray[np.int16]

    def __init__(
        self,
        x: int,
        y: int,
        width: int,
        height: int,
        data: bytes | bytearray | memoryview | npt.ArrayLike,
    ) -> None:
        x, y = _integer("x", x), _integer("y", y)
        width, height = _integer("width", width), _integer("height", height)
        if width < 1 or height < 1:
            raise InvalidInput(
                "a patch needs width >= 1 and height >= 1", width=width, height=height
            )
        if isinstance(data, bytes | bytearray | memoryview):
            values = np.frombuffer(data, dtype=np.int8).astype(np.int16)
        else:
            array = np.asarray(data)
            if array.dtype.kind not in "iu" or array.ndim > 1:
                raise InvalidInput("patch data must be a list of integers")
            if array.size and (array.min() < -1 or array.max() > 100):
                index = int(np.argmax((array < -1) | (array > 100)))
                raise InvalidInput(
                    "patch data values must be -1 (unknown) or in [0, 100]",
                    index=index,
                    value=int(array[index]),
                )
            values = array.astype(np.int16)
        if values.size != width * height:
            raise InvalidInput(
                f"patch data has {values.size} values: a {width} x {height} patch needs "
                f"width * height = {width * height}",
                length=int(values.size),
                width=width,
                height=height,
            )
        bad = (values < -1) | (values > 100)
        if bool(bad.any()):
            index = int(np.argmax(bad))
            raise InvalidInput(
                "patch data values must be -1 (unknown) or in [0, 100]",
                index=index,
                value=int(values[index]),
            )
        values.setflags(write=False)
        for name, value in (
            ("x", x),
            ("y", y),
            ("width", width),
            ("height", height),
            ("data", values),
        ):
            object.__setattr__(self, name, value)

    def cells(self, occupied_threshold: int) -> npt.NDArray[np.int8]:
        """The patch as map cells ``(height, width)``: 1 occupied, 0 free, -1 unknown."""
        cells = np.full(self.data.shape, FREE, np.int8)
        cells[self.data >= occupied_threshold] = OCCUPIED
        cells[self.data < 0] = UNKNOWN
        return cells.reshape(self.height, self.width)


@dataclass(frozen=True, slots=True)
class PolygonPatch:
    """A simple polygon, vertices ``(x, y)`` [m] in the world frame, and the value of its cells.

    At least 3 vertices; a last vertex equal to the first (a closed ring) is dropped.
    """

    points: npt.NDArray[np.float64]
    value: PatchValue = "occupied"

    def __init__(
        self, points: Sequence[Sequence[float]] | npt.ArrayLike, value: PatchValue = "occupied"
    ) -> None:
        try:
            vertices = np.array(points, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidInput("a polygon must be a list of [x, y] points [m]") from exc
        if vertices.ndim != 2 or vertices.shape[1] != 2:
            raise InvalidInput("a polygon must be a list of [x, y] points [m]")
        finite = bool(np.all(np.isfinite(vertices)))
        if not finite or float(np.abs(vertices).max(initial=0.0)) > _LIMIT_M:
            raise InvalidInput("polygon points must be finite numbers within 1e9 m")
        if len(vertices) > 1 and bool(np.all(vertices[0] == vertices[-1])):
            vertices = vertices[:-1]
        if len(vertices) < 3:
            raise InvalidInput("a polygon needs at least 3 points", points=len(vertices))
        vertices = vertices + 0.0  # -0.0 becomes 0.0: one spelling, one record
        vertices.setflags(write=False)
        object.__setattr__(self, "points", vertices)
        object.__setattr__(self, "value", _value(value))


@dataclass(frozen=True, slots=True)
class CirclePatch:
    """A disc: centre ``(x, y)`` [m] in the world frame, ``radius`` [m] > 0, and its value."""

    x: float
    y: float
    radius: float
    value: PatchValue = "occupied"

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", _coordinate("circle x", self.x))
        object.__setattr__(self, "y", _coordinate("circle y", self.y))
        radius = _coordinate("circle radius", self.radius)
        if radius <= 0.0:
            raise InvalidInput("a circle's radius must be > 0 [m]", radius=radius)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "value", _value(self.value))


Patch: TypeAlias = CellPatch | PolygonPatch | CirclePatch


class _Stamp(NamedTuple):
    """One patch rasterised: the cells of ``box`` to write (``mask``; all when ``None``)."""

    box: Box
    values: npt.NDArray[np.int8] | int
    mask: npt.NDArray[np.bool_] | None


@dataclass(frozen=True, eq=False)
class MapChange:
    """What :func:`apply_patches` did.

    Attributes
    ----------
    parent, map
        The map before and after.
    changed_cells
        Cells whose value differs between the two.
    changed_bbox
        The bounding box of those cells, or ``None`` when none changed.
    written
        The rectangles the patches wrote: ``map`` differs from ``parent`` nowhere else.
    blocked_boxes
        Per patch, the bounding box of the cells whose blocked state changed (none
        for a patch that changed none): what the CPGM update recomputes around.
    """

    parent: OccupancyMap
    map: OccupancyMap
    changed_cells: int
    changed_bbox: Box | None
    written: tuple[Box, ...]
    blocked_boxes: tuple[Box, ...]


@dataclass(frozen=True, eq=False)
class GridBuffers:
    """Writable arrays of one map, which :func:`apply_patches` writes in place.

    They must hold exactly the parent's cells, blocked mask, block counts and tile
    digests (a copy, or a spare buffer brought up to date).
    """

    cells: npt.NDArray[np.int8]
    blocked: npt.NDArray[np.bool_]
    block_counts: npt.NDArray[np.int32]
    tile_digests: npt.NDArray[np.uint8]

    @classmethod
    def copy_of(cls, occupancy: OccupancyMap) -> GridBuffers:
        return cls(
            occupancy.cells.copy(),
            occupancy.blocked.copy(),
            occupancy.block_counts.copy(),
            occupancy.tile_digests.copy(),
        )

    def copy_boxes(self, source: OccupancyMap, boxes: Sequence[Box]) -> None:
        """Bring these buffers from a map that differs from ``source`` only in ``boxes``
        to ``source`` (the small arrays are copied whole)."""
        for row0, row1, col0, col1 in boxes:
            self.cells[row0:row1, col0:col1] = source.cells[row0:row1, col0:col1]
            self.blocked[row0:row1, col0:col1] = source.blocked[row0:row1, col0:col1]
        self.block_counts[...] = source.block_counts
        self.tile_digests[...] = source.tile_digests

    def copy_all(self, source: OccupancyMap) -> None:
        self.copy_boxes(source, [(0, source.height, 0, source.width)])

    @property
    def nbytes(self) -> int:
        return int(
            self.cells.nbytes
            + self.blocked.nbytes
            + self.block_counts.nbytes
            + self.tile_digests.nbytes
        )


# ------------------------------------------------------------------------ checks
def _extent(occupancy: OccupancyMap) -> dict[str, float | int]:
    """The map's size in cells and the world bounding box of its corners [m]."""
    height, width = occupancy.shape
    corners = np.array([[0.0, 0.0], [0.0, width], [height, 0.0], [height, width]])
    # Cell centres are at +0.5: shift back to the corners of the grid.
    world = occupancy.cells_to_world(corners - 0.5)
    return {
        "width": width,
        "height": height,
        "x_min": float(world[:, 0].min()),
        "x_max": float(world[:, 0].max()),
        "y_min": float(world[:, 1].min()),
        "y_max": float(world[:, 1].max()),
    }


def _outside(occupancy: OccupancyMap, what: str, index: int) -> InvalidInput:
    extent = _extent(occupancy)
    return InvalidInput(
        f"patch {index}: {what} lies outside the map, which is {extent['width']} x "
        f"{extent['height']} cells (columns x 0..{extent['width'] - 1}, rows y "
        f"0..{extent['height'] - 1}) and spans x {extent['x_min']:.6g}..{extent['x_max']:.6g} m, "
        f"y {extent['y_min']:.6g}..{extent['y_max']:.6g} m",
        patch=index,
        map_extent=extent,
    )


def _to_cells(occupancy: OccupancyMap, xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """World points [m] in map-frame cell units ``(u, v)``, snapped to half cells."""
    dx, dy = xy[:, 0] - occupancy.origin.x, xy[:, 1] - occupancy.origin.y
    yaw = occupancy.origin.yaw
    if yaw != 0.0:
        cos, sin = math.cos(yaw), math.sin(yaw)
        dx, dy = cos * dx + sin * dy, -sin * dx + cos * dy
    uv = np.stack([dx, dy], axis=1) / occupancy.resolution
    halves = np.round(uv * 2.0) / 2.0
    return np.where(np.abs(uv - halves) <= _SNAP_CELLS, halves, uv)


def _clip_rows_cols(
    occupancy: OccupancyMap, low: npt.NDArray[np.float64], high: npt.NDArray[np.float64]
) -> Box | None:
    """The cells whose centres may lie in ``[low, high]`` (u, v), clipped to the map, or
    ``None`` when that box does not meet the map at all."""
    height, width = occupancy.shape
    if high[0] <= 0.0 or high[1] <= 0.0 or low[0] >= width or low[1] >= height:
        return None
    col0 = max(math.floor(low[0] - 0.5), 0)
    col1 = min(math.ceil(high[0] - 0.5) + 1, width)
    row0 = max(math.floor(low[1] - 0.5), 0)
    row1 = min(math.ceil(high[1] - 0.5) + 1, height)
    if row0 >= row1 or col0 >= col1:
        return None
    return (row0, row1, col0, col1)


def _stamp(
    occupancy: OccupancyMap,
    patch: Patch,
    index: int,
    occupied_threshold: int,
    max_vertices: int,
) -> _Stamp:
    height, width = occupancy.shape
    if isinstance(patch, CellPatch):
        if (
            patch.x < 0
            or patch.y < 0
            or patch.x + patch.width > width
            or patch.y + patch.height > height
        ):
            raise _outside(
                occupancy,
                f"the rectangle x {patch.x}..{patch.x + patch.width - 1}, "
                f"y {patch.y}..{patch.y + patch.height - 1}",
                index,
            )
        box = (patch.y, patch.y + patch.height, patch.x, patch.x + patch.width)
        return _Stamp(box, patch.cells(occupied_threshold), None)
    if isinstance(patch, PolygonPatch):
        if len(patch.points) > max_vertices:
            raise InvalidInput(
                f"patch {index}: a polygon of {len(patch.points)} points is over the limit "
                f"of {max_vertices}: simplify it or split it",
                patch=index,
                points=len(patch.points),
                max_points=max_vertices,
            )
        uv = _to_cells(occupancy, patch.points)
        steps = np.roll(uv, -1, axis=0) - uv
        repeated = np.flatnonzero(np.all(steps == 0.0, axis=1))
        if repeated.size:
            raise InvalidInput(
                f"patch {index}: polygon point {int(repeated[0])} repeats the next one",
                patch=index,
                point=int(repeated[0]),
            )
        crossing = raster.polygon_crossing(uv[:, 0], uv[:, 1])
        if crossing >= 0:
            raise InvalidInput(
                f"patch {index}: the polygon crosses or touches itself (its edge from point "
                f"{crossing}): give a simple polygon, points in order around it",
                patch=index,
                edge=crossing,
            )
        within = _clip_rows_cols(occupancy, uv.min(axis=0), uv.max(axis=0))
        if within is None:
            raise _outside(occupancy, "the polygon", index)
        mask = raster.polygon_mask(uv[:, 0], uv[:, 1], within)
        return _Stamp(within, _VALUE_CODES[patch.value], mask)
    if isinstance(patch, CirclePatch):
        centre = _to_cells(occupancy, np.array([[patch.x, patch.y]]))[0]
        radius = patch.radius / occupancy.resolution
        disc = _clip_rows_cols(occupancy, centre - radius, centre + radius)
        if disc is None:
            raise _outside(occupancy, "the circle", index)
        mask = raster.circle_mask(
            (float(centre[0]), float(centre[1])), radius * radius * (1.0 + _RADIUS_TOLERANCE), disc
        )
        return _Stamp(disc, _VALUE_CODES[patch.value], mask)
    raise InvalidInput(f"patch {index} is not a patch", patch=index, type=type(patch).__name__)


def covered_cells(
    occupancy: OccupancyMap, patch: PolygonPatch | CirclePatch
) -> npt.NDArray[np.int64]:
    """``(N, 2)`` ``(row, col)`` of the cells ``patch`` covers on ``occupancy`` (row-major)."""
    vertices = len(patch.points) if isinstance(patch, PolygonPatch) else 0
    stamp = _stamp(occupancy, patch, 0, 65, max(DEFAULT_MAX_VERTICES, vertices))
    assert stamp.mask is not None
    rows, cols = np.nonzero(stamp.mask)
    return np.stack([rows + stamp.box[0], cols + stamp.box[2]], axis=1).astype(np.int64)


# ---------------------------------------------------------------------- applying
def _blocked_of(cells: npt.NDArray[np.int8], unknown: str) -> npt.NDArray[np.bool_]:
    blocked: npt.NDArray[np.bool_] = np.equal(cells, OCCUPIED)
    if unknown == "obstacle":
        blocked |= np.equal(cells, UNKNOWN)
    return blocked


def _bbox(mask: npt.NDArray[np.bool_], row0: int, col0: int) -> Box | None:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return (
        row0 + int(rows[0]),
        row0 + int(rows[-1]) + 1,
        col0 + int(cols[0]),
        col0 + int(cols[-1]) + 1,
    )


def _union(a: Box | None, b: Box | None) -> Box | None:
    if a is None:
        return b
    if b is None:
        return a
    return (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))


def _recount_blocks(buffers: GridBuffers, box: Box) -> None:
    """Recompute the block counts of every block meeting ``box``."""
    edge = BLOCK_COUNT_EDGE
    height, width = buffers.blocked.shape
    br0, br1 = box[0] // edge, (box[1] + edge - 1) // edge
    bc0, bc1 = box[2] // edge, (box[3] + edge - 1) // edge
    area = buffers.blocked[
        br0 * edge : min(br1 * edge, height), bc0 * edge : min(bc1 * edge, width)
    ]
    padded = np.zeros(((br1 - br0) * edge, (bc1 - bc0) * edge), np.int32)
    padded[: area.shape[0], : area.shape[1]] = area
    counts = padded.reshape(br1 - br0, edge, bc1 - bc0, edge).sum(axis=(1, 3), dtype=np.int32)
    buffers.block_counts[br0:br1, bc0:bc1] = counts


def apply_patches(
    occupancy: OccupancyMap,
    patches: Sequence[Patch],
    *,
    occupied_threshold: int = 65,
    max_vertices: int = DEFAULT_MAX_VERTICES,
    into: GridBuffers | None = None,
) -> MapChange:
    """Apply ``patches`` in order to ``occupancy``; see the module's docstring.

    Parameters
    ----------
    occupancy
        The map to change; it is not modified.
    patches
        :class:`CellPatch`, :class:`PolygonPatch` and :class:`CirclePatch` objects;
        where they overlap, the later one wins.
    occupied_threshold
        A :class:`CellPatch` value at or above it is occupied (ROS convention).
    max_vertices
        The most points a polygon may have.
    into
        Buffers holding ``occupancy``'s arrays, written in place and then owned by the
        new map (see :class:`GridBuffers`); ``None`` copies them (O(map) work).

    Raises
    ------
    InvalidInput
        A patch outside the map (the message gives the map's extent), a polygon that
        crosses itself or has too many points, a bad value. Nothing is written then.
    """
    prepared = rasterise(
        occupancy, patches, occupied_threshold=occupied_threshold, max_vertices=max_vertices
    )
    return write(prepared, into)


@dataclass(frozen=True, eq=False)
class Rasterised:
    """Patches checked against a map and turned into cells, not yet written."""

    map: OccupancyMap
    stamps: tuple[_Stamp, ...]


def rasterise(
    occupancy: OccupancyMap,
    patches: Sequence[Patch],
    *,
    occupied_threshold: int = 65,
    max_vertices: int = DEFAULT_MAX_VERTICES,
) -> Rasterised:
    """The first half of :func:`apply_patches`: every check, nothing written."""
    if not 0 <= int(occupied_threshold) <= 100:
        raise InvalidInput(
            "occupied_threshold must be in [0, 100]", occupied_threshold=occupied_threshold
        )
    stamps = tuple(
        _stamp(occupancy, patch, index, int(occupied_threshold), int(max_vertices))
        for index, patch in enumerate(patches)
    )
    return Rasterised(occupancy, stamps)


def write(prepared: Rasterised, into: GridBuffers | None = None) -> MapChange:
    """The second half of :func:`apply_patches`: write checked patches (``into``: see there)."""
    occupancy, stamps = prepared.map, prepared.stamps
    buffers = GridBuffers.copy_of(occupancy) if into is None else into
    cells = buffers.cells
    for (row0, row1, col0, col1), values, mask in stamps:
        region = cells[row0:row1, col0:col1]
        if mask is None:
            region[...] = values
        else:
            np.copyto(region, np.int8(values) if isinstance(values, int) else values, where=mask)
    written = tuple(stamp.box for stamp in stamps)
    changed_cells = 0
    changed_bbox: Box | None = None
    boxes_changed: list[Box] = []
    for index, box in enumerate(written):
        row0, row1, col0, col1 = box
        changed = cells[row0:row1, col0:col1] != occupancy.cells[row0:row1, col0:col1]
        counted = changed.copy()
        for earlier in written[:index]:  # count a cell that two patches wrote once
            r0, r1 = max(row0, earlier[0]), min(row1, earlier[1])
            c0, c1 = max(col0, earlier[2]), min(col1, earlier[3])
            if r0 < r1 and c0 < c1:
                counted[r0 - row0 : r1 - row0, c0 - col0 : c1 - col0] = False
        changed_cells += int(np.count_nonzero(counted))
        cell_box = _bbox(changed, row0, col0)
        if cell_box is not None:
            boxes_changed.append(cell_box)
            changed_bbox = _union(changed_bbox, cell_box)
    # Every array below is a function of the final cells, box by box: first all the
    # blocked cells, then what is counted or hashed from them.
    blocked_boxes: list[Box] = []
    for row0, row1, col0, col1 in boxes_changed:
        blocked = _blocked_of(cells[row0:row1, col0:col1], occupancy.unknown)
        blocked_box = _bbox(blocked != occupancy.blocked[row0:row1, col0:col1], row0, col0)
        buffers.blocked[row0:row1, col0:col1] = blocked
        if blocked_box is not None:
            blocked_boxes.append(blocked_box)
    for box in blocked_boxes:
        _recount_blocks(buffers, box)
    for box in boxes_changed:
        tile_digests(cells, *box, out=buffers.tile_digests)
    new_map = OccupancyMap.derived(
        occupancy,
        cells,
        blocked=buffers.blocked,
        block_counts=buffers.block_counts,
        tile_digests=buffers.tile_digests,
    )
    return MapChange(occupancy, new_map, changed_cells, changed_bbox, written, tuple(blocked_boxes))
