"""What HTTP and zenoh add to a plan, and the throughput of ``POST /plan`` under wrk.

A real ``cpgm serve`` process (HTTP and zenoh on free loopback ports, default
settings otherwise: 2 workers, INFO request logs, no goal field built on its own)
receives the map once by ``POST /maps``; then the same planning request (by
``map_id``, weighted ``gamma = 1`` so that the search itself is short) goes,
interleaved call by call, to:

- ``cpgm.plan`` in this process, on the same CPGM (the floor);
- the service's request handler in this process (JSON parse, validation,
  cache lookup, plan, JSON response: everything but the transport);
- ``POST /plan`` over one keep-alive HTTP/1.1 connection (``http.client``);
- a zenoh query on ``cpgm/plan`` from a client session connected to the
  service's endpoint.

Client and server share the machine's two cores. Throughput: wrk (Debian's
package, installed with apt-get when missing and running as root) at 16
connections for 10 s, POST /plan on a cached 64x64 map, next to GET /healthz
(the HTTP stack's own ceiling) in the same rounds.
"""

from __future__ import annotations

import contextlib
import gc
import http.client
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pydantic_core
import zenoh
from cpgm_client import zenoh_config

import cpgm
from benchmarks import maps
from benchmarks.common import (
    Config,
    Contender,
    Section,
    Table,
    fmt_ms,
    fmt_ratio,
    interleave,
    paired_ratio,
    percentile,
    stat,
)
from benchmarks.report import ROOT
from benchmarks.serving import ServeProcess
from benchmarks.threads import TWO_CORES, process_rate
from benchmarks.zenoh_echo import echo, start_echo_server
from service import json_answers
from service.handler import Call, PlanningService
from service.metrics import ServiceMetrics
from service.settings import Settings, ZenohSettings
from service.store import MapStore

__all__ = ["ensure_wrk", "run"]

PLAN = "in-process cpgm.plan"
HANDLER = "in-process handler"
HTTP = "HTTP POST /plan"
ZENOH = "zenoh query cpgm/plan"
ECHO = "bare zenoh query/reply"
"""The latency contenders, by the names the table and the raw samples use."""


def ensure_wrk() -> tuple[str | None, str]:
    """The path of wrk, installing Debian's package first when it is missing and we may."""
    path = shutil.which("wrk")
    if path:
        return path, "found on PATH"
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        return None, "wrk is not installed and this process cannot apt-get install it"
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    for command in (["apt-get", "update"], ["apt-get", "install", "-y", "wrk"]):
        done = subprocess.run(
            command, env=env, capture_output=True, text=True, timeout=600, check=False
        )
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:]
            return None, f"`{' '.join(command)}` failed: {' '.join(tail)}"
    path = shutil.which("wrk")
    return (path, "installed with apt-get") if path else (None, "apt-get gave no wrk")


_SEARCHING = {"CPGM_GOAL_FIELD_AFTER": "0"}
"""The server's settings beyond the defaults: every plan searched. By default a goal
planned to 20 times gets a goal field, and its plans then follow the field instead
(``metrics.goal_field``): the figures here are those of a search's answer."""


@contextlib.contextmanager
def _serving() -> Iterator[ServeProcess]:
    """A ready ``cpgm serve`` (2 workers, every plan searched), stopped on exit."""
    with tempfile.TemporaryDirectory(prefix="cpgm-bench-serve-") as logs:
        server = ServeProcess(Path(logs), env=_SEARCHING)
        try:
            server.wait_ready()
            yield server
        finally:
            server.stop()


def _post(connection: http.client.HTTPConnection, path: str, body: bytes) -> tuple[int, bytes]:
    # The service closes a keep-alive connection idle for CPGM_HTTP_KEEP_ALIVE_TIMEOUT_S,
    # as any HTTP server does: open it again, as any client does (the request was not read).
    for attempt in (1, 2):
        try:
            connection.request(
                "POST", path, body=body, headers={"Content-Type": "application/json"}
            )
            response = connection.getresponse()
        except (BrokenPipeError, ConnectionResetError, http.client.RemoteDisconnected):
            connection.close()
            if attempt == 2:
                raise
            continue
        return int(response.status), response.read()
    raise AssertionError("unreachable")


def _maps_body(m: maps.BenchMap) -> dict[str, Any]:
    """The ``POST /maps`` body of ``m``: its grid as ROS data, its robot's radii."""
    return {
        "map": maps.ros_map(m.occupancy),
        "robot": {
            "inscribed_radius": m.robot.inscribed_radius,
            "circumscribed_radius": m.robot.circumscribed_radius,
        },
    }


def _zenoh_query(session: zenoh.Session, key: str, payload: bytes) -> bytes:
    for reply in session.get(key, payload=payload, timeout=30.0):
        if reply.ok is not None:
            return bytes(reply.ok.payload.to_bytes())
        raise RuntimeError(f"zenoh error reply: {reply.err}")
    raise RuntimeError(f"no zenoh reply on {key}")


_WRK_LUA = """wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = [==[{body}]==]
"""


def _wrk(wrk: str, url: str, seconds: float, script: Path | None) -> dict[str, float]:
    command = [wrk, "-t2", "-c16", f"-d{seconds:g}s", "--latency"]
    if script is not None:
        command += ["-s", str(script)]
    done = subprocess.run(
        [*command, url], capture_output=True, text=True, timeout=seconds + 60, check=True
    )
    out = done.stdout

    def number(pattern: str) -> float:
        found = re.search(pattern, out)
        return float(found.group(1)) if found else 0.0

    socket_errors = re.search(
        r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", out
    )
    latency: dict[str, float] = {}
    for q in ("50", "99"):
        found = re.search(rf"^\s+{q}%\s+([\d.]+)(us|ms|s)\s*$", out, re.MULTILINE)
        if found:
            scale = {"us": 1e-3, "ms": 1.0, "s": 1e3}[found.group(2)]
            latency[q] = float(found.group(1)) * scale
    return {
        "requests_per_s": number(r"Requests/sec:\s+([\d.]+)"),
        "requests": number(r"(\d+) requests in"),
        "non_2xx": number(r"Non-2xx or 3xx responses:\s+(\d+)"),
        "socket_errors": float(sum(int(v) for v in socket_errors.groups()))
        if socket_errors
        else 0.0,
        "p50_ms": latency.get("50", float("nan")),
        "p99_ms": latency.get("99", float("nan")),
    }


def _latency_rows(
    samples: dict[str, list[float]], floor: str
) -> tuple[list[list[str]], dict[str, dict[str, float]]]:
    rows, figures = [], {}
    base50, base99 = percentile(samples[floor], 50), percentile(samples[floor], 99)
    for name, values in samples.items():
        p50, p99 = percentile(values, 50), percentile(values, 99)
        s = stat(values)
        figures[name] = {"p50": p50, "p99": p99, "add_p50": p50 - base50, "add_p99": p99 - base99}
        rows.append(
            [
                name,
                f"{p50 * 1e3:.3f}",
                f"{p99 * 1e3:.3f}",
                f"{s.low * 1e3:.3f}..{s.high * 1e3:.3f}",
                "" if name == floor else f"{(p50 - base50) * 1e3:+.3f}",
                "" if name == floor else f"{(p99 - base99) * 1e3:+.3f}",
            ]
        )
    return rows, figures


# ------------------------------------------------------------------- set-up


def _send_map(connection: http.client.HTTPConnection, m: maps.BenchMap) -> str:
    """``POST /maps`` of ``m``; its ``map_id``."""
    status, reply = _post(connection, "/maps", json.dumps(_maps_body(m)).encode())
    if status != 200:
        raise RuntimeError(f"POST /maps answered {status}: {reply[:200]!r}")
    map_id: str = json.loads(reply)["map_id"]
    return map_id


def _primed_handler(m: maps.BenchMap) -> PlanningService:
    """The service's request handler in this process, with ``m`` in its cache."""
    handler = PlanningService(
        Settings(zenoh=ZenohSettings(enabled=False)), MapStore(1 << 31), ServiceMetrics()
    )
    primed = handler.handle(Call("maps", "http", "bench", body=json.dumps(_maps_body(m)).encode()))
    assert primed.ok, primed.body[:200]
    return handler


@dataclass(frozen=True)
class _Setup:
    """The clients of every path and the one planning request they all send."""

    m: maps.BenchMap
    connection: http.client.HTTPConnection
    session: zenoh.Session
    handler: PlanningService
    plan_request: bytes
    calls: int


# ------------------------------------------------------------------ latency


def _contenders(
    setup: _Setup,
    answers: dict[str, bytes],
    costs: dict[str, float],
    searched: dict[str, list[bytes]],
) -> dict[str, Callable[[], None]]:
    """One plan by each path; the answers' bytes are kept, to be decoded once after
    (``searched``: every answer's ``metrics`` bytes, in call order)."""
    m, request = setup.m, setup.plan_request
    planner = cpgm.PlannerParams(gamma=1.0)
    workspace = cpgm.SearchWorkspace()
    searched.update({PLAN: [], HANDLER: [], HTTP: [], ZENOH: []})

    def in_process() -> None:
        result = cpgm.plan(m.cpgm_map, m.start, m.goal, planner, workspace=workspace)
        costs[PLAN] = result.metrics.cost
        searched[PLAN].append(json.dumps({"search_ms": result.metrics.search_ms}).encode())

    def kept(name: str, body: bytes) -> None:
        answers[name] = body
        searched[name].append(body[body.index(b'"metrics":') :])

    def in_handler() -> None:
        kept(HANDLER, setup.handler.handle(Call("plan", "http", "bench", body=request)).body)

    def over_http() -> None:
        code, body = _post(setup.connection, "/plan", request)
        if code != 200:
            raise RuntimeError(f"POST /plan answered {code}: {body[:200]!r}")
        kept(HTTP, body)

    def over_zenoh() -> None:
        kept(ZENOH, _zenoh_query(setup.session, "cpgm/plan", request))

    return {PLAN: in_process, HANDLER: in_handler, HTTP: over_http, ZENOH: over_zenoh}


def _interleave_with_floor(
    setup: _Setup, contenders: dict[str, Callable[[], None]]
) -> tuple[dict[str, list[float]], list[float], int]:
    """Samples of ``contenders``; the bare zenoh round trip's, from the same rounds; its size."""
    # The floor under zenoh's share: a bare queryable in another process that
    # answers with as many bytes as the plan's answer, from a worker thread.
    call = Call("plan", "zenoh", "bench", body=setup.plan_request)
    reply_bytes = len(setup.handler.handle(call).body)
    echo_server, echo_endpoint = start_echo_server(reply_bytes)
    try:
        with zenoh.open(zenoh_config(echo_endpoint)) as echo_session:
            timed = [Contender(name, fn) for name, fn in contenders.items()]
            timed.append(Contender(ECHO, lambda: echo(echo_session)))
            samples = interleave(timed, setup.calls, warmup=20)
    finally:
        echo_server.communicate("", timeout=10)
    return samples, samples.pop(ECHO), reply_bytes


def _latency(section: Section, setup: _Setup) -> Callable[[], None]:
    """The latency table and targets; the in-process handler call, for the tails."""
    answers: dict[str, bytes] = {}
    costs: dict[str, float] = {}
    searched: dict[str, list[bytes]] = {}
    contenders = _contenders(setup, answers, costs, searched)
    samples, echo_samples, reply_bytes = _interleave_with_floor(setup, contenders)
    outside = _outside_search(samples, searched)
    for name in (HANDLER, HTTP, ZENOH):
        costs[name] = json.loads(answers[name])["metrics"]["cost"]
    same = len({round(c, 9) for c in costs.values()}) == 1
    rows, figures = _latency_rows(samples, PLAN)
    table = Table(
        f"Latency of one plan on {setup.m.name} (gamma = 1), ms",
        ["path", "p50", "p99", "min..max", "adds at p50", "adds at p99"],
        rows,
    )
    table.notes.append(
        "Same request and same path cost everywhere: "
        + ("yes" if same else f"NO ({costs})")
        + f"; response size {len(answers[HTTP]):,} bytes (path cells and poses)."
    )
    table.notes.append(
        f"The floor under zenoh's share, in the same rounds: a bare zenoh query/reply of "
        f"{reply_bytes:,} bytes with a queryable in another process answering from a "
        f"worker thread (`benchmarks/zenoh_echo.py`) takes "
        f"{percentile(echo_samples, 50) * 1e3:.3f} ms at p50, "
        f"{percentile(echo_samples, 99) * 1e3:.3f} ms at p99."
    )
    section.tables.append(table)
    section.tables.append(_outside_table(outside, len(answers[HTTP])))
    section.raw["outside_search_ms"] = outside
    section.raw["latency_seconds"] = samples
    section.raw["latency"] = figures
    section.raw["zenoh_floor_seconds"] = echo_samples
    section.raw["zenoh_floor_p50"] = percentile(echo_samples, 50)
    for target_id, name, limit in (
        ("service.http-adds", HTTP, 5.0),
        ("service.zenoh-adds", ZENOH, 2.0),
    ):
        add, add99 = figures[name]["add_p50"] * 1e3, figures[name]["add_p99"] * 1e3
        section.target(target_id, f"{add:+.2f} ms (p99 {add99:+.2f} ms)", add <= limit and same)
    for target_id, name in (("service.http-outside-search", HTTP),
                            ("service.zenoh-outside-search", ZENOH)):  # fmt: skip
        median = stat(outside[name]).median
        section.target(target_id, f"{median:.2f} ms median", median <= 1.5 and same)
    return contenders[HANDLER]


def _search_ms(metrics: bytes) -> float:
    """``search_ms`` of an answer's ``"metrics": {...}`` and what follows it."""
    at = metrics.index(b'"search_ms":') + len(b'"search_ms":')
    return float(metrics[at : at + 40].split(b",", 1)[0].split(b"}", 1)[0])


def _outside_search(
    samples: dict[str, list[float]], searched: dict[str, list[bytes]]
) -> dict[str, list[float]]:
    """Per path, each timed call's wall time minus its own ``search_ms`` [ms]."""
    outside = {}
    for name, walls in samples.items():
        timed = searched[name][-len(walls) :]  # the warm-up calls came first
        outside[name] = [w * 1e3 - _search_ms(m) for w, m in zip(walls, timed, strict=True)]
    return outside


def _outside_table(outside: dict[str, list[float]], size: int) -> Table:
    table = Table(
        "Wall time minus the answer's own search_ms, ms (same calls as the latency table)",
        ["path", "median", "p90", "min..max", "vs in-process cpgm.plan"],
    )
    base = stat(outside[PLAN]).median
    for name, values in outside.items():
        s = stat(values)
        table.rows.append([
            name, f"{s.median:.3f}", f"{percentile(values, 90):.3f}",
            f"{s.low:.3f}..{s.high:.3f}", "" if name == PLAN else f"{s.median - base:+.3f}",
        ])  # fmt: skip
    table.notes.append(
        f"What a caller waits for beyond the search ({size:,}-byte answers): the core's "
        "share (in-process cpgm.plan: tracing the path back, describing it, smoothing it "
        "and its poses), then the handler's (parse, validate, cache, JSON writer), then "
        "the transport's."
    )
    return table


# -------------------------------------------------------------------- tails


def _tail(call: Callable[[], None], calls: int) -> list[float]:
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return times


def _gc_tails(section: Section, in_handler: Callable[[], None], calls: int) -> None:
    """The in-process handler with the garbage collector on, then after ``gc.freeze()``."""
    # The timed calls of the latency table run with this process's collector paused; the
    # server's is not. The handler in this process with the collector on, as in the
    # server, then after gc.freeze() (long-lived objects moved out of its reach).
    gc.collect()
    collector_on = _tail(in_handler, calls)
    tracked = len(gc.get_objects())
    gc.collect()
    gc.freeze()
    try:
        frozen = _tail(in_handler, calls)
    finally:
        gc.unfreeze()
    table = Table(
        "In-process handler with the garbage collector running, ms",
        ["collector", "p50", "p99", "max"],
    )
    for label, values in (
        (f"enabled ({tracked:,} tracked objects)", collector_on),
        ("enabled, after gc.freeze()", frozen),
    ):
        table.rows.append(
            [
                label,
                f"{percentile(values, 50) * 1e3:.2f}",
                f"{percentile(values, 99) * 1e3:.2f}",
                f"{max(values) * 1e3:.2f}",
            ]
        )
    section.tables.append(table)
    section.raw["gc_tail_seconds"] = {"enabled": collector_on, "frozen": frozen}
    on99, frozen99 = percentile(collector_on, 99), percentile(frozen, 99)
    if on99 > 2.0 * frozen99:
        section.note(
            "The tens-of-ms p99 tails of the service (see the latency table) are, as far "
            "as can be seen from outside the server, full collections of its garbage "
            "collector: each plan response allocates thousands of objects (a dict per "
            "path pose), which triggers a generation-2 collection every few "
            "dozen requests, and each one walks every long-lived object of the process "
            "(FastAPI, pydantic, zenoh, numba). The same handler in this process, with the "
            f"collector running, has a p99 of {on99 * 1e3:.1f} ms; "
            f"after `gc.freeze()` {frozen99 * 1e3:.1f} ms. Suggestion for "
            "`service/`: `gc.collect(); gc.freeze()` once start-up is done (e.g. at the end "
            "of `ServiceRuntime.warm_up`), which the service now does.",
            "service.http-adds",
            "service.zenoh-adds",
        )


# --------------------------------------------------------------- throughput

WrkRuns = dict[str, list[dict[str, float]]]
"""``plan`` and ``healthz``: one :func:`_wrk` result per round."""


def _small_plan_request(connection: http.client.HTTPConnection) -> str:
    """A ``POST /plan`` body (default planner) for the 64x64 map, now cached by the server."""
    small = maps.bench_map("noise10", 64)
    request = json.dumps(
        {
            "map_id": _send_map(connection, small),
            "robot": _maps_body(small)["robot"],
            "start": {"cell": list(small.start)},
            "goal": {"cell": list(small.goal)},
        }
    )
    status, reply = _post(connection, "/plan", request.encode())
    if status != 200:
        raise RuntimeError(f"POST /plan (64x64) answered {status}: {reply[:200]!r}")
    return request


def _wrk_rounds(wrk: str, base: str, request: str, seconds: float, rounds: int) -> WrkRuns:
    """wrk on ``POST /plan`` and on ``GET /healthz``, alternating which goes first."""
    runs: WrkRuns = {"plan": [], "healthz": []}
    with tempfile.TemporaryDirectory() as scratch:
        script = Path(scratch) / "plan.lua"
        script.write_text(_WRK_LUA.format(body=request))
        _wrk(wrk, base + "/plan", 2.0, script)  # warm-up
        for r in range(rounds):
            for which in ["plan", "healthz"] if r % 2 == 0 else ["healthz", "plan"]:
                if which == "plan":
                    runs["plan"].append(_wrk(wrk, base + "/plan", seconds, script))
                else:
                    runs["healthz"].append(_wrk(wrk, base + "/healthz", 3.0, None))
    return runs


def _wrk_table(runs: WrkRuns, how: str, seconds: float) -> Table:
    table = Table(
        "wrk, 16 connections, 2 threads, 127.0.0.1",
        ["request", "runs", "requests/s", "p50 ms", "p99 ms", "non-2xx", "socket errors"],
    )
    for which, label in (
        ("plan", f"POST /plan, cached 64x64 map, {seconds:g} s each"),
        ("healthz", "GET /healthz (baseline), 3 s each"),
    ):
        rps = stat([r["requests_per_s"] for r in runs[which]])
        table.rows.append(
            [
                label,
                str(rps.n),
                f"{rps.median:.0f} [{rps.low:.0f}..{rps.high:.0f}]",
                f"{stat([r['p50_ms'] for r in runs[which]]).median:.2f}",
                f"{stat([r['p99_ms'] for r in runs[which]]).median:.2f}",
                f"{sum(r['non_2xx'] for r in runs[which]):.0f}",
                f"{sum(r['socket_errors'] for r in runs[which]):.0f}",
            ]
        )
    plan_rps = stat([r["requests_per_s"] for r in runs["plan"]])
    health_rps = stat([r["requests_per_s"] for r in runs["healthz"]])
    table.notes.append(
        f"wrk: {how}. POST /plan reaches "
        f"{plan_rps.median / health_rps.median * 100:.0f} % of the /healthz rate."
    )
    return table


def _throughput(
    section: Section, server: ServeProcess, connection: http.client.HTTPConnection, config: Config
) -> None:
    wrk, how = ensure_wrk()
    section.raw["wrk"] = {"how": how}
    if wrk is None:
        section.target("service.plan-throughput", "skipped", None, f"wrk did not run: {how}")
        return
    request = _small_plan_request(connection)
    seconds = 3.0 if config.quick else 10.0
    rounds = 1 if config.quick else config.repeats
    runs = _wrk_rounds(wrk, server.url, request, seconds, rounds)
    section.raw["wrk"]["runs"] = runs
    section.tables.append(_wrk_table(runs, how, seconds))
    plan_rps = stat([r["requests_per_s"] for r in runs["plan"]])
    errors = sum(r["non_2xx"] + r["socket_errors"] for r in runs["plan"])
    section.target(
        "service.plan-throughput",
        f"{plan_rps.median:.0f} requests/s (median of {plan_rps.n}), {errors:.0f} errors",
        plan_rps.median >= 800 and errors == 0,
    )


# ------------------------------------------------------------ the answer's writer


def _writer(section: Section, m: maps.BenchMap, calls: int) -> None:
    """The answer's path written by the compiled writer against a dict per pose (before)."""
    result = cpgm.plan(m.cpgm_map, m.start, m.goal, cpgm.PlannerParams(gamma=1.0))
    smoothed = result.smoothed.poses if result.smoothed is not None else np.zeros((0, 3))

    def dicts(poses: npt.NDArray[np.float64]) -> list[dict[str, float]]:
        return [{"x": x, "y": y, "yaw": yaw} for x, y, yaw in poses.tolist()]

    def before() -> bytes:
        path = {"cells": result.cells.tolist(), "poses": dicts(result.poses),
                "smoothed": {"poses": dicts(smoothed)}}  # fmt: skip
        return pydantic_core.to_json({"path": path, "metrics": result.metrics}, inf_nan_mode="null")

    def compiled() -> bytes:
        path = {"cells": json_answers.cells_json(result.cells),
                "poses": json_answers.poses_json(result.poses),
                "smoothed": {"poses": json_answers.poses_json(smoothed)}}  # fmt: skip
        return json_answers.to_json({"path": path, "metrics": result.metrics})

    same = before() == compiled()
    samples = interleave(
        [Contender("dict per pose (before)", before), Contender("compiled writer", compiled)],
        calls,
        warmup=20,
    )
    gain = paired_ratio(samples["dict per pose (before)"], samples["compiled writer"])
    table = Table(
        f"Writing a plan's path and metrics as JSON ({len(result.poses):,} poses, "
        f"{len(smoothed):,} smoothed), ms",
        ["writer", "median", "before / compiled"],
    )
    for name, values in samples.items():
        table.rows.append([name, fmt_ms(stat(values)), "" if "before" in name else fmt_ratio(gain)])
    table.notes.append(
        f"Same bytes from both: {'yes' if same else 'NO'}. The compiled writer "
        "(`service/json_answers.py`) has orjson write the poses' array as one list of lists "
        "(the same number text as pydantic-core's, with no Python float per number) and a "
        "numba pass make them objects; numba writes the cells."
    )
    section.tables.append(table)
    section.raw["writer_seconds"] = samples


# ------------------------------------------------------------ 2 workers vs 1

SCALING_CLIENTS = 4
"""Client threads (in one process of their own) sending plans to a replica."""


@dataclass(frozen=True)
class ClientWindow:
    """One window of :data:`SCALING_CLIENTS` client threads against one replica."""

    plans: int
    """Plans answered in the window."""
    rate: float
    """Plans/s answered."""
    server_cpu_ms: float
    """The server process's CPU per plan answered [ms], every thread."""
    client_cpu_ms: float
    """The client process's CPU per plan answered [ms]."""
    cores_busy: float
    """Server and clients' CPU over the window's length: how much of the machine they held."""
    search_ms: float
    """The answers' own ``metrics.search_ms`` per plan [ms]: the searches' share of the server's."""


def _client_rate(
    transport: str, server: ServeProcess, body_file: Path, window_s: float
) -> ClientWindow:
    """What :data:`SCALING_CLIENTS` threads of a client process got from ``server``."""
    target = server.url if transport == "http" else server.endpoint
    command = [
        sys.executable, "-m", "benchmarks.plan_clients", transport, target, str(body_file),
        str(SCALING_CLIENTS), f"{window_s:g}", str(server.process.pid),
    ]  # fmt: skip
    done = subprocess.run(
        command, cwd=ROOT, capture_output=True, text=True, timeout=window_s + 120, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"plan clients failed: {done.stderr.strip()[-500:]}")
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    plans, seconds = int(figures["plans"]), float(figures["seconds"])
    server_s, client_s = float(figures["server_cpu_s"]), float(figures["client_cpu_s"])
    return ClientWindow(
        plans=plans,
        rate=plans / seconds,
        server_cpu_ms=1e3 * server_s / plans,
        client_cpu_ms=1e3 * client_s / plans,
        cores_busy=(server_s + client_s) / seconds,
        search_ms=float(figures["search_ms"]) / plans,
    )


CPU_FIGURES = ("server_cpu_ms", "client_cpu_ms", "cores_busy", "search_ms")
"""The :class:`ClientWindow` figures kept per round beside its rate."""

ScalingRuns = dict[str, list[float]]
"""``"<transport> <workers>"`` and ``"calibration <processes>"``: one rate a round;
``"<transport> <workers> <ClientWindow field>"``: the window's CPU figures."""


def _scaling_rounds(
    replicas: dict[int, tuple[ServeProcess, Path]], rounds: int, window_s: float
) -> ScalingRuns:
    runs: ScalingRuns = {}
    with ProcessPoolExecutor(2) as pool:
        process_rate(pool, 2, 0.2)  # the pool's processes started and compiled
        for r in range(rounds):
            order = [1, 2] if r % 2 == 0 else [2, 1]
            for transport in ("http", "zenoh"):
                for workers in order:
                    server, body_file = replicas[workers]
                    window = _client_rate(transport, server, body_file, window_s)
                    runs.setdefault(f"{transport} {workers}", []).append(window.rate)
                    for field in CPU_FIGURES:
                        key = f"{transport} {workers} {field}"
                        runs.setdefault(key, []).append(getattr(window, field))
            for processes in order:
                rate = process_rate(pool, processes, min(window_s, 2.0))
                runs.setdefault(f"calibration {processes}", []).append(rate)
    return runs


def _scaling(section: Section, config: Config, m: maps.BenchMap) -> None:
    """One replica with 2 workers against one with 1, clients in a process of their own."""
    rounds = 1 if config.quick else config.repeats
    window_s = 1.0 if config.quick else 4.0
    with tempfile.TemporaryDirectory(prefix="cpgm-bench-scaling-") as scratch:
        replicas: dict[int, tuple[ServeProcess, Path]] = {}
        try:
            for workers in (1, 2):
                server = ServeProcess(Path(scratch), env=_SEARCHING, workers=workers)
                replicas[workers] = (server, Path(scratch) / f"plan-{workers}.json")
            for server, body_file in replicas.values():
                server.wait_ready()
                connection = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=60)
                try:
                    body_file.write_bytes(_plan_body(_send_map(connection, m), m))
                finally:
                    connection.close()
            runs = _scaling_rounds(replicas, rounds, window_s)
        finally:
            for server, _ in replicas.values():
                server.stop()
    section.raw["two_workers"] = runs
    calibration = paired_ratio(runs["calibration 2"], runs["calibration 1"])
    table = Table(
        f"One replica, 1 worker vs 2: plans/s on {m.name} (gamma = 1, 1000-pose answers), "
        f"{SCALING_CLIENTS} client threads in another process, {window_s:g} s windows",
        [
            "transport", "1 worker", "2 workers", "2 vs 1", "calibration 2 vs 1 processes",
            "server CPU ms / plan, 1 / 2 workers", "clients' CPU ms / plan",
            "cores busy, 1 / 2 workers",
        ],
    )  # fmt: skip

    def both(transport: str, field: str) -> str:
        one, two = (stat(runs[f"{transport} {w} {field}"]).median for w in (1, 2))
        return f"{one:.2f} / {two:.2f}"

    for transport in ("http", "zenoh"):
        one, two = runs[f"{transport} 1"], runs[f"{transport} 2"]
        scaling = paired_ratio(two, one)
        clients = stat(runs[f"{transport} 1 client_cpu_ms"] + runs[f"{transport} 2 client_cpu_ms"])
        table.rows.append([
            transport, f"{stat(one).median:.0f}", f"{stat(two).median:.0f}",
            fmt_ratio(scaling), fmt_ratio(calibration), both(transport, "server_cpu_ms"),
            f"{clients.median:.2f}", both(transport, "cores_busy"),
        ])  # fmt: skip
        section.target(
            f"service.two-workers-{transport}",
            f"{scaling.median:.2f}x (calibration {calibration.median:.2f}x)",
            scaling.median >= 1.7 if calibration.median >= TWO_CORES else None,
            "" if calibration.median >= TWO_CORES else
            f"the calibration shows {calibration.median:.2f}x of 2 cores: not judged",
        )  # fmt: skip
    table.notes.append(
        "Ratios are medians of per-round ratios (rounds alternate which replica goes "
        "first); the calibration is a compiled busy loop in 1 and 2 processes in the same "
        "rounds (`benchmarks/threads.py`). Server, clients and benchmark share the machine. "
        "CPU is per plan answered in the window, the server's from psutil (every "
        "thread: event loop, zenoh, workers, kernels), the clients' from their own process; "
        "cores busy is both over the window. The clients read each answer's search_ms "
        "without parsing the rest, to leave the server as much of the machine as they can."
    )
    section.tables.append(table)


def _plan_body(map_id: str, m: maps.BenchMap) -> bytes:
    """The latency table's planning request, by ``map_id``."""
    return json.dumps(
        {
            "map_id": map_id,
            "robot": _maps_body(m)["robot"],
            "planner": {"gamma": 1.0},
            "start": {"cell": list(m.start)},
            "goal": {"cell": list(m.goal)},
        }
    ).encode()


def run(config: Config) -> Section:
    started = time.perf_counter()
    size = 1000 if 1000 in config.sizes else max(config.sizes)
    calls = 60 if config.quick else 400
    m = maps.bench_map("noise10", size)
    section = Section(
        "service",
        "Service overhead",
        __doc__.split("\n\n", 1)[1].split("Client and server")[0].strip()
        + f" {calls} calls each after 20 warm-up calls, on {m.name}; latencies in ms.",
    )
    with _serving() as server, contextlib.ExitStack() as stack:
        connection = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=60)
        stack.callback(connection.close)
        plan_request = _plan_body(_send_map(connection, m), m)
        handler = _primed_handler(m)
        session = stack.enter_context(zenoh.open(zenoh_config(server.endpoint)))
        setup = _Setup(m, connection, session, handler, plan_request, calls)
        in_handler = _latency(section, setup)
        _gc_tails(section, in_handler, calls)
        _throughput(section, server, connection, config)
    _writer(section, m, calls)
    _scaling(section, config, m)
    section.seconds = time.perf_counter() - started
    return section
