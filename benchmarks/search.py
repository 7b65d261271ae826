"""The admissible A* against pyastar2d, the pure-Python baseline and networkx.

Our search runs with the default weights (``mu1 = 0.3``, ``mu2 = 0.7``) and
``gamma = mu1`` (admissible), both heuristics, through the public
:func:`cpgm.plan` with one reused :class:`cpgm.SearchWorkspace` and no timeout.

pyastar2d gets weights ``1 + (mu2 / mu1) * P`` with the blocked cells at inf
and ``allow_diagonal=True``. Its model differs from ours: a diagonal step costs
the same as a straight one (no sqrt(2)), diagonals may cut corners, and its
heuristic is the Chebyshev distance. Its path is therefore not optimal in the
CPGM model; we recost it in our model and report how much worse it is, and how
many of its diagonal steps cut a corner (steps our model forbids). Its binding
does not report expansions: :mod:`benchmarks.pyastar2d_replica` replays its
algorithm and is checked to return the very same path.
"""

from __future__ import annotations

import functools
import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import networkx as nx
import numpy as np
import numpy.typing as npt
import pyastar2d

import cpgm
from benchmarks import baseline_astar, maps
from benchmarks.common import (
    Config,
    Contender,
    Section,
    Stat,
    Table,
    fmt_ms,
    fmt_ratio,
    interleave,
    paired_ratio,
    stat,
)
from benchmarks.maps import pyastar2d_weights
from benchmarks.pyastar2d_replica import pyastar2d_counts

__all__ = ["recost", "run"]

MU1, MU2 = 0.3, 0.7
SQRT2 = math.sqrt(2.0)
# networkx only where building its graph takes under a minute: 10-20 s and about 4 GB at
# 1000^2, so about four times that (over a minute, about 14 GB) at 2000^2. The pure-Python
# baseline where one search takes seconds, not minutes.
NETWORKX_MAX_SIZE = 1000
PYTHON_FULL_MAX_SIZE = 1000  # octile, every round
PYTHON_EUCLIDEAN_MAX_SIZE = 500
PYTHON_ONCE_MAX_SIZE = 2000  # octile, a single run


def recost(cpgm_map: cpgm.Cpgm, cells: npt.NDArray[np.integer[Any]]) -> tuple[float, int]:
    """``(cost in the CPGM model, number of corner-cutting diagonal steps)`` of a path."""
    cells = np.asarray(cells, dtype=np.int64)
    steps = np.diff(cells, axis=0)
    diagonal = np.all(steps != 0, axis=1)
    target_p = cpgm_map.probability[cells[1:, 0], cells[1:, 1]].astype(np.float64)
    cost = float(np.sum(MU1 * np.where(diagonal, SQRT2, 1.0) + MU2 * target_p))
    blocked = cpgm_map.zone >= cpgm.ZONE_CODES["fatal"]
    rows, cols = cells[:-1, 0], cells[:-1, 1]
    cut = diagonal & (blocked[rows + steps[:, 0], cols] | blocked[rows, cols + steps[:, 1]])
    return cost, int(np.count_nonzero(cut))


def _networkx_graph(cpgm_map: cpgm.Cpgm) -> nx.DiGraph:
    """Our search graph as a networkx DiGraph: node ``r * W + c``, edge ``mu1 k + mu2 P(b)``."""
    height, width = cpgm_map.shape
    passable = cpgm_map.zone < cpgm.ZONE_CODES["fatal"]
    probability = cpgm_map.probability.astype(np.float64).reshape(-1)
    sources, targets, weights = [], [], []
    for dr, dc, length in cpgm.MOTIONS:
        r0, r1 = max(0, -dr), height - max(0, dr)
        c0, c1 = max(0, -dc), width - max(0, dc)
        ok = passable[r0:r1, c0:c1] & passable[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        if dr and dc:  # no corner cutting
            ok &= passable[r0 + dr : r1 + dr, c0:c1] & passable[r0:r1, c0 + dc : c1 + dc]
        rows, cols = np.nonzero(ok)
        a = (rows + r0) * width + cols + c0
        b = a + dr * width + dc
        sources.append(a)
        targets.append(b)
        weights.append(MU1 * length + MU2 * probability[b])
    graph = nx.DiGraph()
    graph.add_weighted_edges_from(
        zip(
            np.concatenate(sources).tolist(),
            np.concatenate(targets).tolist(),
            np.concatenate(weights).tolist(),
            strict=True,
        )
    )
    return graph


def _octile_cells(width: int, goal: tuple[int, int]) -> Callable[[int, int], float]:
    goal_r, goal_c = goal

    def h(u: int, _v: int) -> float:
        r, c = divmod(u, width)
        dr, dc = abs(r - goal_r), abs(c - goal_c)
        return MU1 * (max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc))

    return h


def _relative(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


INTRO = (
    "The improved A* with `gamma = mu1` (admissible, exact optimum), both heuristics, "
    "through `cpgm.plan` with one reused `SearchWorkspace`, against pyastar2d (C++), the "
    "pure-Python heapq A* of our exact cost model (`benchmarks/baseline_astar.py`) and "
    "networkx `astar_path` on our graph (octile heuristic). `mu1 = 0.3`, `mu2 = 0.7`, "
    "exponential CPGM, no timeout. Times are whole calls in ms (for pyastar2d: its Python "
    "wrapper, which scans and copies the weights, plus its C++ search); `kernel` is "
    "`metrics.search_ms`, the compiled search alone. Ratios are medians of per-round "
    "ratios [min..max]. pyastar2d's cost model differs from ours (no sqrt(2) on diagonals, "
    "corner cutting, Chebyshev heuristic), so its paths are not optimal in the CPGM model: "
    "`vs optimum` is its path recosted in our model against our optimum, and `cuts` counts "
    "its diagonal steps that cut a corner (forbidden in our model). pyastar2d's "
    "expansions come from `benchmarks/pyastar2d_replica.py`, which replays its algorithm "
    "and returns the identical path (`replica` column); they count every pop, as "
    "pyastar2d has no closed set and expands a node each time it is popped (distinct "
    "nodes in parentheses). A negative `vs optimum` means pyastar2d's path is cheaper "
    "than our optimum only because it cuts corners, which makes it infeasible in our "
    "model. The pure-Python baseline breaks ties on the exact f (deeper g first), the "
    "core on f quantised to about 1.5e-11 relative (deeper g first), so their "
    "expansions can differ by a little; their costs agree to 1e-9."
)
COLUMNS = [
    "map",
    "contender",
    "time ms",
    "kernel ms",
    "/ pyastar2d",
    "expanded",
    "cost",
    "vs optimum",
    "check",
]
RATIO_COLUMNS = ["map", "pure Python / cpgm", "networkx / cpgm", "networkx graph build s", "runs"]

Row = list[str]
PythonResult = tuple[float, list[tuple[int, int]], int]
"""What :func:`benchmarks.baseline_astar.astar` returns: cost, cells, expansions."""


@dataclass
class _MapRun:
    """What one map's interleaved rounds produced."""

    samples: dict[str, list[float]]
    results: dict[str, cpgm.PlanResult]
    kernel_ms: dict[str, list[float]]
    python: dict[str, PythonResult]
    pyastar2d_path: npt.NDArray[np.int32]
    weights: npt.NDArray[np.float32]
    networkx_path: list[int] | None
    networkx_build_s: float

    @functools.cached_property
    def stats(self) -> dict[str, Stat]:
        return {name: stat(values) for name, values in self.samples.items()}

    def vs_pyastar2d(self, name: str) -> Stat:
        return paired_ratio(self.samples[name], self.samples["pyastar2d"])


# ------------------------------------------------------------------ contenders


def _cpgm_contenders(
    m: maps.BenchMap, results: dict[str, cpgm.PlanResult], kernel_ms: dict[str, list[float]]
) -> list[Contender]:
    """Our search with each heuristic, each with its own reused workspace."""
    workspaces = {h: cpgm.SearchWorkspace() for h in kernel_ms}

    def ours(heuristic: str) -> Callable[[], None]:
        params = cpgm.PlannerParams(
            mu1=MU1,
            mu2=MU2,
            heuristic=heuristic,  # type: ignore[arg-type]
            timeout_ms=None,
        )

        def call() -> None:
            result = cpgm.plan(m.cpgm_map, m.start, m.goal, params, workspace=workspaces[heuristic])
            results[heuristic] = result
            kernel_ms[heuristic].append(result.metrics.search_ms)

        return call

    return [Contender(f"cpgm {h}", ours(h)) for h in kernel_ms]


def _python_contenders(m: maps.BenchMap, python: dict[str, PythonResult]) -> list[Contender]:
    """The pure-Python baseline, on the sizes where one search takes seconds, not minutes."""
    size = m.size
    if size > PYTHON_ONCE_MAX_SIZE:
        return []
    grid = baseline_astar.PythonGrid.from_layers(
        m.cpgm_map.probability, m.cpgm_map.zone < cpgm.ZONE_CODES["fatal"]
    )

    def pure_python(heuristic: str) -> Callable[[], None]:
        def call() -> None:
            python[heuristic] = baseline_astar.astar(
                grid, m.start, m.goal, MU1, MU2, MU1, heuristic
            )

        return call

    heuristics = ["octile"] + (["euclidean"] if size <= PYTHON_EUCLIDEAN_MAX_SIZE else [])
    # Past the small maps the interpreter is warm: no extra warm-up run.
    return [
        Contender(
            f"python {heuristic}",
            pure_python(heuristic),
            repeats=1 if size > PYTHON_FULL_MAX_SIZE else None,
            warmup=0 if size >= 1000 else None,
        )
        for heuristic in heuristics
    ]


def _networkx_contender(m: maps.BenchMap, paths: list[list[int]]) -> tuple[list[Contender], float]:
    """networkx's A* on our graph where building it takes under a minute; the build's seconds."""
    if m.size > NETWORKX_MAX_SIZE:
        return [], math.nan
    t0 = time.perf_counter()
    graph = _networkx_graph(m.cpgm_map)
    build_s = time.perf_counter() - t0
    width = m.cpgm_map.shape[1]
    heuristic_fn = _octile_cells(width, m.goal)
    source = m.start[0] * width + m.start[1]
    target = m.goal[0] * width + m.goal[1]

    def call() -> None:
        paths[:] = [nx.astar_path(graph, source, target, heuristic=heuristic_fn, weight="weight")]

    big = m.size >= 1000
    contender = Contender(
        "networkx octile", call, repeats=3 if big else None, warmup=0 if big else None
    )
    return [contender], build_s


def _measure(m: maps.BenchMap, config: Config) -> _MapRun:
    """Run every contender that fits this map's size, interleaved."""
    results: dict[str, cpgm.PlanResult] = {}
    kernel_ms: dict[str, list[float]] = {"octile": [], "euclidean": []}
    contenders = _cpgm_contenders(m, results, kernel_ms)
    weights = pyastar2d_weights(m.cpgm_map)
    py_paths: list[npt.NDArray[np.int32]] = []

    def pyastar() -> None:
        py_paths[:] = [pyastar2d.astar_path(weights, m.start, m.goal, allow_diagonal=True)]

    contenders.append(Contender("pyastar2d", pyastar))
    python: dict[str, PythonResult] = {}
    contenders += _python_contenders(m, python)
    networkx_paths: list[list[int]] = []
    networkx, build_s = _networkx_contender(m, networkx_paths)
    contenders += networkx
    samples = interleave(contenders, config.repeats, config.warmup)
    return _MapRun(
        samples,
        results,
        kernel_ms,
        python,
        py_paths[0],
        weights,
        networkx_paths[0] if networkx_paths else None,
        build_s,
    )


# ---------------------------------------------------------------- table rows


@dataclass(frozen=True)
class _PyAstar2d:
    """pyastar2d's path recosted in our model, and the counts of its replica."""

    pops: int
    distinct: int
    cost: float
    cuts: int
    replica_same_path: bool


def _pyastar2d_facts(m: maps.BenchMap, run: _MapRun) -> _PyAstar2d:
    pops, distinct, _pushes, replica_path = pyastar2d_counts(run.weights, m.start, m.goal)
    path = run.pyastar2d_path
    same = replica_path.shape == path.shape and bool(np.array_equal(replica_path, path))
    cost, cuts = recost(m.cpgm_map, path)
    return _PyAstar2d(pops, distinct, cost, cuts, same)


def _cpgm_rows(m: maps.BenchMap, run: _MapRun) -> tuple[list[Row], bool]:
    """Our two rows; and whether both heuristics found the same (optimal) cost."""
    optimum = run.results["octile"].metrics.cost
    euclidean_cost = run.results["euclidean"].metrics.cost
    same = _relative(euclidean_cost, optimum) <= 1e-9
    check = "optimal" if same else f"cost differs by {euclidean_cost - optimum:g}"
    rows = []
    for heuristic in ("octile", "euclidean"):
        name, metrics = f"cpgm {heuristic}", run.results[heuristic].metrics
        rows.append(
            [
                m.name,
                name,
                fmt_ms(run.stats[name]),
                fmt_ms(stat(run.kernel_ms[heuristic]), scale=1.0),
                fmt_ratio(run.vs_pyastar2d(name)),
                f"{metrics.expanded:,}",
                f"{metrics.cost:.6f}",
                "optimum",
                check,
            ]
        )
    return rows, same


def _pyastar2d_row(m: maps.BenchMap, run: _MapRun, py: _PyAstar2d) -> Row:
    optimum = run.results["octile"].metrics.cost
    return [
        m.name,
        "pyastar2d",
        fmt_ms(run.stats["pyastar2d"]),
        "",
        "1",
        f"{py.pops:,} ({py.distinct:,})",
        f"{py.cost:.6f}",
        f"{(py.cost / optimum - 1) * 100:+.2f} %",
        f"{py.cuts} cuts; replica {'same path' if py.replica_same_path else 'DIFFERS'}",
    ]


def _optimal_row(
    m: maps.BenchMap,
    run: _MapRun,
    name: str,
    label: str,
    expanded: str,
    cost: float,
    feasible: bool = True,
) -> tuple[Row, bool]:
    """The row of a contender that should find our optimum; and whether it did (to 1e-9)."""
    optimum = run.results["octile"].metrics.cost
    same = _relative(cost, optimum) <= 1e-9 and feasible
    row = [
        m.name,
        label,
        fmt_ms(run.stats[name]),
        "",
        fmt_ratio(run.vs_pyastar2d(name), 1),
        expanded,
        f"{cost:.6f}",
        "optimum" if same else f"{(cost / optimum - 1) * 100:+.2e} %",
        "same cost (1e-9)" if same else "COST DIFFERS",
    ]
    return row, same


def _python_rows(m: maps.BenchMap, run: _MapRun) -> tuple[list[Row], bool]:
    rows, exact = [], True
    for heuristic, (cost, _path, expanded) in run.python.items():
        name = f"python {heuristic}"
        label = name + (" (1 run)" if len(run.samples[name]) == 1 else "")
        row, same = _optimal_row(m, run, name, label, f"{expanded:,}", cost)
        rows.append(row)
        exact &= same
    return rows, exact


def _networkx_rows(m: maps.BenchMap, run: _MapRun) -> tuple[list[Row], bool]:
    if run.networkx_path is None:
        return [], True
    width = m.cpgm_map.shape[1]
    cells = np.array([divmod(v, width) for v in run.networkx_path], dtype=np.int64)
    cost, cuts = recost(m.cpgm_map, cells)
    name = "networkx octile"
    row, same = _optimal_row(m, run, name, name, "not reported", cost, feasible=cuts == 0)
    return [row], same


def _speedup_row(m: maps.BenchMap, run: _MapRun) -> tuple[Row, Stat | None]:
    """The octile speed-ups of the map; and the pure-Python one, when it ran."""
    stats, samples = run.stats, run.samples
    python: Stat | None = None
    if "python octile" in samples:
        if stats["python octile"].n == 1:
            # One Python run: compare it with our median.
            python = stat([stats["python octile"].median / stats["cpgm octile"].median])
        else:
            python = paired_ratio(samples["python octile"], samples["cpgm octile"])
    networkx = "not run"
    if run.networkx_path is not None:
        networkx = (
            fmt_ratio(paired_ratio(samples["networkx octile"], samples["cpgm octile"]), 0) + "x"
        )

    def runs(name: str) -> str:
        return str(stats[name].n) if name in stats else "0"

    row = [
        m.name,
        "not run" if python is None else fmt_ratio(python, 0) + "x",
        networkx,
        "" if math.isnan(run.networkx_build_s) else f"{run.networkx_build_s:.1f}",
        f"python {runs('python octile')}, networkx {runs('networkx octile')}",
    ]
    return row, python


def _raw(run: _MapRun, m: maps.BenchMap, py: _PyAstar2d) -> dict[str, Any]:
    return {
        "seconds": run.samples,
        "kernel_ms": run.kernel_ms,
        "expanded": {h: r.metrics.expanded for h, r in run.results.items()},
        "optimum": run.results["octile"].metrics.cost,
        "pyastar2d": {
            "cost_in_cpgm_model": py.cost,
            "corner_cuts": py.cuts,
            "pops": py.pops,
            "distinct": py.distinct,
            "replica_same_path": py.replica_same_path,
        },
        "python": {h: {"cost": c, "expanded": e} for h, (c, _p, e) in run.python.items()},
        "networkx_build_s": run.networkx_build_s,
        "goal": list(m.goal),
        "start": list(m.start),
    }


# ------------------------------------------------------------------- targets


@dataclass
class _Tally:
    """What the targets are judged on, gathered map by map (ratios at 1000 and 2000)."""

    octile_ratio: dict[str, float] = field(default_factory=dict)
    euclidean_ratio: dict[str, float] = field(default_factory=dict)
    python_speedup: dict[str, tuple[float, int]] = field(default_factory=dict)
    expansion_gain: dict[str, float] = field(default_factory=dict)
    exact: bool = True
    replicas_match: bool = True

    def add(self, m: maps.BenchMap, run: _MapRun, python: Stat | None) -> None:
        if m.size not in (1000, 2000):
            return
        self.octile_ratio[m.name] = run.vs_pyastar2d("cpgm octile").median
        self.euclidean_ratio[m.name] = run.vs_pyastar2d("cpgm euclidean").median
        expanded = {h: r.metrics.expanded for h, r in run.results.items()}
        self.expansion_gain[m.name] = expanded["euclidean"] / expanded["octile"]
        if python is not None:
            self.python_speedup[m.name] = (python.median, run.stats["python octile"].n)


def _report_map(
    m: maps.BenchMap, run: _MapRun, tables: tuple[Table, Table], tally: _Tally
) -> dict[str, Any]:
    """Add the map's rows to ``tables`` and its figures to ``tally``; its raw record."""
    table, ratio_table = tables
    gc.collect()
    py = _pyastar2d_facts(m, run)
    tally.replicas_match &= py.replica_same_path
    cpgm_rows, cpgm_exact = _cpgm_rows(m, run)
    python_rows, python_exact = _python_rows(m, run)
    networkx_rows, networkx_exact = _networkx_rows(m, run)
    table.rows += [*cpgm_rows, _pyastar2d_row(m, run, py), *python_rows, *networkx_rows]
    tally.exact &= cpgm_exact and python_exact and networkx_exact
    speedup_row, python = _speedup_row(m, run)
    ratio_table.rows.append(speedup_row)
    tally.add(m, run, python)
    return _raw(run, m, py)


def _worst(values: dict[str, float]) -> tuple[str, float] | None:
    return max(values.items(), key=lambda kv: kv[1]) if values else None


def _least(values: dict[str, float]) -> tuple[str, float] | None:
    return min(values.items(), key=lambda kv: kv[1]) if values else None


def _figure(extreme: tuple[str, float] | None, which: str, values: dict[str, float]) -> str:
    """``0.93 (worst, noise20-1000); noise10-1000 0.86, ...``, or "not run"."""
    if extreme is None:
        return "not run"
    unit = "x" if which == "least" else ""
    listing = ", ".join(f"{k} {v:.2f}{unit}" for k, v in values.items())
    return f"{extreme[1]:.2f}{unit} ({which}, {extreme[0]}); {listing}"


def _judge(section: Section, tally: _Tally) -> None:
    w = _worst(tally.octile_ratio)
    section.target(
        "search.octile-vs-pyastar2d",
        _figure(w, "worst", tally.octile_ratio),
        None if w is None else w[1] <= 1.0 and tally.exact,
    )
    w = _worst(tally.euclidean_ratio)
    section.target(
        "search.euclidean-vs-pyastar2d",
        _figure(w, "worst", tally.euclidean_ratio),
        None if w is None else w[1] <= 1.6,
    )
    if tally.python_speedup:
        name, (value, _runs) = min(tally.python_speedup.items(), key=lambda kv: kv[1][0])
        section.target(
            "search.vs-python",
            f"{value:.0f}x (least, {name}); "
            + ", ".join(
                f"{k} {v:.0f}x{' (1 run)' if n == 1 else ''}"
                for k, (v, n) in tally.python_speedup.items()
            ),
            value >= 30.0 and tally.exact,
        )
    else:
        section.target("search.vs-python", "not run", None)
    section.target(
        "search.expansions-reported",
        "ours from metrics.expanded, pure Python from its counter, pyastar2d from the replica"
        + (" (same path everywhere)" if tally.replicas_match else " (a replica DIFFERS)")
        + "; networkx does not report them",
        tally.replicas_match,
    )
    g = _least(tally.expansion_gain)
    section.target(
        "search.octile-fewer-expansions",
        _figure(g, "least", tally.expansion_gain),
        None if g is None else g[1] >= 1.5 and tally.exact,
    )


def run(config: Config) -> Section:
    started = time.perf_counter()
    section = Section("search", "A* search, admissible", INTRO)
    tables = (
        Table("Search times, expansions and costs", COLUMNS),
        Table("Speed-ups of the octile search", RATIO_COLUMNS),
    )
    tally = _Tally()
    for size in config.sizes:
        for kind in maps.KINDS:
            m = maps.bench_map(kind, size)
            measured = _measure(m, config)
            section.raw[m.name] = _report_map(m, measured, tables, tally)
            del measured
            gc.collect()
    section.tables += tables
    _judge(section, tally)
    section.seconds = time.perf_counter() - started
    return section
