"""The compiled writer of an answer's poses and cells (service/json_answers.py).

Every expectation is the standard library's ``json`` on the same values (plain Python
lists and dicts), never the writer's own output: the JSON written must parse to
exactly the same values, every float to the same double.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import numpy.typing as npt
import pydantic_core
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import cpgm
from service import json_answers
from service.handler import Call, PlanningService
from service.metrics import ServiceMetrics
from service.settings import Settings, ZenohSettings
from service.store import MapStore


def plain_poses(poses: npt.NDArray[np.float64]) -> list[dict[str, float | None]]:
    """What the stdlib writes for these poses: non-finite numbers as null, as the service."""

    def value(v: float) -> float | None:
        return v if math.isfinite(v) else None

    return [{"x": value(x), "y": value(y), "yaw": value(t)} for x, y, t in poses.tolist()]


def reference(values: Any) -> Any:
    """``values`` through the standard library's writer and reader."""
    return json.loads(json.dumps(values, allow_nan=False))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 40), st.just(3))))
def test_poses_parse_to_the_same_doubles_as_the_stdlibs_json(poses: Any) -> None:
    written = json.loads(json_answers.to_json({"poses": json_answers.poses_json(poses)}))
    assert written == reference({"poses": plain_poses(poses)})
    # Same doubles, bit for bit (== would let -0.0 pass for 0.0).
    for pose, row in zip(written["poses"], poses.tolist(), strict=True):
        for key, v in zip(("x", "y", "yaw"), row, strict=True):
            if math.isfinite(v):
                assert math.copysign(1.0, pose[key]) == math.copysign(1.0, v)
                assert pose[key].hex() == v.hex()


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(0, 40), st.just(3))))
def test_poses_numbers_are_the_text_the_rest_of_the_answer_has(poses: Any) -> None:
    # One answer, one way of writing a number: the poses' floats are the very text that
    # pydantic-core writes for every other float of the answer (metrics, goal_reached).
    text = json_answers.poses_json(poses).text
    as_lists = text.replace(b'{"x":', b"[").replace(b',"y":', b",").replace(b',"yaw":', b",")
    as_lists = as_lists.replace(b"}", b"]")
    assert as_lists == pydantic_core.to_json(poses.tolist(), inf_nan_mode="null")


def test_poses_of_every_magnitude_and_no_pose() -> None:
    poses = np.array(
        [[0.0, -0.0, 1e-300], [5e-324, 1.7976931348623157e308, -1.5], [np.nan, np.inf, -np.inf]]
    )
    assert json.loads(json_answers.poses_json(poses).text) == reference(plain_poses(poses))
    assert json_answers.poses_json(np.zeros((0, 3))).text == b"[]"


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.int64, st.tuples(st.integers(0, 40), st.just(2))))
def test_cells_are_the_stdlibs_bytes(cells: Any) -> None:
    expected = json.dumps(cells.tolist(), separators=(",", ":")).encode()
    assert json_answers.cells_json(cells).text == expected


def test_fragments_land_where_they_were_and_strings_stay_strings() -> None:
    poses = np.array([[1.0, 2.0, 0.5], [3.25, -4.0, math.pi]])
    cells = np.array([[7, 8], [9, 10]], np.int64)
    # A request's own text that looks like a placeholder is answered as text.
    lookalike = '"0123456789abcdef0123456789abcdef"'
    answer = {
        "name": lookalike,
        "path": {"cells": json_answers.cells_json(cells), "poses": json_answers.poses_json(poses)},
        "smoothed": {"poses": json_answers.poses_json(poses[:1])},
        "after": [1, None, "x"],
    }
    expected = {
        "name": lookalike,
        "path": {"cells": cells.tolist(), "poses": plain_poses(poses)},
        "smoothed": {"poses": plain_poses(poses[:1])},
        "after": [1, None, "x"],
    }
    body = json_answers.to_json(answer)
    assert json.loads(body) == reference(expected)
    assert body == json.dumps(expected, separators=(",", ":")).encode()


def test_an_unknown_object_is_still_refused() -> None:
    with pytest.raises(Exception, match="not JSON serializable"):
        json_answers.to_json({"x": object()})


def test_a_plans_answer_holds_the_plans_cells_and_poses() -> None:
    grid = np.zeros((30, 40), np.int8)
    grid[5:25, 18] = 1
    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.1)
    service = PlanningService(
        Settings(zenoh=ZenohSettings(enabled=False)), MapStore(1 << 26), ServiceMetrics()
    )
    body = {
        "map": {"grid": grid.tolist(), "resolution": 0.1},
        "robot": {"radius": 0.1},
        "start": {"cell": [2, 2]},
        "goal": {"cell": [27, 37]},
    }
    reply = service.handle(Call("plan", "http", "t", body=json.dumps(body).encode()))
    assert reply.ok, reply.body[:300]
    path = json.loads(reply.body)["path"]
    # The same plan in the core, written by the stdlib.
    cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.1))
    result = cpgm.plan(cpgm_map, (2, 2), (27, 37))
    assert result.smoothed is not None
    assert path["cells"] == reference(result.cells.tolist())
    assert path["poses"] == reference(plain_poses(result.poses))
    assert path["smoothed"]["poses"] == reference(plain_poses(result.smoothed.poses))


def test_many_fragments_each_land_in_its_own_place() -> None:
    # A batch answer holds three fragments a task; each must go where its value was.
    rows = [np.array([[float(i), -float(i), i / 7.0]]) for i in range(120)]
    answer = [{"task": i, "poses": json_answers.poses_json(p)} for i, p in enumerate(rows)]
    expected = [{"task": i, "poses": plain_poses(p)} for i, p in enumerate(rows)]
    assert json.loads(json_answers.to_json(answer)) == reference(expected)
