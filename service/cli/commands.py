"""The commands of ``cpgm``, and :func:`main`.

``plan`` and ``render`` read the map file (:mod:`service.cli.mapfiles`), build the
request the API takes (:mod:`service.cli.requests`), have the service's own
handler answer it in this process (:mod:`service.cli.local`) and write the
answer in the format asked (:mod:`service.cli.output`). ``maps`` asks a running
service, with :mod:`cpgm_client`. ``serve`` runs the service; ``warmup`` compiles
its kernels.
"""

from __future__ import annotations

import argparse
import base64
import sys
import time
import urllib.parse
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import cpgm
from service import compiled, convert
from service.cli import output
from service.cli.arguments import build_parser
from service.cli.failures import CliFailure, Exit
from service.cli.local import LocalService
from service.cli.mapfiles import read_map
from service.cli.requests import image_query, maps_body, plan_body, robot_body

__all__ = ["main"]

Usage = Callable[[str], NoReturn]
Written = tuple[str, bytes | None]
"""What a command writes: its output text, and the PNG ``--png`` asked for."""


def _kernels_ms() -> float:
    """Load (or compile) every kernel now, so that build_ms is the build alone [ms]."""
    started = time.perf_counter()
    compiled.warm_up()
    return (time.perf_counter() - started) * 1e3


def _picture(answer: dict[str, Any]) -> tuple[dict[str, Any] | None, bytes | None]:
    """The answer's ``render`` (taken out of it) and its PNG."""
    rendered = answer.pop("render", None)
    return rendered, None if rendered is None else base64.b64decode(rendered["png"])


# ------------------------------------------------------------------ plan
def _plan(args: argparse.Namespace, usage: Usage) -> Written:
    body = plan_body(args, usage)
    occupancy = read_map(args, usage)
    local = LocalService(debug=args.debug)
    kernels_ms = _kernels_ms()
    answer = local.ask("plan", body, upload=occupancy)
    rendered, png = _picture(answer)
    if args.format == "json":
        return output.as_json(answer), png
    if args.format == "csv":
        return output.csv_of(answer["path"]), png
    if args.format == "ros":
        return output.as_json(answer["ros_path"]), png
    cpgm_map = local.store.cpgm_by_id(answer["cpgm_id"])
    assert cpgm_map is not None  # the local store keeps everything
    summary = [output.map_line(args.map.name, occupancy), output.robot_line(cpgm_map)]
    picture = None if rendered is None else output.picture_line(args.png, rendered)
    return output.plan_text(summary, answer, kernels_ms, picture, quiet=args.quiet), png


# ------------------------------------------------------------------ render
def _render(args: argparse.Namespace, usage: Usage) -> Written:
    robot = robot_body(args)
    layer = args.layer or "zone"
    if robot is None and layer != "occupancy":
        usage(f"the {layer} layer is a CPGM's: give the robot (--radius, --radii or --footprint)")
    body = maps_body(args, usage, robot or {"radius": 0.0})
    occupancy = read_map(args, usage)
    local = LocalService(debug=args.debug)
    if robot is None:
        return _render_occupancy(args, local, occupancy)
    kernels_ms = _kernels_ms()
    answer = local.ask("maps", body, upload=occupancy)
    rendered, png = _picture(answer)
    assert rendered is not None
    if args.format == "json":
        return output.as_json(answer), png
    cpgm_map = local.store.cpgm_by_id(answer["cpgm_id"])
    assert cpgm_map is not None
    zones = ", ".join(f"{name} {count}" for name, count in answer["zone_counts"].items())
    lines = [
        output.map_line(args.map.name, occupancy),
        output.robot_line(cpgm_map),
        f"zones     {zones} (cells)",
        f"timings   kernels_ms {kernels_ms:.1f}  build_ms {answer['build_ms']:.1f}",
        output.picture_line(args.png, rendered),
    ]
    return "\n".join(lines) + "\n", png


def _render_occupancy(
    args: argparse.Namespace, local: LocalService, occupancy: cpgm.OccupancyMap
) -> Written:
    """``render --layer occupancy`` with no robot: the picture and metadata of the map alone,
    as ``GET /maps/{map_id}/image.png`` and ``GET /maps/{map_id}`` answer them."""
    local.store.remember(occupancy)
    path = {"map_id": occupancy.map_id}
    query = image_query(args)
    png: bytes = local.ask("map_image", query, path=path)
    if args.format == "json":
        return output.as_json(local.ask("map_info", {}, path=path)), png
    scale = query.get("scale") or cpgm.fit_scale(occupancy.shape, query.get("max_size_px", 1024))
    width, height = convert.png_size(png)
    rendered = {"layer": "occupancy", "width": width, "height": height, "scale": scale}
    lines = [output.map_line(args.map.name, occupancy), output.picture_line(args.png, rendered)]
    return "\n".join(lines) + "\n", png


# ------------------------------------------------------------------ maps
def _maps(args: argparse.Namespace, usage: Usage) -> Written:
    from cpgm_client import (  # noqa: PLC0415 - only this command asks a service
        Client,
        ServiceError,
        TransportError,
    )

    if urllib.parse.urlsplit(args.url).scheme not in ("http", "https"):
        usage(f"--url must be an http:// or https:// address, not {args.url!r}")
    options: dict[str, Any] = {"timeout_s": args.timeout_s, "retries": 0}
    try:
        with Client.http(args.url, api_key=args.api_key, **options) as client:
            if args.map_id is not None:
                return _map_info(args, client.map_info(args.map_id).raw), None
            return _map_list(args, client.list_maps().raw), None
    except ValueError as exc:  # a MAP_ID that is not one
        usage(f"MAP_ID: {exc}")
    except ServiceError as exc:
        raise CliFailure(Exit.SERVICE, f"{args.url}: {exc}") from None
    except TransportError as exc:
        raise CliFailure(
            Exit.SERVICE, f"cannot reach the service at {args.url} ({exc}): is it running?"
        ) from None


def _map_info(args: argparse.Namespace, info: dict[str, Any]) -> str:
    if args.format == "json":
        return output.as_json(info)
    origin, counts = info["origin"], info["cell_counts"]
    lines = [
        f"map       {info['map_id']}",
        f"size      {info['width']} x {info['height']} cells (W x H) at "
        f"{info['resolution']:g} m, origin ({origin['x']:g}, {origin['y']:g}, "
        f"{origin['yaw']:g}), unknown as {info['unknown']}",
        f"cells     free {counts['free']}, occupied {counts['occupied']}, "
        f"unknown {counts['unknown']}",
        *(f"cpgm      {cpgm_id}" for cpgm_id in info["cpgm_ids"]),
    ]
    if "name" in info:  # a named map: its latest version
        lines.insert(0, f"name      {info['name']}, version {info['version']}")
    return "\n".join(lines) + "\n"


def _map_list(args: argparse.Namespace, listing: dict[str, Any]) -> str:
    if args.format == "json":
        return output.as_json(listing)
    lines = [f"{len(listing['maps'])} maps cached at {args.url} (most recently used last)"]
    for entry in listing["maps"]:
        lines.append(
            f"{entry['map_id']}  {entry['width']} x {entry['height']} at "
            f"{entry['resolution']:g} m, {len(entry['cpgms'])} CPGMs"
        )
        lines += [
            f"  cpgm {c['cpgm_id'][:12]}  Ri {c['inscribed_radius']:g} m, "
            f"Rw {c['circumscribed_radius']:g} m, {c['mode']}"
            for c in entry["cpgms"]
        ]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------ main
def _write(path: Path, data: bytes, what: str) -> None:
    try:
        path.write_bytes(data)
    except OSError as exc:
        raise CliFailure(
            Exit.OUTPUT, f"cannot write {what} {path}: {exc.strerror or exc}"
        ) from None


_COMMANDS: dict[str, Callable[[argparse.Namespace, Usage], Written]] = {
    "plan": _plan,
    "render": _render,
    "maps": _maps,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser, subparsers = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # said by the subcommand's parser, whose options they are not
        subparsers.get(args.command, parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    if args.command == "serve":
        from service.server import serve  # noqa: PLC0415 - only the server needs uvicorn

        serve()
        return 0
    if args.command == "warmup":
        print(f"kernels ready in {_kernels_ms() / 1e3:.2f} s")
        return 0
    prog = f"cpgm {args.command}"
    try:
        text, png = _COMMANDS[args.command](args, subparsers[args.command].error)
        if png is not None:
            _write(args.png, png, "the picture")
        if args.output is not None:
            _write(args.output, text.encode(), "the output")
        else:
            sys.stdout.write(text)
    except CliFailure as failure:
        print(f"{prog}: {failure.message}", file=sys.stderr)
        return int(failure.status)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return int(Exit.INTERRUPTED)
    except Exception as exc:
        if args.debug:
            raise
        print(
            f"{prog}: internal error: {type(exc).__name__}: {exc} (run again with --debug "
            "for the traceback, and please report it)",
            file=sys.stderr,
        )
        return int(Exit.INTERNAL)
    return 0
