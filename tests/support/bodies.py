"""Request bodies, and the maps they carry."""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np
import numpy.typing as npt

from tests.support.checks import Json

__all__ = [
    "FULL_EXAMPLE",
    "LONG_PLAN_LEGS",
    "encode",
    "long_plan",
    "maps_body",
    "open_map",
    "plan_body",
    "ros_data",
    "ros_map",
    "small_grid",
]

FULL_EXAMPLE: Json = {
    "map": {
        "grid": [[0, 0, 1], [0, 0, 0]],
        "resolution": 0.05,
        "origin": {"x": 0.0, "y": 0.0, "yaw": 0.0},
        "unknown": "obstacle",
    },
    "robot": {"radius": 0.2},
    "cpgm": {
        "mode": "exponential",
        "danger_factor": 1.5,
        "safe_factor": 2.0,
        "decay": None,
        "zone_values": [0.8, 0.5, 0.3],
        "fatal_radius": "circumscribed",
        "collision_state": None,
    },
    "planner": {
        "mu1": 0.3,
        "mu2": 0.7,
        "gamma": None,
        "heuristic": "model",
        "diagonal": True,
        "corner_cutting": False,
        "max_expansions": None,
        "timeout_ms": 5000,
        "goal_tolerance_m": 0.0,
        "allow_start_in_fatal": False,
        "fatal_step_cost": 1.0,
        "allow_partial": False,
        "smooth": True,
        "landmarks": 8,
    },
    "start": {"cell": [0, 0], "yaw": None},
    "goal": {"x": 0.125, "y": 0.075, "yaw": None},
    "via": [],
    "layers": ["probability", "zone"],
    "layer_encoding": "base64",
}
"""A ``/plan`` body with every field spelled out at its documented default."""


def encode(body: Json | bytes | None) -> bytes | None:
    if body is None or isinstance(body, bytes):
        return body
    return json.dumps(body).encode()


def ros_data(grid: npt.ArrayLike) -> str:
    """``grid`` (0 free, 1 occupied, -1 unknown; or booleans) as base64 ROS ``data``.

    Occupied cells are 100, free 0, unknown -1, as map_server writes them.
    """
    cells = np.asarray(grid).astype(np.int8)
    values = np.where(cells == 1, 100, np.where(cells == -1, -1, 0)).astype(np.int8)
    return base64.b64encode(values.tobytes()).decode("ascii")


def ros_map(grid: npt.ArrayLike, resolution: float = 0.05) -> Json:
    """A ``map`` object in the ROS ``data`` form (base64), for ``grid`` as :func:`ros_data`."""
    height, width = np.shape(grid)
    return {"data": ros_data(grid), "width": width, "height": height, "resolution": resolution}


def open_map(size: int) -> Json:
    """A free ``size`` x ``size`` map (ROS ``data`` form, base64): :func:`long_plan`'s."""
    return ros_map(np.zeros((size, size), dtype=bool))


LONG_PLAN_LEGS = 65
"""The legs of :func:`long_plan`: the most via points a request may have by default, plus 1."""


def long_plan(size: int, legs: int = LONG_PLAN_LEGS, **planner: Any) -> Json:
    """``start``, ``goal``, ``via`` and ``planner`` of a plan that is long by construction.

    On an open ``size`` x ``size`` map (:func:`open_map`), every
    leg runs between the two far corners with no heuristic (euclidean, gamma 0:
    Dijkstra), so each leg expands nearly all ``size**2`` cells before it ends:
    ``legs * size**2`` expansions in all (65 x 4 M for 2000: minutes on a
    loaded 2-core machine, tens of seconds on any), for a path of only
    ``legs * size`` cells. A path exists, so nothing can answer it early: a test
    stops it (the caller's deadline, a disconnect, a shutdown) rather than wait
    for it. ``planner`` adds to or replaces the planner fields.
    """
    corners = [{"cell": [size - 1, size - 1]}, {"cell": [0, 0]}]
    return {
        "start": {"cell": [0, 0]},
        "goal": corners[(legs - 1) % 2],
        "via": [corners[leg % 2] for leg in range(legs - 1)],
        "planner": {
            "heuristic": "euclidean",
            "gamma": 0.0,
            "smooth": False,
            "timeout_ms": 60_000,
            **planner,
        },
    }


def small_grid() -> list[list[int]]:
    """6 x 8 cells with a wall: ``[0, 0]`` to ``[5, 7]`` goes round it."""
    return [
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 1, 1, 1, 1, 0, 0],
        [0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0],
    ]


def plan_body(
    map_spec: Json | None = None,
    *,
    map_id: str | None = None,
    robot: Json | None = None,
    start: Json | None = None,
    goal: Json | None = None,
    **extra: Any,
) -> Json:
    """A ``/plan`` body; by default :func:`small_grid` at 0.1 m, a point robot, corner to corner."""
    body: Json = {}
    if map_id is not None:
        body["map_id"] = map_id
    else:
        body["map"] = (
            map_spec if map_spec is not None else {"grid": small_grid(), "resolution": 0.1}
        )
    body["robot"] = robot if robot is not None else {"radius": 0.0}
    body["start"] = start if start is not None else {"cell": [0, 0]}
    body["goal"] = goal if goal is not None else {"cell": [5, 7]}
    body.update(extra)
    return body


def maps_body(plan: Json) -> Json:
    """The ``/maps`` body matching a ``/plan`` body (no start, goal or planner)."""
    return {k: v for k, v in plan.items() if k not in ("start", "goal", "planner")}
