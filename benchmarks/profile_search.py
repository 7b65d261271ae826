"""What one expansion of the search costs in instructions and cache misses (cachegrind).

``python -m benchmarks.profile_search [--map rects20-1000]``

A profile, not a benchmark (``make bench`` does not run it): it explains the speed
section's time per expansion. Each kernel (today's ``cpgm.plan`` with the octile
heuristic, and round 1's of commit 09246e2 from :mod:`benchmarks.kernel_variants`)
runs under valgrind's cachegrind twice: building the CPGM and searching corner to
corner once, then the same with five searches. The difference is four searches, so
everything else (interpreter, imports, the build) cancels, and it is divided by
their expansions (on a small map the start-up's own variation is larger than a
search). cachegrind simulates this machine's L1 data and last-level caches (sizes
read from the CPU, as valgrind detects them): counts, not seconds, the same
on a loaded machine as on an idle one.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import cpgm
from benchmarks import maps
from benchmarks.kernel_variants import Round1Workspace, round1_costs, round1_search
from benchmarks.report import ROOT

__all__ = ["main"]

EXTRA = 4
"""Searches the second run makes beyond the first's one."""

EVENTS = ("Ir", "D1mr", "D1mw", "DLmr", "DLmw")
"""Instructions; L1 data read and write misses; last-level read and write misses."""


def _search(map_name: str, kernel: str, searches: int) -> None:
    """Inside valgrind: build the map's CPGM, search ``searches`` times, print the expansions."""
    kind, size = map_name.rsplit("-", 1)
    m = maps.bench_map(kind, int(size))
    params = cpgm.PlannerParams(heuristic=cpgm.Heuristic.OCTILE, timeout_ms=None)
    expanded = 0
    if kernel == "today":
        workspace = cpgm.SearchWorkspace()
        for _ in range(searches):
            found = cpgm.plan(m.cpgm_map, m.start, m.goal, params, workspace=workspace)
            expanded = found.metrics.expanded
    else:
        costs = round1_costs(m.cpgm_map)
        width = m.cpgm_map.shape[1] + 2
        old = Round1Workspace(costs.size)
        for _ in range(searches):
            _cost, expanded, _path = round1_search(costs, width, m.start, m.goal, old)
    print(f"expanded {expanded}")


ENV = {"PYTHONMALLOC": "malloc", "PYTHONHASHSEED": "0", "NUMBA_CPU_NAME": "generic"}
"""Under valgrind the CPU looks different, and numba would compile every kernel again,
for hours: compiled for a generic x86-64 (the image's default), the kernels cached by
a native run beforehand are the ones valgrind runs."""


def _inside(map_name: str, kernel: str, searches: int) -> list[str]:
    return [
        sys.executable, "-m", "benchmarks.profile_search", "--inside", kernel, str(searches),
        "--map", map_name,
    ]  # fmt: skip


def _counts(map_name: str, kernel: str, searches: int, scratch: Path) -> tuple[dict[str, int], int]:
    out = scratch / f"cachegrind.{kernel}.{searches}"
    command = [
        "valgrind", "--tool=cachegrind", "--cache-sim=yes", "--smc-check=all-non-file",
        f"--cachegrind-out-file={out}", *_inside(map_name, kernel, searches),
    ]  # fmt: skip
    env = {**os.environ, **ENV}
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    expanded = int(re.findall(r"expanded (\d+)", done.stdout)[-1])
    lines = out.read_text().splitlines()
    names = next(line for line in lines if line.startswith("events:")).split()[1:]
    totals = next(line for line in lines if line.startswith("summary:")).split()[1:]
    counts = dict(zip(names, (int(v) for v in totals), strict=True))
    return {event: counts[event] for event in EVENTS}, expanded


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.profile_search")
    parser.add_argument("--map", default="rects20-1000", help="a benchmark map, kind-size")
    parser.add_argument("--inside", nargs=2, metavar=("KERNEL", "SEARCHES"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.inside:
        _search(args.map, args.inside[0], int(args.inside[1]))
        return 0
    print(f"cachegrind, {args.map}, octile, corner to corner; per expansion of {EXTRA} searches")
    print("\n| kernel | expansions | instructions | L1d misses | last-level misses |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="cpgm-cachegrind-") as scratch:
        for kernel in ("today", "round1"):
            # Natively first: the generic kernels compiled and cached (seconds, not hours).
            subprocess.run(_inside(args.map, kernel, 1), cwd=ROOT, env={**os.environ, **ENV},
                           capture_output=True, check=True)  # fmt: skip
            one, expanded = _counts(args.map, kernel, 1, Path(scratch))
            more, _ = _counts(args.map, kernel, 1 + EXTRA, Path(scratch))
            per = {event: (more[event] - one[event]) / (EXTRA * expanded) for event in EVENTS}
            print(
                f"| {kernel} | {expanded:,} | {per['Ir']:.0f} | {per['D1mr'] + per['D1mw']:.2f} "
                f"| {per['DLmr'] + per['DLmw']:.3f} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
