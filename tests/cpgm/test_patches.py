"""cpgm.patches: which cells a patch covers, what is refused, and the map a change makes."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpgm import (
    CellPatch,
    CirclePatch,
    InvalidInput,
    OccupancyMap,
    PolygonPatch,
    apply_patches,
)
from cpgm.patches import GridBuffers, covered_cells
from tests.cpgm import reference
from tests.cpgm.scenes import map_patches, shape_patches

EMPTY = np.zeros((3, 4), np.int8)


def cells_of(occupancy: OccupancyMap, patch: PolygonPatch | CirclePatch) -> list[list[int]]:
    mask = np.zeros(occupancy.shape, np.int8)
    for r, c in covered_cells(occupancy, patch):
        mask[r, c] = 1
    return mask.tolist()


# ------------------------------------------------------------------ hand-drawn cases
def test_a_cell_patch_is_row_major_from_its_bottom_row_in_ros_values() -> None:
    m = OccupancyMap.from_grid(EMPTY)
    change = apply_patches(m, [CellPatch(1, 0, 2, 2, [100, 0, -1, 70])])
    assert change.map.cells.tolist() == [[0, 1, 0, 0], [0, -1, 1, 0], [0, 0, 0, 0]]
    assert change.changed_cells == 3
    assert change.changed_bbox == (0, 2, 1, 3)
    # 70 is free under a threshold of 80, and bytes are read as int8 (255 is -1).
    lenient = apply_patches(
        m, [CellPatch(1, 0, 2, 2, bytes([100, 0, 255, 70]))], occupied_threshold=80
    )
    assert lenient.map.cells.tolist() == [[0, 1, 0, 0], [0, -1, 0, 0], [0, 0, 0, 0]]


def test_a_polygon_covers_the_cells_whose_centres_lie_inside_half_open() -> None:
    m = OccupancyMap.from_grid(np.zeros((4, 5), np.int8), resolution=0.5)
    # x 0.5..1.5 m, y 0.5..1.0 m: columns 1, 2 (centres 0.75, 1.25 m), row 1 (0.75 m).
    rectangle = PolygonPatch([(0.5, 0.5), (1.5, 0.5), (1.5, 1.0), (0.5, 1.0)])
    assert cells_of(m, rectangle) == [
        [0, 0, 0, 0, 0],
        [0, 1, 1, 0, 0],
        [0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0],
    ]
    # Edges through centres: the left and bottom ones take them, the right and top not.
    through = PolygonPatch([(0.25, 0.25), (1.25, 0.25), (1.25, 1.25), (0.25, 1.25)])
    assert cells_of(m, through) == [
        [1, 1, 0, 0, 0],
        [1, 1, 0, 0, 0],
        [0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0],
    ]
    # The hypotenuse u / 5 + v / 4 = 1 [cells]: in row 3 (v = 3.5) centres below u = 0.625.
    triangle = PolygonPatch([(0.0, 0.0), (2.5, 0.0), (0.0, 2.0)])
    assert cells_of(m, triangle) == [
        [1, 1, 1, 1, 0],
        [1, 1, 1, 0, 0],
        [1, 1, 0, 0, 0],
        [1, 0, 0, 0, 0],
    ]


def test_a_circle_covers_the_cells_whose_centres_lie_in_the_closed_disc() -> None:
    m = OccupancyMap.from_grid(np.zeros((5, 5), np.int8), resolution=1.0)
    # Centre on cell [2, 2]'s centre, radius 1: the four neighbours lie on the circle.
    assert cells_of(m, CirclePatch(2.5, 2.5, 1.0)) == [
        [0, 0, 0, 0, 0],
        [0, 0, 1, 0, 0],
        [0, 1, 1, 1, 0],
        [0, 0, 1, 0, 0],
        [0, 0, 0, 0, 0],
    ]
    # At a resolution whose decimal values are not exact in binary, still on the circle.
    fine = OccupancyMap.from_grid(np.zeros((5, 5), np.int8), resolution=0.1)
    assert cells_of(fine, CirclePatch(0.25, 0.25, 0.1)) == cells_of(m, CirclePatch(2.5, 2.5, 1.0))
    # A disc too small to reach any centre covers nothing.
    assert not np.any(cells_of(m, CirclePatch(2.0, 2.0, 0.3)))


def test_patches_are_placed_in_the_map_frame_of_a_rotated_map() -> None:
    # yaw = pi/2: the map's columns run along world +y, its rows along world -x.
    m = OccupancyMap.from_grid(np.zeros((2, 3), np.int8), 1.0, (0.0, 0.0, math.pi / 2))
    square = PolygonPatch([(-1.0, 1.0), (0.0, 1.0), (0.0, 2.0), (-1.0, 2.0)])
    assert cells_of(m, square) == [[0, 1, 0], [0, 0, 0]]
    assert cells_of(m, CirclePatch(-1.5, 2.5, 0.1)) == [[0, 0, 0], [0, 0, 1]]


def test_later_patches_win_and_unknown_follows_the_maps_policy() -> None:
    m = OccupancyMap.from_grid(EMPTY, unknown="free")
    change = apply_patches(
        m,
        [
            CellPatch(0, 0, 4, 3, [100] * 12),
            PolygonPatch([(1.0, 1.0), (3.0, 1.0), (3.0, 2.0), (1.0, 2.0)], "unknown"),
        ],
    )
    assert change.map.cells.tolist() == [[1, 1, 1, 1], [1, -1, -1, 1], [1, 1, 1, 1]]
    assert change.changed_cells == 12  # counted once though two patches wrote them
    assert change.map.blocked.tolist() == [[True] * 4, [True, False, False, True], [True] * 4]
    # Unknown counts as free here: the two unknown cells changed no blocked state.
    again = apply_patches(change.map, [CellPatch(1, 1, 2, 1, [0, 0])])
    assert again.changed_cells == 2
    assert again.blocked_boxes == ()


def test_a_patch_that_changes_nothing_changes_no_id() -> None:
    m = OccupancyMap.from_grid([[0, 1], [0, 0]])
    change = apply_patches(m, [CellPatch(1, 0, 1, 1, [100])])
    assert change.changed_cells == 0
    assert change.changed_bbox is None
    assert change.map.map_id == m.map_id


# ------------------------------------------------------------------------- refusals
@pytest.mark.parametrize(
    ("patch", "says"),
    [
        (CellPatch(3, 0, 2, 1, [0, 0]), "outside the map, which is 4 x 3 cells"),
        (CellPatch(0, -1, 1, 1, [0]), "outside the map"),
        (CellPatch(0, 2, 1, 2, [0, 0]), "outside the map"),
        (PolygonPatch([(5.0, 0.0), (6.0, 0.0), (6.0, 1.0)]), "the polygon lies outside"),
        (CirclePatch(-2.0, 1.0, 0.9), "the circle lies outside"),
        (PolygonPatch([(0, 0), (2, 2), (2, 0), (0, 2)]), "crosses or touches itself"),
        (PolygonPatch([(0, 0), (2, 0), (1, 0)]), "crosses or touches itself"),
        (PolygonPatch([(0, 0), (2, 0), (2, 2), (1, 0)]), "crosses or touches itself"),
        (PolygonPatch([(0, 0), (1, 0), (1, 0), (1, 1)]), "repeats the next one"),
    ],
)
def test_bad_patches_are_refused_saying_why(patch: object, says: str) -> None:
    m = OccupancyMap.from_grid(EMPTY, resolution=1.0, origin=(0.0, 0.0))
    with pytest.raises(InvalidInput, match=says) as error:
        apply_patches(m, [CellPatch(0, 0, 1, 1, [100]), patch])  # type: ignore[list-item]
    assert error.value.details["patch"] == 1
    if "outside" in says:
        assert error.value.details["map_extent"] == {
            "width": 4,
            "height": 3,
            "x_min": 0.0,
            "x_max": 4.0,
            "y_min": 0.0,
            "y_max": 3.0,
        }
        assert "x 0..4 m, y 0..3 m" in str(error.value)


@pytest.mark.parametrize(
    ("make", "says"),
    [
        (lambda: CellPatch(0, 0, 2, 1, [0]), "has 1 values: a 2 x 1 patch needs"),
        (lambda: CellPatch(0, 0, 2, 1, [0, 101]), "-1 \\(unknown\\) or in \\[0, 100\\]"),
        (lambda: CellPatch(0, 0, 2, 1, [-2, 0]), "-1 \\(unknown\\) or in \\[0, 100\\]"),
        (lambda: CellPatch(0, 0, 0, 1, []), "width >= 1"),
        (lambda: CellPatch(0, 0, 1, 1, [0.5]), "list of integers"),
        (lambda: CellPatch(0.5, 0, 1, 1, [0]), "x must be an integer"),  # type: ignore[arg-type]
        (lambda: PolygonPatch([(0, 0), (1, 0)]), "at least 3 points"),
        (lambda: PolygonPatch([(0, 0), (1, 0), (0, 0)]), "at least 3 points"),
        (lambda: PolygonPatch([(0, 0), (1, float("nan")), (1, 1)]), "finite"),
        (lambda: PolygonPatch([(0, 0), (1, 0), (1, 1)], "lava"), 'must be "occupied"'),  # type: ignore[arg-type]
        (lambda: CirclePatch(0.0, 0.0, 0.0), "radius must be > 0"),
        (lambda: CirclePatch(0.0, float("inf"), 1.0), "finite"),
    ],
)
def test_malformed_patches_are_refused_when_made(make: object, says: str) -> None:
    with pytest.raises(InvalidInput, match=says):
        make()  # type: ignore[operator]


def test_the_vertex_bound_is_a_parameter() -> None:
    m = OccupancyMap.from_grid(np.zeros((20, 20), np.int8))
    angles = np.linspace(0.0, 2 * math.pi, 40, endpoint=False)
    ring = PolygonPatch(np.stack([10 + 5 * np.cos(angles), 10 + 5 * np.sin(angles)], axis=1))
    assert apply_patches(m, [ring], max_vertices=40).changed_cells > 0
    with pytest.raises(InvalidInput, match="40 points is over the limit of 39") as error:
        apply_patches(m, [ring], max_vertices=39)
    assert error.value.details["max_points"] == 39


def test_a_refused_patch_writes_nothing_into_the_buffers() -> None:
    m = OccupancyMap.from_grid(EMPTY)
    buffers = GridBuffers.copy_of(m)
    with pytest.raises(InvalidInput):
        apply_patches(
            m, [CellPatch(0, 0, 4, 3, [100] * 12), CellPatch(9, 9, 1, 1, [0])], into=buffers
        )
    assert not buffers.cells.any()
    assert not buffers.blocked.any()
    assert (buffers.tile_digests == m.tile_digests).all()


# ------------------------------------------------------------------------ properties
EXACT_RESOLUTIONS = (1.0, 0.5, 0.25)
"""Resolutions at which eighths of a cell are exact in binary: the reference's
fractions then see the very numbers the kernel does."""


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_shapes_cover_the_cells_the_exact_reference_finds(data: st.DataObject) -> None:
    height, width = data.draw(st.integers(1, 12), label="H"), data.draw(st.integers(1, 12), "W")
    resolution = data.draw(st.sampled_from(EXACT_RESOLUTIONS), label="resolution")
    m = OccupancyMap.from_grid(np.zeros((height, width), np.int8), resolution)
    patch = data.draw(shape_patches((height, width), resolution), label="patch")
    if isinstance(patch, CirclePatch):
        centre = (Fraction(patch.x / resolution), Fraction(patch.y / resolution))
        expected = reference.circle_cells(centre, Fraction(patch.radius / resolution), m.shape)
    else:
        vertices = [(Fraction(x / resolution), Fraction(y / resolution)) for x, y in patch.points]
        expected = reference.polygon_cells(vertices, m.shape)
    got = np.zeros(m.shape, np.bool_)
    for r, c in covered_cells(m, patch):
        got[r, c] = True
    np.testing.assert_array_equal(got, expected)


@settings(max_examples=300, deadline=None)
@given(points=st.lists(st.tuples(st.integers(0, 3), st.integers(0, 3)), min_size=3, max_size=7))
def test_a_polygon_is_refused_exactly_when_it_crosses_or_touches_itself(
    points: list[tuple[int, int]],
) -> None:
    # Small integer points make every degenerate case common: touching vertices,
    # collinear overlaps, edges folding back.
    if any(points[k] == points[(k + 1) % len(points)] for k in range(len(points))):
        return  # repeated points have their own message
    if len(points) > 3 and points[0] == points[-1]:
        return  # a closed ring: its last point is dropped
    m = OccupancyMap.from_grid(np.zeros((4, 4), np.int8))
    simple = reference.is_simple_polygon([(Fraction(u), Fraction(v)) for u, v in points])
    patch = PolygonPatch([(float(u), float(v)) for u, v in points])
    if simple:
        apply_patches(m, [patch])
    else:
        with pytest.raises(InvalidInput, match="crosses or touches itself"):
            apply_patches(m, [patch])


@settings(max_examples=150, deadline=None)
@given(grid=reference.occupancy_grids(max_side=40), data=st.data())
def test_a_change_gives_the_map_of_its_cells_uploaded_afresh(
    grid: np.ndarray, data: st.DataObject
) -> None:
    resolution = data.draw(st.sampled_from(EXACT_RESOLUTIONS), label="resolution")
    unknown = data.draw(st.sampled_from(reference.UNKNOWN_POLICIES), label="unknown")
    m = OccupancyMap.from_grid(grid, resolution, (0.0, 0.0, 0.0), unknown)
    patches = data.draw(map_patches(m.shape, resolution), label="patches")
    in_place = data.draw(st.booleans(), label="in place")
    change = apply_patches(m, patches, into=GridBuffers.copy_of(m) if in_place else None)
    # The reference writes each patch with numpy, from the exact rasterisation.
    expected = grid.copy()
    for patch in patches:
        if isinstance(patch, CellPatch):
            values = np.where(patch.data >= 65, 1, np.where(patch.data < 0, -1, 0))
            expected[patch.y : patch.y + patch.height, patch.x : patch.x + patch.width] = (
                values.reshape(patch.height, patch.width)
            )
            continue
        code = {"occupied": 1, "free": 0, "unknown": -1}[patch.value]
        if isinstance(patch, CirclePatch):
            centre = (Fraction(patch.x / resolution), Fraction(patch.y / resolution))
            mask = reference.circle_cells(centre, Fraction(patch.radius / resolution), m.shape)
        else:
            vertices = [
                (Fraction(x / resolution), Fraction(y / resolution)) for x, y in patch.points
            ]
            mask = reference.polygon_cells(vertices, m.shape)
        expected[mask] = code
    fresh = OccupancyMap.from_grid(expected, resolution, (0.0, 0.0, 0.0), unknown)
    np.testing.assert_array_equal(change.map.cells, expected)
    assert change.map.map_id == fresh.map_id
    np.testing.assert_array_equal(change.map.blocked, fresh.blocked)
    np.testing.assert_array_equal(change.map.block_counts, fresh.block_counts)
    diff = expected != grid
    assert change.changed_cells == int(diff.sum())
    if diff.any():
        rows, cols = np.nonzero(diff)
        assert change.changed_bbox == (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1)
    else:
        assert change.changed_bbox is None
    # Every blocked change lies in a blocked box, and the map changed only where written.
    moved = fresh.blocked != m.blocked
    inside = np.zeros_like(moved)
    for r0, r1, c0, c1 in change.blocked_boxes:
        inside[r0:r1, c0:c1] = True
    assert not (moved & ~inside).any()
    written = np.zeros_like(moved)
    for r0, r1, c0, c1 in change.written:
        written[r0:r1, c0:c1] = True
    assert not (diff & ~written).any()
    np.testing.assert_array_equal(m.cells, grid)  # the parent is left as it was
