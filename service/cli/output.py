"""The output formats of ``cpgm plan`` and ``cpgm render``, written from the API's answers.

``json`` is the answer itself; ``csv`` and ``ros`` are parts of it; ``text`` is a
summary of it, with what the command line knows besides (the map file's name,
the time the kernels took to load).
"""

from __future__ import annotations

import csv
import io
import json
import math
import shutil
import textwrap
from pathlib import Path
from typing import Any

import cpgm

__all__ = [
    "as_json",
    "csv_of",
    "map_line",
    "picture_line",
    "plan_text",
    "robot_line",
]


def as_json(answer: Any) -> str:
    return json.dumps(answer, indent=2) + "\n"


def _number(value: float | None) -> float:
    # JSON has no infinity: the answer writes a distance too far to measure as null.
    return math.inf if value is None else value


def csv_of(path: dict[str, Any]) -> str:
    """A plan's poses, one a line: ``index,row,col,x,y,yaw``."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["index", "row", "col", "x", "y", "yaw"])
    for index, ((row, col), pose) in enumerate(zip(path["cells"], path["poses"], strict=True)):
        writer.writerow([index, row, col, repr(pose["x"]), repr(pose["y"]), repr(pose["yaw"])])
    return out.getvalue()


def map_line(name: str, occupancy: cpgm.OccupancyMap) -> str:
    origin = occupancy.origin
    return (
        f"map       {name}: {occupancy.width} x {occupancy.height} cells (W x H) "
        f"at {occupancy.resolution:g} m, origin ({origin.x:g}, {origin.y:g}, {origin.yaw:g}); "
        f"map_id {occupancy.map_id[:12]}"
    )


def robot_line(cpgm_map: cpgm.Cpgm) -> str:
    robot, params = cpgm_map.robot, cpgm_map.params
    return (
        f"robot     Ri {robot.inscribed_radius:g} m, Rw {robot.circumscribed_radius:g} m; "
        f"CPGM {params.mode}, cpgm_id {cpgm_map.cpgm_id[:12]}"
    )


def picture_line(path: Path, rendered: dict[str, Any]) -> str:
    return (
        f"picture   {path}: {rendered['width']} x {rendered['height']} px, layer "
        f"{rendered['layer']}, {rendered['scale']:g} px per cell"
    )


def plan_text(
    summary: list[str],
    answer: dict[str, Any],
    kernels_ms: float,
    picture: str | None,
    *,
    quiet: bool,
) -> str:
    """``cpgm plan``'s text: the ``summary`` lines (map, robot), then the answer's path,
    safety, smoothed path, legs and timings, the ``picture`` line, the path's cells."""
    m, path = answer["metrics"], answer["path"]
    offset_m = m["goal_offset_m"]
    ending = "reaches the goal"
    if path["partial"]:
        stopped = path["stopped_by"] or "a limit"
        ending = f"PARTIAL (stopped by {stopped}), ends {offset_m:.3g} m from the goal"
    elif offset_m > 0:
        ending = f"ends at {path['goal_reached']['cell']}, {offset_m:.3g} m from the goal"
    lines = [
        *summary,
        f"path      {m['nodes']} cells, {m['length_m']:.4g} m, cost {m['cost']:.6g}, "
        f"{m['turns']} turns, {'optimal' if m['optimal'] else 'not proven optimal'}; {ending}",
        f"safety    dangerous nodes {m['dangerous_nodes']} ({m['dangerous_node_ratio']:.1%}), "
        f"danger or caution {m['danger_or_caution_nodes']} "
        f"({m['danger_or_caution_ratio']:.1%}), "
        f"min clearance {_number(m['min_clearance_m']):.3g} m, max P {m['max_probability']:.3g}",
    ]
    smoothed = m["smoothed"]
    if smoothed is not None:
        lines.append(
            f"smoothed  {smoothed['waypoints']} waypoints, {smoothed['length_m']:.4g} m, "
            f"{smoothed['turns']} turns, "
            f"min clearance {_number(smoothed['min_clearance_m']):.3g} m"
        )
    if len(m["legs"]) > 1:
        legs = ", ".join(f"{leg['length_m']:.3g} m" for leg in m["legs"])
        lines.append(f"legs      {len(m['legs'])}: {legs}")
    lines.append(
        f"timings   kernels_ms {kernels_ms:.1f}  build_ms {m['build_ms']:.1f}  "
        f"search_ms {m['search_ms']:.1f}  ({m['expanded']} cells expanded)"
    )
    if picture is not None:
        lines.append(picture)
    if not quiet:
        width = shutil.get_terminal_size((100, 24)).columns
        cells = " ".join(f"{r},{c}" for r, c in path["cells"])
        lines.append("cells     ROW,COL from the start (row 0 at the bottom):")
        lines += textwrap.wrap(
            cells, width=max(width, 40), initial_indent="  ", subsequent_indent="  "
        )
    return "\n".join(lines) + "\n"
