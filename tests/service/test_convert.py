"""Wire models to core objects and back, in one place."""

from __future__ import annotations

import base64
import dataclasses
import json
import math
import re

import numpy as np
import pydantic
import pytest

import cpgm
from service import convert, models
from service.errors import PayloadTooLarge, RequestValidationError
from tests.support.bodies import small_grid
from tests.support.checks import valid


def grid_map(grid: list[list[int]], **fields: object) -> models.GridMap:
    return models.GridMap.model_validate({"grid": grid, "resolution": 1.0, **fields})


def test_grid_and_ros_data_in_both_encodings_are_the_same_map() -> None:
    grid = [[0, 1, -1], [0, 0, 1]]
    ros_values = [0, 100, -1, 0, 0, 100]
    raw = np.array(ros_values, dtype=np.int8).tobytes()
    maps = [
        convert.occupancy_from_wire(grid_map(grid, resolution=0.1), 100),
        convert.occupancy_from_wire(
            models.RosMap(data=ros_values, width=3, height=2, resolution=0.1), 100
        ),
        convert.occupancy_from_wire(
            models.RosMap(data=base64.b64encode(raw).decode(), width=3, height=2, resolution=0.1),
            100,
        ),
    ]
    assert len({m.map_id for m in maps}) == 1
    assert maps[0].counts() == {"free": 3, "occupied": 2, "unknown": 1}


def test_the_origin_and_unknown_policy_reach_the_core() -> None:
    spec = grid_map([[0, -1]], resolution=0.5, origin={"x": 1.0, "y": 2.0, "yaw": 0.25})
    occupancy = convert.occupancy_from_wire(spec, 100)
    assert occupancy.origin == cpgm.Pose2D(1.0, 2.0, 0.25)
    assert occupancy.resolution == 0.5
    freed = convert.occupancy_from_wire(grid_map([[0, -1]], unknown="free"), 100)
    assert not freed.blocked.any()
    assert convert.occupancy_from_wire(grid_map([[0, -1]]), 100).blocked.tolist() == [[False, True]]


def test_the_cell_limit_is_checked_before_the_map_is_built() -> None:
    with pytest.raises(PayloadTooLarge) as raised:
        convert.occupancy_from_wire(grid_map([[0] * 5] * 5), 24)
    assert raised.value.details == {"cells": 25, "max_cells": 24}
    # Even a ragged grid is measured by its widest row, so no oversized map slips through.
    with pytest.raises(PayloadTooLarge):
        convert.occupancy_from_wire(grid_map([[0], [0] * 30]), 24)
    with pytest.raises(PayloadTooLarge):
        convert.occupancy_from_wire(models.RosMap(data="", width=5, height=5, resolution=0.1), 24)
    assert convert.occupancy_from_wire(grid_map([[0] * 4] * 6), 24).shape == (6, 4)


def test_data_that_is_not_base64_is_a_validation_error() -> None:
    with pytest.raises(RequestValidationError):
        convert.occupancy_from_wire(
            models.RosMap(data="@@@@", width=1, height=3, resolution=0.1), 100
        )


def test_timeout_is_capped_at_the_servers_maximum() -> None:
    def timeout(value: float | None) -> float | None:
        spec = models.PlannerSpec(timeout_ms=value)
        return convert.planner_params_from_wire(spec, 1000.0).timeout_ms

    assert timeout(5.0) == 5.0
    assert timeout(5000.0) == 1000.0
    assert timeout(None) == 1000.0


def test_planner_and_cpgm_fields_reach_the_core() -> None:
    planner = convert.planner_params_from_wire(
        models.PlannerSpec(
            mu1=0.5,
            mu2=0.5,
            gamma=0.9,
            heuristic=cpgm.Heuristic.OCTILE,
            diagonal=False,
            max_expansions=9,
        ),
        60_000.0,
    )
    assert (planner.mu1, planner.mu2, planner.gamma) == (0.5, 0.5, 0.9)
    assert (planner.heuristic, planner.diagonal, planner.max_expansions) == (
        cpgm.Heuristic.OCTILE,
        False,
        9,
    )
    params = convert.cpgm_params_from_wire(
        models.CpgmSpec(mode="zoned", danger_factor=1.2, safe_factor=3.0, zone_values=(1, 0.5, 0))
    )
    assert (params.mode, params.danger_factor, params.safe_factor) == ("zoned", 1.2, 3.0)
    assert tuple(params.zone_values) == (1.0, 0.5, 0.0)


def test_robots() -> None:
    assert convert.robot_from_wire(models.CircleRobot(radius=0.3)) == cpgm.Robot(0.3, 0.3)
    assert convert.robot_from_wire(
        models.RadiiRobot(inscribed_radius=0.1, circumscribed_radius=0.4)
    ) == cpgm.Robot(0.1, 0.4)
    # A 0.6 x 0.4 m rectangle centred on the origin: Ri = 0.2 (long side), Rw = half diagonal.
    rectangle = [(0.3, 0.2), (-0.3, 0.2), (-0.3, -0.2), (0.3, -0.2)]
    robot = convert.robot_from_wire(models.FootprintRobot(footprint=rectangle))
    assert robot.inscribed_radius == pytest.approx(0.2)
    assert robot.circumscribed_radius == pytest.approx(math.hypot(0.3, 0.2))


def test_world_points_on_a_rotated_map() -> None:
    # yaw = 90 degrees: the map's column axis points along world +y, its row axis along -x.
    # Cell [0, 2] has its centre 2.5 cells along +y and 0.5 cells along -x of the origin.
    occupancy = convert.occupancy_from_wire(
        grid_map([[0] * 4] * 3, resolution=1.0, origin={"x": 1.0, "y": 2.0, "yaw": math.pi / 2}),
        100,
    )
    point = models.WorldPoint(x=1.0 - 0.5, y=2.0 + 2.5)
    assert convert.cell_from_wire(point, occupancy, "goal") == (0, 2)
    assert convert.cell_from_wire(models.CellPoint(cell=(2, 3)), occupancy, "start") == (2, 3)
    with pytest.raises(cpgm.StartOutOfBounds):
        convert.cell_from_wire(models.WorldPoint(x=1.5, y=2.5), occupancy, "start")


def test_layers_in_both_encodings() -> None:
    cpgm_map = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(small_grid(), 0.1), cpgm.Robot.circle(0.1)
    )
    encoded = convert.layers_to_wire(cpgm_map, ["zone", "distance", "probability"], "base64")
    assert list(encoded) == ["zone", "distance", "probability"]
    zone = valid(models.Base64Layer, encoded["zone"])
    assert zone["dtype"] == "uint8"
    assert zone["shape"] == (6, 8)
    assert np.frombuffer(base64.b64decode(zone["data"]), "u1").reshape(6, 8).tolist() == (
        cpgm_map.zone.tolist()
    )
    distance = valid(models.Base64Layer, encoded["distance"])
    assert distance["dtype"] == "float32"
    decoded = np.frombuffer(base64.b64decode(distance["data"]), "<f4").reshape(6, 8)
    np.testing.assert_array_equal(decoded, cpgm_map.distance_m)

    listed = convert.layers_to_wire(cpgm_map, ["distance"], "list")["distance"]
    assert isinstance(listed, list)
    expected = [[None if math.isinf(v) else float(v) for v in row] for row in cpgm_map.distance_m]
    assert listed == expected
    assert any(v is None for row in listed for v in row)


def test_the_wire_metrics_are_the_cores_with_this_requests_build_time() -> None:
    cpgm_map = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid([[0, 0, 0]], 1.0), cpgm.Robot.circle(0.5)
    )
    result = cpgm.plan(cpgm_map, (0, 0), (0, 2))
    # No obstacle on the map: the clearance is to its edge, finite, never null.
    assert result.metrics.min_clearance_m == 1.0
    metrics = convert.metrics_to_wire(result.metrics, 1.25)
    assert metrics.build_ms == 1.25
    assert dataclasses.replace(metrics, build_ms=result.metrics.build_ms) == result.metrics


def test_a_collision_state_sets_the_zone_boundaries_alone() -> None:
    spec = models.CpgmSpec.model_validate_json('{"collision_state": 1, "mode": "zoned"}')
    params = convert.cpgm_params_from_wire(spec)
    assert params == cpgm.CpgmParams.collision_state(1, mode="zoned")
    assert (params.fatal_radius, params.danger_factor, params.safe_factor) == ("inscribed", 1, 1.5)
    with pytest.raises(pydantic.ValidationError, match="collision_state sets danger_factor"):
        models.CpgmSpec.model_validate_json('{"collision_state": 3, "danger_factor": 1.5}')


# ------------------------------------------------------------------------ live maps
def update_request(*patches: dict[str, object]) -> models.UpdateRequest:
    return models.UpdateRequest.model_validate_json(json.dumps({"patches": list(patches)}))


def test_patches_in_list_and_base64_forms_are_the_same_patch() -> None:
    values = [100, 0, -1, 70]
    raw = base64.b64encode(np.array(values, np.int8).tobytes()).decode()
    request = update_request(
        {"x": 1, "y": 0, "width": 2, "height": 2, "data": values},
        {"x": 1, "y": 0, "width": 2, "height": 2, "data": raw},
        {"polygon": [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], "value": "unknown"},
        {"circle": {"x": 1.0, "y": 1.0, "radius": 0.5}},
    )
    patches = convert.patches_from_wire(request.patches, max_cells=100, max_patches=4)
    first, second, polygon, circle = patches
    assert isinstance(first, cpgm.CellPatch)
    assert isinstance(second, cpgm.CellPatch)
    assert first.data.tolist() == second.data.tolist() == values
    assert isinstance(polygon, cpgm.PolygonPatch)
    assert polygon.value == "unknown"
    assert isinstance(circle, cpgm.CirclePatch)
    assert circle.value == "occupied"


def test_too_many_patches_too_large_a_patch_or_bad_base64_are_refused() -> None:
    cell = {"x": 0, "y": 0, "width": 1, "height": 1, "data": [0]}
    with pytest.raises(PayloadTooLarge, match="3 patches is over the limit of 2"):
        convert.patches_from_wire(update_request(cell, cell, cell).patches, 100, 2)
    big = {"x": 0, "y": 0, "width": 20, "height": 20, "data": "AAAA"}
    with pytest.raises(PayloadTooLarge):
        convert.patches_from_wire(update_request(big).patches, 100, 2)
    bad = {"x": 0, "y": 0, "width": 1, "height": 1, "data": "not base64!"}
    with pytest.raises(RequestValidationError, match=r"patches\[0\].data is not valid base64"):
        convert.patches_from_wire(update_request(bad).patches, 100, 2)
    short = {"x": 0, "y": 0, "width": 2, "height": 1, "data": [0]}
    with pytest.raises(cpgm.InvalidInput, match="patch 0: patch data has 1 values"):
        convert.patches_from_wire(update_request(short).patches, 100, 2)


def test_a_patch_in_no_known_form_is_refused_with_the_forms() -> None:
    with pytest.raises(pydantic.ValidationError, match=re.escape('a patch must be {"x", "y"')):
        update_request({"rectangle": [0, 0, 1, 1]})
    with pytest.raises(pydantic.ValidationError, match="exactly one of"):
        models.ValidateRequest.model_validate_json(
            json.dumps({"robot": {"radius": 0.1}, "path": {"cells": [[0, 0]]}})
        )


def test_an_update_answers_its_version_ids_box_and_cpgms() -> None:
    live = cpgm.LiveMap(cpgm.OccupancyMap.from_grid(np.zeros((4, 5), np.int8)))
    with live.acquire() as version:
        parent = live.cpgm(version, cpgm.Robot.circle(0.5), cpgm.CpgmParams())
    update = live.update([cpgm.CellPatch(1, 2, 2, 1, [100, 100])])
    answer = convert.update_to_wire("floor", update, durable=False)
    assert answer["version"] == 2
    assert answer["changed_cells"] == 2
    assert answer["changed_bbox"] == {"x": 1, "y": 2, "width": 2, "height": 1}
    assert answer["parent_map_id"] == parent.map.map_id
    assert answer["map_id"] == cpgm.OccupancyMap(update.version.map.cells).map_id
    (carried,) = answer["cpgms"]
    assert carried["parent_cpgm_id"] == parent.cpgm_id
    assert carried["cpgm_id"] == update.version.cpgms()[0].cpgm_id != parent.cpgm_id


def test_validation_takes_the_poses_a_plan_answers() -> None:
    cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid([[0, 0, 1]], 0.5), cpgm.Robot.circle(0))
    request = models.ValidateRequest.model_validate_json(
        json.dumps(
            {
                "map_id": cpgm_map.map.map_id,
                "robot": {"radius": 0.0},
                "path": {"poses": [{"x": 0.25, "y": 0.25, "yaw": 0.0}, {"x": 1.25, "y": 0.25}]},
            }
        )
    )
    answer = convert.validity_to_wire(cpgm_map, convert.validate_from_wire(cpgm_map, request))
    assert answer["valid"] is False
    assert answer["invalid_indices"] == [1]
    assert answer["first_invalid_index"] == 1
    assert answer["max_probability"] == 1.0
