"""Pictures of a CPGM, or of an occupancy map, and of a path: PNG bytes or a Pillow image.

:func:`render` returns PNG bytes, :func:`render_image` the same picture as a
``PIL.Image.Image``; :func:`fit_scale` is the scale both choose by default.
Nothing here opens a window, and Pillow is imported only when a picture is made,
so ``import cpgm`` stays free of it.

A picture is checked before any of it is drawn (its map area at most
:data:`MAX_SIDE_PX` a side), then drawn a band of rows at a time: :func:`render`
compresses each band as it comes, so that it holds a few bands and the PNG, never
the whole picture (an 8192 x 8192 one, 192 MiB of RGB, takes ~35 MiB), and calls
its checkpoint (``check``, :mod:`cpgm.checkpoint`) between bands.

The map is drawn in its own frame with y up, as ROS viewers show it: the top
pixel row shows the map's last row, the bottom one row 0. A rotated origin
(``origin.yaw != 0``) is not rotated in the picture: the grid stays axis-aligned.

Colours (RGB), the same in every picture:

================  ===============================================================
what              colour
================  ===============================================================
zone safe         grey 255 (white)
zone caution      grey 192
zone danger       grey 128
zone fatal        grey 64
obstacle          (0, 0, 0) in every layer: an occupied cell
unknown           (230, 150, 190), pink, in every layer: a cell of value -1
free (occupancy)  (255, 255, 255)
probability       viridis over P in [0, 1], dark purple (68, 1, 84) at 0 to yellow
distance          viridis over [0, d_max] m, d_max the largest finite distance; ``inf``
                  (beyond the look radius) is the far end, yellow (253, 231, 37)
path              (255, 140, 0), orange, a line through the cells' centres
smoothed path     (0, 200, 255), cyan
start marker      (220, 0, 0), red, as in the paper's figures
goal marker       (0, 60, 220), blue, as in the paper's figures
================  ===============================================================

The zone greys keep the order of the paper's figures (obstacle black, then
fatal, danger and caution lighter and lighter, safe white); no grey levels are
given there, so they are evenly spaced. viridis is Stéfan van der
Walt's and Nathaniel Smith's colormap (CC0 1.0), embedded as its 256 entries
rounded to 8 bits, so that no plotting library is needed.
"""

from __future__ import annotations

import dataclasses
import math
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import (
    TYPE_CHECKING,
    Literal,
    NamedTuple,
    Protocol,
    TypeAlias,
    TypedDict,
    TypeVar,
    Unpack,
    cast,
)

import numpy as np
import numpy.typing as npt

from cpgm.checkpoint import Checkpoint, every_step
from cpgm.errors import InvalidInput
from cpgm.grid import OCCUPIED, UNKNOWN, OccupancyMap
from cpgm.model import ZONE_NAMES

if TYPE_CHECKING:
    from PIL import Image, ImageFont

    from cpgm.costmap import Cpgm

__all__ = [
    "DEFAULT_MAX_SIZE_PX",
    "LAYERS",
    "MAP_MARGIN_PX",
    "MAX_SIDE_PX",
    "RenderLayer",
    "RenderOptions",
    "fit_scale",
    "render",
    "render_image",
]

RenderLayer: TypeAlias = Literal["zone", "probability", "distance", "occupancy"]
LAYERS: tuple[RenderLayer, ...] = ("zone", "probability", "distance", "occupancy")
"""The layers :func:`render` draws; an :class:`OccupancyMap` has only ``"occupancy"``."""

RGB: TypeAlias = tuple[int, int, int]

ZONE_GREYS: tuple[int, ...] = (255, 192, 128, 64, 0)
"""Grey level of each zone, by code: safe, caution, danger, fatal, obstacle."""
OBSTACLE_RGB: RGB = (0, 0, 0)
UNKNOWN_RGB: RGB = (230, 150, 190)
FREE_RGB: RGB = (255, 255, 255)
PATH_RGB: RGB = (255, 140, 0)
SMOOTHED_RGB: RGB = (0, 200, 255)
START_RGB: RGB = (220, 0, 0)
GOAL_RGB: RGB = (0, 60, 220)
BACKGROUND_RGB: RGB = (255, 255, 255)
TEXT_RGB: RGB = (0, 0, 0)
FRAME_RGB: RGB = (96, 96, 96)

DEFAULT_MAX_SIZE_PX = 1024
"""Default bound on the longer side of the map area [px]."""
MAX_CELL_PX = 20
"""Pixels per cell that the default scale never exceeds, so small maps stay readable."""
MAX_SIDE_PX = 8192
"""Longest side of the map area [px] (a legend adds its margin)."""
MAP_MARGIN_PX = 8
"""With a legend, the map's top-left pixel is at ``(MAP_MARGIN_PX, MAP_MARGIN_PX)``."""

# viridis, 256 entries of 8-bit RGB, from its low (dark) end to its high (yellow) end.
_VIRIDIS_HEX = (
    "44015444025645045745055946075a46085c460a5d460b5e470d60470e61471063471164471365481467481668"
    "48176948186a481a6c481b6d481c6e481d6f481f70482071482173482374482475482576482677482878482979"
    "472a7a472c7a472d7b472e7c472f7d46307e46327e46337f463480453581453781453882443983443a83443b84"
    "433d84433e85423f854240864241864142874144874045884046883f47883f48893e49893e4a893e4c8a3d4d8a"
    "3d4e8a3c4f8a3c508b3b518b3b528b3a538b3a548c39558c39568c38588c38598c375a8c375b8d365c8d365d8d"
    "355e8d355f8d34608d34618d33628d33638d32648e32658e31668e31678e31688e30698e306a8e2f6b8e2f6c8e"
    "2e6d8e2e6e8e2e6f8e2d708e2d718e2c718e2c728e2c738e2b748e2b758e2a768e2a778e2a788e29798e297a8e"
    "297b8e287c8e287d8e277e8e277f8e27808e26818e26828e26828e25838e25848e25858e24868e24878e23888e"
    "23898e238a8d228b8d228c8d228d8d218e8d218f8d21908d21918c20928c20928c20938c1f948c1f958b1f968b"
    "1f978b1f988b1f998a1f9a8a1e9b8a1e9c891e9d891f9e891f9f881fa0881fa1881fa1871fa28720a38620a486"
    "21a58521a68522a78522a88423a98324aa8325ab8225ac8226ad8127ad8128ae8029af7f2ab07f2cb17e2db27d"
    "2eb37c2fb47c31b57b32b67a34b67935b77937b87838b9773aba763bbb753dbc743fbc7340bd7242be7144bf70"
    "46c06f48c16e4ac16d4cc26c4ec36b50c46a52c56954c56856c66758c7655ac8645cc8635ec96260ca6063cb5f"
    "65cb5e67cc5c69cd5b6ccd5a6ece5870cf5773d05675d05477d1537ad1517cd2507fd34e81d34d84d44b86d549"
    "89d5488bd6468ed64590d74393d74195d84098d83e9bd93c9dd93ba0da39a2da37a5db36a8db34aadc32addc30"
    "b0dd2fb2dd2db5de2bb8de29bade28bddf26c0df25c2df23c5e021c8e020cae11fcde11dd0e11cd2e21bd5e21a"
    "d8e219dae319dde318dfe318e2e418e5e419e7e419eae51aece51befe51cf1e51df4e61ef6e620f8e621fbe723"
    "fde725"
)
VIRIDIS: npt.NDArray[np.uint8] = np.frombuffer(bytes.fromhex(_VIRIDIS_HEX), np.uint8)
VIRIDIS = VIRIDIS.reshape(256, 3)
"""The viridis colormap, ``(256, 3)`` uint8 RGB."""

# One lookup table for every layer, so that a picture is a single gather:
# 0..255 viridis, then the five zone greys, obstacle, unknown, free.
_ZONE_BASE = 256
_OBSTACLE_INDEX = _ZONE_BASE + len(ZONE_GREYS)
_UNKNOWN_INDEX = _OBSTACLE_INDEX + 1
_FREE_INDEX = _UNKNOWN_INDEX + 1
_LUT: npt.NDArray[np.uint8] = np.concatenate(
    [
        VIRIDIS,
        np.repeat(np.array(ZONE_GREYS, np.uint8)[:, None], 3, axis=1),
        np.array([OBSTACLE_RGB, UNKNOWN_RGB, FREE_RGB], np.uint8),
    ]
)
_LUT.setflags(write=False)

_FONT_PX = 11
_ROW_PX = 16
_SWATCH_PX = 12
_GAP_PX = 6
_COLORBAR_PX = (14, 100)  # width, height
_MIN_LEGEND_PX = 110
_SCALE_BAR_PX = 4
_SCALE_TOLERANCE = 1e-9
_MAX_BLOCK = 1 << 62

_TITLES: dict[str, str] = {
    "zone": "zone",
    "probability": "collision probability",
    "distance": "distance to obstacle [m]",
    "occupancy": "occupancy",
}

_Scalar = TypeVar("_Scalar", bound=np.generic)
IntArray: TypeAlias = npt.NDArray[np.int64]
FloatArray: TypeAlias = npt.NDArray[np.float64]
Font: TypeAlias = "ImageFont.FreeTypeFont | ImageFont.ImageFont"


class HasCells(Protocol):
    """Anything with path waypoints in ``.cells``, such as :class:`cpgm.PlanResult`."""

    @property
    def cells(self) -> npt.ArrayLike: ...


PathInput: TypeAlias = "HasCells | npt.ArrayLike"


# ---------------------------------------------------------------------- public API
def fit_scale(shape: tuple[int, int], max_size_px: int = DEFAULT_MAX_SIZE_PX) -> float:
    """The scale [px per cell] that :func:`render` uses when none is given.

    The largest whole number of pixels per cell, up to ``MAX_CELL_PX`` (20), that
    keeps the longer side of the map within ``max_size_px``; for a map longer
    than that, ``1 / k`` with the smallest whole ``k`` that fits, each pixel then
    showing a block of ``k x k`` cells.

    Parameters
    ----------
    shape : (int, int)
        ``(H, W)`` of the map [cells].
    max_size_px : int
        Bound on the longer side of the map area [px], 1 to :data:`MAX_SIDE_PX`.

    Returns
    -------
    float
        Pixels per cell: a whole number ``>= 1`` or ``1 / k``.

    Examples
    --------
    >>> fit_scale((20, 20))
    20.0
    >>> fit_scale((300, 100))
    3.0
    >>> fit_scale((4000, 3000))
    0.25
    """
    max_size_px = _positive_int("max_size_px", max_size_px)
    if max_size_px > MAX_SIDE_PX:
        raise InvalidInput(f"max_size_px must be at most {MAX_SIDE_PX}", max_size_px=max_size_px)
    if not (
        isinstance(shape, tuple | list)
        and len(shape) == 2
        and all(_is_int(v) and v > 0 for v in shape)
    ):
        raise InvalidInput("shape must be two whole numbers > 0", shape=repr(shape))
    longest = max(int(shape[0]), int(shape[1]))
    if longest <= max_size_px:
        return float(min(MAX_CELL_PX, max_size_px // longest))
    return 1.0 / -(-longest // max_size_px)


class RenderOptions(TypedDict, total=False):
    """The keyword options of :func:`render` and :func:`render_image` (see the latter)."""

    layer: RenderLayer
    scale: float | None
    smoothed: PathInput | None
    legend: bool
    max_size_px: int
    check: Checkpoint | None


def render(
    cpgm_map: Cpgm | OccupancyMap,
    path: PathInput | None = None,
    *,
    max_bytes: int | None = None,
    **options: Unpack[RenderOptions],
) -> bytes:
    """Draw a layer of ``cpgm_map``, and a path on it, as a PNG.

    The picture is :func:`render_image`'s, encoded as an 8-bit RGB PNG; the
    parameters are the same. It is drawn and compressed in bands of rows, so
    that the memory it takes is a few bands and the compressed file, however
    large the picture; ``max_bytes`` bounds the file (:class:`InvalidInput` as
    soon as it would be larger).

    Returns
    -------
    bytes
        The PNG file.

    Examples
    --------
    >>> import cpgm
    >>> occupancy = cpgm.OccupancyMap.from_grid([[0, 0, 0], [0, 1, 0]], resolution=0.5)
    >>> cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.0))
    >>> png = cpgm.render(cpgm_map, [(0, 0), (1, 2)])
    >>> png[:8]
    b'\\x89PNG\\r\\n\\x1a\\n'
    """
    picture = _Picture.plan(cpgm_map, path, options)
    return _png(picture, max_bytes)


def render_image(
    cpgm_map: Cpgm | OccupancyMap,
    path: PathInput | None = None,
    **options: Unpack[RenderOptions],
) -> Image.Image:
    """Draw a layer of ``cpgm_map``, and a path on it, as a Pillow RGB image.

    Cell ``[r, c]`` of an ``H x W`` map at ``n`` pixels per cell fills pixel rows
    ``(H - 1 - r) * n`` to ``(H - r) * n - 1`` and columns ``c * n`` to
    ``(c + 1) * n - 1`` of the map area: y up, row 0 at the bottom. At ``1 / k``
    pixels per cell, pixel ``(i, j)`` of the map area shows the block of cells
    rows ``(Hk - 1 - i) * k`` to ``(Hk - i) * k - 1``, columns ``j * k`` to
    ``(j + 1) * k - 1`` (``Hk = ceil(H / k)``; the blocks on the top and right
    edges may be smaller). A block is drawn as its worst cell, so that thin walls
    survive: black if any cell is occupied, else the unknown colour if any cell
    is unknown, else the highest zone code, the highest probability or the
    smallest distance of its cells. The colours are in the module docstring.

    Parameters
    ----------
    cpgm_map : Cpgm or OccupancyMap
        What to draw. An :class:`~cpgm.OccupancyMap` has only the occupancy layer.
    path : PlanResult-like or array-like of shape (N, 2), optional
        A path of ``N >= 1`` integer cells ``[row, col]``, or an object whose
        ``.cells`` holds them (a :class:`~cpgm.PlanResult`). Drawn as a line
        through the cells' centres, a red disc on the first cell (start) and a
        blue one on the last (goal). When the object also has a ``smoothed``
        attribute that is not None, it is drawn as ``smoothed`` would be.


    Other Parameters
    ----------------
    layer : {"zone", "probability", "distance", "occupancy"}
        Default ``"zone"``. ``zone``: the zones' greys. ``probability``: viridis over ``P`` in
        ``[0, 1]``. ``distance``: viridis from 0 to the largest finite distance
        of the map, ``inf`` at the far (yellow) end. ``occupancy``: free white.
        In all of them occupied cells are black and unknown cells pink.
    scale : float, optional
        Pixels per cell: a whole number ``>= 1`` (each cell a square of that many
        pixels) or ``1 / k`` for a whole ``k >= 2`` up to the map's longer side
        (each pixel a ``k x k`` block of cells). Default :func:`fit_scale` of the
        map and ``max_size_px``. The map area may have at most
        :data:`MAX_SIDE_PX` pixels a side.
    smoothed : array-like of shape (M, 2), optional
        A polyline of ``M >= 1`` points ``(row, col)`` in continuous cell
        coordinates: the centre of cell ``[r, c]`` is ``(r, c)`` and the cell
        spans ``r - 0.5`` to ``r + 0.5``, so points lie in
        ``[-0.5, H - 0.5] x [-0.5, W - 0.5]``. An object whose ``.cells`` holds
        them, or a :class:`~cpgm.SmoothedPath` (its ``.points``), is accepted
        too. Drawn in cyan over the path; it overrides ``path.smoothed``.
    legend : bool
        Default true: with a legend (zone swatches, or a colour bar with its range) and a scale
        bar in metres, in a margin to the right of the map that never covers it;
        the map area's top-left pixel is then at
        ``(MAP_MARGIN_PX, MAP_MARGIN_PX)``. Without, the bare map area, for
        overlays: ``H * n`` rows by ``W * n`` columns, or ``ceil(H / k)`` by
        ``ceil(W / k)``.
    max_size_px : int
        Bound on the longer side of the map area [px] when ``scale`` is not
        given, 1 to :data:`MAX_SIDE_PX`; default :data:`DEFAULT_MAX_SIZE_PX`.
    check : callable, optional
        A checkpoint (:mod:`cpgm.checkpoint`), called between bands of the picture:
        whatever it raises stops the drawing.

    Returns
    -------
    PIL.Image.Image
        An RGB image.

    Raises
    ------
    InvalidInput
        A bad layer, scale, ``max_size_px`` or ``legend``; a path or smoothed
        point outside the map; a map area over ``MAX_SIDE_PX`` a side. All of
        them before anything is drawn.

    Examples
    --------
    >>> import cpgm
    >>> occupancy = cpgm.OccupancyMap.from_grid([[0, 0, 0], [0, 1, 0]])
    >>> cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.0))
    >>> cpgm.render_image(cpgm_map, legend=False).size  # (width, height), 20 px per cell
    (60, 40)
    >>> cpgm.render_image(cpgm_map, legend=False, scale=1).getpixel((1, 0))  # cell [1, 1]
    (0, 0, 0)
    """
    from PIL import Image  # noqa: PLC0415 - keeps Pillow out of `import cpgm`

    picture = _Picture.plan(cpgm_map, path, options)
    canvas = np.empty((picture.height, picture.width, 3), np.uint8)
    top = 0
    for band in picture.bands():
        canvas[top : top + band.pixels.shape[0]] = band.pixels
        top += band.pixels.shape[0]
    return Image.fromarray(canvas)


# ---------------------------------------------------------------------- validation
def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _positive_int(name: str, value: object) -> int:
    if not (isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 1):
        raise InvalidInput(f"{name} must be a whole number >= 1", **{name: repr(value)})
    return int(value)


def _parse_scale(scale: object) -> tuple[int, int]:
    """``(n, k)``: ``n`` pixels per cell when upscaling, ``k`` cells per pixel when not."""
    message = "scale must be a whole number of pixels per cell (>= 1) or 1 / k for a whole number k"
    if isinstance(scale, bool) or not isinstance(scale, int | float | np.integer | np.floating):
        raise InvalidInput(message, scale=repr(scale))
    value = float(scale)
    if not (math.isfinite(value) and value > 0.0):
        raise InvalidInput(message, scale=value)
    # A tolerance, so that 1 / 3 given as 0.333... means blocks of three cells.
    if value >= 1.0 - _SCALE_TOLERANCE:
        whole = round(value)
        if abs(value - whole) > _SCALE_TOLERANCE * whole:
            raise InvalidInput(message, scale=value)
        return whole, 1
    inverse = 1.0 / value
    if inverse > _MAX_BLOCK:
        return 1, _MAX_BLOCK  # more than any map's side: one pixel for the whole map
    whole = round(inverse)
    if abs(inverse - whole) > _SCALE_TOLERANCE * whole:
        raise InvalidInput(message, scale=value)
    return 1, whole


def _checked_scale(scale: object, shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """``(n, k, area height, area width)`` [px] of ``scale`` on a map of ``shape``, checked
    against the picture's bounds before anything is drawn."""
    upscale, block = _parse_scale(scale)
    height, width = shape
    # Blocks as large as the map already make one pixel of it: a larger k is the same picture.
    block = min(block, max(height, width))
    upscale = min(upscale, MAX_SIDE_PX + 1)  # any more is as much too large
    area_height = height * upscale if block == 1 else -(-height // block)
    area_width = width * upscale if block == 1 else -(-width // block)
    if max(area_height, area_width) > MAX_SIDE_PX:
        largest = fit_scale(shape, MAX_SIDE_PX)
        raise InvalidInput(
            f"the picture would be too large (more than {MAX_SIDE_PX} px a side): choose a "
            f"scale of at most {largest:g} on this map",
            scale=float(scale),  # type: ignore[arg-type]
            max_scale=largest,
            max_side_px=MAX_SIDE_PX,
        )
    return upscale, block, area_height, area_width


def _source(cpgm_map: object, layer: object) -> tuple[OccupancyMap, Cpgm | None]:
    if not isinstance(layer, str) or layer not in LAYERS:
        raise InvalidInput(
            "layer must be one of " + ", ".join(f'"{name}"' for name in LAYERS),
            layer=repr(layer),
        )
    if isinstance(cpgm_map, OccupancyMap):
        if layer != "occupancy":
            raise InvalidInput(
                'an OccupancyMap has only the "occupancy" layer; build a CPGM for the others',
                layer=layer,
            )
        return cpgm_map, None
    occupancy = getattr(cpgm_map, "map", None)
    if not isinstance(occupancy, OccupancyMap):
        raise InvalidInput(
            "cpgm_map must be a Cpgm or an OccupancyMap", type=type(cpgm_map).__name__
        )
    # Duck-typed: anything with the layers of a Cpgm and its map.
    return occupancy, cast("Cpgm", cpgm_map)


def _waypoints(value: object) -> object:
    """The waypoints of a path object: a SmoothedPath's ``points``, a PlanResult's ``cells``."""
    for name in ("points", "cells"):
        waypoints = getattr(value, name, None)
        if waypoints is not None:
            return waypoints
    return value


def _paths(
    path: object, smoothed: object, shape: tuple[int, int]
) -> tuple[IntArray | None, FloatArray | None]:
    if smoothed is None and path is not None:
        smoothed = getattr(path, "smoothed", None)
    cells = None if path is None else _path_cells(_waypoints(path), shape)
    points = None if smoothed is None else _smoothed_points(_waypoints(smoothed), shape)
    return cells, points


def _point_array(value: object, name: str, what: str) -> FloatArray:
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(f"{name} must be an (N, 2) array of {what}") from exc
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] == 0:
        raise InvalidInput(f"{name} must be an (N, 2) array of {what}", shape=list(array.shape))
    if array.dtype.kind not in "iuf":
        raise InvalidInput(f"{name} values must be numbers", dtype=str(array.dtype))
    points = array.astype(np.float64)
    if not bool(np.isfinite(points).all()):
        raise InvalidInput(f"{name} values must be finite")
    return points


def _first_outside(outside: npt.NDArray[np.bool_], points: FloatArray) -> dict[str, object]:
    index = int(np.argmax(outside))
    return {"index": index, "point": points[index].tolist()}


def _path_cells(value: object, shape: tuple[int, int]) -> IntArray:
    points = _point_array(value, "path", "[row, col] cells")
    if not bool((points == np.floor(points)).all()):
        raise InvalidInput("path cells must be whole numbers [row, col]")
    height, width = shape
    rows, cols = points[:, 0], points[:, 1]
    outside = (rows < 0) | (rows >= height) | (cols < 0) | (cols >= width)
    if bool(outside.any()):
        raise InvalidInput(
            "path cell outside the map", shape=[height, width], **_first_outside(outside, points)
        )
    return points.astype(np.int64)


def _smoothed_points(value: object, shape: tuple[int, int]) -> FloatArray:
    points = _point_array(value, "smoothed", "(row, col) points")
    height, width = shape
    rows, cols = points[:, 0], points[:, 1]
    outside = (rows < -0.5) | (rows > height - 0.5) | (cols < -0.5) | (cols > width - 0.5)
    if bool(outside.any()):
        raise InvalidInput(
            "smoothed point outside the map",
            shape=[height, width],
            **_first_outside(outside, points),
        )
    return points


# ---------------------------------------------------------------------- the layers
def _pool(values: npt.NDArray[_Scalar], block: int, reduce: np.ufunc) -> npt.NDArray[_Scalar]:
    """``reduce`` (np.maximum or np.minimum) over blocks of ``block x block`` cells.

    Blocks start at row 0 and column 0; those on the far edges may be smaller.
    About two passes over ``values``, whatever the block size.
    """
    if block == 1:
        return values
    return _pool_axis(_pool_axis(values, block, reduce, 0), block, reduce, 1)


def _pool_axis(
    values: npt.NDArray[_Scalar], block: int, reduce: np.ufunc, axis: int
) -> npt.NDArray[_Scalar]:
    """``reduce`` over runs of ``block`` entries along ``axis`` (the last run may be shorter)."""
    length = values.shape[axis]
    whole = length // block * block
    parts = []
    if whole and axis == 1 and block <= _STRIDED_BLOCK:
        # A few strided passes beat a reduction over a short last axis.
        pooled = values[:, 0:whole:block].copy()
        for offset in range(1, block):
            reduce(pooled, values[:, offset:whole:block], out=pooled)
        parts.append(pooled)
    elif whole:
        head = values[:whole] if axis == 0 else values[:, :whole]
        shape = (whole // block, block, -1) if axis == 0 else (head.shape[0], whole // block, block)
        parts.append(reduce.reduce(np.ascontiguousarray(head).reshape(shape), axis=axis + 1))
    if whole < length:
        tail = values[whole:] if axis == 0 else values[:, whole:]
        parts.append(reduce.reduce(tail, axis=axis, keepdims=True))
    pooled_values: npt.NDArray[_Scalar] = np.concatenate(parts, axis=axis)
    return pooled_values


_STRIDED_BLOCK = 16


def _colormap_index(values: npt.NDArray[np.floating]) -> npt.NDArray[np.uint16]:
    """Viridis entry of values in [0, 1] (clipped); ``inf`` is the last entry."""
    scaled = np.rint(np.clip(values, 0.0, 1.0) * 255.0)
    index: npt.NDArray[np.uint16] = scaled.astype(np.uint16)
    return index


def _largest_finite(values: npt.NDArray[np.float32], check: Checkpoint) -> float:
    largest = 0.0
    for start in range(0, values.shape[0], _BAND_ROWS):
        check()
        band = values[start : start + _BAND_ROWS]
        largest = max(largest, float(np.max(band, where=np.isfinite(band), initial=0.0)))
    # Only obstacles and far cells: any positive range draws them the same.
    return largest if largest > 0.0 else 1.0


def _layer_index(
    occupancy: OccupancyMap,
    source: Cpgm | None,
    layer: str,
    block: int,
    rows: slice,
    colorbar_max: float | None,
) -> npt.NDArray[np.uint16]:
    """Index into ``_LUT`` of each map-area pixel of the cell rows ``rows`` (row 0 first,
    ``rows.start`` a multiple of ``block``)."""
    cells = occupancy.cells[rows]
    occupied = _pool(cells, block, np.maximum) == OCCUPIED
    unknown = _pool(cells, block, np.minimum) == UNKNOWN
    base: npt.NDArray[np.uint16] | np.uint16
    if source is None or layer == "occupancy":
        base = np.uint16(_FREE_INDEX)
    elif layer == "zone":
        zone = _pool(source.zone[rows], block, np.maximum)
        base = np.minimum(zone, len(ZONE_GREYS) - 1).astype(np.uint16) + np.uint16(_ZONE_BASE)
    elif layer == "probability":
        base = _colormap_index(_pool(source.probability[rows], block, np.maximum))
    else:
        assert colorbar_max is not None
        distance = _pool(source.distance_m[rows], block, np.minimum)
        base = _colormap_index(distance / np.float32(colorbar_max))
    index = np.where(occupied, np.uint16(_OBSTACLE_INDEX), np.where(unknown, _UNKNOWN_INDEX, base))
    return index.astype(np.uint16, copy=False)


# ---------------------------------------------------------------------- the picture
_BAND_ROWS = 256
"""Cell rows of a band the layers are read in (distance's range)."""
_BAND_BYTES = 1 << 21
"""About the RGB bytes of one band of the picture."""


@dataclass(frozen=True, slots=True)
class _Picture:
    """What one picture is, checked and sized before any of it is drawn; :meth:`bands`
    draws it, top row first, a band of rows at a time."""

    occupancy: OccupancyMap
    source: Cpgm | None
    layer: str
    upscale: int
    block: int
    area_height: int
    area_width: int
    cells: IntArray | None
    smoothed: FloatArray | None
    colorbar_max: float | None
    legend: Image.Image | None
    check: Checkpoint

    @classmethod
    def plan(cls, cpgm_map: object, path: object, options: RenderOptions) -> _Picture:
        unknown = set(options) - set(RenderOptions.__annotations__)
        if unknown:
            raise InvalidInput(f"unknown render options: {', '.join(sorted(unknown))}")
        layer = options.get("layer", "zone")
        legend = options.get("legend", True)
        check = every_step(options.get("check"))
        occupancy, source = _source(cpgm_map, layer)
        if not isinstance(legend, bool):
            raise InvalidInput("legend must be True or False", legend=repr(legend))
        scale = options.get("scale")
        if scale is None:
            scale = fit_scale(occupancy.shape, options.get("max_size_px", DEFAULT_MAX_SIZE_PX))
        upscale, block, area_height, area_width = _checked_scale(scale, occupancy.shape)
        cells, smoothed = _paths(path, options.get("smoothed"), occupancy.shape)
        colorbar_max = None  # the colour bar's top, for the layers drawn in viridis
        if source is not None and layer == "probability":
            colorbar_max = 1.0
        elif source is not None and layer == "distance":
            colorbar_max = _largest_finite(source.distance_m, check)
        picture = cls(
            occupancy, source, layer, upscale, block, area_height, area_width, cells, smoothed,
            colorbar_max, None, check,
        )  # fmt: skip
        if not legend:
            return picture
        key = _legend_image(
            layer,
            colorbar_max,
            occupancy.resolution / picture.pixels_per_cell,
            area_height,
            drawn_path=cells is not None,
            drawn_smoothed=smoothed is not None,
        )
        return dataclasses.replace(picture, legend=key)

    @property
    def pixels_per_cell(self) -> float:
        return self.upscale / self.block

    @property
    def margin(self) -> int:
        return 0 if self.legend is None else MAP_MARGIN_PX

    @property
    def width(self) -> int:
        return (
            self.area_width
            if self.legend is None
            else self.area_width + 2 * MAP_MARGIN_PX + self.legend.width
        )

    @property
    def height(self) -> int:
        return self.area_height if self.legend is None else self.legend.height

    def bands(self) -> Iterator[_Band]:
        """The picture's rows, top first, a band at a time."""
        if self.legend is None:
            yield from self._area_bands()
            return
        margin, frame = MAP_MARGIN_PX, np.array(FRAME_RGB, np.uint8)
        legend = np.asarray(self.legend)
        legend_at = self.area_width + 2 * margin
        right = margin + self.area_width  # the frame's right column
        edges = (margin - 1, margin + self.area_height)  # the frame's rows, around the map

        def canvas(
            top: int, area: npt.NDArray[np.uint8] | None, rows: int
        ) -> npt.NDArray[np.uint8]:
            band = np.empty((rows, self.width, 3), np.uint8)
            if area is None:
                band[:, :legend_at] = BACKGROUND_RGB
            else:
                band[:, :margin] = BACKGROUND_RGB
                band[:, margin:right] = area
                band[:, right:legend_at] = BACKGROUND_RGB
            band[:, legend_at:] = legend[top : top + rows]
            first, last = max(top, edges[0]), min(top + rows, edges[1] + 1)
            framed = slice(first - top, max(first, last) - top)
            band[framed, margin - 1] = frame
            band[framed, right] = frame
            for edge in edges:
                if top <= edge < top + rows:
                    band[edge - top, margin - 1 : right + 1] = frame
            return band

        self.check()
        yield _Band(canvas(0, None, margin), 1)
        top = margin
        for area in self._area_bands():
            yield _Band(canvas(top, area.pixels, area.pixels.shape[0]), area.group)
            top += area.pixels.shape[0]
        step = max(1, _BAND_BYTES // (3 * self.width))
        for start in range(top, self.height, step):
            self.check()
            yield _Band(canvas(start, None, min(self.height, start + step) - start), 1)

    def _area_bands(self) -> Iterator[_Band]:
        """The map area's rows, top first: each band a whole number of cells (or blocks),
        ``n`` rows each at ``n`` pixels per cell."""
        n, k = self.upscale, self.block
        pooled_rows = -(-self.occupancy.height // k)
        per_band = max(1, _BAND_BYTES // (3 * self.area_width * n))
        per_band = min(per_band, max(1, _BAND_CELLS // (k * k * self.area_width)))
        for end in range(pooled_rows, 0, -per_band):  # y up: the last rows first
            self.check()
            start = max(0, end - per_band)
            rows = slice(start * k, min(self.occupancy.height, end * k))
            index = _layer_index(
                self.occupancy, self.source, self.layer, k, rows, self.colorbar_max
            )
            band = np.take(_LUT, index[::-1], axis=0)
            if n > 1:  # each cell an n x n square: columns first, then whole rows copied
                band = np.repeat(np.repeat(band, n, axis=1), n, axis=0)
            yield _Band(self._draw_paths(band, (pooled_rows - end) * n), n)

    def _draw_paths(self, band: npt.NDArray[np.uint8], top: int) -> npt.NDArray[np.uint8]:
        """``band`` (map-area rows from ``top``) with the parts of the paths that cross it."""
        if self.cells is None and self.smoothed is None:
            return band
        from PIL import Image, ImageDraw  # noqa: PLC0415 - keeps Pillow out of `import cpgm`

        ppc = self.pixels_per_cell
        size = (self.area_width, self.area_height)
        pad = max(_line_width(ppc), _marker_radius(ppc)) + 2
        rows = (top - pad, top + band.shape[0] + pad)
        lines = []
        if self.cells is not None:
            lines.append((_pixels(self.cells.astype(np.float64), ppc, size), PATH_RGB))
        if self.smoothed is not None:
            lines.append((_pixels(self.smoothed, ppc, size), SMOOTHED_RGB))
        runs = [(run, colour) for xy, colour in lines for run in _runs_within(xy, rows)]
        ends = []
        if self.cells is not None:
            ends = _pixels(self.cells[[0, -1]].astype(np.float64), ppc, size)
        if not runs and not any(rows[0] <= y < rows[1] for _, y in ends):
            return band
        # Drawn on the band alone, shifted: every shape's pixels are those it has on the
        # whole picture (whole-pixel coordinates), and a shape outside the band is clipped.
        picture = Image.fromarray(band)
        draw = ImageDraw.Draw(picture)
        for run, colour in runs:
            shifted = [(x, y - top) for x, y in run]
            draw.line(shifted, fill=colour, width=_line_width(ppc), joint="curve")
        radius = _marker_radius(ppc)
        # The goal last: a path from a cell to itself shows its goal.
        for (x, y), colour in zip(ends, (START_RGB, GOAL_RGB)[: len(ends)], strict=True):
            box = (x - radius, y - top - radius, x + radius, y - top + radius)
            draw.ellipse(box, fill=colour)
        return np.asarray(picture)


_BAND_CELLS = 1 << 22
"""At most about this many cells are read for one band of the picture."""


class _Band(NamedTuple):
    """Rows of a picture: ``pixels`` ``(rows, width, 3)``, in groups of ``group`` rows that
    repeat their group's first row but where a path is drawn (an upscaled cell's rows)."""

    pixels: npt.NDArray[np.uint8]
    group: int


def _runs_within(
    xy: list[tuple[int, int]], rows: tuple[int, int]
) -> Iterator[list[tuple[int, int]]]:
    """The runs of consecutive segments of the polyline ``xy`` whose rows meet ``rows``.

    A vertex at the end of a run belongs to a segment outside ``rows``, so the joint
    drawn there (no wider than the pad around ``rows``) cannot reach them either.
    """
    if len(xy) < 2:
        return
    y = np.array([p[1] for p in xy])
    low, high = np.minimum(y[:-1], y[1:]), np.maximum(y[:-1], y[1:])
    meets = (high >= rows[0]) & (low < rows[1])
    if not meets.any():
        return
    flags = np.concatenate([[False], meets, [False]]).astype(np.int8)
    starts = np.flatnonzero(np.diff(flags) == 1)
    stops = np.flatnonzero(np.diff(flags) == -1)
    for start, stop in zip(starts.tolist(), stops.tolist(), strict=True):
        yield xy[start : stop + 1]


# ---------------------------------------------------------------------- the PNG
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IDAT_BYTES = 1 << 16


def _png(picture: _Picture, max_bytes: int | None) -> bytes:
    """``picture`` as an 8-bit RGB PNG, compressed a band at a time (zlib level 1; every
    row filtered by its left neighbour, "Sub", which turns flat areas into zeros)."""
    if max_bytes is not None and not (_is_int(max_bytes) and max_bytes > 0):
        raise InvalidInput("max_bytes must be a whole number > 0", max_bytes=repr(max_bytes))
    header = struct.pack(">IIBBBBB", picture.width, picture.height, 8, 2, 0, 0, 0)
    chunks = [_PNG_SIGNATURE, _chunk(b"IHDR", header)]
    size = sum(map(len, chunks))
    compressor = zlib.compressobj(1)
    pending: list[bytes] = []
    pending_bytes = 0

    def flush(data: bytes) -> None:
        nonlocal size
        chunks.append(_chunk(b"IDAT", data))
        size += len(data) + 12
        if max_bytes is not None and size > max_bytes:
            raise InvalidInput(
                f"the PNG would be over the limit of {max_bytes} bytes: choose a smaller "
                "scale, or a map area with fewer pixels",
                max_bytes=max_bytes,
            )

    for band in picture.bands():
        pending.append(compressor.compress(_filtered(band).data))
        pending_bytes += len(pending[-1])
        if pending_bytes >= _IDAT_BYTES:
            flush(b"".join(pending))
            pending, pending_bytes = [], 0
    pending.append(compressor.flush())
    flush(b"".join(pending))
    chunks.append(_chunk(b"IEND", b""))
    return b"".join(chunks)


def _filtered(band: _Band) -> npt.NDArray[np.uint8]:
    """The PNG rows of ``band``: each its filter type, then its bytes filtered.

    The first row of a group is "Sub" (each byte less the pixel's left neighbour's,
    zero in flat areas); the others "Up" (less the row above: zero but for a path).
    """
    rows = band.pixels.reshape(band.pixels.shape[0], -1)
    filtered = np.empty((rows.shape[0], rows.shape[1] + 1), np.uint8)
    filtered[:, 0] = 1
    filtered[:, 1:4] = rows[:, :3]
    np.subtract(rows[:, 3:], rows[:, :-3], out=filtered[:, 4:])
    if band.group > 1:
        groups = rows.reshape(-1, band.group, rows.shape[1])
        up = filtered.reshape(-1, band.group, filtered.shape[1])[:, 1:]
        up[..., 0] = 2
        np.subtract(groups[:, 1:], groups[:, :-1], out=up[..., 1:])
    return filtered


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


# ---------------------------------------------------------------------- the path
def _pixels(
    points: FloatArray, pixels_per_cell: float, image_size: tuple[int, int]
) -> list[tuple[int, int]]:
    """Pillow ``(x, y)`` of the pixels holding continuous cell points ``(row, col)``."""
    image_width, image_height = image_size
    x = np.floor((points[:, 1] + 0.5) * pixels_per_cell)
    y = np.floor(image_height - (points[:, 0] + 0.5) * pixels_per_cell)
    # A point on the map's top or right edge would land just outside it.
    x = np.clip(x, 0, image_width - 1)
    y = np.clip(y, 0, image_height - 1)
    return [(int(a), int(b)) for a, b in zip(x.tolist(), y.tolist(), strict=True)]


def _line_width(pixels_per_cell: float) -> int:
    return max(2, round(pixels_per_cell / 5))


def _marker_radius(pixels_per_cell: float) -> int:
    return max(4, round(pixels_per_cell * 0.4))


# ---------------------------------------------------------------------- the legend
def _font() -> Font:
    from PIL import ImageFont  # noqa: PLC0415 - keeps Pillow out of `import cpgm`

    try:
        return ImageFont.load_default(size=_FONT_PX)
    except TypeError:  # Pillow 10.0: only the fixed-size bitmap font
        return ImageFont.load_default()


def _round_length(metres_per_px: float, max_px: int) -> tuple[float, int]:
    """The longest length ``{1, 2, 5} x 10^e`` [m] that fits in ``max_px``, and its pixels."""
    longest = metres_per_px * max_px
    exponent = math.floor(math.log10(longest))
    for mantissa in (5, 2, 1):
        length = mantissa * 10.0**exponent
        # The tolerance keeps an exact fit (longest = 2 m) from rounding below 2.
        if length <= longest * (1.0 + _SCALE_TOLERANCE):
            return length, min(max_px, round(length / metres_per_px))
    length = 5 * 10.0 ** (exponent - 1)  # log10 rounded up past a power of ten
    return length, min(max_px, round(length / metres_per_px))


def _length_label(metres: float) -> str:
    if metres >= 1000.0:
        return f"{metres / 1000.0:g} km"
    if metres < 0.01:
        return f"{metres * 1000.0:g} mm"
    return f"{metres:g} m"


def _legend_rows(layer: str, drawn_path: bool, drawn_smoothed: bool) -> list[tuple[str, RGB, str]]:
    """``(kind, colour, label)`` of the swatch rows, kind "box", "line" or "disc"."""
    rows: list[tuple[str, RGB, str]] = []
    if layer == "zone":
        rows += [("box", (g, g, g), name) for g, name in zip(ZONE_GREYS, ZONE_NAMES, strict=True)]
    elif layer == "occupancy":
        rows += [("box", FREE_RGB, "free"), ("box", OBSTACLE_RGB, "occupied")]
    else:
        rows.append(("box", OBSTACLE_RGB, "obstacle"))
    rows.append(("box", UNKNOWN_RGB, "unknown"))
    if drawn_path:
        rows += [("line", PATH_RGB, "path")]
    if drawn_smoothed:
        rows += [("line", SMOOTHED_RGB, "smoothed")]
    if drawn_path:
        rows += [("disc", START_RGB, "start"), ("disc", GOAL_RGB, "goal")]
    return rows


def _colorbar_labels(layer: str, top: float) -> tuple[str, str, str]:
    if layer == "probability":
        return "1", "0.5", "0"
    return f"{top:.3g} to inf", f"{top / 2:.3g}", "0"


def _legend_image(
    layer: str,
    colorbar_max: float | None,
    metres_per_px: float,
    area_height: int,
    *,
    drawn_path: bool,
    drawn_smoothed: bool,
) -> Image.Image:
    """The picture's right-hand part: the legend, in a margin right of the map's frame,
    as tall as the whole picture (the map area's height and the legend's, and margins)."""
    from PIL import Image, ImageDraw  # noqa: PLC0415 - keeps Pillow out of `import cpgm`

    font = _font()
    title = _TITLES[layer]
    rows = _legend_rows(layer, drawn_path, drawn_smoothed)
    labels = _colorbar_labels(layer, colorbar_max) if colorbar_max is not None else None
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))

    def text_width(text: str) -> int:
        left, _, right, _ = measure.textbbox((0, 0), text, font=font)
        return math.ceil(right - left)

    texts = [label for _, _, label in rows] + list(labels or ())
    width = max(
        _MIN_LEGEND_PX,
        text_width(title),
        _SWATCH_PX + _GAP_PX + max(text_width(t) for t in texts),
    )
    colorbar_height = 0 if labels is None else _COLORBAR_PX[1] + _ROW_PX
    height = _ROW_PX * (len(rows) + 1) + colorbar_height + _GAP_PX + _SCALE_BAR_PX + 2 * _ROW_PX

    margin = MAP_MARGIN_PX
    # The frame round the map (one pixel outside it) is drawn with the map: _Picture.bands.
    canvas = Image.new(
        "RGB", (width + margin, max(area_height, height) + 2 * margin), BACKGROUND_RGB
    )
    draw = ImageDraw.Draw(canvas)
    x = 0
    y = margin
    draw.text((x, y), title, fill=TEXT_RGB, font=font)
    y += _ROW_PX
    if labels is not None:
        bar_width, bar_height = _COLORBAR_PX
        ramp = np.rint(np.linspace(255.0, 0.0, bar_height)).astype(np.intp)
        bar = np.repeat(VIRIDIS[ramp][:, None, :], bar_width, axis=1)
        top = y + _ROW_PX // 2
        canvas.paste(Image.fromarray(bar), (x, top))
        label_x = x + bar_width + _GAP_PX
        for label, at in zip(labels, (0, bar_height // 2, bar_height - 1), strict=True):
            draw.text((label_x, top + at), label, fill=TEXT_RGB, font=font, anchor="lm")
        y += colorbar_height
    half = _SWATCH_PX // 2
    for kind, colour, label in rows:
        middle = y + _ROW_PX // 2
        if kind == "box":
            draw.rectangle(
                (x, middle - half, x + _SWATCH_PX - 1, middle + half - 1),
                fill=colour,
                outline=FRAME_RGB,
            )
        elif kind == "line":
            draw.line((x, middle, x + _SWATCH_PX - 1, middle), fill=colour, width=3)
        else:
            draw.ellipse(
                (x + 1, middle - half + 1, x + _SWATCH_PX - 2, middle + half - 2), fill=colour
            )
        draw.text((x + _SWATCH_PX + _GAP_PX, middle), label, fill=TEXT_RGB, font=font, anchor="lm")
        y += _ROW_PX
    y += _GAP_PX
    length, length_px = _round_length(metres_per_px, width)
    draw.rectangle((x, y, x + length_px - 1, y + _SCALE_BAR_PX - 1), fill=TEXT_RGB)
    draw.text((x, y + _SCALE_BAR_PX + 2), _length_label(length), fill=TEXT_RGB, font=font)
    return canvas
