"""Second round of the search: the model-aware heuristic, landmarks, time per expansion.

- The default heuristic (``model``: octile length times ``gamma`` plus ``mu2 * p_min``
  per step a path must take) against the previous default (``euclidean``), zoned
  CPGMs, on the noise and rectangle maps.
- Landmarks (ALT, 8 landmarks) against ``octile`` on cached maps: the 4000²
  warehouse-like map, a maze-like map and MovingAI's Boston street map scaled up;
  the landmark tables' build time and bytes.
- Nanoseconds per expansion of the default search, next to pyastar2d (C++, per
  pop, counted by its replica) and scikit-image's ``MCP_Geometric`` (per reached
  cell), on the same maps in the same rounds.

Every comparison runs its contenders round-robin in the same window
(:func:`benchmarks.common.interleave`); ratios are medians of per-round ratios.
"""

from __future__ import annotations

import functools
import importlib
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

import cpgm
from benchmarks import maps, scenes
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
from benchmarks.maps import pyastar2d_weights
from benchmarks.pyastar2d_replica import pyastar2d_counts

__all__ = ["run"]

COST_RTOL = 1e-9


def _same_cost(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=COST_RTOL, abs_tol=1e-9)


def _planner(m: cpgm.Cpgm, start: Any, goal: Any, params: cpgm.PlannerParams, **kw: Any) -> Any:
    workspace = cpgm.SearchWorkspace()
    last: list[cpgm.PlanResult] = []

    def call() -> None:
        last[:] = [cpgm.plan(m, start, goal, params, workspace=workspace, **kw)]

    return call, last


# ------------------------------------------------------------------ model vs euclidean
def _model_vs_euclidean(config: Config, section: Section) -> None:
    sizes = (100, 200) if config.quick else (1000, 2000)
    table = Table(
        "Default heuristic (model) vs the previous default (euclidean), zoned CPGM",
        ["map", "euclidean expanded", "model expanded", "fewer expansions", "euclidean ms",
         "model ms", "time ratio", "same cost", "optimal"],
    )  # fmt: skip
    ratios: list[float] = []
    all_same = all_optimal = True
    zoned = cpgm.CpgmParams(mode="zoned")
    for kind in ("noise10", "rects20"):
        for size in sizes:
            m = maps.bench_map(kind, size)
            cpgm_map = cpgm.build_cpgm(m.occupancy, m.robot, zoned)
            euclidean = cpgm.PlannerParams(heuristic=cpgm.Heuristic.EUCLIDEAN, timeout_ms=None)
            old, old_last = _planner(cpgm_map, m.start, m.goal, euclidean)
            new, new_last = _planner(cpgm_map, m.start, m.goal, cpgm.PlannerParams(timeout_ms=None))
            samples = interleave(
                [Contender("euclidean", old), Contender("model", new)], config.repeats, 1
            )
            a, b = old_last[0].metrics, new_last[0].metrics
            ratio = a.expanded / max(b.expanded, 1)
            same = _same_cost(a.cost, b.cost)
            ratios.append(ratio)
            all_same &= same
            all_optimal &= b.optimal
            table.rows.append([
                m.name, f"{a.expanded:,}", f"{b.expanded:,}", f"{ratio:.2f}x",
                fmt_ms(stat(samples["euclidean"])), fmt_ms(stat(samples["model"])),
                fmt_ratio(paired_ratio(samples["euclidean"], samples["model"])),
                "yes" if same else f"no ({a.cost:.6f} vs {b.cost:.6f})",
                str(b.optimal).lower(),
            ])  # fmt: skip
    table.notes.append(
        "Time ratio = euclidean / model, per round. Expansion counts are deterministic."
    )
    section.tables.append(table)
    least = min(ratios)
    section.target(
        "heuristics.model-vs-euclidean",
        f"{least:.2f}x to {max(ratios):.2f}x fewer expansions; same cost: "
        f"{'yes' if all_same else 'NO'}; optimal true: {'yes' if all_optimal else 'NO'}",
        least >= 2.0 and all_same and all_optimal,
    )


# ------------------------------------------------------------------ landmarks vs octile
def _landmarks_vs_octile(config: Config, section: Section) -> None:
    picks = (
        [("warehouse", 200), ("maze", 120), ("city", 256)]
        if config.quick
        else [("warehouse", 4000), ("maze", 1000), ("city", 1024)]
    )
    table = Table(
        "Landmarks (8) vs octile on cached maps",
        ["map", "octile expanded", "landmarks expanded", "fewer expansions", "octile ms",
         "landmarks ms", "less time", "same cost", "landmark build ms", "landmark MiB"],
    )  # fmt: skip
    met = True
    figures = []
    for kind, size in picks:
        s = scenes.scene(kind, size)
        cpgm_map = s.build()
        octile = cpgm.PlannerParams(heuristic=cpgm.Heuristic.OCTILE, timeout_ms=None)
        alt = cpgm.PlannerParams(heuristic=cpgm.Heuristic.LANDMARKS, landmarks=8, timeout_ms=None)
        started = time.perf_counter()
        tables = cpgm.build_landmarks(cpgm_map, alt)
        build_s = time.perf_counter() - started
        oct_call, oct_last = _planner(cpgm_map, s.start, s.goal, octile)
        alt_call, alt_last = _planner(cpgm_map, s.start, s.goal, alt, landmarks=tables)
        samples = interleave(
            [Contender("octile", oct_call), Contender("landmarks", alt_call)], config.repeats, 1
        )
        a, b = oct_last[0].metrics, alt_last[0].metrics
        fewer = a.expanded / max(b.expanded, 1)
        # Search time as the search reports it: the kernels' own clock.
        less = paired_ratio(samples["octile"], samples["landmarks"])
        same = _same_cost(a.cost, b.cost)
        met &= fewer >= 5.0 and less.median >= 3.0 and same
        figures.append(f"{s.name}: {fewer:.1f}x fewer, {less.median:.1f}x less time")
        table.rows.append([
            s.name, f"{a.expanded:,}", f"{b.expanded:,}", f"{fewer:.1f}x",
            fmt_ms(stat(samples["octile"])), fmt_ms(stat(samples["landmarks"])),
            fmt_ratio(less), "yes" if same else f"no ({a.cost:.6f} vs {b.cost:.6f})",
            f"{build_s * 1e3:.0f}", f"{tables.nbytes / 2**20:.1f}",
        ])  # fmt: skip
        del tables
    table.notes.append(
        "Whole `cpgm.plan` calls (search, path, metrics, smoothing), one reused workspace. "
        "Less time = octile / landmarks per round. Landmark build: `cpgm.build_landmarks` once "
        "(8 exhaustive searches), its tables' bytes (float32 per padded cell per landmark)."
    )
    section.tables.append(table)
    section.target("heuristics.landmarks-vs-octile", "; ".join(figures), met)


# ------------------------------------------------------------------ ns per expansion
def _mcp(
    costs: npt.NDArray[np.float64],
    start: tuple[int, int],
    goal: tuple[int, int],
    reached: list[int],
) -> Callable[[], None]:
    """One ``MCP_Geometric`` search from ``start`` to ``goal``; appends the cells it reached."""
    graph = importlib.import_module("skimage.graph")

    def call() -> None:
        mcp = graph.MCP_Geometric(costs, fully_connected=True)
        cumulative, _ = mcp.find_costs([start], [goal])
        reached.append(int(np.count_nonzero(np.isfinite(cumulative))))

    return call


def _per_expansion(config: Config, section: Section) -> None:
    sizes = (100, 200) if config.quick else (1000, 2000)
    try:
        pyastar2d: Any = importlib.import_module("pyastar2d")
    except ImportError:
        pyastar2d = None
    try:
        importlib.import_module("skimage.graph")
        has_mcp = True
    except ImportError:
        has_mcp = False
    table = Table(
        "Time per expansion (exponential CPGM, default weights)",
        ["map", "cpgm expanded", "cpgm search ms", "cpgm ns/expansion", "pyastar2d ms",
         "pyastar2d pops", "pyastar2d ns/pop", "MCP_Geometric ms", "MCP reached",
         "MCP ns/reached"],
    )  # fmt: skip
    per: list[float] = []
    versus: list[float] = []  # our ns per expansion / pyastar2d's ns per pop, same rounds
    for kind in ("noise10", "rects20"):
        for size in sizes:
            m = maps.bench_map(kind, size)
            call, last = _planner(m.cpgm_map, m.start, m.goal,
                                  cpgm.PlannerParams(timeout_ms=None, smooth=False))  # fmt: skip
            contenders = [Contender("cpgm", call)]
            weights = pyastar2d_weights(m.cpgm_map)
            if pyastar2d is not None:
                astar = functools.partial(
                    pyastar2d.astar_path, weights, m.start, m.goal, allow_diagonal=True
                )
                contenders.append(Contender("pyastar2d", astar))
            reached: list[int] = []
            if has_mcp:
                mcp_call = _mcp(weights.astype(np.float64), m.start, m.goal, reached)
                contenders.append(Contender("mcp", mcp_call, repeats=3))
            search_ms: list[float] = []
            samples = interleave(contenders, config.repeats, 1)
            for _ in range(config.repeats):
                call()
                search_ms.append(last[0].metrics.search_ms)
            expanded = last[0].metrics.expanded
            ns = stat(search_ms).median * 1e6 / expanded
            per.append(ns)
            pops = pyastar2d_counts(weights, m.start, m.goal)[0] if pyastar2d is not None else 0
            py = stat(samples["pyastar2d"]) if pyastar2d is not None else None
            mc = stat(samples["mcp"]) if has_mcp else None
            if py:
                versus.append(ns / (py.median * 1e9 / pops))
            table.rows.append([
                m.name, f"{expanded:,}", f"{stat(search_ms).median:.1f}", f"{ns:.0f}",
                fmt_ms(py) if py else "not installed", f"{pops:,}" if py else "",
                f"{py.median * 1e9 / pops:.0f}" if py else "",
                fmt_ms(mc) if mc else "not installed", f"{reached[-1]:,}" if mc else "",
                f"{mc.median * 1e9 / reached[-1]:.0f}" if mc else "",
            ])  # fmt: skip
    table.notes += [
        "cpgm ns/expansion = the search's own `search_ms` (kernel clock, median of the rounds) "
        "/ expansions, default `model` heuristic, smoothing off (it is not search time).",
        "Anchors, whole calls: pyastar2d 1.1 (C++) with weights `1 + (mu2/mu1) P`: no sqrt(2) "
        "on diagonals, corners may be cut, Chebyshev heuristic, no closed set (pops counted by "
        "`benchmarks/pyastar2d_replica.py`, checked path-identical in the search section). "
        "scikit-image `MCP_Geometric` (fully connected): Dijkstra, no heuristic, a step costs "
        "the mean of the two cells' weights times its length, stops once the goal is reached; "
        "ns per cell it reached (finite cumulative cost).",
    ]
    section.tables.append(table)
    section.target(
        "heuristics.ns-per-expansion",
        f"{min(per):.0f}-{max(per):.0f} ns"
        + (f" ({min(versus):.2f}-{max(versus):.2f}x pyastar2d's ns per pop)" if versus else ""),
        max(per) <= 70.0,
    )
    section.target(
        "heuristics.anchors",
        "pyastar2d: " + ("measured" if pyastar2d is not None else "not installed")
        + "; MCP_Geometric: " + ("measured" if has_mcp else "not installed"),
        pyastar2d is not None and has_mcp,
    )  # fmt: skip


def run(config: Config) -> Section:
    started = time.perf_counter()
    section = Section(
        "heuristics",
        "Heuristics, landmarks and time per expansion (round 2)",
        (__doc__ or "").split("\n\n", 1)[1].strip().replace("\n", " "),
    )
    steps: list[Callable[[Config, Section], None]] = [
        _model_vs_euclidean, _landmarks_vs_octile, _per_expansion
    ]  # fmt: skip
    for step in steps:
        step(config, section)
    section.seconds = time.perf_counter() - started
    return section
