"""What the image's ``NUMBA_CPU_NAME=generic`` costs: kernels for any x86-64 vs for this CPU.

    .venv/bin/python -m benchmarks.cpu_target

Runs the CPGM build and the admissible octile search on noise10-1000 in child
processes whose kernels are compiled for ``generic`` and for the host CPU
(numba's default), alternating the two three times, each with its own empty
numba cache, and prints median times and the generic / host ratios.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile

_CHILD = """
import json, time
import cpgm
from benchmarks import maps
cpgm.warmup()
m = maps.bench_map("noise10", 1000)
workspace = cpgm.SearchWorkspace()
params = cpgm.PlannerParams(heuristic="octile", timeout_ms=None)
build, search = [], []
for _ in range(7):
    started = time.perf_counter()
    costmap = cpgm.build_cpgm(m.costmap.map, m.costmap.robot, m.costmap.params)
    build.append(time.perf_counter() - started)
for _ in range(5):
    started = time.perf_counter()
    cpgm.plan(costmap, m.start, m.goal, params, workspace=workspace)
    search.append(time.perf_counter() - started)
print(json.dumps({"build": sorted(build)[3], "search": sorted(search)[2]}))
"""

TARGETS = {"host": None, "generic": "generic"}


def _child(cpu_name: str | None, cache_dir: str) -> dict[str, float]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    env.pop("NUMBA_CPU_NAME", None)
    if cpu_name is not None:
        env["NUMBA_CPU_NAME"] = cpu_name
    out = subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, check=True, capture_output=True, text=True
    ).stdout
    result: dict[str, float] = json.loads(out.strip().splitlines()[-1])
    return result


def main() -> int:
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in TARGETS}
    with tempfile.TemporaryDirectory() as scratch:
        for _ in range(3):
            for name, cpu_name in TARGETS.items():
                runs[name].append(_child(cpu_name, os.path.join(scratch, name)))
    medians = {
        name: {k: statistics.median(r[k] for r in results) for k in ("build", "search")}
        for name, results in runs.items()
    }
    for name, figures in medians.items():
        build_ms, search_ms = figures["build"] * 1e3, figures["search"] * 1e3
        print(f"{name:8} build {build_ms:7.2f} ms   search {search_ms:7.1f} ms")
    for step in ("build", "search"):
        ratio = medians["generic"][step] / medians["host"][step]
        print(f"generic / host, {step}: {ratio:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
