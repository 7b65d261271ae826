"""Plans per second on 1 and 2 threads, next to a CPU calibration in the same window.

The planning kernels release the GIL, so worker threads plan in parallel. What
a second thread can add depends on whether the machine gives this process a
second core at that moment; the calibration, a compiled ``nogil`` spin loop run
on 1 and 2 threads in the same rounds, measures exactly that. Each thread keeps
its own :class:`cpgm.SearchWorkspace`, as the service's workers do.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from numba import njit

import cpgm
from benchmarks import maps
from benchmarks.common import Config, Section, Stat, Table, fmt_ratio, stat

__all__ = ["TWO_CORES", "process_rate", "rate", "run", "spin", "spin_chunks"]

_SPIN_STEPS = 2_000_000
TWO_CORES = 1.8
"""Calibration scaling from which a round counts as having had two cores."""


@njit(cache=True, nogil=True)
def spin(steps: int = _SPIN_STEPS) -> float:
    """One calibration unit: a compiled loop that holds no GIL."""
    # A loop-carried floating-point chain: neither vectorised nor folded away.
    x = 0.0
    for _ in range(steps):
        x = x * 0.999999 + 1.0
    return x


def rate(
    pool: ThreadPoolExecutor,
    threads: int,
    make_work: Callable[[], Callable[[], object]],
    window_s: float,
) -> float:
    """Calls per second of ``threads`` workers each calling its own work until the window ends."""
    works = [make_work() for _ in range(threads)]
    start = time.perf_counter()
    stop = start + window_s

    def worker(work: Callable[[], object]) -> int:
        count = 0
        while time.perf_counter() < stop:
            work()
            count += 1
        return count

    counts = list(pool.map(worker, works))
    return sum(counts) / (time.perf_counter() - start)


def spin_chunks(count: int) -> int:
    """``count`` chunks of the spin loop, in whichever process runs it (a calibration unit)."""
    for _ in range(count):
        spin(_SPIN_STEPS)
    return count


def _spin_until(stop: float) -> int:
    """Spin chunks done in this process until ``time.time()`` reaches ``stop``."""
    count = 0
    while time.time() < stop:
        spin(_SPIN_STEPS)
        count += 1
    return count


def process_rate(pool: ProcessPoolExecutor, processes: int, window_s: float) -> float:
    """Spin chunks per second of ``processes`` processes spinning for one window."""
    start = time.time() + 0.05  # every process starts at the same instant
    counts = [f.result() for f in [pool.submit(_spin_until, start + window_s)
                                   for _ in range(processes)]]  # fmt: skip
    return sum(counts) / window_s


Job = Callable[[], Callable[[], object]]
"""Makes one thread's work: a call to repeat (with its own workspace)."""


def _measure(
    jobs: dict[str, Job], config: Config, window_s: float
) -> tuple[dict[tuple[str, int], list[float]], dict[int, list[float]]]:
    """Per (job, threads) its rates, one a round, and the spin loop's rate on 1 and 2
    processes: rounds go on (up to three times as many) until enough of them saw two cores."""
    spin(10)
    rates: dict[tuple[str, int], list[float]] = {(j, t): [] for j in jobs for t in (1, 2)}
    windows = [(j, t) for j in jobs for t in (1, 2)]
    process_rates: dict[int, list[float]] = {1: [], 2: []}
    with (
        ThreadPoolExecutor(1) as one,
        ThreadPoolExecutor(2) as two,
        ProcessPoolExecutor(2) as procs,
    ):
        pools = {1: one, 2: two}
        process_rate(procs, 2, 0.2)  # both processes up, their kernel loaded
        r = 0
        while r < config.warmup + 3 * config.repeats:
            round_rates = {}
            for k in range(len(windows)):
                job, threads = windows[(r + k) % len(windows)]
                round_rates[(job, threads)] = rate(pools[threads], threads, jobs[job], window_s)
            process_round = {n: process_rate(procs, n, window_s) for n in ((1, 2), (2, 1))[r % 2]}
            if r >= config.warmup:
                for key, value in round_rates.items():
                    rates[key].append(value)
                for n, value in process_round.items():
                    process_rates[n].append(value)
            r += 1
            cal = rates[("calibration", 2)], rates[("calibration", 1)]
            two_core_rounds = sum(b / a >= TWO_CORES for b, a in zip(*cal, strict=True))
            if r >= config.warmup + config.repeats and two_core_rounds >= config.repeats:
                break
    return rates, process_rates


def _gil_held(m: maps.BenchMap, params: cpgm.PlannerParams) -> tuple[float, float]:
    """How much of a short plan holds the GIL: a plan's median time, and its compiled
    search's (GIL released) [s]."""
    workspace = cpgm.SearchWorkspace()
    totals, kernels = [], []
    for _ in range(50):
        t0 = time.perf_counter()
        result = cpgm.plan(m.cpgm_map, m.start, m.goal, params, workspace=workspace)
        totals.append(time.perf_counter() - t0)
        kernels.append(result.metrics.search_ms / 1e3)
    return stat(totals).median, stat(kernels).median


def run(config: Config) -> Section:
    started = time.perf_counter()
    size = 1000 if 1000 in config.sizes else max(config.sizes)
    window_s = 0.3 if config.quick else 1.0
    m = maps.bench_map("noise10", size)
    workloads: dict[str, cpgm.PlannerParams] = {
        "admissible (default params)": cpgm.PlannerParams(timeout_ms=None),
        "weighted (gamma = 1)": cpgm.PlannerParams(gamma=1.0),
    }
    section = Section(
        "threads",
        "Threads",
        f"Plans per second on {m.name} (corner to corner) with 1 and with 2 worker threads "
        "(`ThreadPoolExecutor`, one `SearchWorkspace` per thread), next to the calibration: a "
        "compiled `nogil` spin loop on 1 and 2 threads. Every round runs each of the six "
        f"windows ({window_s:g} s each) in a rotating order; {config.repeats} rounds after "
        f"{config.warmup} warm-up round. Scaling = rate on 2 threads / rate on 1, per round, "
        "median [min..max].",
    )

    def plan_work(params: cpgm.PlannerParams) -> Callable[[], Callable[[], object]]:
        def make() -> Callable[[], object]:
            workspace = cpgm.SearchWorkspace()
            return lambda: cpgm.plan(m.cpgm_map, m.start, m.goal, params, workspace=workspace)

        return make

    def spin_work() -> Callable[[], object]:
        return lambda: spin(_SPIN_STEPS)

    jobs: dict[str, Job] = {"calibration": spin_work}
    for name, params in workloads.items():
        jobs[name] = plan_work(params)
    rates, process_rates = _measure(jobs, config, window_s)
    table = Table(
        "Throughput on 1 and 2 threads",
        ["work", "1 thread /s", "2 threads /s", "scaling", "scaling / calibration scaling"],
    )
    scaling = {
        job: [b / a for a, b in zip(rates[(job, 1)], rates[(job, 2)], strict=True)] for job in jobs
    }
    calibration = stat(scaling["calibration"])
    # The rounds in which the calibration saw two cores: the target's condition.
    full = [i for i, c in enumerate(scaling["calibration"]) if c >= TWO_CORES]
    for job in jobs:
        one_rate, two_rate = stat(rates[(job, 1)]), stat(rates[(job, 2)])
        unit = " (spin chunks)" if job == "calibration" else ""
        relative = stat([s / c for s, c in zip(scaling[job], scaling["calibration"], strict=True)])
        table.rows.append(
            [
                job + unit,
                f"{one_rate.median:.1f} [{one_rate.low:.1f}..{one_rate.high:.1f}]",
                f"{two_rate.median:.1f} [{two_rate.low:.1f}..{two_rate.high:.1f}]",
                fmt_ratio(stat(scaling[job])),
                "" if job == "calibration" else fmt_ratio(relative),
            ]
        )
    process_scaling = [b / a for a, b in zip(process_rates[1], process_rates[2], strict=True)]
    table.rows.append([
        "calibration, processes (spin chunks)",
        f"{stat(process_rates[1]).median:.1f}", f"{stat(process_rates[2]).median:.1f}",
        fmt_ratio(stat(process_scaling)), "",
    ])  # fmt: skip
    table.notes.append(
        f"{len(scaling['calibration'])} rounds, {len(full)} of them with the calibration at "
        f">= {TWO_CORES}x (two cores free); the target is judged on those rounds."
    )
    section.tables.append(table)

    def on_full(job: str) -> Stat:
        return stat([scaling[job][i] for i in full])

    default = on_full("admissible (default params)")
    weighted = on_full("weighted (gamma = 1)")
    two_cores = len(full) >= min(3, config.repeats)
    section.target(
        "threads.two-threads",
        f"{default.median:.2f}x for the default plan, {weighted.median:.2f}x for gamma = 1 "
        f"(in the {len(full)} rounds with the calibration at "
        f"{on_full('calibration').median:.2f}x)"
        if two_cores
        else f"calibration {calibration.median:.2f}x",
        (default.median >= 1.6) if two_cores else None,
        ""
        if two_cores
        else f"the calibration showed only {calibration.median:.2f} cores' worth in most "
        "rounds: the machine did not give this process 2 cores",
    )
    weighted_all = stat(scaling["weighted (gamma = 1)"])
    processes = stat(process_scaling)
    measurable = processes.median >= TWO_CORES
    section.target(
        "threads.gamma1-two-threads",
        f"{weighted_all.median:.2f}x [{weighted_all.low:.2f}..{weighted_all.high:.2f}] "
        f"(calibration: threads {calibration.median:.2f}x, processes {processes.median:.2f}x, "
        "same rounds)",
        weighted_all.median >= 1.7 if measurable else None,
        ""
        if measurable
        else f"2 processes on a compiled busy loop got only {processes.median:.2f}x the "
        "throughput of 1 in the same rounds: the machine did not give this run a second core, "
        "so no scaling over 2 workers can be judged",
    )
    total_s, kernel_s = _gil_held(m, workloads["weighted (gamma = 1)"])
    held = 1.0 - kernel_s / total_s
    table.notes.append(
        f"A gamma = 1 plan takes {total_s * 1e3:.2f} ms, of which the compiled search (GIL "
        f"released) is {kernel_s * 1e3:.2f} ms: {held * 100:.0f} % of the call holds the GIL."
    )
    if two_cores and weighted.median < 1.6:
        section.note(
            f"Short plans do not scale over threads: with gamma = 1 ({total_s * 1e3:.2f} ms per "
            f"plan) 2 threads give {weighted.median:.2f}x the throughput of 1 (calibration "
            f"{calibration.median:.2f}x). {held * 100:.0f} % of each `cpgm.plan` call runs "
            "Python with the GIL held (argument checks, path tracing, `path_metrics`, poses), "
            f"which caps 2 threads at {1 / (held + (1 - held) / 2):.2f}x even without "
            "contention"
            + (
                "; the GIL hand-offs between the two threads then cost more than the overlap gains"
                if weighted.median < 1.0
                else ""
            )
            + ". Moving the path metrics and the world poses into the compiled, "
            "GIL-free code (one more `nogil` kernel over the path) would shrink the held "
            "share.",
            "threads.two-threads",
        )
    raw: dict[str, Any] = {f"{j} x{t}": v for (j, t), v in rates.items()}
    raw["gil_held_share"] = held
    raw["calibration processes x1"] = process_rates[1]
    raw["calibration processes x2"] = process_rates[2]
    raw["spin_steps"] = _SPIN_STEPS
    raw["window_s"] = window_s
    section.raw = raw
    section.seconds = time.perf_counter() - started
    return section
