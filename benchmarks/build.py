"""The CPGM build against the scipy EDT construction and the floor of writing the output.

Contenders, per map, interleaved:

- ``cpgm``: :func:`cpgm.build_cpgm` (allocates and fills zone, probability,
  distance and the padded search costs: 13 bytes per cell).
- ``scipy``: :func:`benchmarks.scipy_cpgm.build` (EDT over the whole map + numpy).
- ``floor, copy``: copying finished layers into preallocated arrays (13 bytes
  per cell written once): what no builder can beat.
- ``floor, fresh``: the same copy into newly allocated arrays, as any builder
  that returns new arrays pays (page faults included).
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt

import cpgm
from benchmarks import maps, scipy_cpgm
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

__all__ = ["run"]


def run(config: Config) -> Section:
    started = time.perf_counter()
    section = Section(
        "build",
        "CPGM build",
        "`cpgm.build_cpgm` against the same layers built from "
        "`scipy.ndimage.distance_transform_edt` plus numpy (`benchmarks/scipy_cpgm.py`), and "
        "against the floor of writing the 13 output bytes per cell once (into preallocated "
        "arrays, and into fresh ones). Exponential mode, default factors; robots as stated "
        "under the maps. Times in ms, median [min..max] of "
        f"{config.repeats} interleaved rounds after {config.warmup} warm-up.",
    )
    table = Table(
        "Build times [ms] and ratios",
        [
            "map",
            "cpgm",
            "scipy EDT",
            "floor, copy",
            "floor, fresh",
            "scipy / cpgm",
            "cpgm / floor copy",
            "cpgm / floor fresh",
            "layers",
        ],
    )
    raw: dict[str, object] = {}
    worst_identical = True
    speedups: dict[int, list[float]] = {}
    medians: dict[int, list[float]] = {}
    for size in config.sizes:
        for kind in maps.KINDS:
            m = maps.bench_map(kind, size)
            occupancy, robot = m.occupancy, m.robot
            blocked = occupancy.blocked
            reference = scipy_cpgm.build(blocked, maps.RESOLUTION_M, robot)
            identical, detail = scipy_cpgm.compare(m.cpgm_map, reference)
            worst_identical &= identical
            layers = (
                m.cpgm_map.zone,
                m.cpgm_map.probability,
                m.cpgm_map.distance_m,
                m.cpgm_map.search_costs,
            )
            targets = tuple(np.empty_like(a) for a in layers)
            for target in targets:
                target.fill(0)  # touch the pages once, outside the timing

            def floor_copy(
                layers: tuple[np.ndarray, ...] = layers, targets: tuple[np.ndarray, ...] = targets
            ) -> None:
                for source, target in zip(layers, targets, strict=True):
                    np.copyto(target, source)

            def floor_fresh(layers: tuple[np.ndarray, ...] = layers) -> list[np.ndarray]:
                return [a.copy() for a in layers]

            def ours_build(o: cpgm.OccupancyMap = occupancy, r: cpgm.Robot = robot) -> None:
                cpgm.build_cpgm(o, r)

            def scipy_build(b: npt.NDArray[np.bool_] = blocked, r: cpgm.Robot = robot) -> None:
                scipy_cpgm.build(b, maps.RESOLUTION_M, r)

            samples = interleave(
                [
                    Contender("cpgm", ours_build),
                    Contender("scipy", scipy_build),
                    Contender("floor_copy", floor_copy),
                    Contender("floor_fresh", floor_fresh),
                ],
                config.repeats,
                config.warmup,
            )
            ours = stat(samples["cpgm"])
            speedup = paired_ratio(samples["scipy"], samples["cpgm"])
            over_copy = paired_ratio(samples["cpgm"], samples["floor_copy"])
            over_fresh = paired_ratio(samples["cpgm"], samples["floor_fresh"])
            speedups.setdefault(size, []).append(speedup.median)
            medians.setdefault(size, []).append(ours.median)
            table.rows.append(
                [
                    m.name,
                    fmt_ms(ours),
                    fmt_ms(stat(samples["scipy"])),
                    fmt_ms(stat(samples["floor_copy"])),
                    fmt_ms(stat(samples["floor_fresh"])),
                    fmt_ratio(speedup, 1),
                    fmt_ratio(over_copy, 1),
                    fmt_ratio(over_fresh, 1),
                    "identical" if identical else detail,
                ]
            )
            raw[m.name] = {
                "seconds": samples,
                "scipy_over_cpgm": speedup.as_dict(),
                "cpgm_over_floor_copy": over_copy.as_dict(),
                "cpgm_over_floor_fresh": over_fresh.as_dict(),
                "identical": identical,
                "detail": detail,
            }
    section.tables.append(table)
    section.raw = raw

    def worst_time(size: int) -> float | None:
        return max(medians[size]) if size in medians else None

    for size, limit in ((1000, 10.0), (4000, 250.0)):
        worst = worst_time(size)
        section.target(
            f"build.{size}",
            "not run" if worst is None else f"{worst * 1e3:.1f} ms (slowest map, median)",
            None if worst is None else worst * 1e3 <= limit,
        )
    big = [s for s in speedups if s >= 1000]
    least = min(min(speedups[s]) for s in big) if big else None
    section.target(
        "build.vs-scipy",
        "not run" if least is None else f"{least:.1f}x (least, over maps and sizes >= 1000)",
        None if least is None else least >= 8.0,
    )
    section.target(
        "build.identical",
        "identical on every map" if worst_identical else "differences (see table)",
        worst_identical,
    )
    section.seconds = time.perf_counter() - started
    return section
