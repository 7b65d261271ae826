"""cpgm.rendering: pictures of the layers and of a path, checked pixel by pixel.

No stored images: every expected picture is worked out here from the layers
(``zone``, ``probability``, ``distance_m``, the cells) and the colours that the
module docstring and docs/method.md state, written out again below. Downsampling
is checked against a plain loop over the blocks.
"""

from __future__ import annotations

import io
import math
from types import SimpleNamespace

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

import cpgm
from cpgm import (
    Cpgm,
    CpgmParams,
    InvalidInput,
    OccupancyMap,
    PlannerParams,
    Robot,
    build_cpgm,
    plan,
)
from cpgm.rendering import MAP_MARGIN_PX, VIRIDIS, _round_length
from tests.cpgm.reference import occupancy_grids, robot_radii

RGBArray = npt.NDArray[np.uint8]

# The stated colours.
GREYS = (255, 192, 128, 64, 0)  # zones safe, caution, danger, fatal, obstacle
BLACK = (0, 0, 0)
WHITE = (255, 255, 255)
UNKNOWN = (230, 150, 190)
PATH = (255, 140, 0)
SMOOTHED = (0, 200, 255)
START = (220, 0, 0)
GOAL = (0, 60, 220)
LAYERS = ("zone", "probability", "distance", "occupancy")


def pixels(image: Image.Image) -> RGBArray:
    assert image.mode == "RGB"
    return np.asarray(image)


def decode(png: bytes) -> Image.Image:
    image = Image.open(io.BytesIO(png))
    assert image.format == "PNG"
    image.load()
    return image


def bare(c: Cpgm | OccupancyMap, **kwargs: object) -> RGBArray:
    return pixels(cpgm.render_image(c, legend=False, **kwargs))  # type: ignore[arg-type]


def costmap(
    grid: npt.ArrayLike,
    radius_cells: float = 0.0,
    resolution: float = 1.0,
    unknown: cpgm.UnknownPolicy = "obstacle",
    params: CpgmParams | None = None,
) -> Cpgm:
    occupancy = OccupancyMap.from_grid(grid, resolution, unknown=unknown)
    return build_cpgm(occupancy, Robot.circle(radius_cells * resolution), params)


def viridis(values: npt.ArrayLike) -> RGBArray:
    """The stated colormap lookup: entry ``rint(clip(v, 0, 1) * 255)``."""
    index = np.rint(np.clip(np.asarray(values, np.float64), 0.0, 1.0) * 255.0)
    return VIRIDIS[index.astype(np.intp)]


def largest_finite(distance_m: npt.ArrayLike) -> float:
    d = np.asarray(distance_m, np.float64)
    finite = d[np.isfinite(d)]
    top = float(finite.max()) if finite.size else 0.0
    return top if top > 0.0 else 1.0


def expected_cells(c: Cpgm, layer: str) -> RGBArray:
    """The colour of every cell, row 0 first (not yet flipped), from the layers."""
    cells = c.map.cells
    if layer == "zone":
        rgb = np.array([(g, g, g) for g in GREYS], np.uint8)[c.zone]
    elif layer == "probability":
        rgb = viridis(c.probability)
    elif layer == "distance":
        rgb = viridis(np.minimum(c.distance_m / largest_finite(c.distance_m), 1.0))
    else:
        rgb = np.full((*cells.shape, 3), 255, np.uint8)
    rgb[cells == 1] = BLACK
    rgb[cells == -1] = UNKNOWN
    return rgb


def expected_picture(c: Cpgm, layer: str, n: int = 1) -> RGBArray:
    """The bare picture at ``n`` pixels per cell: y up, each cell an n x n square."""
    rgb = expected_cells(c, layer)[::-1]
    return np.repeat(np.repeat(rgb, n, axis=0), n, axis=1)


def expected_blocks(c: Cpgm, layer: str, k: int) -> RGBArray:
    """The bare picture at 1 / k pixels per cell, block by block in plain loops."""
    height, width = c.shape
    rows, cols = -(-height // k), -(-width // k)
    top = largest_finite(c.distance_m)
    out = np.zeros((rows, cols, 3), np.uint8)
    for i in range(rows):
        for j in range(cols):
            block = np.s_[i * k : (i + 1) * k, j * k : (j + 1) * k]
            cells = c.map.cells[block]
            if (cells == 1).any():
                colour: npt.ArrayLike = BLACK
            elif (cells == -1).any():
                colour = UNKNOWN
            elif layer == "zone":
                colour = (GREYS[int(c.zone[block].max())],) * 3
            elif layer == "probability":
                colour = viridis(c.probability[block].max())
            elif layer == "distance":
                colour = viridis(min(float(c.distance_m[block].min()) / top, 1.0))
            else:
                colour = WHITE
            out[i, j] = colour
    return out[::-1]


def centre_pixel(cell: tuple[int, int], height: int, n: int) -> tuple[int, int]:
    """(image row, image column) at the middle of cell ``[r, c]``'s n x n square."""
    r, c = cell
    return (height - 1 - r) * n + n // 2, c * n + n // 2


# ------------------------------------------------------------------------ the colours
def test_viridis_runs_dark_to_light_from_purple_to_yellow() -> None:
    assert VIRIDIS.shape == (256, 3)
    assert VIRIDIS.dtype == np.uint8
    assert tuple(VIRIDIS[0]) == (68, 1, 84)  # #440154
    assert tuple(VIRIDIS[128]) == (33, 145, 140)  # #21918c
    assert tuple(VIRIDIS[255]) == (253, 231, 37)  # #fde725
    srgb = VIRIDIS / 255.0
    linear = np.where(srgb <= 0.04045, srgb / 12.92, ((srgb + 0.055) / 1.055) ** 2.4)
    luminance = linear @ np.array([0.2126, 0.7152, 0.0722])
    # Monotone up to the 8-bit rounding of the table.
    assert np.diff(luminance).min() > -1e-3
    assert luminance[255] - luminance[0] > 0.7


# ------------------------------------------------------------ hand-drawn pictures
def test_a_row_of_every_zone_has_the_stated_greys() -> None:
    # cpgm.build_cpgm's example: D = 5, 4, 3, 2, 1, 0 cells from the obstacle.
    c = costmap([[0, 0, 0, 0, 0, 1]], radius_cells=2.0, params=CpgmParams(mode="zoned"))
    assert c.zone.tolist() == [[0, 1, 2, 3, 3, 4]]
    picture = bare(c, scale=1)
    assert picture[..., 0].tolist() == [[255, 192, 128, 64, 64, 0]]
    assert (picture == picture[..., :1]).all()  # greys: R = G = B


def test_the_map_is_drawn_with_y_up() -> None:
    c = costmap([[1, 0, 0], [0, 0, -1]])
    picture = bare(c, layer="occupancy", scale=1)
    top = [WHITE, WHITE, UNKNOWN]  # row 1
    bottom = [BLACK, WHITE, WHITE]  # row 0
    assert picture.tolist() == [[list(p) for p in top], [list(p) for p in bottom]]


@pytest.mark.parametrize("layer", LAYERS)
@pytest.mark.parametrize("unknown", ["obstacle", "free"])
@pytest.mark.parametrize("n", [1, 3])
def test_every_cell_carries_its_layers_colour(layer: str, unknown: str, n: int) -> None:
    grid = [
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 1, 1, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, -1, -1],
        [0, 0, 0, 0, 0, 0, -1, -1],
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 1],
        [0, 0, 0, 0, 0, 0, 0, 0],
    ]
    c = costmap(grid, radius_cells=1.0, resolution=0.1, unknown=unknown)  # type: ignore[arg-type]
    assert set(np.unique(c.zone).tolist()) == {0, 1, 2, 3, 4}
    np.testing.assert_array_equal(bare(c, layer=layer, scale=n), expected_picture(c, layer, n))


@pytest.mark.parametrize("layer", LAYERS)
def test_obstacles_are_black_and_unknown_cells_pink_in_every_layer(layer: str) -> None:
    grid = np.zeros((6, 7), np.int8)
    grid[1, 1:5] = 1
    grid[4, 2] = -1
    grid[5, 6] = -1
    c = costmap(grid, radius_cells=1.5)
    picture = bare(c, layer=layer, scale=1)[::-1]  # back to row 0 first
    assert (picture[grid == 1] == BLACK).all()
    assert (picture[grid == -1] == UNKNOWN).all()
    others = picture[grid == 0]
    assert not (others == UNKNOWN).all(axis=1).any()
    assert not (others == BLACK).all(axis=1).any()


def test_probability_colours_fall_along_a_corridor_away_from_a_wall() -> None:
    grid = np.zeros((3, 8), np.int8)
    grid[:, 0] = 1
    c = costmap(grid, radius_cells=2.0, params=CpgmParams(safe_factor=3.0))
    row = bare(c, layer="probability", scale=1)[1]  # image row 1 is map row 1
    p = c.probability[1]
    np.testing.assert_array_equal(row[1:], viridis(p[1:]))
    assert (np.diff(p[3:7]) < 0).all()  # the danger and caution cells, falling
    luminance = row.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])
    assert (np.diff(luminance[3:7]) < 0).all()
    assert tuple(row[0]) == BLACK


def test_distance_runs_from_the_wall_to_the_far_end_of_the_colormap() -> None:
    grid = np.zeros((3, 8), np.int8)
    grid[:, 0] = 1
    c = costmap(grid, radius_cells=2.0, resolution=0.5)
    row = bare(c, layer="distance", scale=1)[1]
    d = c.distance_m[1]
    assert math.isinf(d[-1])
    top = float(d[np.isfinite(d)].max())
    np.testing.assert_array_equal(row[1:], viridis(np.minimum(d[1:] / top, 1.0)))
    assert tuple(row[-1]) == tuple(VIRIDIS[255])  # inf: the far end


# ---------------------------------------------------------------------- the path
def test_start_is_red_and_goal_blue_with_y_up() -> None:
    c = costmap(np.zeros((5, 6), np.int8))
    cells = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]
    n = 20
    picture = bare(c, path=cells, scale=n)
    assert picture.shape == (5 * n, 6 * n, 3)
    start_row, start_col = centre_pixel(cells[0], 5, n)
    goal_row, goal_col = centre_pixel(cells[-1], 5, n)
    assert start_row >= 4 * n  # row 0: the bottom n pixel rows
    assert goal_row < n  # row 4: the top n pixel rows
    assert tuple(picture[start_row, start_col]) == START
    assert tuple(picture[goal_row, goal_col]) == GOAL
    for cell in cells[1:-1]:
        assert tuple(picture[centre_pixel(cell, 5, n)]) == PATH
    # Far from the path the map is untouched.
    assert tuple(picture[centre_pixel((4, 0), 5, n)]) == WHITE


def test_a_plan_result_is_drawn_as_its_cells() -> None:
    grid = np.zeros((6, 6), np.int8)
    grid[2:4, 2:4] = 1
    c = costmap(grid, radius_cells=0.5)
    result = plan(c, (0, 0), (5, 5), PlannerParams(smooth=False))
    with_result = cpgm.render(c, result, layer="probability")
    assert with_result == cpgm.render(c, result.cells, layer="probability")
    assert with_result == cpgm.render(c, result.cells.tolist(), layer="probability")
    assert with_result != cpgm.render(c, layer="probability")
    # Its smoothed path, when it has one, is drawn too.
    smoothed = plan(c, (0, 0), (5, 5))
    assert smoothed.smoothed is not None
    drawn = cpgm.render(c, result.cells, smoothed=smoothed.smoothed.points, layer="probability")
    assert cpgm.render(c, smoothed, layer="probability") == drawn


def test_a_one_cell_path_shows_its_goal() -> None:
    c = costmap(np.zeros((3, 3), np.int8))
    picture = bare(c, path=[(1, 1)], scale=10)
    assert tuple(picture[centre_pixel((1, 1), 3, 10)]) == GOAL


def test_the_smoothed_path_comes_from_the_path_or_the_argument() -> None:
    c = costmap(np.zeros((6, 8), np.int8))
    cells = np.array([(0, 0), (0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 7)])
    # A smoothed point in continuous cell coordinates: (row, col), centre of cell [r, c] at (r, c).
    smoothed = np.array([(0.0, 0.0), (0.0, 7.0), (5.0, 7.0)])
    n = 10
    bottom_right = centre_pixel((0, 7), 6, n)
    plain = bare(c, path=cells, scale=n)
    assert tuple(plain[bottom_right]) == WHITE
    from_path = SimpleNamespace(cells=cells, smoothed=smoothed)
    picture = bare(c, path=from_path, scale=n)
    assert tuple(picture[bottom_right]) == SMOOTHED
    assert tuple(picture[centre_pixel((0, 0), 6, n)]) == START
    as_object = SimpleNamespace(cells=smoothed)
    np.testing.assert_array_equal(bare(c, path=cells, smoothed=as_object, scale=n), picture)
    np.testing.assert_array_equal(bare(c, path=cells, smoothed=smoothed, scale=n), picture)
    # The argument wins over the path's attribute.
    other = bare(c, path=from_path, smoothed=[(0.0, 0.0), (5.0, 0.0)], scale=n)
    assert tuple(other[bottom_right]) == WHITE
    assert tuple(other[centre_pixel((3, 0), 6, n)]) == SMOOTHED
    # A path whose smoothed attribute is None has none.
    np.testing.assert_array_equal(
        bare(c, path=SimpleNamespace(cells=cells, smoothed=None), scale=n), plain
    )


def test_a_smoothed_path_alone_has_no_markers() -> None:
    c = costmap(np.zeros((4, 4), np.int8))
    picture = bare(c, smoothed=[(0.0, 0.0), (3.0, 3.0)], scale=10)
    colours = {tuple(p) for p in picture.reshape(-1, 3).tolist()}
    assert colours == {WHITE, SMOOTHED}


# ---------------------------------------------------------------- sizes and scales
def test_the_png_decodes_with_the_stated_size() -> None:
    c = costmap(np.zeros((5, 7), np.int8))
    assert decode(cpgm.render(c, legend=False, scale=3)).size == (21, 15)
    assert decode(cpgm.render(c, legend=False, scale=0.5)).size == (4, 3)
    assert decode(cpgm.render(c, legend=False, scale=1 / 3)).size == (3, 2)
    assert decode(cpgm.render(c, legend=False)).size == (140, 100)  # 20 px per cell
    with_legend = decode(cpgm.render(c))
    assert with_legend.mode == "RGB"
    assert with_legend.width > 140 + 2 * MAP_MARGIN_PX
    assert with_legend.height >= 100 + 2 * MAP_MARGIN_PX


@pytest.mark.parametrize(
    ("shape", "max_size_px", "scale"),
    [
        ((20, 20), 1024, 20.0),
        ((1, 1), 1024, 20.0),
        ((100, 50), 1024, 10.0),
        ((1024, 3), 1024, 1.0),
        ((3, 1025), 1024, 0.5),
        ((4000, 4000), 1024, 0.25),
        ((4097, 10), 1024, 0.2),
        ((20, 20), 100, 5.0),
        ((20, 20), 10, 0.5),
    ],
)
def test_fit_scale(shape: tuple[int, int], max_size_px: int, scale: float) -> None:
    assert cpgm.fit_scale(shape, max_size_px) == scale


def test_the_default_scale_is_fit_scale() -> None:
    c = costmap(np.zeros((30, 45), np.int8))
    size = cpgm.render_image(c, legend=False, max_size_px=100).size
    assert cpgm.fit_scale((30, 45), 100) == 2.0
    assert size == (90, 60)


@settings(max_examples=60, deadline=None)
@given(
    grid=occupancy_grids(max_side=10),
    radius=st.sampled_from([0.0, 1.0, 1.5, 2.5]),
    layer=st.sampled_from(LAYERS),
    n=st.integers(1, 4),
)
def test_upscaling_repeats_every_cell(
    grid: npt.NDArray[np.int8], radius: float, layer: str, n: int
) -> None:
    c = costmap(grid, radius_cells=radius)
    np.testing.assert_array_equal(bare(c, layer=layer, scale=n), expected_picture(c, layer, n))


@settings(max_examples=120, deadline=None)
@given(
    grid=occupancy_grids(max_side=16),
    radii=robot_radii(1.0),
    layer=st.sampled_from(LAYERS),
    k=st.integers(2, 6),
    unknown=st.sampled_from(["obstacle", "free"]),
)
def test_downsampling_draws_the_worst_cell_of_each_block(
    grid: npt.NDArray[np.int8], radii: tuple[float, float], layer: str, k: int, unknown: str
) -> None:
    occupancy = OccupancyMap.from_grid(grid, unknown=unknown)  # type: ignore[arg-type]
    c = build_cpgm(occupancy, Robot(*radii))
    np.testing.assert_array_equal(bare(c, layer=layer, scale=1 / k), expected_blocks(c, layer, k))


@pytest.fixture(scope="module")
def walled_map() -> Cpgm:
    """4000 x 4000 cells, free but for three one-cell walls and one obstacle cell."""
    grid = np.zeros((4000, 4000), np.int8)
    grid[:, 1234] = 1
    grid[2001, :] = 1
    grid[:, 3999] = 1  # on the far edge
    grid[10, 10] = 1
    return build_cpgm(OccupancyMap.from_grid(grid, resolution=0.05), Robot.circle(0.0))


@pytest.mark.slow
@pytest.mark.parametrize("layer", LAYERS)
def test_thin_walls_survive_downsampling_a_large_map(walled_map: Cpgm, layer: str) -> None:
    picture = bare(walled_map, layer=layer)
    assert picture.shape == (1000, 1000, 3)  # 4 x 4 cells per pixel
    black = np.zeros((1000, 1000), bool)  # row 0 first
    black[:, 1234 // 4] = True
    black[2001 // 4, :] = True
    black[:, 3999 // 4] = True
    black[10 // 4, 10 // 4] = True
    flipped = picture[::-1]
    assert (flipped[black] == BLACK).all()
    # A point robot: every other cell is safe, P = 0, far from the walls.
    rest = {"zone": WHITE, "occupancy": WHITE, "probability": tuple(VIRIDIS[0])}
    far = rest.get(layer, tuple(VIRIDIS[255]))
    assert (flipped[~black] == far).all()


def test_a_large_map_with_a_path_and_a_legend_fits_the_default_size(walled_map: Cpgm) -> None:
    # About 0.1 s here (no timing asserted: the machine is shared; pytest's
    # timeout catches a lost vectorisation, which would take minutes).
    result = SimpleNamespace(cells=np.array([[0, 0], [3999, 3998]]))
    png = cpgm.render(walled_map, result, layer="probability")
    assert decode(png).size[1] == 1000 + 2 * MAP_MARGIN_PX


# ---------------------------------------------------------------------- the legend
@pytest.mark.parametrize("layer", LAYERS)
def test_the_legend_margin_never_covers_the_map(layer: str) -> None:
    grid = np.zeros((12, 9), np.int8)
    grid[4, 1:8] = 1
    grid[10:, :2] = -1
    c = costmap(grid, radius_cells=1.0, resolution=0.25)
    path = [(0, 0), (1, 1), (2, 2), (3, 8), (11, 8)]
    smoothed = [(0.0, 0.0), (11.0, 8.0)]
    map_area = bare(c, layer=layer, path=path, smoothed=smoothed, scale=5)
    full = pixels(
        cpgm.render_image(c, path, layer=layer, smoothed=smoothed, scale=5)  # type: ignore[arg-type]
    )
    height, width = map_area.shape[:2]
    m = MAP_MARGIN_PX
    np.testing.assert_array_equal(full[m : m + height, m : m + width], map_area)
    assert full.shape[1] > width + 2 * m + 50  # a margin on the right holds the legend
    legend = full[:, m + width + 1 :]
    assert (legend != WHITE).any(axis=2).sum() > 100  # something is drawn in it


@settings(max_examples=300, deadline=None)
@given(
    metres_per_px=st.floats(1e-5, 1e4, allow_nan=False),
    max_px=st.integers(20, 400),
)
def test_the_scale_bar_has_a_round_length_that_fits(metres_per_px: float, max_px: int) -> None:
    length, length_px = _round_length(metres_per_px, max_px)
    exponent = math.floor(math.log10(length) + 1e-9)
    mantissa = length / 10.0**exponent
    assert any(math.isclose(mantissa, m, rel_tol=1e-9) for m in (1.0, 2.0, 5.0))
    assert length_px <= max_px
    assert length <= metres_per_px * max_px * (1 + 1e-9)
    # The next round length would not fit: the bar is at least 40 % of the room.
    assert length >= 0.4 * metres_per_px * max_px * (1 - 1e-9)
    assert abs(length_px - length / metres_per_px) <= 0.5 + 1e-6


def test_the_scale_bar_label_for_a_known_map() -> None:
    # 0.05 m per cell at 20 px per cell: 0.0025 m per pixel; 110 px hold 0.275 m.
    assert _round_length(0.0025, 110) == (0.2, 80)
    assert _round_length(0.2, 100) == (20.0, 100)


# -------------------------------------------------------------- other map kinds
def test_an_occupancy_map_renders_its_occupancy() -> None:
    grid = [[0, 1, -1], [0, 0, 0]]
    occupancy = OccupancyMap.from_grid(grid)
    c = build_cpgm(occupancy, Robot.circle(0.0))
    assert cpgm.render(occupancy, layer="occupancy") == cpgm.render(c, layer="occupancy")
    with pytest.raises(InvalidInput, match='only the "occupancy" layer'):
        cpgm.render(occupancy)


def test_a_rotated_origin_is_not_rotated_in_the_picture() -> None:
    grid = [[0, 1, 0, 0], [0, 0, 0, -1]]
    straight = OccupancyMap.from_grid(grid, origin=(1.0, 2.0, 0.0))
    rotated = OccupancyMap.from_grid(grid, origin=(1.0, 2.0, math.pi / 3))
    for m in (straight, rotated):
        c = build_cpgm(m, Robot.circle(0.5))
        np.testing.assert_array_equal(bare(c, scale=2), expected_picture(c, "zone", 2))
    assert cpgm.render(straight, layer="occupancy") == cpgm.render(rotated, layer="occupancy")


# ---------------------------------------------------------------------- bad input
@pytest.fixture
def small() -> Cpgm:
    return costmap(np.zeros((4, 5), np.int8))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"layer": "zones"}, "layer must be one of"),
        ({"layer": None}, "layer must be one of"),
        ({"layer": 3}, "layer must be one of"),
        ({"scale": 0}, "scale must be"),
        ({"scale": -2}, "scale must be"),
        ({"scale": 1.5}, "scale must be"),
        ({"scale": 0.3}, "scale must be"),
        ({"scale": math.nan}, "scale must be"),
        ({"scale": math.inf}, "scale must be"),
        ({"scale": True}, "scale must be"),
        ({"scale": "2"}, "scale must be"),
        ({"scale": 10**5}, "too large"),
        ({"max_size_px": 0}, "max_size_px must be"),
        ({"max_size_px": 10.0}, "max_size_px must be"),
        ({"max_size_px": True}, "max_size_px must be"),
        ({"legend": "yes"}, "legend must be"),
        ({"path": [(0, 0), (4, 0)]}, "path cell outside the map"),
        ({"path": [(0, 0), (-1, 0)]}, "path cell outside the map"),
        ({"path": [(0, 5)]}, "path cell outside the map"),
        ({"path": SimpleNamespace(cells=[(0, 0), (0, 9)])}, "path cell outside the map"),
        ({"path": [(0.5, 0)]}, "whole numbers"),
        ({"path": [(math.nan, 0)]}, "finite"),
        ({"path": [(0, 0, 0)]}, r"\(N, 2\) array"),
        ({"path": (1, 2)}, r"\(N, 2\) array"),
        ({"path": []}, r"\(N, 2\) array"),
        ({"path": [[0, 0], [1]]}, r"\(N, 2\) array"),
        ({"path": [("a", "b")]}, "numbers"),
        ({"smoothed": [(0.0, 0.0), (-0.6, 0.0)]}, "smoothed point outside the map"),
        ({"smoothed": [(0.0, 4.6)]}, "smoothed point outside the map"),
        ({"smoothed": [(math.inf, 0.0)]}, "finite"),
        (
            {"path": SimpleNamespace(cells=[(0, 0)], smoothed=[(9.0, 0.0)])},
            "smoothed point outside the map",
        ),
    ],
)
def test_bad_input_raises_invalid_input(
    small: Cpgm, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(InvalidInput, match=message) as caught:
        cpgm.render(small, **kwargs)  # type: ignore[arg-type]
    assert isinstance(caught.value, ValueError)


def test_the_outside_cell_is_named(small: Cpgm) -> None:
    with pytest.raises(InvalidInput) as caught:
        cpgm.render(small, [(0, 0), (1, 1), (2, 7)])
    assert caught.value.details == {"index": 2, "point": [2.0, 7.0], "shape": [4, 5]}


def test_smoothed_points_may_reach_the_map_edges(small: Cpgm) -> None:
    edges = [(-0.5, -0.5), (3.5, -0.5), (3.5, 4.5), (-0.5, 4.5)]
    picture = bare(small, smoothed=edges, scale=10)
    assert picture.shape == (40, 50, 3)
    assert tuple(picture[0, 25]) == SMOOTHED  # the top edge, drawn on the top row
    assert tuple(picture[20, 49]) == SMOOTHED  # the right edge, on the last column


@pytest.mark.parametrize("not_a_map", [np.zeros((3, 3)), None, "map"])
def test_something_else_than_a_map_is_refused(not_a_map: object) -> None:
    with pytest.raises(InvalidInput, match="must be a Cpgm or an OccupancyMap"):
        cpgm.render(not_a_map)  # type: ignore[arg-type]


@pytest.mark.parametrize("shape", [(0, 3), (3,), (2.0, 3), (True, 2), 5, "ab"])
def test_fit_scale_refuses_bad_shapes(shape: tuple[int, int]) -> None:
    with pytest.raises(InvalidInput, match="shape must be"):
        cpgm.fit_scale(shape)


# ------------------------------------------------------------------ drawn in bands
def whole_picture_reference(c: Cpgm, cells: npt.NDArray[np.int64], n: int) -> RGBArray:
    """The bare picture with ``cells`` drawn on it all at once, as Pillow draws a polyline and
    two discs on a whole image (line width max(2, n / 5), disc radius max(4, 0.4 n))."""
    from PIL import ImageDraw

    height = c.shape[0]
    image = Image.fromarray(expected_picture(c, "zone", n))
    x = np.clip(np.floor((cells[:, 1] + 0.5) * n), 0, image.width - 1).astype(int)
    y = np.clip(np.floor(height * n - (cells[:, 0] + 0.5) * n), 0, image.height - 1).astype(int)
    xy = list(zip(x.tolist(), y.tolist(), strict=True))
    draw = ImageDraw.Draw(image)
    if len(xy) >= 2:
        draw.line(xy, fill=PATH, width=max(2, round(n / 5)), joint="curve")
    radius = max(4, round(n * 0.4))
    for (cx, cy), colour in zip([xy[0], xy[-1]], [START, GOAL], strict=True):
        draw.ellipse((cx - radius, cy - radius, cx + radius, cy + radius), fill=colour)
    return pixels(image)


@settings(max_examples=60, deadline=None)
@given(
    grid=occupancy_grids(max_side=12),
    n=st.integers(1, 30),
    steps=st.lists(st.tuples(st.integers(0, 11), st.integers(0, 11)), min_size=1, max_size=12),
    band_bytes=st.sampled_from([1, 97, 3000]),
)
def test_a_picture_drawn_in_bands_is_the_picture_drawn_whole(
    grid: npt.NDArray[np.int8],
    n: int,
    steps: list[tuple[int, int]],
    band_bytes: int,
) -> None:
    c = costmap(grid)
    height, width = c.shape
    cells = np.array([(r % height, col % width) for r, col in steps], np.int64)
    # Bands of one cell row (or a few): the path crosses their edges everywhere.
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cpgm.rendering, "_BAND_BYTES", band_bytes)
        banded = bare(c, path=cells, scale=n)
        png = decode(cpgm.render(c, cells, scale=n))
        legend = pixels(cpgm.render_image(c, cells, scale=n))
    np.testing.assert_array_equal(banded, whole_picture_reference(c, cells, n))
    np.testing.assert_array_equal(pixels(png), legend)
    np.testing.assert_array_equal(pixels(cpgm.render_image(c, cells, scale=n)), legend)


def test_a_picture_is_bounded_before_it_is_drawn() -> None:
    wide = OccupancyMap.from_grid(np.zeros((1, 16384), np.int8))
    with pytest.raises(InvalidInput, match="more than 8192 px a side") as caught:
        cpgm.render(wide, layer="occupancy", scale=64)
    assert caught.value.details["max_scale"] == 0.5
    assert decode(cpgm.render(wide, layer="occupancy", legend=False, scale=0.5)).size == (8192, 1)
    with pytest.raises(InvalidInput, match="max_size_px must be at most 8192"):
        cpgm.render(wide, layer="occupancy", max_size_px=8193)


@pytest.mark.parametrize("scale", [1e-6, 1e-300, 5e-324])
def test_a_scale_below_one_pixel_for_the_map_draws_one_pixel(scale: float) -> None:
    # Blocks of a million cells, or of 1e300: the whole 2 x 2 map in one pixel, at once.
    c = costmap([[0, 1], [0, 0]])
    picture = bare(c, scale=scale)
    assert picture.shape == (1, 1, 3)
    assert tuple(picture[0, 0]) == BLACK


def test_a_png_over_its_byte_limit_is_refused_while_it_is_made() -> None:
    noise = np.random.default_rng(7).choice([0, 1], size=(256, 256)).astype(np.int8)
    c = costmap(noise)
    png = cpgm.render(c, scale=4)
    assert cpgm.render(c, scale=4, max_bytes=len(png)) == png
    with pytest.raises(InvalidInput, match="over the limit of 1000 bytes"):
        cpgm.render(c, scale=4, max_bytes=1000)


def test_the_checkpoint_is_called_between_bands_and_stops_the_drawing() -> None:
    c = costmap(np.zeros((64, 64), np.int8))
    calls: list[int] = []

    class Stop(Exception):
        pass

    def check() -> None:
        calls.append(1)
        if len(calls) == 3:
            raise Stop

    with pytest.raises(Stop):
        cpgm.render(c, scale=64, check=check)  # 4096 x 4096 px: many bands
    assert len(calls) == 3
    counted: list[int] = []
    cpgm.render(c, scale=64, check=lambda: counted.append(1))
    assert len(counted) > 10
