"""cpgm.updates: the incremental CPGM update is bit-identical to a full build of the new map."""

from __future__ import annotations

from typing import Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cpgm
from cpgm import (
    CellPatch,
    CirclePatch,
    Cpgm,
    CpgmParams,
    InvalidInput,
    OccupancyMap,
    PolygonPatch,
    Robot,
    apply_patches,
    build_cpgm,
    update_cpgm,
    with_obstacles,
)
from cpgm._kernels import layers as layers_kernel
from cpgm.costmap import layer_rule
from cpgm.patches import GridBuffers
from cpgm.updates import LayerBuffers
from tests.cpgm import reference
from tests.cpgm.scenes import map_patches

ROW_PASSES = {"measured": layers_kernel.MEASURED, "envelope": 0, "window": 1 << 30}


def full_build(occupancy: OccupancyMap, like: Cpgm, row_pass: str) -> Cpgm:
    """A build from nothing, with one row pass forced (the kernels' seam for benchmarks)."""
    built = build_cpgm(occupancy, like.robot, like.params)
    if row_pass == "measured":
        return built
    window, rule = layer_rule(occupancy, like.robot, like.params)
    height, width = occupancy.shape
    out = layers_kernel.Layers(
        np.empty((height, width), np.uint8),
        np.empty((height, width), np.float32),
        np.empty((height, width), np.float32),
        np.empty((height + 2, width + 2), np.float32),
    )
    layers_kernel.build_layers(occupancy.blocked, window, rule, out, ROW_PASSES[row_pass])
    return Cpgm(
        occupancy, like.robot, like.params, out.probability, out.zone, out.distance, 0.0, out.search
    )


def assert_bit_identical(updated: Cpgm, built: Cpgm) -> None:
    for name in ("zone", "probability", "distance_m", "search_costs", "passable_minima"):
        got, expected = getattr(updated, name), getattr(built, name)
        assert (got.dtype, got.shape) == (expected.dtype, expected.shape), name
        assert got.tobytes() == expected.tobytes(), name
    assert updated.p_min == built.p_min
    assert updated.map.map_id == built.map.map_id
    assert updated.cpgm_id == built.cpgm_id


# ------------------------------------------------------------------------ properties
@settings(max_examples=250, deadline=None)
@given(grid=reference.occupancy_grids(max_side=48), data=st.data())
def test_updates_equal_a_full_build_of_the_new_map_bit_for_bit(
    grid: np.ndarray, data: st.DataObject
) -> None:
    resolution = data.draw(st.sampled_from(reference.RESOLUTIONS), label="resolution")
    ri, rw = data.draw(reference.robot_radii(resolution), label="radii")
    choice = data.draw(reference.cpgm_choices(resolution), label="cpgm")
    unknown = data.draw(st.sampled_from(reference.UNKNOWN_POLICIES), label="unknown")
    occupancy = OccupancyMap.from_grid(grid, resolution, (0.0, 0.0, 0.0), unknown)
    cpgm_map = build_cpgm(occupancy, Robot(ri, rw), choice.params())
    in_place = data.draw(st.booleans(), label="in place")
    grid_buffers = GridBuffers.copy_of(occupancy) if in_place else None
    layer_buffers = LayerBuffers.copy_of(cpgm_map) if in_place else None
    # A chain of updates: each applies to the last one's result, as versions do.
    for step in range(data.draw(st.integers(1, 3), label="updates")):
        patches = data.draw(map_patches(occupancy.shape, resolution), label=f"patches {step}")
        if grid_buffers is not None:  # the buffers now hold the last version: copy them
            grid_buffers, layer_buffers = (
                GridBuffers.copy_of(occupancy),
                LayerBuffers.copy_of(cpgm_map),
            )
        change = apply_patches(occupancy, patches, into=grid_buffers)
        row_pass = data.draw(st.sampled_from(sorted(ROW_PASSES)), label="update's row pass")
        update = update_cpgm(
            cpgm_map, change, into=layer_buffers, envelope_from=ROW_PASSES[row_pass]
        )
        built_with = data.draw(st.sampled_from(sorted(ROW_PASSES)), label="build's row pass")
        assert_bit_identical(update.cpgm, full_build(change.map, cpgm_map, built_with))
        # Nothing outside the recomputed rectangles changed.
        outside = np.ones(occupancy.shape, np.bool_)
        for r0, r1, c0, c1 in update.recomputed:
            outside[r0:r1, c0:c1] = False
        assert (update.cpgm.zone[outside] == cpgm_map.zone[outside]).all()
        occupancy, cpgm_map = change.map, update.cpgm


@pytest.mark.parametrize("seed", range(4))
def test_updated_layers_match_the_scipy_oracle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = (rng.random((60, 70)) < 0.03).astype(np.int8)
    grid[rng.random(grid.shape) < 0.02] = -1
    resolution, ri, rw = 0.05, 0.1, 0.15 + 0.05 * seed
    mode: Literal["exponential", "zoned"] = "exponential" if seed % 2 == 0 else "zoned"
    occupancy = OccupancyMap.from_grid(grid, resolution)
    cpgm_map = build_cpgm(occupancy, Robot(ri, rw), CpgmParams(mode=mode))
    change = apply_patches(
        occupancy,
        [
            CellPatch(0, 0, 70, 3, [100] * 210),  # a wall along the bottom edge
            PolygonPatch([(1.0, 1.0), (2.0, 1.1), (1.5, 2.5)], "occupied"),
            CirclePatch(3.4, 2.9, 0.4, "free"),  # clearing reaches the top right corner
        ],
    )
    updated = update_cpgm(cpgm_map, change).cpgm
    expected = reference.reference_layers(
        reference.blocked_mask(change.map.cells, "obstacle"), resolution, ri, rw, mode=mode
    )
    np.testing.assert_array_equal(updated.zone, expected.zone)
    np.testing.assert_allclose(updated.probability, expected.probability, rtol=1e-6)
    np.testing.assert_allclose(updated.distance_m, expected.distance_m, rtol=1e-6)


# ------------------------------------------------------------------------- hand cases
def test_an_update_recomputes_the_band_of_the_look_radius_only() -> None:
    occupancy = OccupancyMap.from_grid(np.zeros((40, 50), np.int8), 1.0)
    cpgm_map = build_cpgm(occupancy, Robot.circle(2.0))  # look radius 4 cells
    change = apply_patches(occupancy, [CellPatch(20, 10, 3, 2, [100] * 6)])
    update = update_cpgm(cpgm_map, change)
    # Rows 10..11, columns 20..22, grown by 4 cells.
    assert update.recomputed == ((6, 16, 16, 27),)
    assert_bit_identical(update.cpgm, build_cpgm(change.map, cpgm_map.robot, cpgm_map.params))


def test_removing_the_last_obstacle_keeps_p_min_exact() -> None:
    occupancy = OccupancyMap.from_grid([[0, 0, 0, 0, 1]], 1.0)
    cpgm_map = build_cpgm(occupancy, Robot.circle(1.0), CpgmParams(mode="zoned"))
    assert cpgm_map.p_min == pytest.approx(0.3)
    cleared = apply_patches(occupancy, [CellPatch(4, 0, 1, 1, [0])])
    update = update_cpgm(cpgm_map, cleared).cpgm
    assert update.p_min == build_cpgm(cleared.map, cpgm_map.robot, cpgm_map.params).p_min
    full = apply_patches(occupancy, [CellPatch(0, 0, 5, 1, [100] * 5)])
    assert update_cpgm(cpgm_map, full).cpgm.p_min == 0.0  # no passable cell left


def test_an_update_is_refused_for_another_maps_cpgm() -> None:
    one = OccupancyMap.from_grid([[0, 0]])
    other = OccupancyMap.from_grid([[0, 1]])
    change = apply_patches(other, [CellPatch(0, 0, 1, 1, [100])])
    with pytest.raises(InvalidInput, match="not made to this CPGM's map"):
        update_cpgm(build_cpgm(one, Robot.circle(0.0)), change)


def test_obstacles_for_one_plan_leave_the_cpgm_and_its_map_as_they_were() -> None:
    occupancy = OccupancyMap.from_grid(np.zeros((20, 20), np.int8), 0.1)
    cpgm_map = build_cpgm(occupancy, Robot.circle(0.2))
    zone = cpgm_map.zone.copy()
    obstacles: list[PolygonPatch | CirclePatch] = [
        CirclePatch(1.0, 1.0, 0.3, "free"),
        PolygonPatch([(0.0, 0.0), (0.5, 0.0), (0.0, 0.5)]),
    ]
    blocked = with_obstacles(cpgm_map, obstacles)
    assert (cpgm_map.zone == zone).all()
    assert not cpgm_map.map.blocked.any()
    # Every obstacle is occupied whatever value it was given.
    grid = np.zeros((20, 20), np.int8)
    rows, cols = np.indices(grid.shape)
    grid[((cols + 0.5) * 0.1 - 1.0) ** 2 + ((rows + 0.5) * 0.1 - 1.0) ** 2 <= 0.09 + 1e-12] = 1
    grid[(cols + 0.5) / 5 + (rows + 0.5) / 5 < 1.0] = 1
    assert_bit_identical(blocked, build_cpgm(OccupancyMap.from_grid(grid, 0.1), cpgm_map.robot))


@settings(max_examples=60, deadline=None)
@given(grid=reference.occupancy_grids(max_side=40), data=st.data())
def test_an_obstacle_space_reused_plan_after_plan_gives_what_a_fresh_copy_gives(
    grid: np.ndarray, data: st.DataObject
) -> None:
    resolution = 0.1
    ri, rw = data.draw(reference.robot_radii(resolution), label="radii")
    maps = [
        OccupancyMap.from_grid(grid, resolution),
        OccupancyMap.from_grid(grid[::-1], resolution),
    ]
    costmaps = [build_cpgm(m, Robot(ri, rw)) for m in maps]
    zones = [c.zone.copy() for c in costmaps]
    space = cpgm.ObstacleSpace()
    for step in range(data.draw(st.integers(1, 4), label="plans")):
        cpgm_map = costmaps[data.draw(st.integers(0, 1), label=f"base {step}")]
        shapes = data.draw(map_patches(cpgm_map.shape, resolution), label=f"obstacles {step}")
        obstacles = [p for p in shapes if not isinstance(p, CellPatch)]
        reused = space.apply(cpgm_map, obstacles)
        assert_bit_identical(reused, with_obstacles(cpgm_map, obstacles))
    for cpgm_map, zone in zip(costmaps, zones, strict=True):  # the bases never change
        np.testing.assert_array_equal(cpgm_map.zone, zone)
