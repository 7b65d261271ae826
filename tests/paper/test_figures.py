"""paper.figures: what the pictures hold, their legends, and the identical pictures said so."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cpgm
from paper import figures
from tests.paths import REPO

DOC = REPO / "docs" / "paper.md"
TABLES = REPO / "docs" / "paper" / "tables.json"
N = figures.SCALE_PX
M = figures.MARGIN_PX


def small(robot_rw: float) -> cpgm.Cpgm:
    """A 5 x 5 map of 1 m cells with one obstacle in the middle and one in a corner."""
    grid = np.zeros((5, 5), np.int8)
    grid[2, 2] = 1
    grid[4, 0] = 1
    return cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(grid, resolution=1.0),
        cpgm.Robot(min(0.5, robot_rw), robot_rw),
        cpgm.CpgmParams(mode="zoned"),
    )


def pixel(image: object, row: int, col: int, height: int = 5) -> tuple[int, int, int]:
    """The colour at the centre of cell [row, col] (row 0 at the bottom)."""
    x = M + col * N + N // 2
    y = M + (height - 1 - row) * N + N // 2
    value = image.getpixel((x, y))  # type: ignore[attr-defined]
    return (int(value[0]), int(value[1]), int(value[2]))


def test_the_legend_lists_only_what_the_picture_holds() -> None:
    one_cell = small(0.5 * 2**0.5)  # the paper page's robot: no fatal cell
    assert figures.legend_entries(one_cell, None, "zone") == [
        "obstacle",
        "danger",
        "caution",
        "safe",
    ]
    round_robot = small(1.0)  # radius one cell: the 4 cells beside an obstacle are fatal
    assert "fatal" in figures.legend_entries(round_robot, None, "zone")
    straight = np.array([[0, 1], [0, 2], [0, 3]], np.int64)
    assert figures.legend_entries(one_cell, straight, "zone")[-3:] == ["path", "start", "goal"]
    past = np.array([[1, 1], [2, 1], [3, 2]], np.int64)  # (2,1)->(3,2) passes (2,2)'s corner
    assert "corner" in figures.legend_entries(one_cell, past, "zone")
    assert figures.legend_entries(one_cell, None, "occupancy", ((0, 1), (0, 3))) == [
        "obstacle",
        "free",
        "start",
        "goal",
    ]


def test_fatal_and_obstacle_cells_are_drawn_apart() -> None:
    fatal, obstacle = figures.COLOURS["fatal"], figures.COLOURS["obstacle"]
    assert sum(abs(a - b) for a, b in zip(fatal, obstacle, strict=True)) >= 150
    image = figures.draw(small(1.0))
    assert pixel(image, 2, 2) == obstacle
    assert pixel(image, 2, 1) == fatal
    assert pixel(image, 0, 4) == figures.COLOURS["safe"]
    # The legend's swatches are drawn below the map, one per entry.
    assert image.height > M * 2 + 5 * N


def test_every_cell_has_its_line_and_row_zero_is_at_the_bottom() -> None:
    image = figures.draw(small(0.5 * 2**0.5))
    for k in range(6):
        assert image.getpixel((M + k * N, M + N // 2)) == figures.LINE_COLOUR
        assert image.getpixel((M + N // 2, M + k * N)) == figures.LINE_COLOUR
    assert pixel(image, 4, 0) == figures.COLOURS["obstacle"]  # top left: row 4
    assert pixel(image, 0, 0) != figures.COLOURS["obstacle"]


def test_a_path_is_drawn_through_the_cell_centres() -> None:
    image = figures.draw(small(0.5 * 2**0.5), np.array([[0, 0], [0, 1], [0, 2]], np.int64))
    assert pixel(image, 0, 0) == figures.COLOURS["start"]
    assert pixel(image, 0, 1) == figures.COLOURS["path"]
    assert pixel(image, 0, 2) == figures.COLOURS["goal"]


def test_an_unknown_layer_is_refused() -> None:
    with pytest.raises(ValueError, match="layer"):
        figures.draw(small(1.0), layer="probability")


def test_identical_pictures_are_the_ones_the_page_says_are() -> None:
    tables = json.loads(TABLES.read_text())
    page = DOC.read_text()
    paths = tables["figures"]["paths"]
    png = {p["name"]: (REPO / "docs" / "paper" / f"{p['name']}.png").read_bytes() for p in paths}
    said = 0
    for i, path in enumerate(paths):
        twin = path["same_as"]
        if twin is not None:
            assert png[path["name"]] == png[twin], path["name"]
            assert f"`{path['name']}.png` shows the very same cells as `{twin}.png`" in page
            said += 1
        elif path["length_cm"] is not None:
            same_map = [q for q in paths[:i] if q["length_cm"] is not None]
            assert all(png[path["name"]] != png[q["name"]] for q in same_map), path["name"]
    assert said >= 2  # at least Figure 9's "this method", which is Figure 8's 0.3 / 0.7
