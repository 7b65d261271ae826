"""cpgm.grid: occupancy values, the canonical map_id and world/cell coordinates (method.md 2)."""

from __future__ import annotations

import hashlib
import math
import struct

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpgm import InvalidInput, OccupancyMap, Pose2D
from tests.cpgm.reference import cell_centre

GRID = [[0, 0, 1], [-1, 0, 0]]
# The same map as ROS OccupancyGrid data, with threshold 65: 0..64 free, 65..100 occupied.
ROS_DATA = [0, 64, 65, -1, 30, 0]
ROS_DATA_FOR_GRID = [0, 0, 100, -1, 0, 0]


# ---------------------------------------------------------------------- from_grid
def test_from_grid_keeps_cells_row_major_and_counts_them() -> None:
    m = OccupancyMap.from_grid(GRID, resolution=0.05)
    assert m.shape == (2, 3)
    assert (m.height, m.width) == (2, 3)
    assert m.cells.dtype == np.int8
    assert m.cells.tolist() == GRID
    assert m.resolution == 0.05
    assert m.origin == Pose2D(0.0, 0.0, 0.0)
    assert m.unknown == "obstacle"
    assert m.counts() == {"free": 4, "occupied": 1, "unknown": 1}
    assert m.nbytes == 2 * 6


def test_unknown_policy_decides_whether_unknown_cells_block() -> None:
    as_obstacle = OccupancyMap.from_grid(GRID, unknown="obstacle")
    as_free = OccupancyMap.from_grid(GRID, unknown="free")
    assert as_obstacle.blocked.tolist() == [[False, False, True], [True, False, False]]
    assert as_free.blocked.tolist() == [[False, False, True], [False, False, False]]
    # Unknown stays a third state in the cells whatever the policy.
    assert as_free.cells.tolist() == GRID


def test_cells_are_a_read_only_copy() -> None:
    grid = np.array(GRID, np.int8)
    m = OccupancyMap.from_grid(grid)
    grid[0, 0] = 1
    assert m.cells[0, 0] == 0
    with pytest.raises(ValueError, match="read-only"):
        m.cells[0, 0] = 1
    with pytest.raises(ValueError, match="read-only"):
        m.blocked[0, 0] = True


@pytest.mark.parametrize(
    "grid",
    [
        np.array(GRID, np.int8),
        np.array(GRID, np.int64),
        np.array(GRID, np.float64),
        [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]],
    ],
    ids=["int8", "int64", "float64", "float lists"],
)
def test_from_grid_accepts_any_numeric_spelling_of_the_values(grid: npt.ArrayLike) -> None:
    assert OccupancyMap.from_grid(grid).map_id == OccupancyMap.from_grid(GRID).map_id


# ------------------------------------------------------------------------ from_ros
def test_from_ros_applies_the_occupied_threshold() -> None:
    m = OccupancyMap.from_ros(ROS_DATA, width=3, height=2, resolution=0.05)
    assert m.cells.tolist() == [[0, 0, 1], [-1, 0, 0]]
    strict = OccupancyMap.from_ros(ROS_DATA, 3, 2, 0.05, occupied_threshold=30)
    assert strict.cells.tolist() == [[0, 1, 1], [-1, 1, 0]]
    everything = OccupancyMap.from_ros(ROS_DATA, 3, 2, 0.05, occupied_threshold=0)
    assert everything.cells.tolist() == [[1, 1, 1], [-1, 1, 1]]


def test_from_ros_accepts_a_list_an_array_and_raw_bytes() -> None:
    expected = OccupancyMap.from_ros(ROS_DATA, 3, 2, 0.05).map_id
    raw = bytes(v & 0xFF for v in ROS_DATA)  # int8 two's complement: -1 is 0xFF
    assert raw[3] == 0xFF
    spellings: list[object] = [
        ROS_DATA,
        tuple(ROS_DATA),
        np.array(ROS_DATA, np.int8),
        np.array(ROS_DATA, np.int32),
        np.array(ROS_DATA, np.int8).reshape(2, 3),
        raw,
        bytearray(raw),
        memoryview(raw),
    ]
    for data in spellings:
        m = OccupancyMap.from_ros(data, 3, 2, 0.05)  # type: ignore[arg-type]
        assert m.cells.tolist() == [[0, 0, 1], [-1, 0, 0]], type(data)
        assert m.map_id == expected, type(data)


def test_from_grid_and_from_ros_give_the_same_map_the_same_id() -> None:
    for unknown in ("obstacle", "free"):
        for origin in ((0.0, 0.0, 0.0), (-3.5, 2.25, 0.7)):
            a = OccupancyMap.from_grid(GRID, 0.05, origin, unknown)
            b = OccupancyMap.from_ros(ROS_DATA, 3, 2, 0.05, origin, unknown=unknown)
            c = OccupancyMap.from_ros(ROS_DATA_FOR_GRID, 3, 2, 0.05, origin, unknown=unknown)
            assert a.map_id == b.map_id == c.map_id


@pytest.mark.parametrize("value", [101, 127, -2, -128])
def test_from_ros_rejects_values_outside_minus_one_to_100(value: int) -> None:
    with pytest.raises(InvalidInput) as error:
        OccupancyMap.from_ros([0, value], 2, 1, 1.0)
    assert error.value.details["value"] == value
    assert error.value.details["index"] == 1
    with pytest.raises(InvalidInput):
        OccupancyMap.from_ros(bytes([0, value & 0xFF]), 2, 1, 1.0)


# -------------------------------------------------------------------------- map_id
def documented_map_id(
    cells: list[list[int]] | npt.NDArray[np.int8],
    resolution: float,
    origin: tuple[float, float, float],
    unknown: str,
    tile: int = 128,
) -> str:
    """The encoding written in OccupancyMap.map_id's docstring, rebuilt here."""
    array = np.array(cells, np.int8)
    header = struct.pack(
        "<IIddddB", *array.shape, resolution, *origin, 1 if unknown == "obstacle" else 0
    )
    digests = b"".join(
        hashlib.sha256(array[r : r + tile, c : c + tile].tobytes()).digest()
        for r in range(0, array.shape[0], tile)
        for c in range(0, array.shape[1], tile)
    )
    return hashlib.sha256(
        b"cpgm.map.v2\x00" + header + struct.pack("<I", tile) + digests
    ).hexdigest()


def test_map_id_is_the_sha256_of_the_documented_encoding() -> None:
    m = OccupancyMap.from_grid(GRID, 0.05, (1.0, -2.0, 0.5), "free")
    assert m.map_id == documented_map_id(GRID, 0.05, (1.0, -2.0, 0.5), "free")
    assert len(m.map_id) == 64
    assert int(m.map_id, 16) >= 0


def test_map_id_hashes_tiles_of_128_cells_edge_tiles_smaller() -> None:
    # 300 x 260 cells: 3 x 3 tiles, the last row and column of tiles cut short.
    cells = np.random.default_rng(3).integers(-1, 2, size=(300, 260)).astype(np.int8)
    m = OccupancyMap(cells, 0.05)
    assert m.tile_digests.shape == (3, 3, 32)
    assert m.map_id == documented_map_id(cells, 0.05, (0.0, 0.0, 0.0), "obstacle")
    # One cell in the last tile changes that tile's digest only.
    changed = cells.copy()
    changed[299, 259] = 1 - changed[299, 259] if changed[299, 259] != -1 else 0
    other = OccupancyMap(changed, 0.05)
    differs = np.any(other.tile_digests != m.tile_digests, axis=2)
    assert differs.tolist() == [[False] * 3, [False] * 3, [False, False, True]]
    assert other.map_id != m.map_id


def test_map_id_changes_with_everything_that_defines_the_map() -> None:
    base = OccupancyMap.from_grid(GRID, 0.05, (0.0, 0.0, 0.0), "obstacle")
    changed_cell = [row[:] for row in GRID]
    changed_cell[1][2] = 1
    variants = {
        "resolution": OccupancyMap.from_grid(GRID, 0.1),
        "origin x": OccupancyMap.from_grid(GRID, 0.05, (0.05, 0.0, 0.0)),
        "origin y": OccupancyMap.from_grid(GRID, 0.05, (0.0, 0.05, 0.0)),
        "origin yaw": OccupancyMap.from_grid(GRID, 0.05, (0.0, 0.0, 0.1)),
        "a cell": OccupancyMap.from_grid(changed_cell, 0.05),
        "unknown policy": OccupancyMap.from_grid(GRID, 0.05, unknown="free"),
        "shape": OccupancyMap.from_grid(np.array(GRID).T, 0.05),
    }
    ids = {name: m.map_id for name, m in variants.items()}
    assert base.map_id not in ids.values()
    assert len(set(ids.values())) == len(ids)
    # An unknown cell differs from both a free and an occupied one.
    unknown_as_free = [[0, 0, 1], [0, 0, 0]]
    unknown_as_occupied = [[0, 0, 1], [1, 0, 0]]
    for cells in (unknown_as_free, unknown_as_occupied):
        for policy in ("obstacle", "free"):
            other = OccupancyMap.from_grid(cells, 0.05, unknown=policy)
            assert other.map_id != base.map_id


def test_map_id_does_not_depend_on_how_the_origin_is_spelled() -> None:
    ids = {
        OccupancyMap.from_grid(GRID, 0.05, origin).map_id  # type: ignore[arg-type]
        for origin in [(0.0, 0.0), (0.0, 0.0, 0.0), (-0.0, -0.0, -0.0), [0, 0, 0], Pose2D()]
    }
    assert len(ids) == 1


# -------------------------------------------------------------------- coordinates
def test_spec_example_goal_point_lies_in_cell_1_2() -> None:
    m = OccupancyMap.from_grid([[0, 0, 1], [0, 0, 0]], resolution=0.05)
    assert m.world_to_cell(0.125, 0.075) == (1, 2)
    assert m.cell_center(1, 2) == pytest.approx((0.125, 0.075), abs=1e-12)
    assert m.cell_center(0, 0) == pytest.approx((0.025, 0.025), abs=1e-12)


def test_cell_centres_follow_spec_section_2_without_yaw() -> None:
    m = OccupancyMap.from_grid(np.zeros((3, 4), np.int8), 0.5, (-1.0, 2.0))
    for row in range(3):
        for col in range(4):
            x, y = m.cell_center(row, col)
            assert x == pytest.approx(-1.0 + (col + 0.5) * 0.5, abs=1e-12)
            assert y == pytest.approx(2.0 + (row + 0.5) * 0.5, abs=1e-12)
    # Row 0 is at origin.y: the row index grows with y.
    assert m.world_to_cell(-0.99, 2.01) == (0, 0)
    assert m.world_to_cell(0.99, 3.49) == (2, 3)


def test_world_points_on_a_cell_edge_belong_to_the_upper_cell() -> None:
    m = OccupancyMap.from_grid(np.zeros((4, 6), np.int8), resolution=0.05)
    # floor((x - origin.x) / resolution), with 0.15 / 0.05 = 2.9999999999999996.
    assert m.world_to_cell(0.15, 0.0) == (0, 3)
    assert m.world_to_cell(0.0, 0.15) == (3, 0)
    assert m.world_to_cell(0.1, 0.05) == (1, 2)
    assert m.world_to_cell(0.149, 0.0499) == (0, 2)


def test_points_outside_the_grid_give_cells_outside_it() -> None:
    m = OccupancyMap.from_grid(np.zeros((2, 3), np.int8), resolution=1.0, origin=(1.0, 1.0))
    assert m.world_to_cell(0.5, 1.5) == (0, -1)
    assert m.world_to_cell(1.5, 0.999) == (-1, 0)
    assert m.world_to_cell(4.0, 1.5) == (0, 3)
    assert not m.contains(0, -1)
    assert not m.contains(-1, 0)
    assert not m.contains(0, 3)
    assert not m.contains(2, 0)
    assert m.contains(1, 2)


def test_rotated_origin_by_hand() -> None:
    # yaw = 90 degrees: the map's x axis points along world +y, its y axis along -x.
    m = OccupancyMap.from_grid(np.zeros((2, 3), np.int8), 0.5, (1.0, 2.0, math.pi / 2))
    assert m.cell_center(0, 0) == pytest.approx((0.75, 2.25), abs=1e-12)
    assert m.cell_center(1, 2) == pytest.approx((0.25, 3.25), abs=1e-12)
    assert m.world_to_cell(0.25, 3.25) == (1, 2)
    assert m.world_to_cell(0.9, 2.1) == (0, 0)
    # A point "before" the origin along the map's x axis is at col -1.
    assert m.world_to_cell(0.9, 1.9) == (0, -1)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi, 3 * math.pi / 2])
def test_cell_centre_round_trip_with_yaw(yaw: float) -> None:
    m = OccupancyMap.from_grid(np.zeros((5, 7), np.int8), 0.1, (0.4, -1.3, yaw))
    cells = np.array([(r, c) for r in range(5) for c in range(7)])
    poses = m.cells_to_world(cells)
    for (row, col), (x, y) in zip(cells.tolist(), poses.tolist(), strict=True):
        assert (x, y) == pytest.approx(cell_centre(row, col, 0.1, (0.4, -1.3, yaw)), abs=1e-12)
        assert m.cell_center(row, col) == pytest.approx((x, y), abs=1e-15)
        assert m.world_to_cell(x, y) == (row, col)


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    yaw=st.floats(-math.pi, math.pi),
    resolution=st.sampled_from([0.05, 0.1, 0.25, 1.0]),
    ox=st.floats(-10, 10),
    oy=st.floats(-10, 10),
)
def test_world_to_cell_finds_the_cell_whose_square_holds_the_point(
    x: float, y: float, yaw: float, resolution: float, ox: float, oy: float
) -> None:
    m = OccupancyMap.from_grid([[0]], resolution, (ox, oy, yaw))
    row, col = m.world_to_cell(x, y)
    # The point in the map frame, in cells.
    dx, dy = x - ox, y - oy
    u = (math.cos(yaw) * dx + math.sin(yaw) * dy) / resolution
    v = (-math.sin(yaw) * dx + math.cos(yaw) * dy) / resolution
    slack = 1e-6  # cells: points this close to an edge may go either way
    assert col - slack <= u < col + 1 + slack
    assert row - slack <= v < row + 1 + slack


def test_world_to_cell_rejects_non_finite_points() -> None:
    m = OccupancyMap.from_grid([[0]])
    for x, y in ((math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0)):
        with pytest.raises(InvalidInput):
            m.world_to_cell(x, y)


# ---------------------------------------------------------------------- Pose2D
def test_pose_coercion() -> None:
    assert Pose2D.coerce((1, 2)) == Pose2D(1.0, 2.0, 0.0)
    assert Pose2D.coerce([1.0, 2.0, 3.0]) == Pose2D(1.0, 2.0, 3.0)
    pose = Pose2D(0.5, 0.25, 0.1)
    assert Pose2D.coerce(pose) == pose
    for bad in ((1.0,), (1.0, 2.0, 3.0, 4.0), (math.nan, 0.0), (0.0, 0.0, math.inf)):
        with pytest.raises(InvalidInput):
            Pose2D.coerce(bad)
