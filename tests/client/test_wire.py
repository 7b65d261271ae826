"""Python values to the wire and back, checked against what the service reads and writes.

The service's own parsing (its pydantic models and :mod:`service.convert`) is the
oracle: a map the client encodes must become the same occupancy map, with the
same ``map_id``, as the grid it came from; layers the service encodes must
decode to the core's arrays, in both encodings.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pydantic
import pytest
from cpgm_client import Cell, OccupancyGrid, Point, PointLike, Task
from cpgm_client._wire import (
    decode_layer,
    decode_layers,
    map_to_wire,
    point_to_wire,
    robot_to_wire,
    task_to_wire,
)

import cpgm
from service import convert, models
from tests.support.bodies import small_grid

MAX_CELLS = 1 << 24


def parse(shape: Any, value: Any) -> Any:
    """``value`` sent as JSON and read as the service reads it (strict models)."""
    return pydantic.TypeAdapter(shape).validate_json(json.dumps(value))


def occupancy(map_wire: dict[str, Any]) -> cpgm.OccupancyMap:
    """The map the service builds from a ``map`` object."""
    return convert.occupancy_from_wire(parse(models.MapSpec, map_wire), MAX_CELLS)


def test_a_grid_is_sent_as_ros_data_and_read_back_the_same() -> None:
    grid = np.array(small_grid(), dtype=np.int8)
    grid[0, 7] = -1
    wire = OccupancyGrid(grid, 0.1, origin=(1.0, -2.0, 0.5), unknown="free").to_wire()
    assert set(wire) == {"data", "width", "height", "resolution", "origin", "unknown"}
    read = occupancy(wire)
    expected = cpgm.OccupancyMap.from_grid(grid, 0.1, (1.0, -2.0, 0.5), "free")
    np.testing.assert_array_equal(read.cells, grid)
    assert read.map_id == expected.map_id


def test_a_bare_array_and_booleans_are_grids_too() -> None:
    occupied = np.zeros((3, 4), dtype=bool)
    occupied[1, 2] = True
    read = occupancy(map_to_wire(occupied))
    assert read.resolution == 0.05
    np.testing.assert_array_equal(read.cells, occupied.astype(np.int8))
    assert occupancy(map_to_wire(occupied.astype(np.int64))).map_id == read.map_id


def test_ros_data_given_as_bytes_or_an_array_is_encoded() -> None:
    values = np.array([[0, 100, -1], [0, 0, 70]], dtype=np.int8)
    for data in (values.tobytes(), values):
        wire = map_to_wire({"data": data, "width": 3, "height": 2, "resolution": 0.1})
        assert isinstance(wire["data"], str)
        np.testing.assert_array_equal(occupancy(wire).cells, [[0, 1, -1], [0, 0, 1]])


@pytest.mark.parametrize(
    "cells", [np.zeros((2, 2)), np.full((2, 2), 2), np.zeros(3, dtype=np.int8), np.zeros((0, 2))]
)
def test_maps_the_service_would_refuse_are_refused_here(cells: np.ndarray[Any, Any]) -> None:
    with pytest.raises(ValueError, match="map"):
        OccupancyGrid(cells).to_wire()


def test_points() -> None:
    for value, expected in [
        ((2, 3), {"cell": [2, 3]}),
        ((np.int64(2), np.int32(3)), {"cell": [2, 3]}),
        (Cell(2, 3, yaw=-1.0), {"cell": [2, 3], "yaw": -1.0}),
        (Point(0.35, 0.45), {"x": 0.35, "y": 0.45}),
        (Point(1, 2, 0.5), {"x": 1.0, "y": 2.0, "yaw": 0.5}),
        ({"x": 0.1, "y": 0.2}, {"x": 0.1, "y": 0.2}),
    ]:
        wire = point_to_wire(value)  # type: ignore[arg-type]
        assert wire == expected
        parse(models.PointSpec, wire)


@pytest.mark.parametrize("value", [(0.35, 0.45), (1, 2, 3), (True, 1), "a"])
def test_ambiguous_points_are_refused(value: Any) -> None:
    with pytest.raises(TypeError, match="Point"):
        point_to_wire(value)


def test_robots() -> None:
    square = [(0.2, 0.2), (-0.2, 0.2), (-0.2, -0.2), (0.2, -0.2)]
    cases: list[tuple[Any, cpgm.Robot]] = [
        (0.3, cpgm.Robot.circle(0.3)),
        (0, cpgm.Robot.circle(0.0)),
        ((0.2, 0.3), cpgm.Robot(0.2, 0.3)),
        (np.array(square), cpgm.Robot.from_footprint(square)),
        ({"radius": 0.1}, cpgm.Robot.circle(0.1)),
    ]
    for value, expected in cases:
        parsed = parse(models.RobotSpec, robot_to_wire(value))
        assert convert.robot_from_wire(parsed) == expected
    refused: list[Any] = [True, "0.3", [(0.0, 1.0)], (1.0, 2.0, 3.0)]
    for value in refused:
        with pytest.raises(TypeError, match="robot"):
            robot_to_wire(value)


def test_tasks() -> None:
    via: list[PointLike] = [Cell(1, 1), (2, 2)]
    assert task_to_wire(Task((0, 0), Point(0.5, 0.5), via)) == task_to_wire(
        ((0, 0), Point(0.5, 0.5), via)
    )
    wire = task_to_wire(((0, 0), (5, 7), via))
    assert wire["via"] == [{"cell": [1, 1]}, {"cell": [2, 2]}]
    parse(models.Task, wire)


@pytest.mark.parametrize("encoding", ["base64", "list"])
def test_layers_decode_to_the_cores_arrays(encoding: Any) -> None:
    grid = np.zeros((5, 7), dtype=np.int8)
    grid[2, 1:5] = 1
    grid[4, 6] = -1
    cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(grid, 0.1), cpgm.Robot.circle(0.1))
    wire = convert.layers_to_wire(cpgm_map, ["probability", "zone", "distance"], encoding)
    layers = decode_layers(wire)  # type: ignore[arg-type]
    arrays: dict[str, np.ndarray[Any, Any]] = {
        "probability": cpgm_map.probability,
        "zone": cpgm_map.zone,
        "distance": cpgm_map.distance_m,
    }
    for name, expected in arrays.items():
        assert layers[name].dtype == expected.dtype, name
        np.testing.assert_array_equal(layers[name], expected, err_msg=name)


def test_an_infinite_distance_survives_both_encodings() -> None:
    cpgm_map = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(np.zeros((2, 3), np.int8), 0.1), cpgm.Robot.circle(0.0)
    )
    assert math.isinf(float(cpgm_map.distance_m[0, 0]))
    for encoding in ("base64", "list"):
        wire = convert.layers_to_wire(cpgm_map, ["distance"], encoding)
        np.testing.assert_array_equal(
            decode_layer("distance", wire["distance"]), cpgm_map.distance_m
        )
