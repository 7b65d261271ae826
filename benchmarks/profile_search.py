"""Where the admissible search's time goes: the open list.

For the 1000x1000 and 2000x2000 maps: the heap traffic of the lazy-deletion
open list the core had before (counted by
:func:`benchmarks.kernel_variants.astar_lazy`, a counting copy of that kernel),
and the core's indexed heap timed against it and pyastar2d, interleaved.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pyastar2d

import cpgm
from benchmarks import maps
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
from benchmarks.kernel_variants import Workspace, astar_lazy
from benchmarks.pyastar2d_replica import pyastar2d_counts
from benchmarks.search import MU1, MU2, pyastar2d_weights

__all__ = ["run"]


def _rounds(
    m: maps.BenchMap, config: Config, variant_ws: Workspace, results: dict[str, Any]
) -> dict[str, list[float]]:
    """Interleave pyastar2d, the core and the lazy-heap copy, both heuristics, on ``m``."""
    costmap = m.costmap
    search = costmap.search_costs.reshape(-1)
    width = costmap.shape[1] + 2
    start = (m.start[0] + 1) * width + m.start[1] + 1
    goal = (m.goal[0] + 1) * width + m.goal[1] + 1
    weights = pyastar2d_weights(costmap)
    core_ws = cpgm.SearchWorkspace()

    def pyastar() -> None:
        pyastar2d.astar_path(weights, m.start, m.goal, allow_diagonal=True)

    def core(heuristic: str) -> Callable[[], None]:
        params = cpgm.PlannerParams(
            mu1=MU1,
            mu2=MU2,
            heuristic=heuristic,  # type: ignore[arg-type]
            timeout_ms=None,
        )

        def call() -> None:
            results[f"core {heuristic}"] = cpgm.plan(
                costmap, m.start, m.goal, params, workspace=core_ws
            )

        return call

    def lazy(heuristic: str) -> Callable[[], None]:
        octile = heuristic == "octile"

        def call() -> None:
            results[f"lazy {heuristic}"] = astar_lazy(
                search, width, start, goal, MU1, octile, variant_ws
            )

        return call

    contenders = [Contender("pyastar2d", pyastar)]
    for heuristic in ("octile", "euclidean"):
        contenders += [
            Contender(f"core {heuristic}", core(heuristic)),
            Contender(f"lazy {heuristic}", lazy(heuristic)),
        ]
    return interleave(contenders, config.repeats, config.warmup)


def run(config: Config) -> Section:
    started = time.perf_counter()
    sizes = [s for s in config.sizes if s in (1000, 2000)] or [max(config.sizes)]
    section = Section(
        "profile",
        "8. Profile of the admissible search",
        " ".join(__doc__.split("\n\n", 1)[1].split())
        + f" Whole calls in ms, median [min..max] of {config.repeats} rounds after "
        f"{config.warmup} warm-up; ratios are medians of per-round ratios.",
    )
    counts = Table(
        "Open-list traffic of the lazy-deletion heap (counting copy of the previous kernel; "
        "its expansions are checked equal to the core's)",
        [
            "map",
            "heuristic",
            "expanded",
            "pushes",
            "pops",
            "stale pops",
            "pyastar2d pops",
            "pyastar2d pushes",
        ],
    )
    timing = Table(
        "The core's indexed heap against the lazy-deletion heap it replaced",
        [
            "map",
            "heuristic",
            "core ms",
            "lazy ms",
            "core / lazy",
            "core / pyastar2d",
            "lazy / pyastar2d",
            "same cost",
        ],
    )
    raw: dict[str, Any] = {}
    core_vs_lazy: list[float] = []
    all_same = True
    for size in sizes:
        for kind in maps.KINDS:
            m = maps.bench_map(kind, size)
            costmap = m.costmap
            search = costmap.search_costs.reshape(-1)
            weights = pyastar2d_weights(costmap)
            py_pops, _distinct, py_pushes, _path = pyastar2d_counts(weights, m.start, m.goal)
            variant_ws = Workspace(search.size)
            results: dict[str, Any] = {}
            samples = _rounds(m, config, variant_ws, results)
            for heuristic in ("octile", "euclidean"):
                core_result: cpgm.PlanResult = results[f"core {heuristic}"]
                lazy_cost, c = results[f"lazy {heuristic}"]
                optimum = core_result.metrics.cost
                same = abs(lazy_cost - optimum) <= 1e-9 * optimum
                # The counting copy searches in the core's order: the same expansions.
                copy_faithful = int(c[0]) == core_result.metrics.expanded
                all_same &= same and copy_faithful
                expanded, pushes, pops, stale = (int(v) for v in c)
                counts.rows.append(
                    [
                        m.name,
                        heuristic,
                        f"{expanded:,}",
                        f"{pushes:,}",
                        f"{pops:,}",
                        f"{stale:,} ({stale / pops * 100:.0f} %)",
                        f"{py_pops:,}",
                        f"{py_pushes:,}",
                    ]
                )
                core_s = samples[f"core {heuristic}"]
                lazy_s = samples[f"lazy {heuristic}"]
                ratio = paired_ratio(core_s, lazy_s)
                core_vs_lazy.append(ratio.median)
                timing.rows.append(
                    [
                        m.name,
                        heuristic,
                        fmt_ms(stat(core_s)),
                        fmt_ms(stat(lazy_s)),
                        fmt_ratio(ratio),
                        fmt_ratio(paired_ratio(core_s, samples["pyastar2d"])),
                        fmt_ratio(paired_ratio(lazy_s, samples["pyastar2d"])),
                        "yes" if same and copy_faithful else "NO",
                    ]
                )
                raw[f"{m.name} {heuristic}"] = {
                    "counters": {
                        "expanded": expanded,
                        "pushes": pushes,
                        "pops": pops,
                        "stale": stale,
                    },
                    "pyastar2d": {"pops": py_pops, "pushes": py_pushes},
                    "core_s": core_s,
                    "lazy_s": lazy_s,
                    "pyastar2d_s": samples["pyastar2d"],
                    "same": same,
                }
    section.tables += [counts, timing]
    section.raw = raw
    stale_share = [
        r["counters"]["stale"] / r["counters"]["pops"]
        for r in raw.values()
        if r["counters"]["pops"]
    ]
    section.findings.append(
        "The open list is where the search's time goes: with lazy deletion "
        f"{min(stale_share) * 100:.0f}..{max(stale_share) * 100:.0f} % of all pops were stale "
        "duplicates, each costing a sift-down whose comparisons the branch predictor loses. "
        "The core's indexed heap (decrease-key, Floyd's pop, branch-free child choice) takes "
        f"{min(core_vs_lazy):.2f}..{max(core_vs_lazy):.2f}x the lazy heap's time on these maps, "
        "with the same expansions and optimal costs"
        + ("." if all_same else " - BUT a cost or an expansion count differs: see the tables.")
    )
    section.seconds = time.perf_counter() - started
    return section
