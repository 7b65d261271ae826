"""Map files: MovingAI ``.map``/``.scen`` and ROS map_server YAML + image.

Pillow (images) and PyYAML (map YAML) are imported only when a ROS map is read.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cpgm.errors import InvalidInput
from cpgm.grid import FREE, OCCUPIED, OccupancyMap, UnknownPolicy

__all__ = ["Scenario", "read_movingai", "read_movingai_scenarios", "read_ros_map"]

_MOVINGAI_PASSABLE = frozenset(".G")


def read_movingai(path: str | Path) -> OccupancyMap:
    """Read a MovingAI ``.map`` file: ``.`` and ``G`` passable, any other symbol blocked.

    Text row ``i`` becomes grid row ``i``; the resolution is 1 m per cell.
    """
    lines = Path(path).read_text().splitlines()
    header: dict[str, str] = {}
    for index, line in enumerate(lines):
        words = line.split()
        if words == ["map"]:
            body = lines[index + 1 :]
            break
        if len(words) == 2:
            header[words[0]] = words[1]
    else:
        raise InvalidInput("MovingAI map has no 'map' line", path=str(path))
    try:
        height, width = int(header["height"]), int(header["width"])
    except (KeyError, ValueError) as exc:
        raise InvalidInput("MovingAI map needs integer 'height' and 'width'") from exc
    rows = [row for row in body if row.strip()]
    if len(rows) != height or any(len(row) != width for row in rows):
        raise InvalidInput(
            "MovingAI map body does not match its height and width",
            height=height,
            width=width,
            rows=len(rows),
        )
    grid = np.array(
        [[FREE if ch in _MOVINGAI_PASSABLE else OCCUPIED for ch in row] for row in rows],
        dtype=np.int8,
    )
    return OccupancyMap.from_grid(grid, resolution=1.0)


@dataclass(frozen=True, slots=True)
class Scenario:
    """One line of a MovingAI ``.scen`` file; cells as ``(row, col)``."""

    bucket: int
    map_name: str
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def read_movingai_scenarios(path: str | Path) -> list[Scenario]:
    """Read a MovingAI ``.scen`` (version 1) file; its x is the column and y the row."""
    scenarios = []
    for line in Path(path).read_text().splitlines():
        fields = line.split("\t")
        if len(fields) != 9:
            continue  # the "version 1" header
        bucket, name, _w, _h, sx, sy, gx, gy, length = fields
        scenarios.append(
            Scenario(int(bucket), name, (int(sy), int(sx)), (int(gy), int(gx)), float(length))
        )
    return scenarios


def read_ros_map(
    yaml_path: str | Path,
    occupied_threshold: int = 65,
    unknown: UnknownPolicy = "obstacle",
) -> OccupancyMap:
    """Read a ROS map_server map (YAML + PGM/PNG) as nav2's map_server does.

    YAML keys: ``image`` (relative to the YAML file), ``resolution``, ``origin``
    ``[x, y, yaw]``, ``negate`` (default 0), ``occupied_thresh`` (default 0.65),
    ``free_thresh`` (default 0.25), ``mode`` ``trinary`` (default), ``scale`` or
    ``raw``. A pixel's shade is the mean of its colour channels in [0, 1]
    (trinary mode averages alpha in too; in scale mode a pixel that is not fully
    opaque is unknown); ``occ = shade`` when negated, ``1 - shade`` otherwise.
    The image's top row is the map's last row, so that row 0 is at ``origin.y``.
    The resulting ROS values are read with ``occupied_threshold`` as by
    :meth:`OccupancyMap.from_ros`.
    """
    import yaml  # noqa: PLC0415 - only map files need it

    yaml_path = Path(yaml_path)
    with yaml_path.open() as stream:
        meta: dict[str, Any] = yaml.safe_load(stream) or {}
    try:
        image_path = yaml_path.parent / str(meta["image"])
        resolution = float(meta["resolution"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInput(
            "map YAML needs 'image' and a numeric 'resolution'", path=str(yaml_path)
        ) from exc
    origin = [float(v) for v in meta.get("origin", [0.0, 0.0, 0.0])]
    negate = bool(int(meta.get("negate", 0)))
    occupied_thresh = float(meta.get("occupied_thresh", 0.65))
    free_thresh = float(meta.get("free_thresh", 0.25))
    mode = str(meta.get("mode", "trinary"))
    if mode not in ("trinary", "scale", "raw"):
        raise InvalidInput('map mode must be "trinary", "scale" or "raw"', mode=mode)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise InvalidInput(
            "map thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1",
            free_thresh=free_thresh,
            occupied_thresh=occupied_thresh,
        )

    shade, opaque = _read_shade(image_path, average_alpha=mode == "trinary")
    values = _map_server_values(shade, opaque, negate, occupied_thresh, free_thresh, mode)
    height, width = values.shape
    return OccupancyMap.from_ros(
        values[::-1].reshape(-1), width, height, resolution, origin, occupied_threshold, unknown
    )


def _read_shade(
    image_path: Path, *, average_alpha: bool
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Per pixel: mean channel value in [0, 1], and whether the pixel is fully opaque."""
    from PIL import Image  # noqa: PLC0415 - only map files need it

    with Image.open(image_path) as image:
        if image.mode.startswith("I;16") or image.mode == "I":
            gray = np.asarray(image, dtype=np.float64) / 65535.0
            return gray, np.ones(gray.shape, np.bool_)
        has_alpha = "A" in image.getbands() or "transparency" in image.info
        pixels = np.asarray(image.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64)
    pixels /= 255.0
    opaque = pixels[..., 3] >= 1.0 if has_alpha else np.ones(pixels.shape[:2], np.bool_)
    channels = pixels if has_alpha and average_alpha else pixels[..., :3]
    return channels.mean(axis=2), opaque


def _map_server_values(
    shade: npt.NDArray[np.float64],
    opaque: npt.NDArray[np.bool_],
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str,
) -> npt.NDArray[np.int8]:
    """ROS OccupancyGrid values (-1, 0..100) of each pixel, image rows top first."""
    if mode == "raw":
        raw = np.round(shade * 255.0)
        return np.where((raw >= 0) & (raw <= 100), raw, -1).astype(np.int8)
    occ = shade if negate else 1.0 - shade
    values = np.full(shade.shape, -1, np.int8)
    if mode == "scale":
        band = occupied_thresh - free_thresh
        if band > 0:
            scaled = np.rint((occ - free_thresh) / band * 100.0)
            values = np.clip(scaled, 0, 100).astype(np.int8)
    values[occ < free_thresh] = 0
    values[occ > occupied_thresh] = 100
    if mode == "scale":
        values[~opaque] = -1
    return values
