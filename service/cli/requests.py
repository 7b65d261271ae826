"""The request a command builds from its arguments: the body ``POST /plan`` or ``POST /maps``
takes (without its map, which the map file gives), defaults left to the API."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any, NoReturn

from pydantic import BaseModel

from service import models
from service.cli.arguments import option_of

__all__ = ["image_query", "maps_body", "plan_body", "robot_body"]


def _present(**fields: Any) -> dict[str, Any]:
    """The fields the command line gave: the others keep the API's defaults."""
    return {key: value for key, value in fields.items() if value is not None}


def robot_body(args: argparse.Namespace) -> dict[str, Any] | None:
    if args.radius is not None:
        return {"radius": args.radius}
    if args.radii is not None:
        return {"inscribed_radius": args.radii[0], "circumscribed_radius": args.radii[1]}
    if args.footprint is not None:
        return {"footprint": [list(point) for point in args.footprint]}
    return None


def _given(args: argparse.Namespace, section: str, model: type[BaseModel]) -> dict[str, Any]:
    """The fields of ``model`` (the request's ``section``) the command line gave: each is
    set by its option (:func:`~service.cli.arguments.option_of`)."""
    values = {}
    for field in model.model_fields:
        option = option_of((section, field))
        if option is not None:
            values[field] = getattr(args, option.removeprefix("--").replace("-", "_"), None)
    return _present(**values)


def cpgm_body(args: argparse.Namespace) -> dict[str, Any]:
    return _given(args, "cpgm", models.CpgmSpec)


def layers_body(args: argparse.Namespace, usage: Callable[[str], NoReturn]) -> dict[str, Any]:
    if (args.layers is not None or args.layer_encoding is not None) and args.format != "json":
        usage("--layers and --layer-encoding are answered in the json format: add --format json")
    return _present(layers=args.layers, layer_encoding=args.layer_encoding)


def render_body(args: argparse.Namespace) -> dict[str, Any]:
    return _present(
        layer=args.layer,
        max_size_px=args.max_size_px,
        legend=False if args.no_legend else None,
    )


def point_body(cell: list[int] | None, xy: list[float] | None, yaw: float | None) -> Any:
    point: dict[str, Any] = {"cell": cell} if cell is not None else {"x": xy[0], "y": xy[1]}  # type: ignore[index]
    if yaw is not None:
        point["yaw"] = yaw
    return point


def planner_body(args: argparse.Namespace) -> dict[str, Any]:
    mu1, mu2 = args.mu1, args.mu2
    given = mu2 if mu1 is None else mu1
    if (mu1 is None) != (mu2 is None) and 0.0 <= given <= 1.0:
        # One weight given: the other completes it to 1.
        mu1, mu2 = (mu1, 1.0 - mu1) if mu1 is not None else (1.0 - mu2, mu2)
    return {**_given(args, "planner", models.PlannerSpec), **_present(mu1=mu1, mu2=mu2)}


def plan_body(args: argparse.Namespace, usage: Callable[[str], NoReturn]) -> dict[str, Any]:
    """The body of ``POST /plan`` for ``cpgm plan`` (its map comes from the map file)."""
    body: dict[str, Any] = {
        "robot": robot_body(args),
        "cpgm": cpgm_body(args),
        "planner": planner_body(args),
        "start": point_body(args.start, args.start_xy, args.start_yaw),
        "goal": point_body(args.goal, args.goal_xy, args.goal_yaw),
        "via": [
            point_body(values, None, None) if option == "--via" else point_body(None, values, None)
            for option, values in args.via or []
        ],
    }
    if args.obstacle:
        body["obstacles"] = [{"circle": {"x": x, "y": y, "radius": r}} for x, y, r in args.obstacle]
    body.update(layers_body(args, usage))
    if args.frame_id is not None or args.format == "ros":
        body["ros_path"] = {"frame_id": args.frame_id or "map"}
    if args.png is not None:
        body["render"] = render_body(args)
    elif args.layer is not None or args.max_size_px is not None or args.no_legend:
        usage("--layer, --max-size-px and --no-legend shape the picture: give --png FILE")
    return body


def maps_body(
    args: argparse.Namespace, usage: Callable[[str], NoReturn], robot: dict[str, Any]
) -> dict[str, Any]:
    """The body of ``POST /maps`` for ``cpgm render`` (its map comes from the map file)."""
    return {
        "robot": robot,
        "cpgm": cpgm_body(args),
        "render": {**render_body(args), "layer": args.layer or "zone"},
        **layers_body(args, usage),
    }


def image_query(args: argparse.Namespace) -> dict[str, Any]:
    """The query of ``GET /maps/{map_id}/image.png`` for ``cpgm render --layer occupancy``."""
    return {**render_body(args), "layer": "occupancy", "legend": not args.no_legend}
