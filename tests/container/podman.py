"""Containers of the image under test, run with podman on the host network."""

from __future__ import annotations

import contextlib
import json
import os
import resource
import socket
import subprocess
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import httpx

# scripts/container-test removes whatever has this label when a run was killed
# before it could clean up after itself.
LABEL = "cpgm-container-test"
API_KEY = "container-test-key"
SERVICE_UID = 10001
PODMAN_TIMEOUT_S = 120.0
READY_TIMEOUT_S = float(os.environ.get("CPGM_TEST_READY_TIMEOUT", "120"))
ROS2_PLANNERS = {"GridBased": {"robot": {"radius": 0.1}}}
"""The containers' CPGM_ROS2_PLANNERS."""


class PodmanError(RuntimeError):
    pass


def podman(*args: str, timeout_s: float = PODMAN_TIMEOUT_S) -> str:
    """Run podman; its standard output, or PodmanError with its standard error."""
    result = subprocess.run(
        ["podman", *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )
    if result.returncode != 0:
        raise PodmanError(
            f"podman {' '.join(args)} exited with {result.returncode}: {result.stderr.strip()}"
        )
    return result.stdout


@dataclass(frozen=True)
class ImageConfig:
    user: str
    healthcheck: list[str] | None
    """The HEALTHCHECK's test: ``["CMD", argv...]`` or ``["CMD-SHELL", command]``."""


def image_config(image: str) -> ImageConfig:
    [inspected] = json.loads(podman("image", "inspect", image))
    # podman 4 reports the HEALTHCHECK beside the Config, not in it as Docker does.
    healthcheck = inspected.get("Healthcheck") or inspected["Config"].get("Healthcheck") or {}
    return ImageConfig(
        user=inspected["Config"].get("User", ""), healthcheck=healthcheck.get("Test")
    )


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def ulimit_options() -> list[str]:
    # podman's defaults for root (1048576 files, 4194304 processes) can only be
    # set with CAP_SYS_RESOURCE, which root lacks in some VMs and sandboxes
    # ("error setting rlimit type 7"): ask for no more than this process may have.
    options = []
    for name, limit, most in (
        ("nofile", resource.RLIMIT_NOFILE, 65536),
        ("nproc", resource.RLIMIT_NPROC, 4096),
    ):
        _, hard = resource.getrlimit(limit)
        value = most if hard == resource.RLIM_INFINITY else min(hard, most)
        options += ["--ulimit", f"{name}={value}:{value}"]
    return options


@dataclass(frozen=True)
class Container:
    """A running service container: HTTP and zenoh on 127.0.0.1, with an API key."""

    name: str
    http_port: int
    zenoh_port: int

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"

    @property
    def zenoh_endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.zenoh_port}"

    def exec(self, *command: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            ["podman", "exec", self.name, *command],
            capture_output=True,
            text=True,
            timeout=PODMAN_TIMEOUT_S,
            check=False,
        )

    def state(self) -> dict[str, Any]:
        [inspected] = json.loads(podman("container", "inspect", self.name))
        state: dict[str, Any] = inspected["State"]
        return state

    def exists(self) -> bool:
        command = ["podman", "container", "exists", self.name]
        return subprocess.run(command, timeout=PODMAN_TIMEOUT_S, check=False).returncode == 0

    def logs(self, lines: int = 80) -> str:
        return subprocess.run(
            ["podman", "logs", "--tail", str(lines), self.name],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=PODMAN_TIMEOUT_S,
            check=False,
        ).stdout

    def wait_ready(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            with contextlib.suppress(httpx.TransportError):
                if httpx.get(f"{self.base_url}/readyz", timeout=5.0).status_code == 200:
                    return
            if not self.state()["Running"]:
                raise AssertionError(f"the container exited before it was ready:\n{self.logs()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"/readyz did not answer 200 within {timeout_s} s")
            time.sleep(0.5)


@contextlib.contextmanager
def running(image: str, ready_timeout_s: float = READY_TIMEOUT_S) -> Iterator[Container]:
    """A container of ``image``, ready, and removed when the block ends, however it ends."""
    container = Container(
        f"{LABEL}-{uuid.uuid4().hex[:8]}", http_port=free_port(), zenoh_port=free_port()
    )
    try:
        podman(
            "run",
            "--detach",
            f"--name={container.name}",
            f"--label={LABEL}",
            "--network=host",
            *ulimit_options(),
            # podman runs HEALTHCHECKs from systemd timers, and there may be no
            # systemd: the tests run the image's HEALTHCHECK command themselves.
            "--no-healthcheck",
            "--cap-drop=all",
            "--security-opt=no-new-privileges",
            "--env=CPGM_HTTP_HOST=127.0.0.1",
            f"--env=CPGM_HTTP_PORT={container.http_port}",
            f'--env=CPGM_ZENOH_LISTEN=["{container.zenoh_endpoint}"]',
            f"--env=CPGM_API_KEY={API_KEY}",
            # The ROS 2 front end on the same session (tests/container/test_ros2.py).
            "--env=CPGM_ROS2_ENABLED=true",
            f"--env=CPGM_ROS2_PLANNERS={json.dumps(ROS2_PLANNERS)}",
            image,
        )
        container.wait_ready(ready_timeout_s)
        yield container
    finally:
        with contextlib.suppress(PodmanError):
            podman("rm", "--force", "--time=10", container.name)
