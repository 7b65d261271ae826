"""Canonical grid bytes, as the live-maps design fixes them (docs/notes: ``cpgm.encode_grid``).

PROVISIONAL: the live-maps branch adds ``cpgm.encode_grid`` / ``cpgm.decode_grid``
with exactly this format; once it is merged this module only re-exports them.
Until then the shared store and its tests use these two functions.

    b"cpgm.grid.v1\\0" + struct "<IIddddB" (H, W, resolution, origin x, y, yaw,
                          unknown: 1 obstacle, 0 free)
                       + zlib.compress(int8 cells, C order, level 6)

The map_id check is :attr:`cpgm.OccupancyMap.map_id`, never a second implementation.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np

import cpgm
from cpgm.errors import InvalidInput

__all__ = ["MAGIC", "decode_grid", "encode_grid", "encoded_bound"]

MAGIC = b"cpgm.grid.v1\x00"
_HEADER = struct.Struct("<IIddddB")
_UNKNOWN: dict[str, int] = {"obstacle": 1, "free": 0}
_UNKNOWN_NAMES: dict[int, cpgm.UnknownPolicy] = {1: "obstacle", 0: "free"}


def encode_grid(occupancy: cpgm.OccupancyMap) -> bytes:
    """The canonical bytes of ``occupancy``: the same map always gives the same bytes."""
    header = _HEADER.pack(
        occupancy.height,
        occupancy.width,
        occupancy.resolution,
        occupancy.origin.x,
        occupancy.origin.y,
        occupancy.origin.yaw,
        _UNKNOWN[occupancy.unknown],
    )
    return MAGIC + header + zlib.compress(occupancy.cells.tobytes(), 6)


def encoded_bound(max_cells: int) -> int:
    """Most bytes :func:`encode_grid` writes for a map of at most ``max_cells`` cells.

    zlib's worst case (incompressible data) adds 5 bytes per 16 KiB block and 6 more.
    """
    return len(MAGIC) + _HEADER.size + max_cells + 5 * (max_cells // 16_384 + 1) + 6


def decode_grid(blob: bytes, *, max_cells: int, map_id: str | None = None) -> cpgm.OccupancyMap:
    """The map that ``blob`` encodes; refuses anything :func:`encode_grid` did not write.

    Raises :class:`~cpgm.errors.InvalidInput` for a wrong magic, a header over
    ``max_cells`` (checked before decompressing, which is bounded to H*W + 1
    bytes), a wrong length, a cell value outside {-1, 0, 1}, and, when ``map_id``
    is given, a grid whose map_id differs.

    >>> m = cpgm.OccupancyMap.from_grid([[0, 1], [-1, 0]], resolution=0.5)
    >>> decode_grid(encode_grid(m), max_cells=4, map_id=m.map_id).map_id == m.map_id
    True
    """
    head = len(MAGIC) + _HEADER.size
    if len(blob) < head or not blob.startswith(MAGIC):
        raise InvalidInput("not a cpgm grid (wrong magic)", length=len(blob))
    height, width, resolution, x, y, yaw, unknown = _HEADER.unpack_from(blob, len(MAGIC))
    cells = height * width
    if cells > max_cells:
        raise InvalidInput(
            "stored map has more cells than CPGM_MAX_CELLS",
            cells=cells,
            max_cells=max_cells,
        )
    if unknown not in _UNKNOWN_NAMES:
        raise InvalidInput("stored map has an unknown policy code", code=unknown)
    inflate = zlib.decompressobj()
    try:
        raw = inflate.decompress(blob[head:], cells + 1)
    except zlib.error as exc:
        raise InvalidInput(f"stored map does not decompress: {exc}") from None
    if len(raw) != cells or not inflate.eof or inflate.unconsumed_tail or inflate.unused_data:
        raise InvalidInput(
            "stored map's cells do not match its header", cells=cells, decoded=len(raw)
        )
    values = np.frombuffer(raw, dtype=np.int8).reshape(height, width)
    if bool(np.any((values < -1) | (values > 1))):
        raise InvalidInput("stored map has cell values outside -1, 0, 1")
    occupancy = cpgm.OccupancyMap(values, resolution, (x, y, yaw), _UNKNOWN_NAMES[unknown])
    if map_id is not None and occupancy.map_id != map_id:
        raise InvalidInput("stored map's content does not hash to its map_id", map_id=map_id)
    return occupancy
