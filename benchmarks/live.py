"""Live maps: an incremental update against a full rebuild, obstacles for one plan, validation.

Contenders, interleaved round by round in one run:

- ``update``: :meth:`cpgm.LiveMap.update` of one square patch (cells set
  occupied, then free again at the same place the next time, so that the map
  stays what it was), and the new grid's ``map_id``: what an update request
  costs the core. Steady state: the spare buffers are reused (the first two
  updates of a name copy the map whole; their cost is reported apart).
- ``rebuild``: :func:`cpgm.build_cpgm` of the same map from nothing, the
  alternative the update replaces; beside it the two costs the update avoids:
  copying the layers whole and hashing the whole grid.
- ``plan`` and ``plan + obstacles``: :func:`cpgm.plan` on a cached CPGM, and the
  same plan after :func:`cpgm.with_obstacles` with 10 robot-sized circles.
- ``validate``: :func:`cpgm.validate_path` of a 1000-pose path.
"""

from __future__ import annotations

import hashlib
import math
import time

import numpy as np
import numpy.typing as npt

import cpgm
from benchmarks.common import (
    Config,
    Contender,
    Section,
    Table,
    fmt_ms,
    fmt_ratio,
    interleave,
    paired_ratio,
    stat,
)
from cpgm.updates import LayerBuffers

__all__ = ["run"]

RESOLUTION_M = 0.05
ROBOT = cpgm.Robot.circle(0.3)
UPDATES_PER_CALL = 8
"""Updates timed together in one call (each is a few ms at most): the figure is per update."""


def _warehouse(shape: tuple[int, int], seed: int) -> npt.NDArray[np.int8]:
    """Racks: rectangles 0.5..2 m wide, about 10 % of the cells, on an open floor."""
    rng = np.random.default_rng(seed)
    height, width = shape
    grid = np.zeros(shape, np.int8)
    for _ in range(height * width // 4000):
        h, w = int(rng.integers(10, 40)), int(rng.integers(10, 40))
        r, c = int(rng.integers(0, height - h)), int(rng.integers(0, width - w))
        grid[r : r + h, c : c + w] = 1
    return grid


def _square(centre: tuple[int, int], side: int, value: int) -> cpgm.CellPatch:
    r, c = centre
    return cpgm.CellPatch(c - side // 2, r - side // 2, side, side, np.full(side * side, value))


def run(config: Config) -> Section:
    started = time.perf_counter()
    section = Section(
        "live",
        "Live maps",
        "Incremental updates of a named map's CPGM (`cpgm.LiveMap.update`: the patch, the new "
        "`map_id`, every layer, the search costs and `p_min`) against a full rebuild, at "
        f"{RESOLUTION_M} m per cell with a round robot of radius {ROBOT.circumscribed_radius} m "
        "(look radius 0.6 m, 12 cells); obstacles for one plan; path validation. Times in ms, "
        f"median [min..max] of {config.repeats} interleaved rounds after {config.warmup} "
        "warm-up; ratios are medians of the per-round ratios.",
    )
    _updates(config, section)
    _obstacles(config, section)
    _validation(config, section)
    section.seconds = time.perf_counter() - started
    return section


def _measure_map(
    config: Config, shape: tuple[int, int], sides_m: list[float]
) -> tuple[dict[str, list[float]], float, bool]:
    """Samples of every contender on one map, its first update [ms], and whether its layers
    still equal a full build's afterwards."""
    occupancy = cpgm.OccupancyMap.from_grid(_warehouse(shape, seed=shape[0]), RESOLUTION_M)
    live = cpgm.LiveMap(occupancy)
    with live.acquire() as version:
        live.cpgm(version, ROBOT, cpgm.CpgmParams())
    first_ms = live.update([_square((100, 100), 10, 100)]).update_ms
    for value in (0, 100, 0):  # the second update copies whole too (its spare is new)
        live.update([_square((100, 100), 10, value)])
    rng = np.random.default_rng(7)
    contenders = []
    for side_m in sides_m:
        side = round(side_m / RESOLUTION_M)
        margin = side + 20
        spots = [
            (
                int(rng.integers(margin, shape[0] - margin)),
                int(rng.integers(margin, shape[1] - margin)),
            )
            for _ in range(UPDATES_PER_CALL // 2)
        ]

        def updates(spots: list[tuple[int, int]] = spots, side: int = side) -> None:
            for spot in spots:  # occupied, then free again: the map stays as it was
                for value in (100, 0):
                    live.update([_square(spot, side, value)]).version.map.map_id  # noqa: B018

        contenders.append(Contender(f"update {side_m:g} m", updates))

    def rebuild() -> None:
        cpgm.build_cpgm(live.latest.map, ROBOT)

    def copy_layers() -> None:
        with live.acquire() as version:
            LayerBuffers.copy_of(version.cpgms()[0])

    def rehash() -> None:
        hashlib.sha256(live.latest.map.cells.data).hexdigest()

    contenders += [
        Contender("rebuild", rebuild),
        Contender("copy layers", copy_layers),
        Contender("sha256", rehash),
    ]
    samples = interleave(contenders, config.repeats, config.warmup)
    with live.acquire() as version:
        cpgm_map = version.cpgms()[0]
        built = cpgm.build_cpgm(version.map, ROBOT)
        identical = all(
            getattr(cpgm_map, layer).tobytes() == getattr(built, layer).tobytes()
            for layer in ("zone", "probability", "distance_m", "search_costs")
        )
        fresh = cpgm.OccupancyMap(version.map.cells, RESOLUTION_M)
        identical &= cpgm_map.p_min == built.p_min and version.map.map_id == fresh.map_id
    return samples, first_ms, identical


def _updates(config: Config, section: Section) -> None:
    shapes = [(200, 400), (400, 800)] if config.quick else [(1000, 2000), (2000, 4000)]
    sides_m = [0.5, 1.0, 3.0] if config.quick else [1.0, 3.0, 10.0]
    table = Table(
        "Update of one square patch vs a full rebuild [ms]",
        ["map", "patch", "update", "rebuild", "rebuild / update", "copy layers", "SHA-256 grid"],
    )
    per_patch: dict[float, list[float]] = {side: [] for side in sides_m}
    headline: float | None = None
    identical = True
    for shape in shapes:
        samples, first_ms, same = _measure_map(config, shape, sides_m)
        identical &= same
        height_m, width_m = shape[0] * RESOLUTION_M, shape[1] * RESOLUTION_M
        name = f"{shape[0]} x {shape[1]} ({height_m:g} m x {width_m:g} m)"
        for side_m in sides_m:
            per_update = [s / UPDATES_PER_CALL for s in samples[f"update {side_m:g} m"]]
            ratio = paired_ratio(samples["rebuild"], per_update)
            per_patch[side_m].append(stat(per_update).median)
            if side_m == 3.0 and shape == shapes[-1]:
                headline = ratio.median
            table.rows.append(
                [
                    name,
                    f"{side_m:g} m ({round(side_m / RESOLUTION_M)} cells)",
                    fmt_ms(stat(per_update), digits=2),
                    fmt_ms(stat(samples["rebuild"])),
                    fmt_ratio(ratio, 0),
                    fmt_ms(stat(samples["copy layers"])),
                    fmt_ms(stat(samples["sha256"])),
                ]
            )
        table.notes.append(
            f"{name}: the first update of the name took {first_ms:.1f} ms (it copies the map "
            "and its layers whole: there is no spare yet; so does the second)."
        )
        section.raw[name] = {"seconds": samples}
    table.notes.append(
        f"update: per update, {UPDATES_PER_CALL} updates timed together; a patch of n cells a "
        "side recomputes (n + 24)^2 cells from a band of (n + 48)^2. copy layers: what a new "
        "version would cost if it copied the CPGM's 17 bytes per cell; SHA-256 grid: a plain "
        "hash of the whole grid (map_id hashes 128-cell tiles, so an update rehashes its own)."
    )
    section.tables.append(table)
    big = shapes[-1]
    section.target(
        "live.update-50x",
        "not run" if headline is None else f"{headline:.0f}x (3 m patch, {big[0]} x {big[1]})",
        None if headline is None else headline >= 50.0,
    )
    growth = {side: values[1] / values[0] for side, values in per_patch.items()}
    section.target(
        "live.follows-patch",
        ", ".join(f"{side:g} m: {g:.2f}x" for side, g in growth.items()) + " on the 4x larger map",
        all(g <= 1.5 for g in growth.values()),
    )
    section.target(
        "live.identical",
        "identical" if identical else "layers differ from a full build",
        identical,
    )


def _clear_disc(grid: npt.NDArray[np.int8], cell: tuple[int, int], radius: int) -> None:
    rows, cols = np.indices(grid.shape)
    grid[(rows - cell[0]) ** 2 + (cols - cell[1]) ** 2 <= radius * radius] = 0


def _obstacles(config: Config, section: Section) -> None:
    size = 300 if config.quick else 1000
    grid = _warehouse((size, size), seed=11)
    start, goal = (20, 20), (size - 21, size - 21)
    for cell in (start, goal):
        _clear_disc(grid, cell, 20)
    occupancy = cpgm.OccupancyMap.from_grid(grid, RESOLUTION_M)
    cpgm_map = cpgm.build_cpgm(occupancy, ROBOT)
    workspace = cpgm.SearchWorkspace()
    rng = np.random.default_rng(3)
    circles: list[cpgm.CirclePatch | cpgm.PolygonPatch] = []
    while len(circles) < 10:  # other robots, on the floor and away from start and goal
        r, c = (int(v) for v in rng.integers(60, size - 60, size=2))
        if not grid[r - 8 : r + 8, c - 8 : c + 8].any():
            x, y = occupancy.cell_center(r, c)
            circles.append(cpgm.CirclePatch(x, y, ROBOT.circumscribed_radius))

    space = cpgm.ObstacleSpace()

    def plain() -> None:
        cpgm.plan(cpgm_map, start, goal, workspace=workspace)

    def with_obstacles() -> None:  # as the service plans: one obstacle space per worker
        cpgm.plan(space.apply(cpgm_map, circles), start, goal, workspace=workspace)

    def with_copy() -> None:
        cpgm.plan(cpgm.with_obstacles(cpgm_map, circles), start, goal, workspace=workspace)

    def obstacles_only() -> None:
        space.apply(cpgm_map, circles)

    samples = interleave(
        [
            Contender("plan", plain),
            Contender("plan + obstacles", with_obstacles),
            Contender("plan + obstacles, fresh copy", with_copy),
            Contender("obstacles only", obstacles_only),
        ],
        config.repeats,
        config.warmup,
    )
    ratio = paired_ratio(samples["plan + obstacles"], samples["plan"])
    copied = paired_ratio(samples["plan + obstacles, fresh copy"], samples["plan"])
    table = Table(
        "A plan with 10 robot-sized circles for that plan only [ms]",
        ["map", "plan", "plan + obstacles", "ratio", "obstacles alone", "with a fresh copy"],
        [
            [
                f"{size} x {size}",
                fmt_ms(stat(samples["plan"])),
                fmt_ms(stat(samples["plan + obstacles"])),
                fmt_ratio(ratio),
                fmt_ms(stat(samples["obstacles only"])),
                f"{fmt_ms(stat(samples['plan + obstacles, fresh copy']))} ({fmt_ratio(copied)})",
            ]
        ],
        [
            "plan: corner to corner on a cached CPGM. obstacles: 10 circles of the robot's "
            "radius, in a CPGM of this plan only (the cached one is untouched), so the search "
            "also differs where they stand. The service keeps one cpgm.ObstacleSpace per worker: "
            "its copy of the CPGM is made once and brought back by the last obstacles' boxes; "
            "with a fresh copy (cpgm.with_obstacles) every plan copies 17 bytes per cell."
        ],
    )
    section.tables.append(table)
    section.raw["obstacles"] = {"seconds": samples}
    section.target(
        "live.obstacles",
        f"{ratio.median:.2f}x ({size} x {size})",
        ratio.median <= 1.3,
    )


def _validation(config: Config, section: Section) -> None:
    size = 300 if config.quick else 1000
    grid = _warehouse((size, size), seed=13)
    start, goal = (20, 20), (size - 21, size - 21)
    for cell in (start, goal):
        _clear_disc(grid, cell, 20)
    cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(grid, RESOLUTION_M), ROBOT)
    result = cpgm.plan(cpgm_map, start, goal)
    poses = result.poses
    index = np.linspace(0, len(poses) - 1, 1000).round().astype(int)
    path = poses[index]

    def validate() -> None:
        cpgm.validate_path(cpgm_map, poses=path, max_probability=0.9)

    samples = interleave([Contender("validate", validate)], config.repeats * 20, config.warmup)
    median = stat(samples["validate"])
    section.tables.append(
        Table(
            "Validating a 1000-pose path [ms]",
            ["map", "validate"],
            [[f"{size} x {size}", fmt_ms(median, digits=3)]],
            ["the core's time (cpgm.validate_path); the service adds parsing the request"],
        )
    )
    section.target(
        "live.validate-1000",
        f"{median.median * 1e3:.3f} ms",
        median.median * 1e3 < 1.0 and not math.isnan(median.median),
    )
