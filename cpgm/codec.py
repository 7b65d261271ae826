"""Canonical bytes of an occupancy map, for storing it (files, a shared store) by ``map_id``.

The encoding is ``b"cpgm.grid.v1\\0"``, the 41-byte header that ``map_id`` hashes
(little-endian uint32 H, W, float64 resolution, origin x, y, yaw, one byte for
the unknown policy), then the int8 cells in C order compressed with zlib (level
1: big maps are compressed on every upload and snapshot, and level 6 costs 4 to 7
times as long for half the size). The same map always gives the same bytes.

>>> import cpgm
>>> m = cpgm.OccupancyMap.from_grid([[0, 1], [-1, 0]], 0.05)
>>> decode_grid(encode_grid(m), max_cells=4, map_id=m.map_id).cells.tolist()
[[0, 1], [-1, 0]]
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

from cpgm.errors import InvalidInput
from cpgm.grid import OccupancyMap

__all__ = ["decode_grid", "encode_grid"]

_MAGIC = b"cpgm.grid.v1\x00"
_HEADER = struct.Struct("<IIddddB")
_UNKNOWN = {1: "obstacle", 0: "free"}


def encode_grid(occupancy: OccupancyMap, level: int = 1) -> bytes:
    """The canonical bytes of ``occupancy`` (see the module's docstring)."""
    return _MAGIC + occupancy.header + zlib.compress(occupancy.cells.tobytes(), level)


def decode_grid(blob: bytes, *, max_cells: int, map_id: str | None = None) -> OccupancyMap:
    """The map ``blob`` encodes; refused with :class:`~cpgm.errors.InvalidInput` when it is
    not one, holds more than ``max_cells`` cells (checked before decompressing) or, with
    ``map_id``, is another map than that one."""
    start = len(_MAGIC) + _HEADER.size
    if not blob.startswith(_MAGIC) or len(blob) < start:
        raise InvalidInput("not a cpgm grid: its first bytes are not cpgm.grid.v1")
    height, width, resolution, x, y, yaw, unknown = _HEADER.unpack_from(blob, len(_MAGIC))
    if unknown not in _UNKNOWN:
        raise InvalidInput("a cpgm grid's unknown policy byte must be 0 or 1", unknown=unknown)
    cells = height * width
    if cells == 0 or cells > max_cells:
        raise InvalidInput(
            f"a stored grid of {height} x {width} cells is over the limit of {max_cells} cells",
            cells=cells,
            max_cells=max_cells,
        )
    inflater = zlib.decompressobj()
    try:
        raw = inflater.decompress(blob[start:], cells + 1)
    except zlib.error as exc:
        raise InvalidInput(f"a stored grid's cells do not decompress: {exc}") from None
    if len(raw) > cells or inflater.unconsumed_tail:
        raise InvalidInput(f"a stored grid holds more than its {height} x {width} cells")
    if len(raw) < cells or not inflater.eof:
        raise InvalidInput(
            f"a stored grid holds {len(raw)} bytes of cells, not {height} x {width}", cells=cells
        )
    values = np.frombuffer(raw, np.int8).reshape(height, width)
    if bool(np.any((values < -1) | (values > 1))):
        raise InvalidInput("a stored grid's cells must be -1, 0 or 1")
    occupancy = OccupancyMap(values, resolution, (x, y, yaw), _UNKNOWN[unknown])  # type: ignore[arg-type]
    if map_id is not None and occupancy.map_id != map_id:
        raise InvalidInput(
            f"the stored grid is map {occupancy.map_id}, not {map_id}: corrupted or foreign",
            map_id=map_id,
            found=occupancy.map_id,
        )
    return occupancy
