"""The report: a plain-text table on stdout and ``docs/benchmarks.md``."""

from __future__ import annotations

import contextlib
import datetime as dt
import importlib.metadata
import os
import platform
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import cpgm
from benchmarks import maps
from benchmarks.common import LOST, Config, Section, Table, Target
from benchmarks.explanations import EXPLANATIONS, PAST_DECISIONS

__all__ = ["machine", "maps_table", "render_markdown", "render_text", "why_missed"]

ROOT = Path(__file__).resolve().parents[1]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _git(*args: str) -> str:
    try:
        done = subprocess.run(
            ["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=10, check=True
        )
        return done.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def machine() -> dict[str, str]:
    """What the figures were measured on."""
    memory = ""
    try:
        import psutil  # noqa: PLC0415 - only for the report

        memory = f"{psutil.virtual_memory().total / 2**30:.1f} GiB"
    except ImportError:
        pass
    dirty = [line[3:] for line in _git("status", "--porcelain").splitlines() if line]
    changed = sorted({p.split("/")[0] + "/" for p in dirty if p.startswith(("cpgm/", "service/"))})
    commit = _git("rev-parse", "--short", "HEAD") or "unknown"
    if changed:
        commit += f" with uncommitted changes in {', '.join(changed)}"
    return {
        "CPU": f"{_cpu_model()}, {os.cpu_count()} logical CPUs",
        "memory": memory,
        "OS": f"{platform.system()} {platform.release()} ({platform.machine()})",
        "Python": f"{platform.python_implementation()} {platform.python_version()}",
        "numpy / numba / scipy": " / ".join(_version(p) for p in ("numpy", "numba", "scipy")),
        "pyastar2d / networkx": " / ".join(_version(p) for p in ("pyastar2d", "networkx")),
        "fastapi / uvicorn / eclipse-zenoh": " / ".join(
            _version(p) for p in ("fastapi", "uvicorn", "eclipse-zenoh")
        ),
        "cpgm": f"{cpgm.__version__}, commit {commit}",
    }


def maps_table(sizes: Sequence[int]) -> Table:
    table = Table(
        "Benchmark maps (resolution 0.05 m; seeds 1000 * kind index + size)",
        ["map", "robot Ri / Rw [m]", "occupied", "passable with P > 0", "start", "goal"],
    )
    for size in sizes:
        for kind in maps.KINDS:
            m = maps.bench_map(kind, size)
            passable = m.cpgm_map.zone < cpgm.ZONE_CODES["fatal"]
            risky = int(np.count_nonzero(passable & (m.cpgm_map.probability > 0)))
            table.rows.append(
                [
                    m.name,
                    f"{m.robot.inscribed_radius:g} / {m.robot.circumscribed_radius:g}",
                    f"{m.fill * 100:.1f} %",
                    f"{risky / max(1, int(np.count_nonzero(passable))) * 100:.0f} %",
                    str(list(m.start)),
                    str(list(m.goal)) + (" (moved to stay connected)" if m.goal_moved else ""),
                ]
            )
    table.notes.append(
        "noise10/noise20: each cell occupied with probability 0.10/0.20; rects20: axis-aligned "
        "rectangles with sides of 10 to 60 cells (0.5 to 3 m) until 20 % of the cells are "
        "occupied. A clearing is carved around start and goal; the goal is checked to lie in "
        "the start's 4-connected component of passable CPGM cells (exactly the reachability "
        "of the 8-connected search without corner cutting). The sub-cell robot on the noise "
        "maps (Rw = 0.8 cells) leaves every free cell passable; the rectangles' robot "
        "(Rw = 3 cells) keeps corridors of 7 cells and more open."
    )
    return table


def _status(target: Target) -> str:
    if target.figure == LOST:
        return "**lost**"
    if target.met is None:
        return "not measured" if "not run" in target.figure or "skipped" in target.figure else "—"
    return "met" if target.met else "**missed**"


def _ids(about: Sequence[str]) -> str:
    return ", ".join(f"`{target_id}`" for target_id in about)


def _markdown_table(table: Table) -> list[str]:
    lines = [f"**{table.title}**", ""]
    lines.append("| " + " | ".join(table.columns) + " |")
    lines.append("|" + "|".join("---" for _ in table.columns) + "|")
    for row in table.rows:
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |")
    lines.append("")
    for note in table.notes:
        lines.append(note)
        lines.append("")
    return lines


def why_missed(sections: Sequence[Section]) -> list[str]:
    """One paragraph per missed (or unmeasurable) target, then the sections' notes."""
    by_key = {s.key: s for s in sections}
    out: list[str] = []
    for section in sections:
        for target in section.targets:
            if target.met is False or (target.met is None and target.why):
                explain = EXPLANATIONS.get(target.id)
                text = target.why or (
                    explain(by_key) if explain is not None else "see the section's table."
                )
                out.append(f"- **{target.text}** (`{target.id}`; {target.figure}): {text}")
    for section in sections:
        out.extend(f"- {note.text} (targets {_ids(note.about)})" for note in section.notes)
    return out


def render_markdown(
    sections: Sequence[Section],
    config: Config,
    command: str,
    started: dt.datetime,
    seconds: float,
    info: dict[str, str],
    load: tuple[tuple[float, ...], tuple[float, ...]],
) -> str:
    lines = [
        "# Benchmarks",
        "",
        "Generated by the benchmark suite in `benchmarks/`; do not edit by hand. Re-run with "
        "`make bench` (which installs the `bench` extra, then runs `.venv/bin/python -m "
        "benchmarks`).",
        "",
        f"- Command: `{command}`"
        + (" (**quick smoke run: not fit for claims**)" if config.quick else ""),
        f"- Date: {started:%Y-%m-%d %H:%M} UTC; total run time {seconds / 60:.1f} min",
        f"- Load average (1, 5, 15 min) at start {', '.join(f'{v:.2f}' for v in load[0])}, "
        f"at end {', '.join(f'{v:.2f}' for v in load[1])} (a shared 2-core machine: "
        "absolute times drift, ratios measured in the same rounds hold)",
        f"- Every figure: median [min..max] of {config.repeats} interleaved rounds after "
        f"{config.warmup} warm-up unless its table says otherwise; ratios are medians of "
        "per-round ratios.",
        "",
        "## Machine",
        "",
        "| | |",
        "|---|---|",
    ]
    lines += [f"| {k} | {v} |" for k, v in info.items()]
    lines += ["", "## Targets", ""]
    lines += ["| id | target | measured | status |", "|---|---|---|---|"]
    for section in sections:
        for target in section.targets:
            lines.append(
                f"| `{target.id}` | {target.text} | {target.figure.replace('|', '/')} | "
                f"{_status(target)} |"
            )
    lines += ["", "## What misses its target and why", ""]
    lines += why_missed(sections) or ["Nothing missed."]
    lines += ["", "## Past decisions", ""]
    lines += [f"- {d.text} (targets {_ids(d.about)})" for d in PAST_DECISIONS]
    lines += ["", "## Maps", ""]
    lines += _markdown_table(maps_table(config.sizes))
    for section in sections:
        lines += [f"## {section.title}", "", section.intro, ""]
        for table in section.tables:
            lines += _markdown_table(table)
        lines.append(f"_Section run time {section.seconds:.0f} s._")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def _text_table(table: Table) -> list[str]:
    widths = [len(c) for c in table.columns]
    for row in table.rows:
        widths = [max(w, len(cell)) for w, cell in zip(widths, row, strict=True)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(cell.ljust(w) for cell, w in zip(cells, widths, strict=True)).rstrip()

    out = [table.title, line(table.columns), line(["-" * w for w in widths])]
    out += [line(row) for row in table.rows]
    return out


def render_text(sections: Sequence[Section]) -> str:
    out: list[str] = []
    for section in sections:
        out.append("")
        out.append(f"== {section.title} ({section.seconds:.0f} s)")
        for table in section.tables:
            out.append("")
            out += _text_table(table)
    out += ["", "== Targets"]
    target_table = Table("", ["id", "target", "measured", "status"])
    for section in sections:
        for target in section.targets:
            target_table.rows.append(
                [target.id, target.text, target.figure, _status(target).strip("*")]
            )
    out += _text_table(target_table)[1:]
    return "\n".join(out) + "\n"


def dump_json(sections: Sequence[Section], path: Path, extra: dict[str, Any]) -> None:
    import json  # noqa: PLC0415

    document = {"sections": {s.key: s.raw for s in sections}, **extra}
    path.write_text(json.dumps(document, default=str, indent=1))


def python_command() -> str:
    exe = Path(sys.executable)
    with contextlib.suppress(ValueError):
        exe = exe.relative_to(ROOT)
    return " ".join([str(exe), "-m", "benchmarks", *sys.argv[1:]])
