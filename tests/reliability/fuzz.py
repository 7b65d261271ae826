"""The fuzzer: property-based requests to a real ``cpgm serve``, looking for the next 500.

``python -m tests.reliability.fuzz --duration 600`` (``make fuzz``; ``FUZZ_S=3600 make
fuzz`` for longer): one ``cpgm serve`` with small limits (:data:`FUZZ_ENV`, so that a
few minutes reach every one of them), and, in turns until the time is up:

- every HTTP route of the service's own OpenAPI document, with requests schemathesis
  generates from it, valid and invalid (:func:`fuzz_http`);
- hostile map files as multipart uploads (:mod:`tests.reliability.hostile`,
  :func:`fuzz_map_files`);
- every zenoh key, with hostile payloads and attachments (:func:`fuzz_zenoh`); every
  query must also be counted in ``cpgm_requests_total``.

Each request must get a reply within :data:`REPLY_S`, never a 5xx, and every 4xx must be
the JSON error body, no larger than :data:`ERROR_BYTES` (nothing echoed unbounded).
Meanwhile a probe process of its own asks ``/healthz`` and ``/readyz`` every 10 ms
(p99 under :data:`HEALTHZ_P99_S`, none over :data:`HEALTHZ_MAX_S`, none failed), and the
server's peak RSS must stay inside the budget of its limits (:func:`rss_budget`, the
arithmetic of docs/reliability.md). A violation is a :class:`Finding`, kept with the
request that caused it; the run goes on, and fails at the end if there is any.
``tests/reliability/test_fuzz.py`` runs the same for a minute or two in ``make test``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import random
import statistics
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import requests
import schemathesis
import zenoh
from cpgm_client import zenoh_config
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from hypothesis.errors import Unsatisfiable
from prometheus_client.parser import text_string_to_metric_families
from schemathesis import GenerationMode

from tests.reliability.hostile import hostile_attachments, hostile_payloads, hostile_uploads
from tests.reliability.support import HealthProbe, Memory, live_service
from tests.support.live import LiveServer
from tests.support.zenoh import wait_for_queryable

__all__ = ["FUZZ_ENV", "Finding", "FuzzReport", "fuzz_http", "fuzz_map_files", "main", "run"]

MIB = 1 << 20
FUZZ_ENV = {
    "CPGM_MAX_CELLS": str(1_000_000),
    "CPGM_MAX_BODY_BYTES": str(4 * MIB),
    "CPGM_MAX_INFLIGHT_BODY_BYTES": str(16 * MIB),
    "CPGM_MAX_RESPONSE_BYTES": str(16 * MIB),
    "CPGM_MAX_JSON_VALUES": str(65_536),
    "CPGM_CACHE_BYTES": str(64 * MIB),
    "CPGM_MAX_TIMEOUT_MS": "3000",
    "CPGM_QUEUE_LIMIT": "8",
    "CPGM_ZENOH_ENABLED": "true",
    "CPGM_API_KEY": "fuzz-key",
}
"""The fuzzed service's limits: small, so that generated requests reach them. It has an API
key, which most requests carry (the others: none, or a wrong one)."""
API_KEY = FUZZ_ENV["CPGM_API_KEY"]
WORKERS = 2
REPLY_S = 30.0
"""Longest wait for one reply (the longest a request may work is 3 s here)."""
ERROR_BYTES = 64 * 1024
"""Largest error body: 50 validation errors listed, and nothing from the input at length."""
HEALTHZ_P99_S = 0.100
HEALTHZ_MAX_S = 1.0
EXAMPLES_PER_ROUND = 20


@dataclass(frozen=True)
class Finding:
    """A request that broke a rule, and how."""

    surface: str
    what: str
    request: str


@dataclass
class FuzzReport:
    """What a run sent, what came back, and what broke."""

    seconds: dict[str, float] = field(default_factory=dict)
    cases: Counter[str] = field(default_factory=Counter)
    statuses: Counter[str] = field(default_factory=Counter)
    findings: list[Finding] = field(default_factory=list)
    healthz: list[float] = field(default_factory=list)
    healthz_failures: int = 0
    rss_start: int = 0
    rss_peak: int = 0
    rss_budget: int = 0
    operations: int = 0
    """Operations of the OpenAPI document (when the HTTP routes were fuzzed)."""

    def problems(self) -> list[str]:
        """Every rule the run broke: its findings, the probe's bounds, the memory budget."""
        problems = [f"{f.surface}: {f.what}\n    {f.request}" for f in self.findings]
        if self.healthz_failures:
            problems.append(f"/healthz or /readyz failed {self.healthz_failures} times")
        if len(self.healthz) >= 20:
            p99 = statistics.quantiles(self.healthz, n=100, method="inclusive")[98]
            if p99 > HEALTHZ_P99_S:
                problems.append(f"/healthz p99 {p99 * 1e3:.0f} ms > {HEALTHZ_P99_S * 1e3:.0f} ms")
            if max(self.healthz) > HEALTHZ_MAX_S:
                problems.append(f"/healthz took {max(self.healthz):.2f} s once")
        if self.rss_peak > self.rss_budget:
            peak, budget = self.rss_peak / MIB, self.rss_budget / MIB
            problems.append(f"peak RSS {peak:.0f} MiB over the budget of {budget:.0f} MiB")
        return problems

    def summary(self) -> str:
        def listed(counts: Counter[str]) -> str:
            return ", ".join(f"{key} {count}" for key, count in sorted(counts.items()) if count)

        p99 = float("nan")
        if len(self.healthz) >= 20:
            p99 = statistics.quantiles(self.healthz, n=100, method="inclusive")[98]
        slowest = max(self.healthz, default=0.0)
        return "\n".join(
            [
                "time: " + ", ".join(f"{name} {s:.0f} s" for name, s in self.seconds.items()),
                f"requests: {sum(self.cases.values())} ({listed(self.cases)})",
                f"answers: {listed(self.statuses)}",
                f"/healthz and /readyz: {len(self.healthz)} samples, p99 {p99 * 1e3:.1f} ms, "
                f"max {slowest * 1e3:.1f} ms, {self.healthz_failures} failed",
                f"RSS: {self.rss_start / MIB:.0f} MiB at start, peak "
                f"{self.rss_peak / MIB:.0f} MiB (budget {self.rss_budget / MIB:.0f} MiB)",
                f"findings: {len(self.findings)}",
            ]
        )


def rss_budget(start: int) -> int:
    """The fuzzed service's memory budget, docs/reliability.md's arithmetic for its limits:
    the cache, 3x the bodies in flight, and per worker a largest map's build (48 bytes a
    cell) and a picture's bands and answer, on top of the start."""
    cells = int(FUZZ_ENV["CPGM_MAX_CELLS"])
    per_worker = 48 * cells + 2 * int(FUZZ_ENV["CPGM_MAX_RESPONSE_BYTES"]) + 32 * MIB
    return (
        start
        + int(FUZZ_ENV["CPGM_CACHE_BYTES"])
        + 3 * int(FUZZ_ENV["CPGM_MAX_INFLIGHT_BODY_BYTES"])
        + WORKERS * per_worker
        + 48 * MIB  # allocator and interpreter noise
    )


def _rounds(until: float, run_round: Callable[[], None]) -> None:
    while time.monotonic() < until:
        run_round()


def _hypothesis(examples: int) -> settings:
    # No shrinking: a violation is recorded (not raised), and the run goes on. Never
    # derandomized, though hypothesis's "ci" profile (loaded wherever CI is set) is: every
    # round would draw the same examples, and a route missed once would be missed always.
    return settings(
        max_examples=examples,
        derandomize=False,
        deadline=None,
        database=None,
        phases=(Phase.generate,),
        suppress_health_check=list(HealthCheck),
    )


def _check_reply(
    surface: str,
    status: int,
    content_type: str,
    size: int,
    body: bytes,
    request: str,
    report: FuzzReport,
) -> None:
    """Record the reply's status; a :class:`Finding` if it breaks a rule of a reply."""
    problem = None
    code = ""
    if status >= 500:
        problem = f"answered {status}: {body[:300]!r}"
    elif status >= 400 and not content_type.startswith("application/json"):
        problem = f"a {status} that is not JSON"
    elif status >= 400 and size > ERROR_BYTES:
        problem = f"a {status} of {size} bytes"
    elif status >= 400:
        try:
            code = " " + str(json.loads(body)["error"]["code"])
        except (ValueError, KeyError, TypeError):
            problem = f"a {status} without the error body"
    report.statuses[f"{status}{code}"] += 1
    if problem is not None:
        report.findings.append(Finding(surface, problem, request))


def fuzz_http(server: LiveServer, until: float, report: FuzzReport) -> None:
    """Every operation of the OpenAPI document, valid and invalid requests, until ``until``."""
    schema = schemathesis.openapi.from_url(f"{server.url}/openapi.json")
    operations: list[Any] = [result.ok() for result in schema.get_all_operations()]  # type: ignore[union-attr]
    report.operations = len(operations)
    session = requests.Session()
    known = _known_map(server)

    def send(case: Any, label: str) -> None:
        if time.monotonic() >= until:
            return
        _aim(case, known)
        report.cases[f"http {label}"] += 1
        headers = _key_header()
        try:
            response = case.call(
                base_url=server.url, session=session, headers=headers, timeout=REPLY_S
            )
        except requests.RequestException as exc:
            what = f"no reply: {type(exc).__name__}"
            report.findings.append(Finding("http", what, case.as_curl_command()))
            return
        content_type = (response.headers.get("content-type") or [""])[0]
        reply = (response.status_code, content_type, response.content_size, response.content)
        _check_reply("http", *reply, case.as_curl_command(), report)

    def examples(operation: Any, mode: GenerationMode) -> Callable[[], None]:
        label = f"{operation.method.upper()} {operation.path}"

        @given(case=operation.as_strategy(generation_mode=mode))
        @_hypothesis(EXAMPLES_PER_ROUND)
        def run_examples(case: Any) -> None:
            send(case, label)

        return run_examples

    no_invalid: set[str] = set()  # operations without an input to make invalid

    def one_round() -> None:
        order = list(operations)
        _CHANCE.shuffle(order)
        for operation in order:
            for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
                if time.monotonic() >= until:
                    return
                if mode is GenerationMode.NEGATIVE and operation.path in no_invalid:
                    continue
                try:
                    examples(operation, mode)()
                except Unsatisfiable:
                    no_invalid.add(operation.path)

    try:
        _rounds(until, one_round)
    finally:
        session.close()


_CHANCE = random.Random()
"""Not the global one: hypothesis seeds that alike for every example."""


def _known_map(server: LiveServer) -> dict[str, str]:
    """``map_id`` and ``cpgm_id`` of a map cached for the fuzzer: ids it would never guess."""
    grid = [[1 if (row * 7 + col * 3) % 11 == 0 else 0 for col in range(40)] for row in range(30)]
    body = {"map": {"grid": grid, "resolution": 0.05}, "robot": {"radius": 0.0}}
    answer = httpx.post(
        f"{server.url}/maps", json=body, headers={"X-API-Key": API_KEY}, timeout=REPLY_S
    )
    answer.raise_for_status()
    return {"map_id": answer.json()["map_id"], "cpgm_id": answer.json()["cpgm_id"]}


def _key_header() -> dict[str, str]:
    """The API key, most of the time; else none, or a wrong one."""
    draw = _CHANCE.random()
    if draw < 0.9:
        return {"X-API-Key": API_KEY}
    return {} if draw < 0.95 else {"X-API-Key": "not-the-key"}


def _aim(case: Any, known: dict[str, str]) -> None:
    """Most of the time, the ids of ``case`` made those of the known map: past the 404."""
    places = [case.path_parameters, case.query, case.body]
    for place in places:
        if isinstance(place, dict):
            for name, value in known.items():
                if name in place and _CHANCE.random() < 0.7:
                    place[name] = value


def fuzz_map_files(server: LiveServer, until: float, report: FuzzReport) -> None:
    """Hostile map files (YAML, images, MovingAI) as multipart uploads, until ``until``."""
    client = httpx.Client(base_url=server.url, timeout=REPLY_S)

    @given(upload=hostile_uploads())
    @_hypothesis(EXAMPLES_PER_ROUND)
    def send(upload: tuple[str, dict[str, Any]]) -> None:
        if time.monotonic() >= until:
            return
        route, parts = upload
        report.cases[f"files {route}"] += 1
        request = f"POST {route} parts " + ", ".join(
            f"{name}={value[1][:120]!r}{'...' if len(value[1]) > 120 else ''}"
            for name, value in parts.items()
        )
        try:
            response = client.post(route, files=parts, headers=_key_header())
        except httpx.HTTPError as exc:
            report.findings.append(Finding("files", f"no reply: {type(exc).__name__}", request))
            return
        content_type = response.headers.get("content-type", "")
        reply = (response.status_code, content_type, len(response.content), response.content)
        _check_reply("files", *reply, request, report)

    try:
        _rounds(until, send)
    finally:
        client.close()


_ZENOH_ROUTES = ["plan", "plan/batch", "maps", "maps_list", "maps/{id}", "maps/{id}/image"]


def fuzz_zenoh(server: LiveServer, until: float, report: FuzzReport) -> None:
    """Every zenoh key, with hostile payloads and attachments, until ``until``; and every
    query counted in ``cpgm_requests_total``."""
    known = _known_map(server)
    map_ids = st.one_of(
        st.just(known["map_id"]),
        st.text(alphabet="0123456789abcdef", min_size=64, max_size=64),
        st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789_-.", min_size=1, max_size=80),
    )
    sent = 0
    with zenoh.open(zenoh_config(connect=[server.endpoint])) as session:
        wait_for_queryable(session, "cpgm/plan")
        counted = _zenoh_counted(server)

        @given(
            route=st.sampled_from(_ZENOH_ROUTES),
            map_id=map_ids,
            payload=hostile_payloads(),
            attachment=hostile_attachments(API_KEY),
        )
        @_hypothesis(EXAMPLES_PER_ROUND)
        def send(route: str, map_id: str, payload: bytes | None, attachment: bytes | None) -> None:
            nonlocal sent
            if time.monotonic() >= until:
                return
            key = "cpgm/" + route.replace("{id}", map_id)
            request = f"zenoh get {key} payload={payload!r:.200} attachment={attachment!r:.200}"
            report.cases[f"zenoh {route}"] += 1
            sent += 1
            replies = list(
                session.get(key, payload=payload, attachment=attachment, timeout=REPLY_S)
            )
            if not replies:
                report.findings.append(Finding("zenoh", "no reply", request))
            for reply in replies:
                if reply.ok is not None:
                    report.statuses["200"] += 1
                    continue
                assert reply.err is not None
                body = reply.err.payload.to_bytes()
                try:
                    status = int(json.loads(body)["status"])
                except (ValueError, KeyError, TypeError):
                    report.findings.append(
                        Finding("zenoh", f"an error reply {body[:200]!r}", request)
                    )
                    continue
                _check_reply("zenoh", status, "application/json", len(body), body, request, report)

        _rounds(until, send)
        uncounted = sent - (_zenoh_counted(server) - counted)
        if uncounted > 0:
            what = f"{uncounted} of {sent} queries not counted in cpgm_requests_total"
            report.findings.append(Finding("zenoh", what, "(all of them)"))


def _zenoh_counted(server: LiveServer) -> float:
    """Zenoh queries counted so far, every route and code."""
    total = 0.0
    for family in text_string_to_metric_families(server.get("/metrics").text):
        for sample in family.samples:
            if sample.name == "cpgm_requests_total" and sample.labels.get("transport") == "zenoh":
                total += sample.value
    return total


SHARES = {"http": 0.45, "files": 0.3, "zenoh": 0.25}
"""How a run's time is shared between the surfaces."""
SURFACES: dict[str, Callable[[LiveServer, float, FuzzReport], None]] = {
    "http": fuzz_http,
    "files": fuzz_map_files,
    "zenoh": fuzz_zenoh,
}


@contextlib.contextmanager
def fuzzed_service(log_dir: Path) -> Iterator[LiveServer]:
    """The ``cpgm serve`` the fuzzer attacks: :data:`FUZZ_ENV`, zenoh off."""
    with live_service(log_dir, workers=WORKERS, **FUZZ_ENV) as server:
        yield server


def run(server: LiveServer, shares: dict[str, float]) -> FuzzReport:
    """Fuzz ``server``, each surface for its share [s], watched by a probe and its RSS."""
    report = FuzzReport()
    memory = Memory(server.process.pid)
    report.rss_start = memory.before
    report.rss_budget = rss_budget(memory.before)
    with HealthProbe(server.url) as probe:
        for surface, seconds in shares.items():
            started = time.monotonic()
            SURFACES[surface](server, started + seconds, report)
            report.seconds[surface] = time.monotonic() - started
    report.healthz, report.healthz_failures = probe.latencies, probe.failures
    report.rss_peak = memory.peak()
    server.assert_running()
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--duration", type=float, default=600.0, help="seconds in all")
    parser.add_argument("--seed", type=int, default=None, help="random order of operations")
    args = parser.parse_args(argv)
    _CHANCE.seed(args.seed)
    shares = {name: args.duration * share for name, share in SHARES.items()}
    with tempfile.TemporaryDirectory() as log_dir, fuzzed_service(Path(log_dir)) as server:
        report = run(server, shares)
        log = server.log_text()
    print(report.summary())
    problems = report.problems()
    if "Traceback" in log:
        problems.append("the server logged a traceback")
    for problem in problems:
        print("PROBLEM:", problem)
    print("verdict:", "FAIL" if problems else "PASS")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
