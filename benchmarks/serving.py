"""A real ``cpgm serve`` on free loopback ports, for the sections that time it from outside."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import httpx

__all__ = ["READY_TIMEOUT_S", "ServeProcess", "free_port", "wait_until", "zenoh_endpoint"]

ROOT = Path(__file__).resolve().parents[1]
READY_TIMEOUT_S = 360.0
"""Bound on waiting for ``/readyz``: an empty numba cache compiles for a minute or more."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def zenoh_endpoint() -> str:
    """A zenoh TCP endpoint on a free loopback port."""
    return f"tcp/127.0.0.1:{free_port()}"


def wait_until(
    predicate: Callable[[], bool], timeout_s: float, what: str, interval_s: float = 0.02
) -> None:
    """Poll ``predicate`` until it holds; :class:`TimeoutError` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(interval_s)


class ServeProcess:
    """``cpgm serve`` in a child process, its settings from ``env`` on top of its defaults.

    ``started`` is the ``perf_counter`` just before the process began;
    :meth:`wait_listening` records in ``healthz_s`` when ``/healthz`` first answered.
    """

    def __init__(self, log_dir: Path, env: Mapping[str, str] | None = None, workers: int = 2):
        self.http_port = free_port()
        self.url = f"http://127.0.0.1:{self.http_port}"
        self.endpoint = zenoh_endpoint()
        environment = {k: v for k, v in os.environ.items() if not k.startswith("CPGM_")}
        environment.update(
            PYTHONUNBUFFERED="1",
            CPGM_HTTP_HOST="127.0.0.1",
            CPGM_HTTP_PORT=str(self.http_port),
            CPGM_ZENOH_LISTEN=json.dumps([self.endpoint]),
            CPGM_WORKERS=str(workers),
        )
        environment.update(env or {})
        self.log_path = log_dir / f"cpgm-serve-{self.http_port}.log"
        self.healthz_s: float | None = None
        self.started = time.perf_counter()
        with self.log_path.open("wb") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "service.cli", "serve"],
                cwd=ROOT,
                env=environment,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        self.http = httpx.Client(base_url=self.url, timeout=60)

    def get(self, path: str) -> httpx.Response:
        return self.http.get(path)

    def wait_listening(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        """Wait until HTTP answers at all (``/healthz``), whatever ``/readyz`` says."""

        def answers() -> bool:
            if self.process.poll() is not None:
                raise RuntimeError(f"cpgm serve exited: {self.log_path.read_text()[-2000:]}")
            try:
                alive = self.get("/healthz").status_code == 200
            except httpx.TransportError:
                return False
            if alive and self.healthz_s is None:
                self.healthz_s = time.perf_counter() - self.started
            return alive

        wait_until(answers, timeout_s, f"{self.url}/healthz", interval_s=0.005)

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        self.wait_listening(timeout_s)
        wait_until(lambda: self.get("/readyz").status_code == 200, timeout_s, "/readyz")

    def stop(self, timeout_s: float = 15.0) -> int:
        """SIGTERM, then the exit code (killed when it does not exit in ``timeout_s``)."""
        self.http.close()
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
        try:
            return self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait(10)
