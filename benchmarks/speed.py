"""Round three of the search: against round 1's kernel and pyastar2d, short plans, goal fields.

- **Round 1's kernel beside today's**, in the same process, interleaved, on the same
  plans: ``benchmarks/kernel_variants.py`` keeps the kernel of commit 09246e2, which
  today's must not be slower than (same expansions, same cost), so that a regression
  like round two's (1.45-1.6x, the last round's features paid on every expansion)
  shows in the next run. Also the time per expansion of today's.
- **pyastar2d, each side in its own process**: one child process per contender and
  map per round (the contenders share no cache), order alternating by round.
- **No workspace**: ``cpgm.plan`` without one (the calling thread's own is reused)
  against one passed in, interleaved.
- **Short plans**: a 40-cell plan on a cached 1000x1000 map, whole ``cpgm.plan``
  calls, and their throughput on 1 and 2 threads next to a compiled ``nogil``
  calibration loop in the same rounds.
- **Goal fields** on Nav2's warehouse map: the plain plan's ``search_ms`` against the
  same plan answered from a field of its goal, interleaved; each field's build time
  and bytes.
"""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
from benchmarks.kernel_variants import Round1Workspace, round1_costs, round1_search
from benchmarks.threads import TWO_CORES, rate, spin

__all__ = ["run"]

ROOT = Path(__file__).resolve().parents[1]
RELATIVE = 1e-9
SHORT_CELLS = 40

Plan = tuple[tuple[int, int], tuple[int, int]]


@dataclass(frozen=True)
class _Plans:
    """Plans on one CPGM, with the parameters they are made with."""

    name: str
    cpgm_map: cpgm.Cpgm
    plans: tuple[Plan, ...]
    params: cpgm.PlannerParams
    child: str
    """How a child process builds the same: ``rects <size>`` or ``warehouse <count>``."""


def _workloads(config: Config) -> list[_Plans]:
    size = 500 if config.quick else 1000
    rects = maps.bench_map("rects20", size)
    count = 2 if config.quick else 12
    warehouse = scenes.nav2_warehouse(count)
    octile = cpgm.PlannerParams(heuristic=cpgm.Heuristic.OCTILE, timeout_ms=None)
    return [
        _Plans(rects.name, rects.cpgm_map, ((rects.start, rects.goal),), octile, f"rects {size}"),
        _Plans(
            f"{warehouse.name} ({count} plans)",
            warehouse.cpgm_map,
            warehouse.plans,
            cpgm.PlannerParams(timeout_ms=None),
            f"warehouse {count}",
        ),
    ]


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=RELATIVE, abs_tol=1e-12)


# ------------------------------------------------------------ round 1's kernel
def _round1_pass(
    work: _Plans,
    costs: Any,
    width: int,
    workspace: Round1Workspace,
    out: dict[Plan, tuple[float, int]],
) -> Callable[[], None]:
    def call() -> None:
        for start, goal in work.plans:
            cost, expanded, _path = round1_search(costs, width, start, goal, workspace)
            out[(start, goal)] = (cost, expanded)

    return call


def _today_pass(
    work: _Plans,
    params: cpgm.PlannerParams,
    workspace: cpgm.SearchWorkspace,
    out: dict[Plan, tuple[float, int]],
    kernel_s: list[float],
) -> Callable[[], None]:
    def call() -> None:
        total = 0.0
        for start, goal in work.plans:
            found = cpgm.plan(work.cpgm_map, start, goal, params, workspace=workspace)
            out[(start, goal)] = (found.metrics.cost, found.metrics.expanded)
            total += found.metrics.search_ms / 1e3
        kernel_s.append(total)

    return call


def _round_one(config: Config, section: Section, workloads: list[_Plans]) -> None:
    table = Table(
        "Today's search kernel beside round 1's (commit 09246e2), same process, interleaved",
        ["plans", "heuristic", "expanded", "same expansions and cost", "round 1 ms",
         "today ms", "today / round 1", "today ns per expansion"],
    )  # fmt: skip
    worst_ratio, worst_ns = 0.0, 0.0
    all_same = True
    for work in workloads:
        # Round 1 had euclidean and octile only: both run octile here.
        params = cpgm.PlannerParams(heuristic=cpgm.Heuristic.OCTILE, timeout_ms=None)
        costs = round1_costs(work.cpgm_map)
        width = work.cpgm_map.shape[1] + 2
        old_ws, new_ws = Round1Workspace(costs.size), cpgm.SearchWorkspace()
        old: dict[Plan, tuple[float, int]] = {}
        new: dict[Plan, tuple[float, int]] = {}
        kernel_s: list[float] = []

        samples = interleave(
            [
                Contender("round 1", _round1_pass(work, costs, width, old_ws, old)),
                Contender("today", _today_pass(work, params, new_ws, new, kernel_s)),
            ],
            config.repeats,
            config.warmup,
        )
        # Today's figure is its search alone (search_ms): round 1's call did the search
        # and traced its path, no more.
        timed = kernel_s[-len(samples["today"]) :]
        same = all(_same(old[key][0], new[key][0]) and old[key][1] == new[key][1] for key in old)
        all_same &= same
        expanded = sum(e for _c, e in new.values())
        ratio = paired_ratio(timed, samples["round 1"])
        ns = stat(timed).median * 1e9 / expanded
        worst_ratio, worst_ns = max(worst_ratio, ratio.median), max(worst_ns, ns)
        table.rows.append([
            work.name, "octile", f"{expanded:,}", "yes" if same else "NO",
            fmt_ms(stat(samples["round 1"])), fmt_ms(stat(timed)), fmt_ratio(ratio), f"{ns:.0f}",
        ])  # fmt: skip
        section.raw[f"round1 {work.name}"] = {"round1_s": samples["round 1"], "today_s": timed}
    section.tables.append(table)
    section.target(
        "speed.round1-kernel",
        f"{worst_ratio:.2f}x round 1's time (worst of the maps)"
        + ("" if all_same else "; expansions or costs DIFFER"),
        worst_ratio <= 1.0 and all_same,
    )
    section.target(
        "speed.ns-per-expansion", f"{worst_ns:.0f} ns (worst of the maps)", worst_ns <= 100.0
    )


# ----------------------------------------------------------- separate processes
_CHILD = """
import json, statistics, sys, time
import cpgm
from benchmarks import maps, scenes
contender, kind, value, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
if kind == "rects":
    m = maps.bench_map("rects20", value)
    cpgm_map, plans = m.cpgm_map, [(m.start, m.goal)]
    params = cpgm.PlannerParams(heuristic=cpgm.Heuristic.OCTILE, timeout_ms=None)
else:
    w = scenes.nav2_warehouse(value)
    cpgm_map, plans = w.cpgm_map, list(w.plans)
    params = cpgm.PlannerParams(timeout_ms=None)
if contender == "pyastar2d":
    import pyastar2d
    weights = maps.pyastar2d_weights(cpgm_map, params.mu1, params.mu2)
    def once():
        for start, goal in plans:
            pyastar2d.astar_path(weights, start, goal, allow_diagonal=True)
else:
    workspace = cpgm.SearchWorkspace()
    def once():
        for start, goal in plans:
            cpgm.plan(cpgm_map, start, goal, params, workspace=workspace)
once()
times = []
for _ in range(repeats):
    started = time.perf_counter()
    once()
    times.append(time.perf_counter() - started)
print(json.dumps({"median_s": statistics.median(times)}))
"""


def _child(contender: str, work: _Plans, repeats: int) -> float:
    kind, value = work.child.split()
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, contender, kind, value, str(repeats)],
        cwd=ROOT, capture_output=True, text=True, timeout=900, check=True,
    )  # fmt: skip
    median: float = json.loads(done.stdout.strip().splitlines()[-1])["median_s"]
    return median


def _processes(config: Config, section: Section, workloads: list[_Plans]) -> None:
    try:
        import pyastar2d  # noqa: F401, PLC0415 (the bench extra's anchor)
    except ImportError:
        section.target("speed.vs-pyastar2d", "not run", None, "pyastar2d is not installed")
        return
    table = Table(
        "Whole calls in separate processes: one child per contender, map and round",
        ["plans", "cpgm ms", "pyastar2d ms", "cpgm / pyastar2d", "rounds"],
    )
    rounds = 1 if config.quick else config.repeats
    repeats = 2 if config.quick else 5
    worst = 0.0
    for work in workloads:
        ours: list[float] = []
        theirs: list[float] = []
        for r in range(rounds):
            for contender in ("cpgm", "pyastar2d")[:: 1 if r % 2 == 0 else -1]:
                (ours if contender == "cpgm" else theirs).append(_child(contender, work, repeats))
        ratio = paired_ratio(ours, theirs)
        worst = max(worst, ratio.median)
        table.rows.append([
            work.name, fmt_ms(stat(ours)), fmt_ms(stat(theirs)), fmt_ratio(ratio), str(rounds),
        ])  # fmt: skip
        section.raw[f"processes {work.name}"] = {"cpgm_s": ours, "pyastar2d_s": theirs}
    table.notes.append(
        "Each child imports, builds its map, makes one untimed pass, then times "
        f"{repeats} passes over its plans; its median is the round's figure. pyastar2d gets "
        "weights `1 + (mu2 / mu1) P` (its model differs: see the search section)."
    )
    section.tables.append(table)
    section.target("speed.vs-pyastar2d", f"{worst:.2f}x (worst of the maps)", worst <= 0.8)


# ------------------------------------------------------------------ workspaces
def _no_workspace(config: Config, section: Section, work: _Plans) -> None:
    (start, goal), params = work.plans[0], work.params
    workspace = cpgm.SearchWorkspace()
    samples = interleave(
        [
            Contender("workspace", lambda: cpgm.plan(work.cpgm_map, start, goal, params,
                                                     workspace=workspace)),
            Contender("none", lambda: cpgm.plan(work.cpgm_map, start, goal, params)),
        ],
        config.repeats * 2, config.warmup,
    )  # fmt: skip
    ratio = paired_ratio(samples["none"], samples["workspace"])
    table = Table(
        f"`cpgm.plan` with and without a workspace, {work.name}, whole calls",
        ["with a workspace ms", "without ms", "without / with"],
    )
    table.rows.append([
        fmt_ms(stat(samples["workspace"])), fmt_ms(stat(samples["none"])), fmt_ratio(ratio)
    ])  # fmt: skip
    section.tables.append(table)
    section.target("speed.no-workspace", f"{ratio.median:.2f}x", ratio.median <= 1.05)


# ----------------------------------------------------------------- short plans
def _short_plan(cpgm_map: cpgm.Cpgm) -> Plan:
    """A plan of about :data:`SHORT_CELLS` cells from the middle of ``cpgm_map``."""
    height, width = cpgm_map.shape
    start = (height // 2, width // 2)
    start = cpgm_map.nearest_passable(start) or start
    for d in range(SHORT_CELLS - 12, 3 * SHORT_CELLS):
        goal = (min(start[0] + d, height - 1), min(start[1] + d // 3, width - 1))
        if cpgm_map.zone[goal] >= cpgm.Zone.FATAL:
            continue
        try:
            nodes = cpgm.plan(cpgm_map, start, goal).metrics.nodes
        except cpgm.PlanningError:
            continue
        if nodes >= SHORT_CELLS:
            return start, goal
    raise RuntimeError("no short plan found")


def _short_plans(config: Config, section: Section) -> None:
    m = maps.bench_map("noise10", 1000 if 1000 in config.sizes else max(config.sizes))
    start, goal = _short_plan(m.cpgm_map)
    params = cpgm.PlannerParams()
    calls = 50 if config.quick else 400

    def batch() -> None:
        for _ in range(calls):
            cpgm.plan(m.cpgm_map, start, goal, params)

    samples = interleave([Contender("batch", batch)], config.repeats, config.warmup)
    per_call = stat([s / calls for s in samples["batch"]])
    result = cpgm.plan(m.cpgm_map, start, goal, params)
    window_s = 0.3 if config.quick else 1.0

    def make_plan() -> Callable[[], object]:
        return lambda: cpgm.plan(m.cpgm_map, start, goal, params)

    def make_spin() -> Callable[[], object]:
        return spin

    scaling: dict[str, list[float]] = {"plans": [], "calibration": []}
    with ThreadPoolExecutor(1) as one, ThreadPoolExecutor(2) as two:
        for r in range(config.warmup + config.repeats):
            rates = {}
            order = [("plans", make_plan), ("calibration", make_spin)][:: 1 if r % 2 == 0 else -1]
            for name, make in order:
                rates[name] = (rate(one, 1, make, window_s), rate(two, 2, make, window_s))
            if r >= config.warmup:
                for name, (single, double) in rates.items():
                    scaling[name].append(double / single)
    plans, calibration = stat(scaling["plans"]), stat(scaling["calibration"])
    table = Table(
        f"A {result.metrics.nodes}-cell plan on {m.name} (cached), default parameters, "
        "no workspace given",
        ["per call us", "search_ms us", "expanded", "2 threads / 1", "calibration 2 / 1"],
    )
    table.rows.append([
        fmt_ms(per_call, scale=1e6, digits=1), f"{result.metrics.search_ms * 1e3:.1f}",
        str(result.metrics.expanded), fmt_ratio(plans), fmt_ratio(calibration),
    ])  # fmt: skip
    section.tables.append(table)
    section.target(
        "speed.short-plan",
        f"{per_call.median * 1e6:.1f} us ({result.metrics.nodes} cells)",
        per_call.median <= 60e-6,
    )
    measurable = calibration.median >= TWO_CORES
    section.target(
        "speed.short-plan-two-threads",
        f"{plans.median:.2f}x (calibration {calibration.median:.2f}x)",
        plans.median >= 1.7 if measurable else None,
        "" if measurable else "the calibration loop did not get two cores in these rounds",
    )
    section.raw["short"] = {"per_call_s": [s / calls for s in samples["batch"]], **scaling}


# ------------------------------------------------------------------ goal fields
def _goal_fields(config: Config, section: Section, work: _Plans) -> None:
    params = work.params
    fields = {}
    for _start, goal in work.plans:
        if goal not in fields:
            fields[goal] = cpgm.build_goal_field(work.cpgm_map, goal, params)
    workspace = cpgm.SearchWorkspace()
    searched: dict[Plan, list[cpgm.PlanResult]] = {p: [] for p in work.plans}
    followed: dict[Plan, list[cpgm.PlanResult]] = {p: [] for p in work.plans}

    def contender(plans: dict[Plan, list[cpgm.PlanResult]], use_field: bool) -> Callable[[], None]:
        def call() -> None:
            for (start, goal), results in plans.items():
                extra: dict[str, Any] = {"goal_fields": [fields[goal]]} if use_field else {}
                results.append(
                    cpgm.plan(work.cpgm_map, start, goal, params, workspace=workspace, **extra)
                )

        return call

    interleave(
        [Contender("search", contender(searched, False)),
         Contender("field", contender(followed, True))],
        config.repeats, config.warmup,
    )  # fmt: skip
    ratios, same = [], True
    turns = {"search": 0, "field": 0}
    for key in work.plans:
        plain = statistics.median(r.metrics.search_ms for r in searched[key])
        along = statistics.median(r.metrics.search_ms for r in followed[key])
        ratios.append(plain / along)
        a, b = searched[key][-1].metrics, followed[key][-1].metrics
        same &= _same(a.cost, b.cost) and b.goal_field
        turns["search"] += a.turns
        turns["field"] += b.turns
    least = min(ratios)
    builds = stat([f.build_ms / 1e3 for f in fields.values()])
    table = Table(
        f"Goal fields on {work.name}, default parameters",
        ["fields", "build ms", "MiB each", "plain search_ms / following (least..most)",
         "same cost", "turns: search, field"],
    )  # fmt: skip
    nbytes = next(iter(fields.values())).nbytes
    table.rows.append([
        str(len(fields)), fmt_ms(builds), f"{nbytes / 2**20:.1f}",
        f"{least:.0f}x..{max(ratios):.0f}x (median {statistics.median(ratios):.0f}x)",
        "yes" if same else "NO", f"{turns['search']}, {turns['field']}",
    ])  # fmt: skip
    section.tables.append(table)
    section.target(
        "speed.goal-field",
        f"{least:.0f}x less (least of {len(ratios)} plans)" + ("" if same else "; costs DIFFER"),
        least >= 30.0 and same,
    )
    section.raw["goal_fields"] = {"ratios": ratios, "build_s": builds.as_dict()}


def run(config: Config) -> Section:
    started = time.perf_counter()
    section = Section("speed", "Round three: search speed, short plans, goal fields", __doc__)
    section.intro = " ".join(" ".join(__doc__.split("\n\n")[1:]).split())
    workloads = _workloads(config)
    _round_one(config, section, workloads)
    _processes(config, section, workloads)
    _no_workspace(config, section, workloads[0])
    _short_plans(config, section)
    _goal_fields(config, section, workloads[1])
    section.seconds = time.perf_counter() - started
    return section
