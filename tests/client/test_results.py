"""Typed results read the answers the service builds, field by field.

The service's converters (:mod:`service.convert`) and its JSON encoder make the
answers here from plans of the core, which is the oracle for every value; the
metrics views must have an attribute for every field of the core's dataclasses.
"""

from __future__ import annotations

import dataclasses
import json
import math
from typing import Any

import numpy as np
import pytest
from cpgm_client import LegMetrics, Metrics, SmoothedMetrics
from cpgm_client._results import Path, _View

import cpgm
from service import convert, json_answers


def typed_fields(view: type[_View]) -> set[str]:
    return {name for name in dir(view) if not name.startswith("_") and name != "raw"}


@pytest.mark.parametrize(
    ("view", "core"),
    [
        (Metrics, cpgm.PathMetrics),
        (LegMetrics, cpgm.LegMetrics),
        (SmoothedMetrics, cpgm.SmoothedMetrics),
    ],
)
def test_every_metric_of_the_core_has_a_typed_attribute(view: type[_View], core: Any) -> None:
    assert typed_fields(view) == {field.name for field in dataclasses.fields(core)}


def planned() -> tuple[cpgm.PlanResult, cpgm.OccupancyMap]:
    grid = np.zeros((8, 10), dtype=np.int8)
    grid[2:6, 4] = 1
    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.1, origin=(1.0, 2.0, 0.0))
    cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.05))
    return cpgm.plan(cpgm_map, (0, 0), (7, 9), via=[(6, 2)], goal_yaw=0.5), occupancy


def as_json(value: Any) -> Any:
    """``value`` as the service encodes it (non-finite floats as null)."""
    return json.loads(json_answers.to_json(value))


def assert_same(view: _View, core: Any) -> None:
    for field in dataclasses.fields(core):
        typed, expected = getattr(view, field.name), getattr(core, field.name)
        if isinstance(typed, _View):
            assert_same(typed, expected)
        elif isinstance(typed, tuple):
            assert len(typed) == len(expected)
            for item, core_item in zip(typed, expected, strict=True):
                assert_same(item, core_item)
        elif dataclasses.is_dataclass(expected):
            assert typed == dataclasses.asdict(expected), field.name  # type: ignore[arg-type]
        else:
            assert typed == expected, field.name
            assert type(typed) is type(expected), field.name


def test_metrics_read_the_cores_values() -> None:
    result, _ = planned()
    metrics = Metrics(as_json(result.metrics))
    assert metrics.smoothed is not None
    assert len(metrics.legs) == 2
    assert_same(metrics, result.metrics)


def test_a_null_metric_is_infinite() -> None:
    # The service writes the clearance of a map without obstacles as null if infinite.
    assert math.isinf(SmoothedMetrics({"min_clearance_m": None}).min_clearance_m)


def test_a_path_reads_the_cores_arrays() -> None:
    result, occupancy = planned()
    path = Path.from_wire(as_json(convert.path_to_wire(result, occupancy)))
    np.testing.assert_array_equal(path.cells, result.cells)
    np.testing.assert_array_equal(path.poses, result.poses)
    assert result.smoothed is not None
    assert path.smoothed is not None
    np.testing.assert_array_equal(path.smoothed, result.smoothed.poses)
    assert path.reached.cell == result.reached
    assert (path.reached.x, path.reached.y) == occupancy.cell_center(*result.reached)
    assert path.leg_ends == result.leg_ends
    assert not path.partial
    assert repr(path).startswith(f"Path(<{len(result.cells)} cells>")
