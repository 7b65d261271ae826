"""Peak RSS of building and planning on 4000x4000, and the service's start-up time.

Memory: a fresh interpreter imports cpgm, loads the kernels, generates the
map, builds the CPGM and plans corner to corner with the default parameters;
the baseline child stops after making the map, so the difference is what the
build and the search cost. The peak resident set is the child's ``VmHWM``
(``/proc/self/status``): ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` would be
wrong here, since Linux carries the parent's high-water mark across fork and
exec, so a child of this (large) process reports at least the parent's size;
it is kept in the JSON for the record.

Start-up: wall time from starting ``cpgm serve`` to the first ``/readyz`` 200
(polled every 5 ms), with numba's cache warm (a cache directory filled by an
earlier start) and cold (an empty ``NUMBA_CACHE_DIR``, so every kernel
compiles); the first ``/healthz`` 200 (the process is up and serving HTTP) is
the baseline.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks import maps
from benchmarks.common import Config, Section, Table, stat
from benchmarks.serving import READY_TIMEOUT_S, ServeProcess, wait_until

__all__ = ["run"]

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, resource, sys
def peak():
    # VmHWM: the high-water mark of this process's own address space, reset at exec.
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
phase, kind, size = sys.argv[1], sys.argv[2], int(sys.argv[3])
start, goal = tuple(json.loads(sys.argv[4])), tuple(json.loads(sys.argv[5]))
out = {}
import cpgm
from benchmarks.maps import make_grid, robot_for, RESOLUTION_M
cpgm.warmup()
out["import"] = peak()
grid, _, _ = make_grid(kind, size)
occupancy = cpgm.OccupancyMap.from_grid(grid, resolution=RESOLUTION_M)
del grid
occupancy.blocked
out["map"] = peak()
if phase == "full":
    cpgm_map = cpgm.build_cpgm(occupancy, robot_for(kind))
    out["build"] = peak()
    result = cpgm.plan(cpgm_map, start, goal, cpgm.PlannerParams(timeout_ms=None))
    out["plan"] = peak()
    out["expanded"] = result.metrics.expanded
# For the record: ru_maxrss, which on Linux keeps the parent's high-water mark across
# fork and exec, so a child of a large process reports at least the parent's size.
out["ru_maxrss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps(out))
"""


def _child(phase: str, m: maps.BenchMap) -> dict[str, int]:
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            _CHILD,
            phase,
            m.kind,
            str(m.size),
            json.dumps(list(m.start)),
            json.dumps(list(m.goal)),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    result: dict[str, int] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def _start_up(log_dir: Path, cache: Path) -> tuple[float, float]:
    """Seconds from starting ``cpgm serve`` to its first ``/healthz`` and ``/readyz`` 200."""
    server = ServeProcess(log_dir, env={"NUMBA_CACHE_DIR": str(cache)})
    try:
        server.wait_listening()
        # Every 5 ms, as /healthz is polled: the gap between the two is a column.
        wait_until(
            lambda: server.get("/readyz").status_code == 200,
            READY_TIMEOUT_S,
            "/readyz to answer 200",
            interval_s=0.005,
        )
        ready = time.perf_counter() - server.started
    finally:
        server.stop()
    assert server.healthz_s is not None
    return server.healthz_s, ready


def _mib(values: list[float]) -> str:
    s = stat(values)
    return f"{s.median / 2**20:.0f} [{s.low / 2**20:.0f}..{s.high / 2**20:.0f}]"


def run(config: Config) -> Section:
    started = time.perf_counter()
    size = max(config.sizes)
    m = maps.bench_map("noise10", size)
    section = Section(
        "memory",
        "Memory and start-up",
        " ".join(" ".join(__doc__.split("\n\n")[1:]).split())
        + f" Map {m.name}; {config.repeats} runs of each, interleaved.",
    )
    runs: dict[str, list[dict[str, int]]] = {"full": [], "map": []}
    for r in range(config.repeats):
        for phase in ["full", "map"] if r % 2 == 0 else ["map", "full"]:
            runs[phase].append(_child(phase, m))
    full, base = runs["full"], runs["map"]
    memory = Table(
        f"Peak RSS [MiB] on {m.name}, median [min..max]",
        ["process", "after import + warmup", "after map", "after build", "after plan"],
    )
    memory.rows.append(
        [
            "baseline (import + map only)",
            _mib([r["import"] for r in base]),
            _mib([r["map"] for r in base]),
            "",
            "",
        ]
    )
    memory.rows.append(
        [
            "build + plan",
            _mib([r["import"] for r in full]),
            _mib([r["map"] for r in full]),
            _mib([r["build"] for r in full]),
            _mib([r["plan"] for r in full]),
        ]
    )
    peak = stat([r["plan"] for r in full]).median
    added = peak - stat([r["map"] for r in base]).median
    inherited = stat([r["ru_maxrss"] for r in full]).median
    memory.notes.append(
        f"(`ru_maxrss` of the same children: {inherited / 2**20:.0f} MiB, the parent's size "
        "carried over, as explained above.)"
    )
    memory.notes.append(
        f"Build + plan add {added / 2**20:.0f} MiB over the baseline "
        f"({added / m.size**2:.1f} bytes per cell); the search expanded "
        f"{full[0]['expanded']:,} nodes."
    )
    section.tables.append(memory)
    section.target(
        "memory.peak-rss-4000",
        f"{peak / 1e9:.2f} GB ({peak / 2**20:.0f} MiB, median"
        + ("" if size == 4000 else f"; on {size}x{size}")
        + ")",
        peak <= 1.2e9 if size == 4000 else None,
    )
    section.target(
        "memory.peak-rss-4000-round2",
        f"{peak / 2**20:.0f} MiB" + ("" if size == 4000 else f" (on {size}x{size})"),
        peak <= 550 * 2**20 if size == 4000 else None,
    )

    # -------------------------------------------------------------- start-up
    times: dict[str, list[tuple[float, float]]] = {"warm": [], "cold": []}
    with tempfile.TemporaryDirectory(prefix="cpgm-bench-startup-") as scratch:
        logs, warm_dir = Path(scratch), Path(scratch) / "numba-warm"
        _start_up(logs, warm_dir)  # fills the warm cache
        for r in range(config.repeats):
            for which in ["warm", "cold"] if r % 2 == 0 else ["cold", "warm"]:
                if which == "warm":
                    times[which].append(_start_up(logs, warm_dir))
                    continue
                cold_dir = Path(tempfile.mkdtemp(prefix="numba-cold-", dir=scratch))
                try:
                    times[which].append(_start_up(logs, cold_dir))
                finally:
                    shutil.rmtree(cold_dir, ignore_errors=True)
    startup = Table(
        "Start-up of `cpgm serve` [s], median [min..max]",
        ["numba cache", "to /healthz 200", "to /readyz 200", "readyz - healthz"],
    )
    for which in ("warm", "cold"):
        health = stat([h for h, _ in times[which]])
        ready = stat([r for _, r in times[which]])
        gap = stat([r - h for h, r in times[which]])
        startup.rows.append(
            [
                which,
                f"{health.median:.2f} [{health.low:.2f}..{health.high:.2f}]",
                f"{ready.median:.2f} [{ready.low:.2f}..{ready.high:.2f}]",
                f"{gap.median:.2f}",
            ]
        )
    section.tables.append(startup)
    warm = stat([r for _, r in times["warm"]]).median
    cold = stat([r for _, r in times["cold"]]).median
    section.target("memory.ready-warm", f"{warm:.2f} s", warm <= 2.0)
    section.target("memory.ready-cold", f"{cold:.2f} s", None)
    raw: dict[str, Any] = {"memory": runs, "startup_s": times}
    section.raw = raw
    section.seconds = time.perf_counter() - started
    return section
