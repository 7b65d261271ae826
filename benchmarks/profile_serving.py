"""Where a replica's plans hold the GIL: py-spy on a real ``cpgm serve`` under plan load.

``python -m benchmarks.profile_serving [--transport http|zenoh] [--workers N] [--seconds S]``

A profile, not a benchmark (``make bench`` does not run it): it explains the service
section's 2-workers-vs-1 figures. One ``cpgm serve`` (``N`` workers, every plan
searched) holds noise10-1000; :mod:`benchmarks.plan_clients` sends it the scaling
section's plan (``gamma = 1``, 1000-pose answers) from 4 threads in their own process,
while ``py-spy record --gil`` samples the thread that holds the GIL at 200 Hz. Each
sample goes to the innermost frame of a known part of the stack (HTTP or zenoh
transport, handler, answer writer, validation, core, logs), split between the event
loop's thread and the rest. The sum is the GIL's time per plan: what no second
worker can run beside the first. ``py-spy`` comes from the bench extra.
"""

from __future__ import annotations

import argparse
import http.client
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from benchmarks import maps
from benchmarks.plan_clients import WARMUP_CALLS
from benchmarks.service_overhead import (
    _SEARCHING,
    SCALING_CLIENTS,
    ClientWindow,
    _client_rate,
    _plan_body,
    _send_map,
)
from benchmarks.serving import ServeProcess

__all__ = ["main"]

RATE_HZ = 200

PARTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("logs", ("logging/", "service/logs.py")),
    ("answer writer", ("service/json_answers.py", "service/convert.py")),
    ("validation", ("pydantic/", "service/inputs.py", "service/models.py")),
    ("core (cpgm)", ("cpgm/",)),
    ("metrics", ("prometheus_client/", "service/metrics.py")),
    ("handler", ("service/handler.py", "service/admission.py", "service/cache.py")),
    ("worker pool", ("service/pool.py", "concurrent/futures/")),
    ("zenoh transport", ("service/zenoh_transport.py", "zenoh/")),
    ("HTTP stack", ("uvicorn/", "starlette/", "fastapi/", "service/api/", "service/http_")),
    ("event loop", ("asyncio/", "uvloop/", "anyio/")),
)
"""Part -> path fragments of its frames; the first part met from the leaf up wins."""


def _part(frames: list[str]) -> str:
    for frame in reversed(frames):
        for name, fragments in PARTS:
            if any(fragment in frame for fragment in fragments):
                return name
    return "other"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.profile_serving")
    parser.add_argument("--transport", choices=("http", "zenoh"), default="http")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args(argv)
    spy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    if not Path(spy).exists():
        parser.error("py-spy is not installed: `make bench` installs the bench extra")
    m = maps.bench_map("noise10", 1000)
    with tempfile.TemporaryDirectory(prefix="cpgm-profile-") as scratch:
        server = ServeProcess(Path(scratch), env=_SEARCHING, workers=args.workers)
        try:
            server.wait_ready()
            connection = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=60)
            body = Path(scratch) / "plan.json"
            body.write_bytes(_plan_body(_send_map(connection, m), m))
            connection.close()
            pid = server.process.pid
            _client_rate(args.transport, server, body, 2.0)  # warm: kernels, connections
            raw = Path(scratch) / "gil.txt"
            duration = int(args.seconds) + 10  # the clients' start-up and warm-up inside
            record = subprocess.Popen(
                [spy, "record", "--gil", "--format", "raw", "--rate", str(RATE_HZ), "--pid",
                 str(pid), "--duration", str(duration), "--output", str(raw)],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )  # fmt: skip
            time.sleep(1.0)  # py-spy attached before the clients start
            window = _client_rate(args.transport, server, body, args.seconds)
            record.wait(timeout=duration + 60)
        finally:
            server.stop()
        samples = Counter[tuple[str, str]]()
        for line in raw.read_text().splitlines():
            stack, _, count = line.rpartition(" ")
            frames = stack.split(";")
            thread = "event loop" if "_run_module_as_main" in frames[0] else "other threads"
            samples[(thread, _part(frames))] += int(count)
    _print(args, window, samples)
    return 0


def _print(
    args: argparse.Namespace,
    window: ClientWindow,
    samples: Counter[tuple[str, str]],
) -> None:
    # py-spy sampled the whole client run: the plans of the window and of the warm-up.
    seen = window.plans + SCALING_CLIENTS * WARMUP_CALLS
    total = sum(samples.values())
    print(
        f"{args.transport}, {args.workers} worker(s): {window.rate:.1f} plans/s; per plan "
        f"{window.server_cpu_ms:.2f} ms of server CPU, {window.search_ms:.2f} ms search, "
        f"{1e3 * total / RATE_HZ / seen:.2f} ms with the GIL held "
        f"({total} samples at {RATE_HZ} Hz)"
    )
    print("\n| thread | part | share of GIL samples | ms per plan |\n|---|---|---|---|")
    for (thread, part), count in samples.most_common():
        share = count / total
        print(f"| {thread} | {part} | {100 * share:.1f} % | {1e3 * count / RATE_HZ / seen:.2f} |")


if __name__ == "__main__":
    sys.exit(main())
