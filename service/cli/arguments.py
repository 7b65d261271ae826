"""The command line's arguments: the parser of ``cpgm`` and its commands, and which option
sets which field of the request (for messages that name the option, not the field)."""

from __future__ import annotations

import argparse
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

import cpgm
from service.cli.failures import Exit, exit_table

__all__ = ["DESCRIPTION", "build_parser", "in_options", "option_of", "validation_message"]

DESCRIPTION = (
    "The ``cpgm`` command: ``plan`` and ``render`` on map files, ``maps`` of a running "
    "service,\n``serve`` the service, ``warmup``."
)

CONVENTIONS = """\
coordinates:
  Cells are ROW COL. Row 0 is the map's bottom row, at origin.y, and y grows
  upwards (as in ROS OccupancyGrid and map_server: the image's top pixel row is
  the map's last row); column 0 is at origin.x. --start-xy, --goal-xy and --via-xy
  are metres in the map frame. In a MovingAI .map, text row i is map row i.
  Yaws are radians, counter-clockwise from the x axis.

maps:
  A ROS map_server YAML gives the resolution, origin, negate, thresholds and mode
  (its image, PGM or PNG, is read as nav2's map_server reads it); a MovingAI .map
  has no scale: give --resolution (default 1 m) and --origin.
"""


_OPTION_OF_FIELD = {
    "radius": "--radius",
    "inscribed_radius": "--radii",
    "circumscribed_radius": "--radii",
    "footprint": "--footprint",
    "goal_tolerance_m": "--goal-tolerance",
}
"""Wire field -> the option that sets it, for messages (others: ``--`` + the field name)."""


def option_of(loc: Sequence[int | str]) -> str | None:
    """The option behind a validation error's location, e.g. ``("planner", "mu1")`` -> --mu1."""
    # A union's location holds its form's tag, e.g. ("robot", "radius", "radius"): the field
    # is the last name.
    names = [part for part in loc if isinstance(part, str)]
    if not names or names[-1] in ("map", "robot", "cpgm", "planner", "render"):
        return None  # a check of several fields together: its message names them
    if names[0] in ("start", "goal", "via"):
        suffix = "-xy" if names[-1] in ("x", "y") else "-yaw" if names[-1] == "yaw" else ""
        return f"--{names[0]}{suffix}"
    field = names[-1]
    return _OPTION_OF_FIELD.get(field, "--" + field.replace("_", "-"))


_PLANNER_FIELD = re.compile(r"\bplanner\.(\w+)")


def in_options(message: str) -> str:
    """``message`` with the planner fields it names (``planner.goal_tolerance_m``) written as
    the options that set them (``--goal-tolerance``)."""
    return _PLANNER_FIELD.sub(lambda match: option_of(("planner", match.group(1))) or "", message)


def validation_message(errors: Iterable[Mapping[str, Any]]) -> str:
    """What a list of validation errors (``loc``, ``msg``) says, each named by its option."""
    problems = []
    for error in errors:
        message = str(error["msg"]).removeprefix("Value error, ")
        option = option_of(error["loc"])
        problems.append(message if option is None else f"{option}: {message}")
    return "; ".join(dict.fromkeys(problems))


# ------------------------------------------------------------------ options
class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors on one line (and a pointer to ``--help``)."""

    def error(self, message: str) -> NoReturn:
        self.exit(int(Exit.USAGE), f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _xy_pair(text: str) -> tuple[float, float]:
    """``X,Y`` -> (x, y) [m]."""
    try:
        x, y = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not X,Y (two numbers)") from None
    return x, y


class _AppendVia(argparse.Action):
    """``--via ROW COL`` and ``--via-xy X Y`` append to one list, in command-line order."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        points = list(getattr(namespace, self.dest) or [])
        assert isinstance(values, list)
        points.append((option_string, values))
        setattr(namespace, self.dest, points)


def _map_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "map",
        type=Path,
        metavar="MAP",
        help="a ROS map_server YAML (not its image), or a MovingAI .map",
    )
    group = parser.add_argument_group("map (a map_server YAML's values can be overridden)")
    group.add_argument(
        "--resolution",
        type=float,
        metavar="M",
        help="cell edge [m] of a MovingAI .map (default 1); a YAML gives its own",
    )
    group.add_argument(
        "--origin",
        nargs=3,
        type=float,
        metavar=("X", "Y", "YAW"),
        help="outer corner of cell [0, 0] of a MovingAI .map [m, m, rad] (default 0 0 0)",
    )
    group.add_argument(
        "--unknown",
        choices=["obstacle", "free"],
        help="how unknown cells count (default obstacle)",
    )
    group.add_argument(
        "--occupied-threshold",
        type=int,
        metavar="N",
        help="a ROS value (0..100) at or above N is occupied (default 65; matters in scale mode)",
    )
    group.add_argument(
        "--occupied-thresh",
        type=float,
        metavar="P",
        help="map_server: pixels whose occupancy is above P are occupied (YAML's occupied_thresh)",
    )
    group.add_argument(
        "--free-thresh",
        type=float,
        metavar="P",
        help="map_server: pixels whose occupancy is below P are free (YAML's free_thresh)",
    )
    group.add_argument(
        "--negate",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="map_server: white is occupied (YAML's negate)",
    )
    group.add_argument(
        "--map-mode",
        choices=["trinary", "scale", "raw"],
        help="map_server: how pixels become values (YAML's mode)",
    )


def _robot_options(parser: argparse.ArgumentParser, *, required: bool) -> None:
    group = parser.add_argument_group("robot (one of)")
    size = group.add_mutually_exclusive_group(required=required)
    size.add_argument("--radius", type=float, metavar="R", help="round robot: Ri = Rw = R [m]")
    size.add_argument(
        "--radii",
        nargs=2,
        type=float,
        metavar=("RI", "RW"),
        help="inscribed and circumscribed radius [m]",
    )
    size.add_argument(
        "--footprint",
        nargs="+",
        type=_xy_pair,
        metavar="X,Y",
        help="footprint polygon in the robot frame [m], 3 or more vertices: 0.3,0.2 -0.3,0.2 ...",
    )


def _cpgm_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("CPGM (docs/method.md)")
    group.add_argument("--mode", choices=["exponential", "zoned"], help="default exponential")
    group.add_argument(
        "--collision-state",
        type=int,
        choices=[1, 2, 3],
        help="the paper's collision state (sets fatal radius and zone factors)",
    )
    group.add_argument(
        "--danger-factor", type=float, metavar="F", help="danger zone ends at F x Rw (1.5)"
    )
    group.add_argument(
        "--safe-factor", type=float, metavar="F", help="caution zone ends at F x Rw (2.0)"
    )
    group.add_argument(
        "--fatal-radius",
        choices=["circumscribed", "inscribed"],
        help="the fatal zone ends at Rw (default) or Ri",
    )
    group.add_argument(
        "--decay", type=float, metavar="K", help="[1/m] probability decay (default 1/resolution)"
    )
    group.add_argument(
        "--zone-values",
        nargs=3,
        type=float,
        metavar=("PD", "PC", "PS"),
        help="zoned mode: probability of danger, caution, safe cells (0.8 0.5 0.3)",
    )


def _planner_options(parser: argparse.ArgumentParser) -> None:
    points = parser.add_argument_group("start, goal and via points (cells, or metres)")
    start = points.add_mutually_exclusive_group(required=True)
    start.add_argument("--start", nargs=2, type=int, metavar=("ROW", "COL"))
    start.add_argument("--start-xy", nargs=2, type=float, metavar=("X", "Y"), help="[m]")
    goal = points.add_mutually_exclusive_group(required=True)
    goal.add_argument("--goal", nargs=2, type=int, metavar=("ROW", "COL"))
    goal.add_argument("--goal-xy", nargs=2, type=float, metavar=("X", "Y"), help="[m]")
    points.add_argument("--start-yaw", type=float, metavar="RAD", help="heading at the start")
    points.add_argument("--goal-yaw", type=float, metavar="RAD", help="heading wanted at the goal")
    points.add_argument(
        "--via",
        nargs=2,
        type=int,
        action=_AppendVia,
        dest="via",
        metavar=("ROW", "COL"),
        help="pass through this cell (repeatable; in order, with --via-xy)",
    )
    points.add_argument(
        "--via-xy",
        nargs=2,
        type=float,
        action=_AppendVia,
        dest="via",
        metavar=("X", "Y"),
        help="pass through this point [m] (repeatable)",
    )
    points.add_argument(
        "--obstacle",
        nargs=3,
        type=float,
        action="append",
        metavar=("X", "Y", "R"),
        help="a disc [m] occupied for this plan only: another robot, a person (repeatable)",
    )

    group = parser.add_argument_group("planner (docs/method.md)")
    group.add_argument(
        "--mu1",
        type=float,
        metavar="W",
        help="weight of length (0.3); give one of mu1, mu2: the other is 1-it",
    )
    group.add_argument(
        "--mu2", type=float, metavar="W", help="weight of collision probability (0.7)"
    )
    group.add_argument(
        "--gamma",
        type=float,
        metavar="G",
        help="weight of the heuristic's length (default mu1: admissible)",
    )
    group.add_argument(
        "--heuristic", choices=[h.label for h in cpgm.Heuristic], help="default model"
    )
    group.add_argument(
        "--landmarks", type=int, metavar="N", help='landmarks of the "landmarks" heuristic (8)'
    )
    group.add_argument(
        "--diagonal",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="8-connected moves (default); --no-diagonal: 4-connected",
    )
    group.add_argument(
        "--corner-cutting",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="a diagonal step may pass between two blocked orthogonal cells (default off)",
    )
    group.add_argument(
        "--max-expansions", type=int, metavar="N", help="stop after N expansions (exit 7)"
    )
    group.add_argument(
        "--timeout-ms", type=float, metavar="MS", help="stop after MS milliseconds (5000; exit 7)"
    )
    group.add_argument(
        "--goal-tolerance",
        type=float,
        metavar="M",
        help="when the goal is blocked or unreachable, end at the nearest reachable cell "
        "within M metres",
    )
    group.add_argument(
        "--allow-start-in-fatal",
        action="store_true",
        default=None,
        help="a start in the fatal zone may step through fatal cells to leave it",
    )
    group.add_argument(
        "--fatal-step-cost",
        type=float,
        metavar="C",
        help="extra cost of each fatal step when leaving (1)",
    )
    group.add_argument(
        "--allow-partial",
        action="store_true",
        default=None,
        help="on a timeout or the expansion limit, answer the path to the cell nearest the goal",
    )
    group.add_argument(
        "--smooth",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also make the smoothed any-angle path (default on)",
    )


def _picture_options(parser: argparse.ArgumentParser, *, required: bool) -> None:
    group = parser.add_argument_group("picture (cpgm.render: y up, row 0 at the bottom)")
    group.add_argument(
        "--png", type=Path, metavar="FILE", required=required, help="write a PNG picture"
    )
    group.add_argument(
        "--layer",
        choices=["zone", "probability", "distance", "occupancy"],
        default=None,
        help="what the picture shows (default zone)",
    )
    group.add_argument(
        "--max-size-px", type=int, metavar="N", help="longest side of the map area [px] (1024)"
    )
    group.add_argument(
        "--no-legend", action="store_true", help="the bare map, without legend and scale bar"
    )


def _layer_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("layers (json format)")
    group.add_argument(
        "--layers",
        nargs="+",
        choices=["zone", "probability", "distance"],
        help="also answer these CPGM layers, as the API's layers field",
    )
    group.add_argument(
        "--layer-encoding", choices=["base64", "list"], help="default base64 (as the API)"
    )


def _output_options(parser: argparse.ArgumentParser, formats: Sequence[str]) -> None:
    group = parser.add_argument_group("output")
    group.add_argument("--format", choices=formats, default="text", help="default text (see above)")
    if "json" in formats:
        group.add_argument(
            "--json", dest="format", action="store_const", const="json", help="--format json"
        )
    group.add_argument(
        "-o", "--output", type=Path, metavar="FILE", help="write the output to FILE, not stdout"
    )
    if "ros" in formats:
        group.add_argument(
            "--frame-id",
            metavar="FRAME",
            help="header.frame_id of the ros format (default map); with json, adds ros_path",
        )
    group.add_argument("-q", "--quiet", action="store_true", help="text: the summary, no path")
    group.add_argument(
        "--debug", action="store_true", help="on an internal error, print the traceback"
    )


PLAN_FORMATS = """\
output formats (--format):
  text  a summary (map, robot, path metrics, timings kernels_ms / build_ms /
        search_ms), then the path's cells ROW,COL wrapped to the terminal
        (--quiet leaves them out)
  json  the body POST /plan answers (map_id, cpgm_id, path, metrics...)
  csv   a header line, then one line per pose: index,row,col,x,y,yaw
  ros   a nav_msgs/Path as rosbridge publishes it: header.frame_id
        (--frame-id), poses as PoseStamped with quaternion orientations
  kernels_ms is the numba kernels' first-call load (or compile, with an empty
  cache), done before the build so that build_ms is the CPGM build alone.
"""


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The ``cpgm`` parser, and the parsers of ``plan`` and ``render``."""
    formatter = argparse.RawDescriptionHelpFormatter
    parser = _Parser(
        prog="cpgm",
        description=DESCRIPTION,
        epilog=CONVENTIONS + "\n" + exit_table(),
        formatter_class=formatter,
        allow_abbrev=False,
    )
    commands = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=_Parser
    )
    commands.add_parser(
        "serve",
        help="start HTTP and zenoh (settings from CPGM_* environment variables)",
        description="Start the service: HTTP on CPGM_HTTP_HOST:CPGM_HTTP_PORT and the zenoh "
        "session of the CPGM_ZENOH_* settings.",
    )
    commands.add_parser("warmup", help="compile the planning kernels into numba's cache, then exit")

    plan = commands.add_parser(
        "plan",
        help="plan a path on a map file (ROS map_server YAML or MovingAI .map)",
        description="Build the CPGM of MAP for the robot and plan from the start to the goal, "
        "as POST /plan does.",
        epilog=CONVENTIONS + "\n" + PLAN_FORMATS + "\n" + exit_table() + "\nexamples:\n"
        "  cpgm plan map.yaml --start-xy 0.5 0.5 --goal-xy 4.0 2.5 --radius 0.2\n"
        "  cpgm plan maze.map --resolution 0.05 --start 0 0 --goal 31 31 --radius 0 "
        "--format csv -o path.csv\n"
        "  cpgm plan map.yaml --start 5 5 --goal 40 60 --radii 0.2 0.3 --png path.png\n",
        formatter_class=formatter,
        allow_abbrev=False,
    )
    _map_options(plan)
    _robot_options(plan, required=True)
    _cpgm_options(plan)
    _planner_options(plan)
    _picture_options(plan, required=False)
    _layer_options(plan)
    _output_options(plan, ["text", "json", "csv", "ros"])

    render = commands.add_parser(
        "render",
        help="draw a map's CPGM (or its occupancy) as a PNG",
        description="Build the CPGM of MAP for the robot and draw a layer of it as a PNG "
        "(--layer occupancy needs no robot).",
        epilog=CONVENTIONS + "\noutput formats (--format):\n  text  what was drawn, the zone "
        "counts and the timings\n  json  the body POST /maps answers (map_id, cpgm_id, "
        "zone_counts, build_ms...);\n        with --layer occupancy and no robot, the body "
        "of GET /maps/{map_id}\n\n" + exit_table() + "\nexample:\n"
        "  cpgm render map.yaml --radius 0.2 --layer probability --png cpgm.png\n",
        formatter_class=formatter,
        allow_abbrev=False,
    )
    _map_options(render)
    _robot_options(render, required=False)
    _cpgm_options(render)
    _picture_options(render, required=True)
    _layer_options(render)
    _output_options(render, ["text", "json"])

    maps = commands.add_parser(
        "maps",
        help="list the maps a running service has cached (or one map's metadata)",
        description="Ask a running service for its cached maps (GET /maps), or for one map "
        "(GET /maps/{name}: a named map's latest version, or a map by its map_id).",
        epilog=exit_table() + "\nexample:\n  cpgm maps --url http://127.0.0.1:8000\n",
        formatter_class=formatter,
        allow_abbrev=False,
    )
    maps.add_argument(
        "map_id", nargs="?", metavar="MAP_ID", help="one map's metadata (a map_id, or a name)"
    )
    maps.add_argument(
        "--url", default="http://127.0.0.1:8000", help="the service (default %(default)s)"
    )
    maps.add_argument("--api-key", metavar="KEY", help="sent as X-API-Key")
    maps.add_argument(
        "--timeout-s", type=float, default=10.0, metavar="S", help="wait at most S seconds (10)"
    )
    _output_options(maps, ["text", "json"])
    return parser, {"plan": plan, "render": render, "maps": maps}
