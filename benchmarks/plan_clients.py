"""Clients in a process of their own: threads sending one plan request for a time window.

``python -m benchmarks.plan_clients http|zenoh TARGET BODY_FILE THREADS WINDOW_S [SERVER_PID]``
(``TARGET`` an HTTP base URL or a zenoh endpoint) warms each thread's connection up,
then has every thread send the request for ``WINDOW_S`` seconds from the same instant
and prints one JSON line: the plans answered, the window measured, the summed
``metrics.search_ms``, and the CPU seconds that this process and the server (by
psutil, when ``SERVER_PID`` is given) spent in that window. Run by
:mod:`benchmarks.service_overhead`, so that no client shares the server's interpreter
(nor the benchmark's).
"""

from __future__ import annotations

import http.client
import json
import re
import sys
import threading
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path

import psutil
import zenoh
from cpgm_client import zenoh_config

__all__ = ["main"]

WARMUP_CALLS = 5


def _http_sender(url: str, body: bytes) -> Callable[[], bytes]:
    parts = urllib.parse.urlsplit(url)
    connection = http.client.HTTPConnection(parts.hostname or "127.0.0.1", parts.port, timeout=60)
    headers = {"Content-Type": "application/json"}

    def send() -> bytes:
        connection.request("POST", "/plan", body=body, headers=headers)
        response = connection.getresponse()
        answer = response.read()
        if response.status != 200:
            raise RuntimeError(f"POST /plan answered {response.status}: {answer[:200]!r}")
        return answer

    return send


def _zenoh_sender(session: zenoh.Session, body: bytes) -> Callable[[], bytes]:
    def send() -> bytes:
        for reply in session.get("cpgm/plan", payload=body, timeout=60.0):
            if reply.ok is None:
                raise RuntimeError(f"zenoh error reply: {reply.err}")
            return bytes(reply.ok.payload.to_bytes())
        raise RuntimeError("no zenoh reply on cpgm/plan")

    return send


def main(argv: list[str]) -> int:
    transport, target, body_file, threads_arg, window_arg, *server = argv
    body = Path(body_file).read_bytes()
    threads, window_s = int(threads_arg), float(window_arg)
    server_pid = int(server[0]) if server else None
    if transport == "zenoh":
        with zenoh.open(zenoh_config(target)) as session:
            senders = [_zenoh_sender(session, body) for _ in range(threads)]
            return _run(senders, window_s, server_pid)
    return _run([_http_sender(target, body) for _ in range(threads)], window_s, server_pid)


_SEARCH_MS = re.compile(rb'"search_ms":(-?[0-9.eE+-]+)')


def _search_ms(answer: bytes) -> float:
    """The answer's ``metrics.search_ms``, read without parsing the rest of it.

    The clients share the server's two cores: parsing every 91 kB answer cost them
    more CPU per plan than the server's own search, and took it from the server.
    """
    found = _SEARCH_MS.search(answer)
    if found is None:
        raise RuntimeError(f"an answer without metrics.search_ms: {answer[:200]!r}")
    return float(found.group(1))


def _run(senders: list[Callable[[], bytes]], window_s: float, server_pid: int | None) -> int:
    """Every sender on its own thread for one window; prints the figures."""

    server = None if server_pid is None else psutil.Process(server_pid)

    def cpu_now() -> tuple[float, float]:
        if server is None:
            return time.process_time(), 0.0
        used = server.cpu_times()  # every thread's
        return time.process_time(), used.user + used.system

    threads = len(senders)
    counts = [0] * threads
    search_ms = [0.0] * threads
    failures: list[BaseException] = []
    warm = threading.Barrier(threads + 1)
    window = [0.0, 0.0]  # start, stop: set once every thread is warm
    go = threading.Event()

    def run(index: int) -> None:
        send = senders[index]
        try:
            for _ in range(WARMUP_CALLS):
                send()
        except Exception as exc:
            failures.append(exc)
            warm.abort()
            return
        try:
            warm.wait()
        except threading.BrokenBarrierError:
            return
        go.wait()
        try:
            while time.perf_counter() < window[1]:
                search_ms[index] += _search_ms(send())
                counts[index] += 1
        except Exception as exc:  # reported below: a window with a failure counts for nothing
            failures.append(exc)

    workers = [threading.Thread(target=run, args=(i,)) for i in range(threads)]
    for worker in workers:
        worker.start()
    try:
        warm.wait()  # the window opens for every thread at once
        window[0] = time.perf_counter()
        window[1] = window[0] + window_s
    except threading.BrokenBarrierError:
        pass
    cpu_start = cpu_now()
    go.set()
    for worker in workers:
        worker.join()
    if failures:
        print(f"plan clients failed: {failures[0]!r}", file=sys.stderr)
        return 1
    seconds = time.perf_counter() - window[0]
    client_end, server_end = cpu_now()
    figures = {
        "plans": sum(counts),
        "seconds": seconds,
        "search_ms": sum(search_ms),
        "client_cpu_s": client_end - cpu_start[0],
        "server_cpu_s": None if server_pid is None else server_end - cpu_start[1],
    }
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
