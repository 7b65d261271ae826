"""Start and stop a real ``cpgm serve`` process on free loopback ports, and talk to it."""

from __future__ import annotations

import base64
import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import cpgm

__all__ = ["Server", "free_port", "map_body", "start_server"]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cpgm_command() -> list[str]:
    script = Path(sys.executable).with_name("cpgm")
    if script.exists():
        return [str(script), "serve"]
    return [sys.executable, "-m", "service.cli", "serve"]


@dataclass
class Server:
    """A running service; ``started`` is the ``perf_counter`` just before the process began."""

    process: subprocess.Popen[bytes]
    http_port: int
    zenoh_endpoint: str
    started: float
    log_path: Path
    healthz_s: float | None = None
    readyz_s: float | None = None
    _log: Any = field(default=None, repr=False)

    def get(self, path: str, timeout_s: float = 2.0) -> int:
        connection = http.client.HTTPConnection("127.0.0.1", self.http_port, timeout=timeout_s)
        try:
            connection.request("GET", path)
            response = connection.getresponse()
            response.read()
            return int(response.status)
        finally:
            connection.close()

    def wait_ready(self, timeout_s: float = 180.0) -> None:
        """Poll until ``/readyz`` answers 200; record when /healthz and /readyz first did."""
        deadline = time.perf_counter() + timeout_s
        while time.perf_counter() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"cpgm serve exited early; see {self.log_path}")
            try:
                if self.healthz_s is None and self.get("/healthz", 0.5) == 200:
                    self.healthz_s = time.perf_counter() - self.started
                if self.get("/readyz", 0.5) == 200:
                    self.readyz_s = time.perf_counter() - self.started
                    if self.healthz_s is None:
                        self.healthz_s = self.readyz_s
                    return
            except OSError:
                pass
            time.sleep(0.005)
        raise TimeoutError(f"cpgm serve not ready after {timeout_s} s; see {self.log_path}")

    def post(
        self, connection: http.client.HTTPConnection, path: str, body: bytes
    ) -> tuple[int, bytes]:
        connection.request("POST", path, body=body, headers={"Content-Type": "application/json"})
        response = connection.getresponse()
        return int(response.status), response.read()

    def stop(self) -> None:
        """SIGINT this process only (uvicorn shuts down gracefully), then SIGKILL if it hangs."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)
        if self._log is not None:
            self._log.close()


def start_server(extra_env: dict[str, str] | None = None, wait: bool = True) -> Server:
    """Start ``cpgm serve`` with HTTP and zenoh on free 127.0.0.1 ports."""
    http_port, zenoh_port = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{zenoh_port}"
    env = dict(os.environ)
    env.update(
        {
            "CPGM_HTTP_HOST": "127.0.0.1",
            "CPGM_HTTP_PORT": str(http_port),
            "CPGM_ZENOH_LISTEN": json.dumps([endpoint]),
            "CPGM_ZENOH_MODE": "peer",
        }
    )
    env.update(extra_env or {})
    log = tempfile.NamedTemporaryFile(prefix="cpgm-bench-serve-", suffix=".log", delete=False)  # noqa: SIM115
    started = time.perf_counter()
    process = subprocess.Popen(
        _cpgm_command(), env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
    )
    server = Server(process, http_port, endpoint, started, Path(log.name), _log=log)
    if wait:
        try:
            server.wait_ready()
        except BaseException:
            server.stop()
            raise
    return server


def map_body(occupancy: cpgm.OccupancyMap, robot: cpgm.Robot) -> dict[str, Any]:
    """A ``POST /maps`` body for ``occupancy`` (ROS data, base64) and ``robot``'s radii."""
    values = np.where(occupancy.cells == 1, 100, np.where(occupancy.cells == -1, -1, 0))
    return {
        "map": {
            "data": base64.b64encode(values.astype(np.int8).tobytes()).decode("ascii"),
            "width": occupancy.width,
            "height": occupancy.height,
            "resolution": occupancy.resolution,
        },
        "robot": {
            "inscribed_radius": robot.inscribed_radius,
            "circumscribed_radius": robot.circumscribed_radius,
        },
    }
