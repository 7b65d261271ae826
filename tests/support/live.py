"""A real ``cpgm serve`` process (uvicorn and the embedded zenoh peer) on free ports."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import httpx

from tests.paths import REPO
from tests.support.app import READY_TIMEOUT_S, wait_ready
from tests.support.checks import Json
from tests.support.net import free_port, wait_until
from tests.support.zenoh import QUERY_TIMEOUT_S

__all__ = ["LiveServer", "clean_environment", "command"]


def command(*args: str) -> Sequence[str]:
    """The ``cpgm`` command line, run by this interpreter."""
    return [sys.executable, "-m", "service.cli", *args]


def clean_environment(**extra: str) -> dict[str, str]:
    """This process's environment without any CPGM_* variable, plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("CPGM_")}
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra)
    return env


class LiveServer:
    """A real ``cpgm serve`` process, with its log in ``log_dir``.

    ``started`` is the ``perf_counter`` just before the process began;
    :meth:`wait_ready` records when ``/healthz`` and ``/readyz`` first answered 200.
    ``argv`` runs another command line than ``cpgm serve`` (one that serves the same way).
    """

    def __init__(
        self,
        log_dir: Path,
        env: Mapping[str, str] | None = None,
        workers: int = 2,
        argv: Sequence[str] | None = None,
    ) -> None:
        self.http_port = free_port()
        self.zenoh_port = free_port()
        self.url = f"http://127.0.0.1:{self.http_port}"
        self.endpoint = f"tcp/127.0.0.1:{self.zenoh_port}"
        self.log_path = log_dir / f"cpgm-serve-{self.http_port}.log"
        environment = clean_environment(
            CPGM_HTTP_HOST="127.0.0.1",
            CPGM_HTTP_PORT=str(self.http_port),
            CPGM_ZENOH_LISTEN=json.dumps([self.endpoint]),
            CPGM_WORKERS=str(workers),
            CPGM_LOG_FORMAT="json",
        )
        environment.update(env or {})
        self.healthz_s: float | None = None
        self.readyz_s: float | None = None
        self.started = time.perf_counter()
        with self.log_path.open("wb") as log:
            self.process = subprocess.Popen(
                command("serve") if argv is None else argv,
                cwd=REPO,
                env=environment,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        self.http = httpx.Client(base_url=self.url, timeout=QUERY_TIMEOUT_S)

    def get(self, path: str) -> httpx.Response:
        return self.http.get(path)

    def wait_listening(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        """Wait until HTTP answers at all (``/healthz``), whatever ``/readyz`` says."""

        def answers() -> bool:
            self.assert_running()
            try:
                alive = self.http.get("/healthz").status_code == 200
            except httpx.TransportError:
                return False
            if alive and self.healthz_s is None:
                self.healthz_s = time.perf_counter() - self.started
            return alive

        wait_until(answers, timeout_s, f"{self.url}/healthz", interval_s=0.005)

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> None:
        self.wait_listening(timeout_s)
        wait_ready(self.get, timeout_s)
        self.readyz_s = time.perf_counter() - self.started

    def assert_running(self) -> None:
        if self.process.poll() is not None:
            raise AssertionError(
                f"cpgm serve exited with {self.process.returncode}:\n{self.log_text()}"
            )

    def stop(self, timeout_s: float = 15.0, sig: signal.Signals = signal.SIGTERM) -> int:
        """Send ``sig``, then the exit code; kills the process and fails if it does not exit."""
        self.http.close()
        if self.process.poll() is None:
            self.process.send_signal(sig)
        try:
            return self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(10)
            raise AssertionError(
                f"cpgm serve did not exit within {timeout_s} s of {sig.name}:\n{self.log_text()}"
            ) from None

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace")

    def log_records(self) -> list[Json]:
        """The JSON log lines written so far (other lines are skipped)."""
        records = []
        for line in self.log_text().splitlines():
            with contextlib.suppress(ValueError):
                record = json.loads(line)
                if isinstance(record, dict):
                    records.append(record)
        return records
