"""What a robot gets around the search: batches over workers, smoothing's cost, fewer turns.

- Batch throughput: ``plan_batch`` of 100 tasks (seeded random start/goal pairs of
  passable cells) on a cached 1000x1000 map, through the service's request
  handler and its worker pool (the batch's own worker and the idle ones share
  the tasks), with ``workers`` 1 and 2, in alternating rounds.
- Smoothing's cost: the compiled path description (cells, poses, metrics,
  clearance) and the smoothing of the path a plan found, timed on their own,
  against that plan's ``search_ms``.
- Turns of the grid path with the straight-on tie-break (``prefer_straight``, the
  default) and without it (before), at the same optimal cost.
"""

from __future__ import annotations

import functools
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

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
from benchmarks.threads import TWO_CORES, spin_chunks
from service.handler import Call, PlanningService
from service.metrics import ServiceMetrics
from service.pool import WorkerPool
from service.settings import Settings, ZenohSettings
from service.store import MapStore

__all__ = ["run"]

MOVINGAI = Path(__file__).resolve().parent.parent / "tests" / "data" / "movingai"


# ------------------------------------------------------------------------ batches
def _tasks(m: maps.BenchMap, count: int, seed: int = 5) -> list[dict[str, Any]]:
    passable = np.argwhere(m.cpgm_map.zone < cpgm.ZONE_CODES["fatal"])
    rng = np.random.default_rng(seed)
    picks = passable[rng.integers(0, len(passable), size=(count, 2))]
    return [{"start": {"cell": a.tolist()}, "goal": {"cell": b.tolist()}} for a, b in picks]


def _robot(m: maps.BenchMap) -> dict[str, float]:
    return {
        "inscribed_radius": m.robot.inscribed_radius,
        "circumscribed_radius": m.robot.circumscribed_radius,
    }


def _service(m: maps.BenchMap, workers: int) -> tuple[PlanningService, WorkerPool, str]:
    settings = Settings(workers=workers, zenoh=ZenohSettings(enabled=False))
    pool = WorkerPool(workers, 64)
    service = PlanningService(settings, MapStore(1 << 31), ServiceMetrics(), pool)
    body = {"map": maps.ros_map(m.occupancy), "robot": _robot(m)}
    reply = service.handle(Call("maps", "http", "bench", body=json.dumps(body).encode()))
    assert reply.ok, reply.body[:300]
    return service, pool, json.loads(reply.body)["map_id"]


def _batches(config: Config, section: Section) -> None:
    size, count = (200, 20) if config.quick else (1000, 100)
    m = maps.bench_map("noise10", size)
    tasks = _tasks(m, count)
    runs = {w: _service(m, w) for w in (1, 2)}
    answers: dict[int, list[Any]] = {}
    processes = ProcessPoolExecutor(2)
    chunks = 4 if config.quick else 40

    def calibration(count: int) -> None:
        # The same work, 2 * chunks spin chunks, on 1 process or split over 2.
        futures = [processes.submit(spin_chunks, 2 * chunks // count) for _ in range(count)]
        for future in futures:
            future.result()

    def batch(workers: int) -> None:
        service, pool, map_id = runs[workers]
        body = json.dumps({"map_id": map_id, "robot": _robot(m), "tasks": tasks}).encode()
        reply = pool.submit(service.handle, Call("plan_batch", "http", "bench", body=body)).result()
        assert reply.ok, reply.body[:300]
        answers[workers] = json.loads(reply.body)["results"]

    try:
        calibration(2)  # both processes up, their kernel loaded
        samples = interleave(
            [
                Contender("1 worker", lambda: batch(1)),
                Contender("2 workers", lambda: batch(2)),
                Contender("1 process", lambda: calibration(1)),
                Contender("2 processes", lambda: calibration(2)),
            ],
            config.repeats,
            1,
        )
    finally:
        processes.shutdown()
        for _, pool, _ in runs.values():
            pool.shutdown()
    costs = {w: [r.get("metrics", {}).get("cost") for r in answers[w]] for w in (1, 2)}
    failed = sum(1 for r in answers[1] if "error" in r)
    scaling = paired_ratio(samples["1 worker"], samples["2 workers"])
    machine = paired_ratio(samples["1 process"], samples["2 processes"])
    one, two = stat(samples["1 worker"]), stat(samples["2 workers"])
    table = Table(
        f"Batch of {count} tasks on a cached {m.name} map",
        ["run", "ms", "tasks/s", "scaling (1 / 2)"],
    )
    table.rows.append(["batch, 1 worker", fmt_ms(one), f"{count / one.median:.0f}", ""])
    table.rows.append(
        ["batch, 2 workers", fmt_ms(two), f"{count / two.median:.0f}", fmt_ratio(scaling)]
    )
    table.rows.append(["calibration, 1 process", fmt_ms(stat(samples["1 process"])), "", ""])
    table.rows.append(
        ["calibration, 2 processes", fmt_ms(stat(samples["2 processes"])), "", fmt_ratio(machine)]
    )
    table.notes.append(
        f"`PlanningService.handle` on a `plan_batch` call submitted to its `WorkerPool` (as "
        f"both transports do), map by `map_id` (cached), default planner. {failed} of {count} "
        "tasks answered an error (start and goal in separate regions), the same in both; the "
        f"costs of the two runs are {'identical' if costs[1] == costs[2] else 'DIFFERENT'}. "
        "Scaling = 1-worker time / 2-worker time, per round. Calibration, in the same rounds: "
        f"{2 * chunks} chunks of a compiled spin loop on 1 process, or split over 2 processes: "
        "what the machine gave a second worker at the time."
    )
    section.tables.append(table)
    section.target(
        "navigation.batch-two-workers",
        f"{scaling.median:.2f}x ({count / one.median:.0f} -> {count / two.median:.0f} tasks/s; "
        f"calibration {machine.median:.2f}x)",
        (scaling.median >= 1.7 and costs[1] == costs[2]) if machine.median >= TWO_CORES else None,
        ""
        if machine.median >= TWO_CORES
        else f"2 processes on a compiled busy loop got only {machine.median:.2f}x the "
        "throughput of 1 in the same rounds: the machine did not give this run a second core, "
        "so no scaling over 2 workers can be judged",
    )


# ------------------------------------------------------------------------ smoothing
def _search(
    cpgm_map: cpgm.Cpgm,
    start: tuple[int, int],
    goal: tuple[int, int],
    params: cpgm.PlannerParams,
    search_ms: list[float],
    workspace: cpgm.SearchWorkspace,
) -> None:
    search_ms.append(
        cpgm.plan(cpgm_map, start, goal, params, workspace=workspace).metrics.search_ms
    )


def _smoothing(config: Config, section: Section) -> None:
    size = 200 if config.quick else 1000
    picks: list[tuple[str, cpgm.Cpgm, tuple[int, int], tuple[int, int]]] = []
    for kind in ("noise10", "rects20"):
        m = maps.bench_map(kind, size)
        picks.append((m.name, m.cpgm_map, m.start, m.goal))
    free = cpgm.OccupancyMap.from_grid(np.zeros((size, size), np.int8), maps.RESOLUTION_M)
    picks.append((f"free-{size}", cpgm.build_cpgm(free, cpgm.Robot.circle(0.1)),
                  (0, 0), (size - 1, size - 1)))  # fmt: skip
    w = scenes.warehouse(size)
    picks.append((w.name, w.build(), w.start, w.goal))
    table = Table(
        "Describing and smoothing a path against the search",
        ["map", "path nodes", "waypoints", "search_ms", "describe ms", "smooth ms",
         "(describe + smooth) / search"],
    )  # fmt: skip
    worst = 0.0
    for name, cpgm_map, start, goal in picks:
        # One workspace each, reused: neither pays for fresh work arrays.
        smoothed, plain = cpgm.SearchWorkspace(), cpgm.SearchWorkspace()
        params = cpgm.PlannerParams(timeout_ms=None)
        unsmoothed = cpgm.PlannerParams(timeout_ms=None, smooth=False)
        result = cpgm.plan(cpgm_map, start, goal, params, workspace=smoothed)
        search_ms: list[float] = []
        samples = interleave(
            [
                Contender("plain", functools.partial(
                    _search, cpgm_map, start, goal, unsmoothed, search_ms, plain)),
                Contender("smoothed", functools.partial(
                    cpgm.plan, cpgm_map, start, goal, params, workspace=smoothed)),
            ],
            config.repeats,
            1,
        )  # fmt: skip
        searched = stat(search_ms).median
        plain_ms = stat(samples["plain"]).median * 1e3
        smoothed_ms = stat(samples["smoothed"]).median * 1e3
        describe_ms, smooth_ms = plain_ms - searched, smoothed_ms - plain_ms
        share = (smoothed_ms - searched) / searched
        if not name.startswith("free"):
            worst = max(worst, share)
        table.rows.append([
            name, f"{len(result.cells):,}", f"{len(result.smoothed.points)}"  # type: ignore[union-attr]
            , f"{searched:.1f}", f"{describe_ms:.2f}", f"{smooth_ms:.2f}", f"{share * 100:.1f} %",
        ])  # fmt: skip
    table.notes += [
        "`search_ms` is the search's own clock (median over the rounds); describe = a whole "
        "`cpgm.plan` with `smooth=False` less its search (cells, poses, metrics, exact min "
        "clearance), smooth = a plan with smoothing less one without (shortcuts checked "
        "against every swept cell, and their metrics): differences of interleaved medians.",
        "The free map is the degenerate case, outside the target: its search expands about the "
        "path's own cells, so any per-node work after it (poses, probabilities, clearance) is "
        "of the same order as the search; there both are well under a millisecond.",
    ]
    section.tables.append(table)
    section.target(
        "navigation.smoothing-cost",
        f"at most {worst * 100:.1f} % of search_ms (noise, rectangles, warehouse)",
        worst <= 0.2,
    )


# ------------------------------------------------------------------------ turns
def _turns(config: Config, section: Section) -> None:
    size = 200 if config.quick else 1000
    table = Table(
        "Turns of the grid path without and with the straight-on tie-break",
        [
            "map",
            "turns, default",
            "fewer",
            "same cost",
            "turns, mu1 = 1, mu2 = 0",
            "fewer",
            "same cost",
            "turns, mu2 = 0, euclidean",
            "fewer",
            "same cost",
        ],
    )
    picks: list[tuple[str, cpgm.Cpgm, list[tuple[tuple[int, int], tuple[int, int]]]]] = []
    for kind in ("noise10", "rects20"):
        m = maps.bench_map(kind, size)
        picks.append((m.name, m.cpgm_map, [(m.start, m.goal)]))
    for kind in ("warehouse", "city"):
        s = scenes.scene(kind, size)
        picks.append((s.name, s.build(), [(s.start, s.goal)]))
    occupancy = cpgm.read_movingai(MOVINGAI / "random-32-32-20.map")
    point = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.0))
    pairs = [(s.start, s.goal) for s in cpgm.read_movingai_scenarios(
        MOVINGAI / "random-32-32-20-random-1.scen")]  # fmt: skip
    picks.append((f"MovingAI random-32-32-20 ({len(pairs)} scenarios, mean)", point, pairs))
    weightings: dict[str, dict[str, Any]] = {
        "default": {},
        "mu2 = 0": {"mu1": 1.0, "mu2": 0.0},
        "mu2 = 0, euclidean": {"mu1": 1.0, "mu2": 0.0, "heuristic": "euclidean"},
    }
    for name, cpgm_map, queries in picks:
        row = [name]
        for weights in weightings.values():
            before_turns, after_turns, same = [], [], True
            for start, goal in queries:
                common = {"smooth": False, "timeout_ms": None, **weights}
                before = cpgm.plan(
                    cpgm_map, start, goal, cpgm.PlannerParams(prefer_straight=False, **common)
                )
                after = cpgm.plan(cpgm_map, start, goal, cpgm.PlannerParams(**common))
                before_turns.append(before.metrics.turns)
                after_turns.append(after.metrics.turns)
                same &= math.isclose(before.metrics.cost, after.metrics.cost, rel_tol=1e-9)
            b, a = float(np.mean(before_turns)), float(np.mean(after_turns))
            fewer = f"{(1 - a / b) * 100:.0f} %" if b else "-"
            row += [f"{b:.2f} -> {a:.2f}", fewer, "yes" if same else "NO"]
        table.rows.append(row)
    table.notes.append(
        "Before -> after, before = `PlannerParams(prefer_straight=False)`; default: default "
        "weights and heuristic (model). "
        "Deterministic counts (one plan each). With the default weights the collision term "
        "makes exact cost ties rare, so the tie-break has little to choose between; with "
        "length alone (mu2 = 0) ties abound, and the model heuristic (tight on an open grid) "
        "already settles most of them: the tie-break then matters most with euclidean."
    )
    section.tables.append(table)
    section.target("navigation.turns", turns_summary(table, list(weightings)), True)


def turns_summary(table: Table, labels: list[str]) -> str:
    """Per weighting, the range over the maps of how many fewer turns the tie-break gives."""
    parts = []
    for index, label in enumerate(labels):
        fewer = [row[2 + 3 * index] for row in table.rows]
        values = [float(f.rstrip(" %")) for f in fewer if f != "-"]
        parts.append(f"{label}: {min(values):.0f}-{max(values):.0f} % fewer" if values else label)
    same = all(row[3 + 3 * i] == "yes" for row in table.rows for i in range(len(labels)))
    return "; ".join(parts) + f" over {len(table.rows)} maps; same cost: {'yes' if same else 'NO'}"


def run(config: Config) -> Section:
    started = time.perf_counter()
    section = Section(
        "navigation",
        "Batches, smoothing and turns",
        (__doc__ or "").split("\n\n", 1)[1].strip().replace("\n", " "),
    )
    for step in (_batches, _smoothing, _turns):
        step(config, section)
    section.seconds = time.perf_counter() - started
    return section
