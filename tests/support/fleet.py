"""Many replicas, one world: a redis-server, a zenoh router and N ``cpgm serve`` processes.

Every replica is a real ``cpgm serve`` in zenoh client mode behind the router,
with ``CPGM_STORE_URL`` pointing at the redis-server (AOF on, ``appendfsync
always``), each with its own HTTP port. A test (or benchmark) can SIGKILL and
restart Redis, the router or any replica.
"""

from __future__ import annotations

import contextlib
import json
import re
import signal
from collections.abc import Iterator, Mapping
from pathlib import Path

from tests.support.live import LiveServer
from tests.support.net import free_port
from tests.support.redis import RedisServer
from tests.support.zenoh_router import RouterProcess

__all__ = ["Fleet", "fleet", "rss_bytes"]


class Fleet:
    """A redis-server, a zenoh router and the replicas; see :func:`fleet`."""

    def __init__(
        self, directory: Path, replicas: int, workers: int, env: Mapping[str, str] | None
    ) -> None:
        self.directory = directory
        self.redis = RedisServer(directory / "redis")
        self.router = RouterProcess(free_port(), directory)
        self.workers = workers
        self.prefix = "fleet:"
        self.env = {
            "CPGM_ZENOH_MODE": "client",
            "CPGM_ZENOH_CONNECT": json.dumps([self.router.endpoint]),
            "CPGM_ZENOH_LISTEN": "[]",
            "CPGM_STORE_URL": self.redis.url,
            "CPGM_STORE_PREFIX": self.prefix,
            "CPGM_STORE_HEALTH_INTERVAL_S": "0.1",
            **(env or {}),
        }
        self.count = replicas
        self.replicas: list[LiveServer] = []

    def start(self) -> Fleet:
        self.redis.start()
        self.router.start()
        self.replicas = [self.replica() for _ in range(self.count)]
        for replica in self.replicas:
            replica.wait_ready()
        return self

    def replica(self, env: Mapping[str, str] | None = None) -> LiveServer:
        """One more replica (not waited for)."""
        return LiveServer(self.directory, env={**self.env, **(env or {})}, workers=self.workers)

    def restart(self, index: int, sig: signal.Signals = signal.SIGKILL) -> LiveServer:
        """Stop replica ``index`` with ``sig`` and start a new one in its place (not waited)."""
        self.replicas[index].stop(sig=sig)
        self.replicas[index] = self.replica()
        return self.replicas[index]

    def close(self) -> None:
        for replica in self.replicas:
            with contextlib.suppress(AssertionError):
                replica.stop()
        self.router.stop()
        self.redis.stop()


@contextlib.contextmanager
def fleet(
    directory: Path, replicas: int = 3, workers: int = 1, env: Mapping[str, str] | None = None
) -> Iterator[Fleet]:
    """Start a fleet and stop every process of it at the end, whatever happened."""
    started = Fleet(directory, replicas, workers, env)
    try:
        yield started.start()
    finally:
        started.close()


_RSS = re.compile(r"^VmRSS:\s+(\d+) kB$", re.MULTILINE)


def rss_bytes(pid: int) -> int:
    """Resident memory of process ``pid`` now [bytes] (Linux ``/proc``)."""
    match = _RSS.search(Path(f"/proc/{pid}/status").read_text())
    if match is None:
        raise RuntimeError(f"no VmRSS for process {pid}")
    return int(match.group(1)) * 1024
