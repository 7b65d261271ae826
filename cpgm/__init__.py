"""cpgm: collision probability grid maps and the improved A* for mobile robots.

The method of "Map Construction and Path Planning Method for Mobile Robots Based
on Collision Probability Model" (MDPI, 2023): build a CPGM from an occupancy grid
and the robot's size, then plan on it with step cost ``mu1 * length + mu2 * P``.

>>> import cpgm
>>> occupancy = cpgm.OccupancyMap.from_grid([[0, 0, 0, 0],
...                                          [0, 0, 1, 0],
...                                          [0, 0, 0, 0]], resolution=0.5)
>>> cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.25))
>>> result = cpgm.plan(cpgm_map, (0, 0), (2, 3))
>>> result.cells.tolist()
[[0, 0], [1, 0], [2, 1], [2, 2], [2, 3]]

This package depends on numpy and numba, and on Pillow when it draws a picture
(:func:`render`) or reads a map image, and PyYAML when it reads a map_server YAML:
both are imported only then, so ``import cpgm`` loads neither. The service
around it lives in ``service``.
"""

from __future__ import annotations

import contextlib

from cpgm.codec import decode_grid, encode_grid
from cpgm.costmap import Cpgm, CpgmMode, CpgmParams, build_cpgm, make_cpgm_id
from cpgm.errors import (
    Cancelled,
    CellBlocked,
    CpgmError,
    ExpansionLimit,
    GoalBlocked,
    GoalOutOfBounds,
    InvalidInput,
    NoPath,
    OutOfBounds,
    PlanningError,
    SearchLimit,
    StartBlocked,
    StartOutOfBounds,
    Timeout,
    VersionConflict,
)
from cpgm.fields import GoalField, build_goal_field
from cpgm.grid import OccupancyMap, Pose2D, UnknownPolicy
from cpgm.landmarks import Landmarks, build_landmarks
from cpgm.live import LiveMap, LiveUpdate, LiveVersion
from cpgm.mapfiles import (
    MapServerSettings,
    Scenario,
    image_size,
    map_from_image,
    movingai_size,
    parse_map_yaml,
    parse_movingai,
    read_movingai,
    read_movingai_scenarios,
    read_ros_map,
)
from cpgm.model import MOTIONS, STRAIGHT_MOTIONS, ZONE_CODES, ZONE_NAMES, Heuristic, Zone
from cpgm.params import PlannerParams
from cpgm.patches import (
    CellPatch,
    CirclePatch,
    MapChange,
    Patch,
    PatchValue,
    PolygonPatch,
    apply_patches,
)
from cpgm.planner import cell_at_point, plan, plan_world
from cpgm.rendering import RenderLayer, fit_scale, render, render_image
from cpgm.results import (
    LegMetrics,
    PathMetrics,
    PathZoneCounts,
    PlanResult,
    SmoothedMetrics,
    SmoothedPath,
)
from cpgm.robot import Robot
from cpgm.updates import CpgmUpdate, ObstacleSpace, update_cpgm, with_obstacles
from cpgm.validation import PathValidity, validate_path
from cpgm.workspace import Search, SearchWorkspace

__version__ = "0.1.0"

__all__ = [
    "MOTIONS",
    "STRAIGHT_MOTIONS",
    "ZONE_CODES",
    "ZONE_NAMES",
    "Cancelled",
    "CellBlocked",
    "CellPatch",
    "CirclePatch",
    "Cpgm",
    "CpgmError",
    "CpgmMode",
    "CpgmParams",
    "CpgmUpdate",
    "ExpansionLimit",
    "GoalBlocked",
    "GoalField",
    "GoalOutOfBounds",
    "Heuristic",
    "InvalidInput",
    "Landmarks",
    "LegMetrics",
    "LiveMap",
    "LiveUpdate",
    "LiveVersion",
    "MapChange",
    "MapServerSettings",
    "NoPath",
    "ObstacleSpace",
    "OccupancyMap",
    "OutOfBounds",
    "Patch",
    "PatchValue",
    "PathMetrics",
    "PathValidity",
    "PathZoneCounts",
    "PlanResult",
    "PlannerParams",
    "PlanningError",
    "PolygonPatch",
    "Pose2D",
    "RenderLayer",
    "Robot",
    "Scenario",
    "Search",
    "SearchLimit",
    "SearchWorkspace",
    "SmoothedMetrics",
    "SmoothedPath",
    "StartBlocked",
    "StartOutOfBounds",
    "Timeout",
    "UnknownPolicy",
    "VersionConflict",
    "Zone",
    "__version__",
    "apply_patches",
    "build_cpgm",
    "build_goal_field",
    "build_landmarks",
    "cell_at_point",
    "decode_grid",
    "encode_grid",
    "fit_scale",
    "image_size",
    "make_cpgm_id",
    "map_from_image",
    "movingai_size",
    "parse_map_yaml",
    "parse_movingai",
    "plan",
    "plan_world",
    "read_movingai",
    "read_movingai_scenarios",
    "read_ros_map",
    "render",
    "render_image",
    "update_cpgm",
    "validate_path",
    "warmup",
    "with_obstacles",
]


def warmup() -> None:
    """Compile, or load from numba's on-disk cache, every kernel the planner uses.

    Call it before reporting readiness: afterwards no call pays compilation. It
    runs the public functions on tiny maps, so the kernels see exactly the
    argument types (read-only layers included) that real calls give them.
    """
    # 2 x 60 cells and Rw = 30 cells: a look radius of 60 cells takes the
    # lower-envelope row pass, the 3 x 3 map the window pass.
    wide = OccupancyMap.from_grid([[0] * 59 + [1], [0] * 60])
    small = OccupancyMap.from_grid([[0, 0, 0], [0, 1, 0], [0, 0, 0]])
    build_cpgm(wide, Robot.circle(30.0), CpgmParams(mode="zoned"))
    cpgm_map = build_cpgm(small, Robot.circle(0.0))
    for heuristic in Heuristic:  # one search kernel per heuristic and turns tie-break
        for straight in (True, False):
            params = PlannerParams(heuristic=heuristic, landmarks=1, prefer_straight=straight)
            tables = build_landmarks(cpgm_map, params) if heuristic is Heuristic.LANDMARKS else None
            plan(cpgm_map, (0, 0), (2, 2), params, landmarks=tables)
    # The options around the search: a blocked goal with a tolerance, a partial path,
    # a start leaving the fatal zone, via points with yaws.
    walled = build_cpgm(small, Robot.circle(1.0))
    options = PlannerParams(
        goal_tolerance_m=1.5, allow_start_in_fatal=True, allow_partial=True, max_expansions=1
    )
    plan(walled, (0, 1), (2, 1), options)
    plan(cpgm_map, (0, 0), (2, 2), PlannerParams(goal_tolerance_m=1.0), via=[(2, 0)],
         goal_yaw=0.5, via_yaws=[None])  # fmt: skip
    for goal, tolerance in (((1, 1), 0.5), ((2, 1), 0.0)):  # blocked: the errors' way out
        with contextlib.suppress(PlanningError):
            plan(walled, (0, 0), goal, PlannerParams(goal_tolerance_m=tolerance))
    # No path at all: the diagnosis of why (separate regions, a passage too narrow).
    split = build_cpgm(OccupancyMap.from_grid([[0, 1, 0]]), Robot.circle(0.0))
    with contextlib.suppress(PlanningError):
        plan(split, (0, 0), (0, 2), PlannerParams())
    plan(split, (0, 0), (0, 2), PlannerParams(goal_tolerance_m=2.0))  # ends at the start
    # Goal fields: the reverse search (leaving the fatal zone too) and a plan along one.
    field = build_goal_field(walled, (2, 0), options)
    plan(walled, (0, 1), (2, 0), options, goal_fields=[field])
    # Live maps: a patch of each kind (rasterising, the self-intersection check), the
    # incremental update of a live map's CPGM and its per-block minima, obstacles.
    patches: list[Patch] = [
        CellPatch(0, 0, 1, 1, [100]),
        PolygonPatch([(0.0, 0.0), (2.0, 0.0), (0.0, 2.0)], "free"),
        CirclePatch(1.5, 1.5, 0.5, "unknown"),
    ]
    live = LiveMap(small)
    with live.acquire() as version:
        live.cpgm(version, Robot.circle(1.0), CpgmParams())
    live.update(patches)
    validate_path(with_obstacles(walled, [CirclePatch(0.5, 0.5, 0.5)]), cells=[(0, 0)])
