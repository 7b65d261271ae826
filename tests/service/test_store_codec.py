"""The canonical grid bytes the shared store keeps (provisional until cpgm.encode_grid)."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

import cpgm
from service.store_codec import MAGIC, decode_grid, encode_grid, encoded_bound


def test_round_trip_keeps_every_field() -> None:
    cells = np.array([[0, 1, -1], [1, 0, 0]], dtype=np.int8)
    occupancy = cpgm.OccupancyMap(cells, 0.25, (1.0, -2.0, 0.5), "free")
    decoded = decode_grid(encode_grid(occupancy), max_cells=6, map_id=occupancy.map_id)
    np.testing.assert_array_equal(decoded.cells, cells)
    assert decoded.resolution == 0.25
    assert (decoded.origin.x, decoded.origin.y, decoded.origin.yaw) == (1.0, -2.0, 0.5)
    assert decoded.unknown == "free"


def test_bound_holds_for_incompressible_cells() -> None:
    rng = np.random.default_rng(0)
    cells = rng.choice(np.array([-1, 0, 1], dtype=np.int8), size=(300, 700))
    blob = encode_grid(cpgm.OccupancyMap(cells))
    assert len(blob) <= encoded_bound(cells.size)


def _blob(cells: bytes, height: int, width: int) -> bytes:
    good = encode_grid(cpgm.OccupancyMap(np.zeros((height, width), np.int8)))
    return good[: len(MAGIC) + 41] + zlib.compress(cells)


@pytest.mark.parametrize(
    ("blob", "message"),
    [
        (b"PNG....", "wrong magic"),
        (_blob(b"\x00" * 5, 2, 3), "do not match its header"),
        (_blob(b"\x00" * 7, 2, 3), "do not match its header"),
        (_blob(b"\x00\x00\x02\x00\x00\x00", 2, 3), "outside -1, 0, 1"),
        (_blob(b"", 2, 3)[:-3] + b"xyz", "does not decompress"),
    ],
)
def test_malformed_bytes_are_refused(blob: bytes, message: str) -> None:
    with pytest.raises(cpgm.InvalidInput, match=message):
        decode_grid(blob, max_cells=100)


def test_cells_over_the_limit_are_refused_before_decompressing() -> None:
    blob = encode_grid(cpgm.OccupancyMap(np.zeros((100, 100), np.int8)))
    with pytest.raises(cpgm.InvalidInput, match="more cells than CPGM_MAX_CELLS"):
        decode_grid(blob, max_cells=9_999)


def test_another_map_id_is_refused() -> None:
    a = cpgm.OccupancyMap(np.zeros((2, 2), np.int8))
    b = cpgm.OccupancyMap(np.ones((2, 2), np.int8))
    with pytest.raises(cpgm.InvalidInput, match="does not hash to its map_id"):
        decode_grid(encode_grid(a), max_cells=4, map_id=b.map_id)
