"""``python -m benchmarks``: run the suite, print the table, write ``docs/benchmarks.md``."""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from benchmarks.common import Config, Section
from benchmarks.explanations import unknown_references
from benchmarks.report import (
    ROOT,
    dump_json,
    machine,
    python_command,
    render_markdown,
    render_text,
)

SECTIONS: dict[str, str] = {
    "build": "benchmarks.build",
    "search": "benchmarks.search",
    "speed": "benchmarks.speed",
    "heuristics": "benchmarks.heuristics",
    "repeated": "benchmarks.repeated",
    "threads": "benchmarks.threads",
    "navigation": "benchmarks.navigation",
    "service": "benchmarks.service_overhead",
    "wire": "benchmarks.wire",
    "ros2": "benchmarks.ros2",
    "memory": "benchmarks.memory_startup",
    "live": "benchmarks.live",
}
"""Section key -> its module, in the order they run and are reported.

A module is imported only when its section runs: ``--only build`` needs neither
the bench extra's contenders nor the service stack.
"""


def section_runner(key: str) -> Callable[[Config], Section]:
    """The ``run`` function of section ``key``."""
    run: Callable[[Config], Section] = importlib.import_module(SECTIONS[key]).run
    return run


def _parse(argv: list[str] | None) -> tuple[argparse.Namespace, list[str]]:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__)
    parser.add_argument(
        "--quick", action="store_true", help="small maps, 3 rounds: a smoke run, not for claims"
    )
    parser.add_argument(
        "--only", default="", help=f"comma-separated sections of: {', '.join(SECTIONS)}"
    )
    parser.add_argument(
        "--output",
        type=Path,
        default=ROOT / "docs" / "benchmarks.md",
        help="markdown report to write (default docs/benchmarks.md; '-' for none)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the raw samples here")
    args = parser.parse_args(argv)
    chosen = [s.strip() for s in args.only.split(",") if s.strip()] or list(SECTIONS)
    unknown = [s for s in chosen if s not in SECTIONS]
    if unknown:
        parser.error(f"unknown sections: {', '.join(unknown)}")
    # Fail before measuring for minutes, not after, when a note names no target.
    dangling = unknown_references()
    if dangling:
        parser.error(f"explanations name ids that no target has: {', '.join(dangling)}")
    return args, [key for key in SECTIONS if key in chosen]


def _run_sections(chosen: list[str], config: Config) -> tuple[list[Section], list[str]]:
    """The sections run, and the ids of targets a section did not report."""
    sections: list[Section] = []
    lost: list[str] = []
    for key in chosen:
        print(f"[benchmarks] {key} ...", file=sys.stderr, flush=True)
        section = section_runner(key)(config)
        if section.key != key:
            raise RuntimeError(f"{SECTIONS[key]} produced section {section.key!r}, not {key!r}")
        lost += section.report_lost()
        print(f"[benchmarks] {key} done in {section.seconds:.0f} s", file=sys.stderr, flush=True)
        sections.append(section)
    return sections, lost


def main(argv: list[str] | None = None) -> int:
    args, chosen = _parse(argv)
    config = Config.smoke() if args.quick else Config.full()
    started_at = dt.datetime.now(dt.UTC)
    started = time.perf_counter()
    load_start = os.getloadavg()
    info = machine()
    sections, lost = _run_sections(chosen, config)
    seconds = time.perf_counter() - started
    load_end = os.getloadavg()
    print(render_text(sections))
    print(f"total {seconds / 60:.1f} min", flush=True)
    command = python_command()
    if str(args.output) != "-":
        markdown = render_markdown(
            sections, config, command, started_at, seconds, info, (load_start, load_end)
        )
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(markdown)
        print(f"wrote {args.output}", file=sys.stderr)
    if args.json is not None:
        dump_json(sections, args.json, {"machine": info, "command": command})
    if lost:
        print(f"[benchmarks] targets not reported: {', '.join(lost)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
