"""A real ``cpgm serve`` under attack: its memory, its /healthz latency, its answers."""

from __future__ import annotations

import base64
import contextlib
import json
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from tests.paths import REPO
from tests.support.live import LiveServer

__all__ = [
    "HealthProbe",
    "Memory",
    "data_base64_body",
    "data_list_body",
    "grid_list_body",
    "live_service",
    "raw_exchange",
]


class Memory:
    """RSS and peak RSS (VmHWM) of a process, from /proc/<pid>/status [bytes]."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.before = self.rss()

    def _field(self, name: str) -> int:
        for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
            if line.startswith(name + ":"):
                return int(line.split()[1]) * 1024
        raise AssertionError(f"no {name} in /proc/{self.pid}/status")

    def rss(self) -> int:
        return self._field("VmRSS")

    def peak(self) -> int:
        return self._field("VmHWM")

    def peak_growth(self) -> int:
        """How far the peak went above the RSS measured when this object was made."""
        return self.peak() - self.before


@contextlib.contextmanager
def live_service(
    log_dir: Path, workers: int = 2, argv: Sequence[str] | None = None, **env: str
) -> Iterator[LiveServer]:
    """``cpgm serve`` with ``env`` (zenoh off unless asked), ready, stopped afterwards."""
    env.setdefault("CPGM_ZENOH_ENABLED", "false")
    server = LiveServer(log_dir, env=env, workers=workers, argv=argv)
    try:
        server.wait_ready()
        yield server
    finally:
        server.stop()


class HealthProbe:
    """GET /healthz and /readyz every 10 ms from a process of its own
    (:mod:`tests.reliability.probe`).

    ``latencies`` [s] and ``failures`` are known once the ``with`` block has ended;
    :meth:`count` asks how many so far (for a test that loads until there are enough).
    """

    def __init__(self, url: str) -> None:
        self.port = int(url.rsplit(":", 1)[1])
        self.latencies: list[float] = []
        self.failures = 0
        self._started = 0.0

    def __enter__(self) -> HealthProbe:
        self._process = subprocess.Popen(
            [sys.executable, "-m", "tests.reliability.probe", str(self.port)],
            cwd=REPO,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert self._process.stdout is not None
        assert self._process.stdout.readline().strip() == "ready"
        self._started = time.monotonic()
        return self

    def __exit__(self, *exc: object) -> None:
        output, _ = self._process.communicate("", timeout=30)
        result = json.loads(output)
        self.latencies = result["latencies"]
        self.failures = result["failures"]

    def count(self) -> int:
        """Samples taken so far, about: one per 10 ms plus the answer time."""
        return int((time.monotonic() - self._started) / 0.011)

    def p99(self) -> float:
        assert len(self.latencies) >= 20, "too few /healthz samples"
        return statistics.quantiles(self.latencies, n=100, method="inclusive")[98]


def grid_list_body(rows: int, cols: int, extra: bytes = b"") -> bytes:
    """A POST /maps body with an inline ``grid`` list, written compactly (2 bytes a cell)."""
    row = b"[" + b",".join([b"0"] * cols) + b"]"
    grid = b"[" + b",".join([row] * rows) + b"]"
    return b'{"map":{"grid":' + grid + b',"resolution":0.05},"robot":{"radius":0.0}' + extra + b"}"


def data_list_body(width: int, height: int) -> bytes:
    """A POST /maps body with a ROS ``data`` list (2 bytes a cell)."""
    data = b"[" + b",".join([b"0"] * (width * height)) + b"]"
    return (
        b'{"map":{"data":'
        + data
        + f',"width":{width},"height":{height},'.encode()
        + b'"resolution":0.05},"robot":{"radius":0.0}}'
    )


def data_base64_body(width: int, height: int) -> bytes:
    data = base64.b64encode(bytes(width * height)).decode()
    return (
        f'{{"map":{{"data":"{data}","width":{width},"height":{height},'
        '"resolution":0.05},"robot":{"radius":0.0}}'
    ).encode()


def raw_exchange(port: int, request: bytes, timeout_s: float = 5.0) -> bytes:
    """Send ``request`` on a fresh connection; everything the server answers until it closes."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout_s) as sock:
        sock.sendall(request)
        chunks = []
        with contextlib.suppress(TimeoutError, ConnectionResetError):
            while chunk := sock.recv(65536):
                chunks.append(chunk)
        return b"".join(chunks)
