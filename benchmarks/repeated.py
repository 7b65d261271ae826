"""Repeated plans on one cached map, as a robot replans, with one reused workspace.

Weighted A* (``gamma = 1``, default weights) from corner to corner of each
1000x1000 map, many times. The reused :class:`cpgm.SearchWorkspace` is compared
with a fresh workspace per call (which allocates the per-cell arrays each
time). No per-cell allocation per call is verified three ways: the
workspace's arrays are the same objects before and after; tracemalloc (which
numpy reports its buffers to) sees a per-call peak far below one per-cell
array; and the process RSS does not grow over hundreds of calls.
"""

from __future__ import annotations

import time
import tracemalloc
from collections.abc import Callable
from typing import Any

import psutil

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
    percentile,
    stat,
)

__all__ = ["run"]


def _capacity(workspace: cpgm.SearchWorkspace) -> tuple[int, ...]:
    return (workspace.cell_capacity, workspace.heap_capacity, workspace.nbytes)


def _allocations(
    call: Callable[[], None], calls: int, process: psutil.Process
) -> tuple[list[int], int, int]:
    """What ``call`` allocates: the tracemalloc peak of each of 30 calls above what was
    allocated before it (numpy reports its buffers), what those 30 calls kept, and the RSS
    growth over ``calls`` more [bytes]."""
    tracemalloc.start()
    peaks = []
    retained_start = tracemalloc.get_traced_memory()[0]
    for _ in range(30):
        tracemalloc.reset_peak()
        current = tracemalloc.get_traced_memory()[0]
        call()
        peaks.append(tracemalloc.get_traced_memory()[1] - current)
    retained = tracemalloc.get_traced_memory()[0] - retained_start
    tracemalloc.stop()
    rss_before = process.memory_info().rss
    for _ in range(calls):
        call()
    return peaks, retained, process.memory_info().rss - rss_before


def run(config: Config) -> Section:
    started = time.perf_counter()
    size = 1000 if 1000 in config.sizes else max(config.sizes)
    calls = 40 if config.quick else 300
    section = Section(
        "repeated",
        "Repeated plans on one cached map",
        f"Weighted A* (`gamma = 1`, `mu1 = 0.3`, `mu2 = 0.7`, euclidean) corner to corner on "
        f"each {size}x{size} map, {calls} calls per contender, interleaved call by call after "
        "5 warm-up calls. `reused` passes one `SearchWorkspace` to every call (what the "
        "service does per worker thread); `fresh` lets `cpgm.plan` make a new one per call. "
        "Times per whole `cpgm.plan` call in ms: median [min..max] and p90; `kernel` is the "
        "compiled search alone (`metrics.search_ms`).",
    )
    table = Table(
        "Per-plan time and allocations",
        [
            "map",
            "reused ms",
            "p90",
            "kernel ms",
            "fresh ms",
            "fresh / reused",
            "expanded",
            "per-call peak alloc",
            "per-cell array",
            "RSS growth",
            "same arrays",
        ],
    )
    params = cpgm.PlannerParams(gamma=1.0)
    worst_median = 0.0
    no_alloc = True
    raw: dict[str, Any] = {}
    process = psutil.Process()
    for kind in maps.KINDS:
        m = maps.bench_map(kind, size)
        workspace = cpgm.SearchWorkspace()
        kernel: list[float] = []
        last: list[cpgm.PlanResult] = []

        def reused(
            m: maps.BenchMap = m,
            ws: cpgm.SearchWorkspace = workspace,
            kernel: list[float] = kernel,
            last: list[cpgm.PlanResult] = last,
        ) -> None:
            result = cpgm.plan(m.cpgm_map, m.start, m.goal, params, workspace=ws)
            kernel.append(result.metrics.search_ms)
            last[:] = [result]

        def fresh(m: maps.BenchMap = m) -> None:
            cpgm.plan(m.cpgm_map, m.start, m.goal, params)

        for _ in range(5):
            reused()
        before = _capacity(workspace)
        samples = interleave(
            [Contender("reused", reused), Contender("fresh", fresh)], calls, warmup=5
        )
        timed_kernel = kernel[-calls:]
        same = _capacity(workspace) == before

        peaks, retained, rss_growth = _allocations(reused, calls, process)

        cells = (m.size + 2) ** 2
        per_cell_array = cells * 4  # the smallest per-cell array (int32 parent/stamp)
        peak = max(peaks)
        ok = same and peak < per_cell_array / 10 and rss_growth < per_cell_array
        no_alloc &= ok
        ours = stat(samples["reused"])
        worst_median = max(worst_median, ours.median)
        table.rows.append(
            [
                m.name,
                fmt_ms(ours),
                f"{percentile(samples['reused'], 90) * 1e3:.2f}",
                fmt_ms(stat(timed_kernel), scale=1.0),
                fmt_ms(stat(samples["fresh"])),
                fmt_ratio(paired_ratio(samples["fresh"], samples["reused"])),
                f"{last[0].metrics.expanded:,}",
                f"{peak / 1024:.0f} KiB",
                f"{per_cell_array / 2**20:.1f} MiB",
                f"{rss_growth / 2**20:+.1f} MiB over {calls} calls",
                "yes" if same else "NO",
            ]
        )
        raw[m.name] = {
            "seconds": samples,
            "kernel_ms": timed_kernel,
            "per_call_peak_bytes": peaks,
            "retained_bytes_over_30_calls": retained,
            "rss_growth_bytes": rss_growth,
            "same_arrays": same,
            "expanded": last[0].metrics.expanded,
            "path_nodes": last[0].metrics.nodes,
        }
    table.notes.append(
        "`per-call peak alloc` is the largest tracemalloc peak of one call above what was "
        "allocated before it (the path, its poses and metrics: O(path length)); `per-cell "
        "array` is the size of the smallest array the workspace keeps per cell."
    )
    section.tables.append(table)
    section.raw = raw
    section.target(
        "repeated.weighted-1000",
        f"{worst_median * 1e3:.2f} ms (slowest map, median"
        + ("" if size == 1000 else f"; on {size}x{size}")
        + ")",
        worst_median * 1e3 <= 3.0 if size == 1000 else None,
    )
    section.target(
        "repeated.no-per-call-alloc",
        "same workspace arrays, per-call peak and RSS growth far below one per-cell array"
        if no_alloc
        else "allocation seen (see table)",
        no_alloc,
    )
    section.seconds = time.perf_counter() - started
    return section
