"""Figures 7 to 9: maps and paths, drawn here with Pillow (no plotting library).

Drawn apart from :func:`cpgm.render` because these small maps need what a general
renderer does not: a line around every cell, so that steps and turns can be
counted; a fatal colour that cannot be taken for an obstacle; a legend that
lists only what the picture holds; and the diagonal steps that pass an
obstacle's corner marked. Row 0 is at the bottom, as in ``cpgm.render``.

>>> import numpy as np, cpgm
>>> grid = np.zeros((3, 3), np.int8); grid[1, 1] = 1
>>> cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(grid, resolution=1.0),
...     cpgm.Robot(0.5, 0.5 * 2 ** 0.5), cpgm.CpgmParams(mode="zoned"))
>>> legend_entries(cpgm_map, None, "zone")
['obstacle', 'danger', 'caution']
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

import cpgm
from cpgm.model import Zone
from paper import analysis
from paper.experiments import FigurePlan

__all__ = [
    "COLOURS",
    "LINE_COLOUR",
    "SCALE_PX",
    "draw",
    "legend_entries",
    "write_figures",
]

SCALE_PX = 12
"""Pixels per cell: a 20 x 20 map in 241 px, so that four pictures fit side by side."""
MARGIN_PX = 6
LEGEND_ROW_PX = 15

Colour = tuple[int, int, int]

COLOURS: dict[str, Colour] = {
    "obstacle": (0, 0, 0),
    "fatal": (150, 30, 30),
    "danger": (150, 150, 150),
    "caution": (205, 205, 205),
    "safe": (255, 255, 255),
    "free": (255, 255, 255),
    "path": (255, 140, 0),
    "corner": (210, 0, 210),
    "start": (220, 0, 0),
    "goal": (0, 60, 220),
}
"""Obstacle black, fatal dark red (never a grey that could pass for black), then
danger, caution and safe lighter and lighter, as the paper's figures order them."""
LINE_COLOUR: Colour = (95, 95, 95)
"""The cell lines: darker than every zone grey, lighter than an obstacle."""

LABELS: dict[str, str] = {
    "obstacle": "obstacle",
    "fatal": "fatal (not passable)",
    "danger": "danger",
    "caution": "caution",
    "safe": "safe",
    "free": "free",
    "path": "path",
    "corner": "step past a corner",
    "start": "start",
    "goal": "goal",
}

_ZONE_KEYS: dict[int, str] = {
    int(Zone.SAFE): "safe",
    int(Zone.CAUTION): "caution",
    int(Zone.DANGER): "danger",
    int(Zone.FATAL): "fatal",
    int(Zone.OBSTACLE): "obstacle",
}
_LEGEND_ORDER = ("obstacle", "fatal", "danger", "caution", "safe", "free")


def _cell_keys(cpgm_map: cpgm.Cpgm, layer: str) -> npt.NDArray[np.str_]:
    """The colour key of every cell: its zone, or obstacle / free."""
    if layer == "occupancy":
        return np.where(cpgm_map.map.blocked, "obstacle", "free")
    if layer != "zone":
        raise ValueError(f"layer must be 'zone' or 'occupancy', not {layer!r}")
    lookup = np.array([_ZONE_KEYS[code] for code in range(len(_ZONE_KEYS))])
    return lookup[cpgm_map.zone]


def legend_entries(
    cpgm_map: cpgm.Cpgm,
    path: npt.NDArray[np.int64] | None,
    layer: str,
    endpoints: Sequence[tuple[int, int]] = (),
) -> list[str]:
    """What the picture holds, in legend order: the kinds of cell present, then the path,
    its steps past a corner when there are any, and the start and goal markers."""
    present = set(np.unique(_cell_keys(cpgm_map, layer)).tolist())
    entries = [key for key in _LEGEND_ORDER if key in present]
    if path is not None:
        entries.append("path")
        if analysis.corner_cuts(cpgm_map.map.blocked, path):
            entries.append("corner")
    if path is not None or endpoints:
        entries += ["start", "goal"]
    return entries


def _label(key: str, cpgm_map: cpgm.Cpgm) -> str:
    """The legend's text; a zone's probability with it in the zoned mode."""
    zones = ("danger", "caution", "safe")
    if key in zones and cpgm_map.params.mode == "zoned":
        return f"{LABELS[key]} (P {cpgm_map.params.zone_values[zones.index(key)]:g})"
    return LABELS[key]


def _centre(cell: Sequence[int], height: int, scale: int) -> tuple[float, float]:
    r, c = int(cell[0]), int(cell[1])
    return (MARGIN_PX + c * scale + scale / 2.0, MARGIN_PX + (height - 1 - r) * scale + scale / 2.0)


def draw(
    cpgm_map: cpgm.Cpgm,
    path: npt.NDArray[np.int64] | None = None,
    layer: str = "zone",
    scale: int = SCALE_PX,
    endpoints: Sequence[tuple[int, int]] = (),
) -> Image.Image:
    """The map with a line around every cell, ``path`` over it, and a legend below.

    ``endpoints`` (start, goal) are marked when no path is given.
    """
    keys = _cell_keys(cpgm_map, layer)
    height, width = keys.shape
    rgb = np.zeros((height, width, 3), np.uint8)
    for key, colour in COLOURS.items():
        rgb[keys == key] = colour
    # Row 0 at the bottom; each cell an n x n square, then one-pixel lines on the borders.
    area = np.repeat(np.repeat(rgb[::-1], scale, axis=0), scale, axis=1)
    area = np.pad(area, ((0, 1), (0, 1), (0, 0)))
    area[::scale, :, :] = LINE_COLOUR
    area[:, ::scale, :] = LINE_COLOUR
    entries = legend_entries(cpgm_map, path, layer, endpoints)
    columns = 2
    legend_rows = (len(entries) + columns - 1) // columns
    size = (width * scale + 1 + 2 * MARGIN_PX, height * scale + 1 + 2 * MARGIN_PX)
    image = Image.new("RGB", (size[0], size[1] + legend_rows * LEGEND_ROW_PX), "white")
    image.paste(Image.fromarray(area), (MARGIN_PX, MARGIN_PX))
    pen = ImageDraw.Draw(image)
    line = max(2, round(scale / 4))
    radius = max(3, round(0.35 * scale))
    marks: list[tuple[int, int]] = []
    if path is not None:
        cells = path.tolist()
        points = [_centre(cell, height, scale) for cell in cells]
        if len(points) > 1:
            pen.line(points, fill=COLOURS["path"], width=line)
        blocked = cpgm_map.map.blocked
        for (r0, c0), (r1, c1), a, b in zip(cells, cells[1:], points, points[1:], strict=False):
            if r0 != r1 and c0 != c1 and (blocked[r0, c1] or blocked[r1, c0]):
                pen.line([a, b], fill=COLOURS["corner"], width=line)
        marks = [(cells[0][0], cells[0][1]), (cells[-1][0], cells[-1][1])]
    elif endpoints:
        marks = [endpoints[0], endpoints[-1]]
    for cell, key in zip(marks, ("start", "goal"), strict=False):
        x, y = _centre(cell, height, scale)
        pen.ellipse((x - radius, y - radius, x + radius, y + radius), fill=COLOURS[key])
    font = ImageFont.load_default(size=11)
    column_px = (size[0] - MARGIN_PX) // columns
    for i, key in enumerate(entries):
        x = MARGIN_PX + (i % columns) * column_px
        y = size[1] + (i // columns) * LEGEND_ROW_PX
        swatch = (x, y + 2, x + 10, y + 12)
        if key in ("start", "goal"):
            pen.ellipse(swatch, fill=COLOURS[key])
        elif key in ("path", "corner"):
            pen.line([(x, y + 7), (x + 10, y + 7)], fill=COLOURS[key], width=line)
        else:
            pen.rectangle(swatch, fill=COLOURS[key], outline=LINE_COLOUR)
        pen.text((x + 14, y + 1), _label(key, cpgm_map), fill=(0, 0, 0), font=font)
    return image


def write_figures(
    plans: Sequence[FigurePlan], directory: Path, endpoints: Sequence[tuple[int, int]] = ()
) -> list[Path]:
    """One PNG per plan, ``<name>.png`` in ``directory``; ``endpoints`` (start, goal)
    are marked on the pictures without a path."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for plan in plans:
        # The cells alone, not the PlanResult: the paper's figures have no smoothed path.
        path = None if plan.result is None else plan.result.cells
        image = draw(plan.cpgm_map, path, plan.layer, endpoints=endpoints)
        target = directory / f"{plan.name}.png"
        image.save(target, format="PNG", optimize=True)
        written.append(target)
    return written
