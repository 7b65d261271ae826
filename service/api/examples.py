"""Request examples of the OpenAPI document, one per form a map can take.

Every example carries the same 3 x 4 map at 0.05 m per cell (row 0 at the
bottom, a two-cell obstacle in the middle row), so every form gets the same
``map_id``; the ``map_id`` example plans on that map once any other example has
sent it. A test posts every example to the app and expects a 200.
"""

from __future__ import annotations

import base64
import json
from typing import Any

import cpgm

__all__ = [
    "BATCH_EXAMPLES",
    "BATCH_UPLOAD",
    "BODY_EXAMPLES",
    "EXAMPLE_MAP_ID",
    "MAPS_EXAMPLES",
    "MAPS_UPLOAD",
    "PLAN_EXAMPLES",
    "PLAN_UPLOAD",
    "multipart",
]

Example = dict[str, Any]

_GRID = [[0, 0, 0, 0], [0, 1, 1, 0], [0, 0, 0, 0]]
_RESOLUTION = 0.05
_ROS_DATA = [0 if cell == 0 else 100 for row in _GRID for cell in row]
"""The grid as ROS values, row-major from row 0 (the bottom row): 100 occupied, 0 free."""

EXAMPLE_MAP_ID = cpgm.OccupancyMap.from_grid(_GRID, _RESOLUTION).map_id
"""The ``map_id`` of the examples' map, whatever form carries it."""

_MAPS: dict[str, tuple[str, dict[str, Any]]] = {
    "grid": (
        "JSON grid: grid[row][col], 0 free, 1 occupied, -1 unknown; row 0 at the bottom",
        {"grid": _GRID, "resolution": _RESOLUTION},
    ),
    "ros_data": (
        "ROS data form: nav_msgs/OccupancyGrid values, row-major from the bottom row",
        {"data": _ROS_DATA, "width": 4, "height": 3, "resolution": _RESOLUTION},
    ),
    "ros_base64": (
        "ROS data form, base64 of the int8 bytes (compact for large maps)",
        {
            "data": base64.b64encode(bytes(_ROS_DATA)).decode("ascii"),
            "width": 4,
            "height": 3,
            "resolution": _RESOLUTION,
            "origin": {"x": 0.0, "y": 0.0, "yaw": 0.0},
            "occupied_threshold": 65,
        },
    ),
    "rosbridge": (
        "nav_msgs/OccupancyGrid as rosbridge or foxglove publish it in JSON",
        {
            "header": {"stamp": {"sec": 1700000000, "nanosec": 0}, "frame_id": "map"},
            "info": {
                "map_load_time": {"sec": 1700000000, "nanosec": 0},
                "resolution": _RESOLUTION,
                "width": 4,
                "height": 3,
                "origin": {
                    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                },
            },
            "data": _ROS_DATA,
        },
    ),
}

_PLAN_TAILS: dict[str, Example] = {
    "grid": {"layers": ["zone"], "layer_encoding": "list"},
    "ros_data": {"planner": {"mu1": 0.3, "mu2": 0.7, "diagonal": True}},
    "ros_base64": {"layers": ["probability"], "layer_encoding": "base64"},
    "rosbridge": {"ros_path": {"frame_id": "map"}},
}


def _plan(source: Example, tail: Example) -> Example:
    return {
        **source,
        "robot": {"radius": 0.04},
        "start": {"cell": [0, 0]},
        "goal": {"x": 0.175, "y": 0.125, "yaw": 1.5708},
        **tail,
    }


def _examples(body: Any) -> dict[str, Example]:
    examples = {
        name: {"summary": summary, "value": body({"map": spec}, name)}
        for name, (summary, spec) in _MAPS.items()
    }
    examples["map_id"] = {
        "summary": "By map_id: a map sent before (by any other example here), now cached",
        "value": body({"map_id": EXAMPLE_MAP_ID}, "map_id"),
    }
    return examples


PLAN_EXAMPLES = _examples(lambda source, name: _plan(source, _PLAN_TAILS.get(name, {})))
"""``POST /plan``: each map form, and by ``map_id``."""

MAPS_EXAMPLES = _examples(
    lambda source, name: {
        **source,
        "robot": {"radius": 0.04},
        **({"cpgm": {"mode": "zoned"}} if name == "ros_data" else {}),
        **({"layers": ["zone"], "layer_encoding": "list"} if name == "grid" else {}),
    }
)
"""``POST /maps``: each map form, and by ``map_id``."""

BATCH_EXAMPLES = _examples(
    lambda source, name: {
        **source,
        "robot": {"radius": 0.04},
        "tasks": [
            {"start": {"cell": [0, 0]}, "goal": {"cell": [2, 3]}},
            {
                "start": {"x": 0.175, "y": 0.025},
                "goal": {"cell": [2, 0]},
                "via": [{"cell": [2, 2]}],
            },
        ],
    }
)
"""``POST /plan/batch``: each map form, and by ``map_id``."""

MAPS_UPLOAD: Example = {"robot": {"radius": 0.2}}
"""The ``request`` part of a ``POST /maps`` upload (the map comes from ``yaml`` and ``image``)."""
PLAN_UPLOAD: Example = {
    "robot": {"radius": 0.2},
    "start": {"x": 0.0, "y": 0.0},
    "goal": {"x": 1.0, "y": 1.0},
}
"""The ``request`` part of a ``POST /plan`` upload: world points [m] on the uploaded map."""
BATCH_UPLOAD: Example = {
    "robot": {"radius": 0.2},
    "tasks": [{"start": {"x": 0.0, "y": 0.0}, "goal": {"x": 1.0, "y": 1.0}}],
}
"""The ``request`` part of a ``POST /plan/batch`` upload."""


BODY_EXAMPLES: dict[str, tuple[dict[str, Example], Example]] = {
    "plan": (PLAN_EXAMPLES, PLAN_UPLOAD),
    "plan_batch": (BATCH_EXAMPLES, BATCH_UPLOAD),
    "maps": (MAPS_EXAMPLES, MAPS_UPLOAD),
}
"""A body operation's name -> its JSON examples and its multipart upload's ``request`` part."""


def multipart(request_part: Example) -> dict[str, Any]:
    """The ``multipart/form-data`` form of a body route (map_server uploads), its
    ``request`` part's example ``request_part``."""
    return {
        "schema": _MULTIPART_SCHEMA,
        "encoding": {"request": {"contentType": "application/json"}},
        "examples": {
            "map_server": {
                "summary": "map_server files: attach the YAML and its PGM or PNG",
                "value": {"request": json.dumps(request_part)},
            }
        },
    }


_MULTIPART_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["request"],
    "properties": {
        "request": {
            "type": "string",
            "contentMediaType": "application/json",
            "description": "The route's JSON body without map (yaml and image parts), or "
            "with map holding the image's map_server settings (image part alone)",
        },
        "yaml": {
            "type": "string",
            "format": "binary",
            "contentMediaType": "application/yaml",
            "description": "A map_server YAML (resolution, origin, negate, thresholds, mode)",
        },
        "image": {
            "type": "string",
            "format": "binary",
            "contentMediaType": "application/octet-stream",
            "description": "The map_server image the YAML names: PGM or PNG",
        },
        "movingai": {
            "type": "string",
            "format": "binary",
            "contentMediaType": "text/plain",
            "description": "A MovingAI .map; the request's map gives its resolution",
        },
    },
}
