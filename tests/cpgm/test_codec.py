"""cpgm.codec: canonical grid bytes, and everything a stored value can be refused for."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from cpgm import InvalidInput, OccupancyMap, decode_grid, encode_grid

MAGIC = b"cpgm.grid.v1\x00"


def sample() -> OccupancyMap:
    cells = np.random.default_rng(2).integers(-1, 2, size=(7, 9)).astype(np.int8)
    return OccupancyMap(cells, 0.05, (1.5, -2.0, 0.25), "free")


def test_the_bytes_are_the_documented_header_and_zlib_cells() -> None:
    m = sample()
    header = struct.pack("<IIddddB", 7, 9, 0.05, 1.5, -2.0, 0.25, 0)
    assert encode_grid(m) == MAGIC + header + zlib.compress(m.cells.tobytes(), 1)
    back = decode_grid(encode_grid(m), max_cells=63, map_id=m.map_id)
    assert back.map_id == m.map_id
    assert (back.origin, back.unknown, back.resolution) == (m.origin, "free", 0.05)


def test_equal_maps_give_equal_bytes() -> None:
    m = sample()
    again = OccupancyMap.from_ros(
        np.where(m.cells == 1, 100, m.cells), 9, 7, 0.05, (1.5, -2.0, 0.25), unknown="free"
    )
    assert encode_grid(again) == encode_grid(m)


@pytest.mark.parametrize(
    ("mangle", "says"),
    [
        (lambda b: b"xpgm" + b[4:], "not a cpgm grid"),
        (lambda b: b[:20], "not a cpgm grid"),
        (lambda b: b[:-3], "bytes of cells|decompress"),
        (lambda b: b[:54] + zlib.compress(bytes(62)), "holds 62 bytes"),
        (lambda b: b[:54] + zlib.compress(bytes(64)), "more than its 7 x 9 cells"),
        (lambda b: b[:54] + zlib.compress(bytes([5]) * 63), "must be -1, 0 or 1"),
        (lambda b: b[:53] + b"\x07" + b[54:], "unknown policy byte"),
        (lambda b: b[:13] + struct.pack("<I", 10**6) + b[17:], "over the limit of 63 cells"),
    ],
)
def test_a_bad_stored_value_is_refused(mangle: object, says: str) -> None:
    blob = mangle(encode_grid(sample()))  # type: ignore[operator]
    with pytest.raises(InvalidInput, match=says):
        decode_grid(blob, max_cells=63)


def test_a_foreign_map_is_refused_by_its_id() -> None:
    m = sample()
    other = OccupancyMap(np.zeros((7, 9), np.int8), 0.05)
    with pytest.raises(InvalidInput, match="corrupted or foreign"):
        decode_grid(encode_grid(other), max_cells=63, map_id=m.map_id)
