"""The map file of ``cpgm plan`` and ``cpgm render``: found, sniffed, read and decoded.

A map_server YAML (with its image) or a MovingAI ``.map`` becomes the map
settings the API's multipart upload would carry (``MapFileSettings``), with the
command line's overrides, and then the map itself, decoded as the service
decodes an upload (:func:`service.convert.occupancy_from_wire`). Every fault of
the file is exit 3, with a message that names the file.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import pydantic

import cpgm
from service import convert, models
from service.cli.arguments import validation_message
from service.cli.failures import CliFailure, Exit

__all__ = ["MapFile", "read_map"]

IMAGE_SUFFIXES = frozenset({".pgm", ".png", ".bmp", ".jpg", ".jpeg", ".tif", ".tiff", ".gif"})
_IMAGE_MAGIC = (b"P2", b"P5", b"\x89PNG", b"BM", b"\xff\xd8", b"GIF8", b"II*\x00", b"MM\x00*")
_MAX_CELLS = 2**62
"""The command line's maps are the user's own files on the user's own machine: no cell limit."""
_SETTINGS = pydantic.TypeAdapter(models.MapFileSettings)


@dataclass(frozen=True, slots=True)
class MapFile:
    """A map file as the service's multipart upload would carry it."""

    spec: dict[str, Any]
    """The ``map`` object of the request (map_server settings: resolution, origin...)."""
    from_file: frozenset[str]
    """The keys of ``spec`` the file gave (not the command line)."""
    source: str
    """The map file, for messages."""
    image: bytes | None = None
    movingai: str | None = None


def _looks_like_image(path: Path, head: bytes) -> bool:
    return path.suffix.lower() in IMAGE_SUFFIXES or head.startswith(_IMAGE_MAGIC)


def _read_map_file(args: argparse.Namespace, usage: Callable[[str], NoReturn]) -> MapFile:
    path: Path = args.map
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CliFailure(Exit.MAP_FILE, f"cannot read {path}: {exc.strerror or exc}") from None
    overrides: dict[str, Any] = {
        key: value
        for key, value in (
            ("unknown", args.unknown),
            ("occupied_threshold", args.occupied_threshold),
        )
        if value is not None
    }
    if _looks_like_image(path, raw[:8]):
        raise CliFailure(
            Exit.MAP_FILE,
            f"{path} is an image: pass the map's YAML (the map_server .yaml that names this "
            "image and gives its resolution and origin), or write one",
        )
    if path.suffix.lower() == ".map" or raw.startswith(b"type "):
        for option in _map_server_options(args):
            usage(f"{option} is a map_server setting: a MovingAI .map has no pixels")
        try:
            text = raw.decode()
        except UnicodeDecodeError:
            raise CliFailure(Exit.MAP_FILE, f"{path} is not a MovingAI .map (not text)") from None
        spec: dict[str, Any] = {"resolution": 1.0 if args.resolution is None else args.resolution}
        if args.origin is not None:
            spec["origin"] = dict(zip(("x", "y", "yaw"), args.origin, strict=True))
        return MapFile({**spec, **overrides}, frozenset(), str(path), movingai=text)

    if args.resolution is not None or args.origin is not None:
        option = "--resolution" if args.resolution is not None else "--origin"
        usage(f"{option} is for a MovingAI .map: {path.name}, a map YAML, gives its own")
    try:
        text = raw.decode()
        image_name, settings = cpgm.parse_map_yaml(text, str(path))
    except UnicodeDecodeError:
        raise CliFailure(
            Exit.MAP_FILE, f"{path} is not a map YAML (not text): pass the map_server .yaml"
        ) from None
    except cpgm.InvalidInput as exc:
        message = exc.message if str(path) in exc.message else f"{path}: {exc.message}"
        raise CliFailure(Exit.MAP_FILE, message) from None
    image_path = path.parent / image_name
    try:
        image = image_path.read_bytes()
    except OSError as exc:
        raise CliFailure(
            Exit.MAP_FILE,
            f"{path.name} names the image {image_name}, which cannot be read "
            f"({exc.strerror or exc}; the path is relative to the YAML's folder)",
        ) from None
    from_file = convert.map_server_fields(settings)
    overrides.update(_map_server_options(args).values())
    return MapFile(
        {**from_file, **overrides}, frozenset(from_file) - set(overrides), str(path), image=image
    )


_MAP_SERVER_OPTIONS = (
    ("--negate", "negate", "negate"),
    ("--occupied-thresh", "occupied_thresh", "occupied_thresh"),
    ("--free-thresh", "free_thresh", "free_thresh"),
    ("--map-mode", "map_mode", "mode"),
)
"""The options that override a map_server YAML: (option, its dest, the YAML's key)."""


def _map_server_options(args: argparse.Namespace) -> dict[str, tuple[str, Any]]:
    """The map_server options given: option -> (the YAML's key, its value)."""
    return {
        option: (key, getattr(args, dest))
        for option, dest, key in _MAP_SERVER_OPTIONS
        if getattr(args, dest) is not None
    }


def read_map(args: argparse.Namespace, usage: Callable[[str], NoReturn]) -> cpgm.OccupancyMap:
    """The map of ``args.map``, with the command line's overrides; :class:`CliFailure`
    (exit 3 for the file's own faults, 4 for an option's) when it cannot be had."""
    map_file = _read_map_file(args, usage)
    try:
        settings = _SETTINGS.validate_json(json.dumps(map_file.spec))
    except pydantic.ValidationError as exc:
        first = exc.errors()[0]
        field = next((part for part in first["loc"] if part in map_file.from_file), None)
        if field is not None:
            raise CliFailure(Exit.MAP_FILE, f"{map_file.source}: {field}: {first['msg']}") from None
        message = validation_message(exc.errors(include_url=False, include_input=False))
        raise CliFailure(Exit.INVALID, f"VALIDATION_ERROR: {message}") from None
    try:
        return convert.occupancy_from_wire(settings, _MAX_CELLS, map_file.image, map_file.movingai)
    except cpgm.InvalidInput as exc:
        raise CliFailure(Exit.MAP_FILE, exc.message) from None
