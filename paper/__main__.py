"""``python -m paper``: run the paper's protocol; write ``docs/paper.md``, figures and tables."""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import importlib.metadata
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import cpgm
from paper.experiments import Tables, compute, figure_plans, search_floor_us
from paper.figures import write_figures
from paper.protocol import Protocol
from paper.report import render_markdown

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUTPUT = ROOT / "docs" / "paper.md"
TABLES_NAME = "tables.json"


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m paper", description=__doc__)
    parser.add_argument("--seed", type=int, default=Protocol().seed, help="base seed of the maps")
    parser.add_argument(
        "--output",
        type=Path,
        default=DEFAULT_OUTPUT,
        help="markdown to write (default docs/paper.md); figures and tables.json go to "
        "the folder 'paper' beside it",
    )
    parser.add_argument(
        "--quick", action="store_true", help="3 maps per ratio, one timed run: a smoke run"
    )
    return parser.parse_args(argv)


def _cpu() -> str:
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{line.split(':', 1)[1].strip()}, {os.cpu_count()} logical CPUs"
    return f"{platform.processor() or 'unknown CPU'}, {os.cpu_count()} logical CPUs"


def _command(argv: list[str]) -> str:
    exe = Path(sys.executable)
    with contextlib.suppress(ValueError):
        exe = exe.relative_to(ROOT)
    return " ".join([str(exe), "-m", "paper", *argv])


def _load() -> str:
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


_PLAIN = (str, int, float, bool, type(None))


def _flat(value: Any) -> bool:
    """A plain value, or a list of plain values: what fits on one line of a row."""
    return isinstance(value, _PLAIN) or (
        isinstance(value, list) and all(isinstance(v, _PLAIN) for v in value)
    )


def dumps(value: Any, indent: str = "") -> str:
    """JSON with one line per object or list of flat values: a table row is a line,
    so a changed number is a one-line diff."""
    inner = indent + " "
    if isinstance(value, dict) and not all(_flat(v) for v in value.values()):
        items = [f"{inner}{json.dumps(k)}: {dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list) and not all(_flat(v) for v in value):
        return "[\n" + ",\n".join(inner + dumps(v, inner) for v in value) + "\n" + indent + "]"
    return json.dumps(value, ensure_ascii=False)


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    try:
        # Imported here so that everything else runs without the docs extra.
        from paper.charts import write_chart  # noqa: PLC0415
    except ImportError as exc:
        print(
            f"python -m paper needs matplotlib ({exc}): run `make paper`, which installs "
            "the docs extra",
            file=sys.stderr,
        )
        return 2
    protocol = Protocol.quick(args.seed) if args.quick else Protocol(seed=args.seed)
    started = time.perf_counter()
    started_at = dt.datetime.now(dt.UTC)
    load_start = _load()
    print("[paper] computing the tables ...", file=sys.stderr, flush=True)
    tables: Tables = compute(protocol)
    floor = search_floor_us(protocol)
    figures = args.output.parent / "paper"
    print(f"[paper] drawing the figures into {figures} ...", file=sys.stderr, flush=True)
    write_figures(figure_plans(protocol), figures, (protocol.start, protocol.goal))
    write_chart(tables, figures / "fig10.png")
    tables["run"] = {
        "command": _command(sys.argv[1:] if argv is None else argv),
        "quick": args.quick,
        "date": f"{started_at:%Y-%m-%d %H:%M} UTC",
        "seconds": round(time.perf_counter() - started, 1),
        "machine": _cpu(),
        "load_start": load_start,
        "load_end": _load(),
        "cpgm": cpgm.__version__,
        "numpy": importlib.metadata.version("numpy"),
        "numba": importlib.metadata.version("numba"),
        "search_floor_us": floor,
    }
    (figures / TABLES_NAME).write_text(dumps(tables) + "\n")
    args.output.write_text(render_markdown(tables))
    print(f"[paper] wrote {args.output} in {tables['run']['seconds']} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
