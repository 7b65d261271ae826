"""cpgm.validation: Nav2's IsPathValid on cells and poses, against the layers read directly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpgm import (
    CpgmParams,
    InvalidInput,
    OccupancyMap,
    Robot,
    build_cpgm,
    validate_path,
)
from tests.cpgm import reference

GRID = [
    [0, 0, 0, 0, 0, 0],
    [0, 0, 0, 1, 0, 0],
    [0, 0, 0, 0, 0, 0],
]


def test_a_path_through_obstacle_fatal_or_outside_cells_is_invalid_at_those_points() -> None:
    cpgm_map = build_cpgm(
        OccupancyMap.from_grid(GRID, 1.0), Robot.circle(1.0), CpgmParams(mode="zoned")
    )
    # Zones: [1, 3] obstacle, its 4-neighbours fatal (D = 1), diagonals danger (D = 1.41).
    path = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (2, 4), (2, 5), (3, 5)]
    validity = validate_path(cpgm_map, cells=path)
    assert not validity.valid
    assert validity.invalid_indices.tolist() == [3, 4, 7]
    assert validity.first_invalid == 3
    assert validity.max_probability == 1.0
    # A threshold makes danger cells (0.8) invalid too, and caution ones (0.5) pass.
    strict = validate_path(cpgm_map, cells=[(0, 0), (0, 1), (0, 2), (2, 2)], max_probability=0.5)
    assert strict.invalid_indices.tolist() == [2, 3]
    np.testing.assert_allclose(strict.max_probability, 0.8)
    fine = validate_path(cpgm_map, cells=[(0, 0), (1, 1)], max_probability=0.5)  # D = 2: caution
    assert fine.valid
    assert fine.first_invalid is None
    assert fine.max_probability == pytest.approx(0.5)


def test_poses_are_read_in_the_maps_frame() -> None:
    occupancy = OccupancyMap.from_grid(GRID, 0.5, origin=(10.0, 20.0, 0.0))
    cpgm_map = build_cpgm(occupancy, Robot.circle(0.0))
    poses = [(10.25, 20.25, 0.0), (11.75, 20.75, 1.0), (9.0, 20.0, 0.0), (11.5, 21.49, 0.0)]
    validity = validate_path(cpgm_map, poses=poses)
    # [0, 0] free, [1, 3] the obstacle, then outside the map, then [2, 3] free.
    assert validity.cells.tolist() == [[0, 0], [1, 3], [0, -2], [2, 3]]
    assert validity.invalid_indices.tolist() == [1, 2]


@pytest.mark.parametrize(
    ("kwargs", "says"),
    [
        ({}, "as cells or as poses"),
        ({"cells": [(0, 0)], "poses": [(0.0, 0.0)]}, "as cells or as poses"),
        ({"cells": []}, "non-empty"),
        ({"cells": [(0.5, 0)]}, "integer"),
        ({"poses": [(0.0, float("nan"))]}, "finite"),
        ({"poses": [(0.0,)]}, "2 or 3 numbers"),
        ({"cells": [(0, 0)], "max_probability": 1.5}, "in \\[0, 1\\]"),
    ],
)
def test_bad_paths_are_refused(kwargs: dict[str, object], says: str) -> None:
    cpgm_map = build_cpgm(OccupancyMap.from_grid(GRID), Robot.circle(0.0))
    with pytest.raises(InvalidInput, match=says):
        validate_path(cpgm_map, **kwargs)  # type: ignore[arg-type]


@settings(max_examples=80, deadline=None)
@given(grid=reference.occupancy_grids(max_side=30), data=st.data())
def test_validity_is_what_the_reference_layers_say(grid: np.ndarray, data: st.DataObject) -> None:
    resolution = 0.1
    ri, rw = data.draw(reference.robot_radii(resolution), label="radii")
    cpgm_map = build_cpgm(OccupancyMap.from_grid(grid, resolution), Robot(ri, rw))
    layers = reference.reference_layers(
        reference.blocked_mask(grid, "obstacle"), resolution, ri, rw
    )
    height, width = grid.shape
    cells = data.draw(
        st.lists(
            st.tuples(st.integers(-2, height + 1), st.integers(-2, width + 1)),
            min_size=1,
            max_size=40,
        ),
        label="path",
    )
    limit = data.draw(st.none() | st.floats(0.0, 1.0), label="max_probability")
    validity = validate_path(cpgm_map, cells=cells, max_probability=limit)
    expected, worst = [], 0.0
    for index, (r, c) in enumerate(cells):
        if not (0 <= r < height and 0 <= c < width):
            expected.append(index)
            worst = 1.0
            continue
        p = float(layers.probability[r, c])
        worst = max(worst, p)
        if not layers.passable[r, c] or (
            limit is not None and layers.probability[r, c] > np.float32(limit)
        ):
            expected.append(index)
    assert validity.invalid_indices.tolist() == expected
    assert validity.max_probability == pytest.approx(worst, rel=1e-6)
