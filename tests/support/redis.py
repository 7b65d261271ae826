"""A real ``redis-server`` on a free loopback port, in a directory of its own.

Debian's ``redis-server`` (``scripts/ensure-redis``, run by ``make test``), never
a stand-in. The server keeps its append-only file in ``directory`` with
``appendfsync always``, as compose and docs/deploy.md configure it, and no RDB
snapshots: after :meth:`RedisServer.kill` (SIGKILL), :meth:`RedisServer.start`
brings back exactly what the AOF holds, on the same port.

Run as a script (``python -m tests.support.redis DIR``) it starts one server in
``DIR`` and prints its URL, for trying the service by hand.
"""

from __future__ import annotations

import contextlib
import shutil
import signal
import socket
import ssl
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

from service.settings import StoreSettings
from tests.support.net import free_port, wait_until

__all__ = ["REDIS_SERVER", "RedisServer", "redis_server_path", "store_settings"]

REDIS_SERVER = "/usr/bin/redis-server"
START_TIMEOUT_S = 30.0


def redis_server_path() -> str:
    """The ``redis-server`` binary; fails with the command that installs it."""
    found = shutil.which("redis-server") or (REDIS_SERVER if Path(REDIS_SERVER).exists() else None)
    if found is None:
        raise AssertionError(
            "redis-server is missing: run scripts/ensure-redis (make test does), "
            "or apt-get install redis-server"
        )
    return found


class RedisServer:
    """One ``redis-server`` process on ``127.0.0.1:<port>`` with its AOF in ``directory``.

    ``extra`` adds ``redis.conf`` directives (``{"requirepass": "..."}``) on the
    command line. With ``tls`` (certificate, key and CA files) the port speaks TLS
    only and :attr:`url` is ``rediss://``. The server is not started until :meth:`start`.
    """

    def __init__(
        self,
        directory: Path,
        port: int | None = None,
        extra: dict[str, str] | None = None,
        tls: tuple[Path, Path, Path] | None = None,
    ) -> None:
        self.directory = directory
        self.directory.mkdir(parents=True, exist_ok=True)
        self.port = port or free_port()
        self.tls = tls
        scheme = "rediss" if tls else "redis"
        self.url = f"{scheme}://127.0.0.1:{self.port}/0"
        self.log_path = directory / "redis-server.log"
        self.extra = dict(extra or {})
        self.process: subprocess.Popen[bytes] | None = None
        self.starts = 0

    def command(self) -> list[str]:
        options = {
            "port": str(self.port),
            "bind": "127.0.0.1",
            "dir": str(self.directory),
            "daemonize": "no",
            # Durability as deployed: every write reaches the disk before its reply.
            "appendonly": "yes",
            "appendfsync": "always",
            "save": "",
            "logfile": "",
            "databases": "1",
        }
        if self.tls is not None:
            cert, key, ca = self.tls
            options.update(
                {
                    "port": "0",
                    "tls-port": str(self.port),
                    "tls-cert-file": str(cert),
                    "tls-key-file": str(key),
                    "tls-ca-cert-file": str(ca),
                    "tls-auth-clients": "no",
                }
            )
        options.update(self.extra)
        args = [redis_server_path()]
        for name, value in options.items():
            args += [f"--{name}", value]
        return args

    def start(self) -> RedisServer:
        """Start the server (again after :meth:`kill`), and wait until it answers PING.

        A restarted server loads its AOF before it answers anything but ``LOADING``.
        """
        assert self.process is None or self.process.poll() is not None, "already running"
        with self.log_path.open("ab") as log:
            self.process = subprocess.Popen(
                self.command(),
                cwd=self.directory,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        self.starts += 1
        wait_until(self._answers, START_TIMEOUT_S, f"redis-server on port {self.port}")
        return self

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def kill(self) -> None:
        """SIGKILL: no shutdown, no final fsync; only what the AOF holds survives."""
        if self.running:
            assert self.process is not None
            self.process.send_signal(signal.SIGKILL)
            self.process.wait(10)

    def stop(self) -> None:
        """SIGTERM (redis-server saves nothing more with ``save ""``), then SIGKILL if stuck."""
        if self.running:
            assert self.process is not None
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.kill()

    def restart(self) -> RedisServer:
        """SIGKILL, then start again from the AOF on the same port."""
        self.kill()
        return self.start()

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def ping(self) -> bool:
        """Whether the server answers ``PING`` with ``PONG`` (not ``LOADING``) now."""
        try:
            with contextlib.ExitStack() as stack:
                sock = stack.enter_context(
                    socket.create_connection(("127.0.0.1", self.port), timeout=0.5)
                )
                if self.tls is not None:
                    context = ssl.create_default_context(cafile=str(self.tls[2]))
                    context.check_hostname = False
                    sock = stack.enter_context(context.wrap_socket(sock))
                password = self.extra.get("requirepass")
                if password:
                    sock.sendall(_command("AUTH", password))
                    if not _read_line(sock).startswith(b"+OK"):
                        return False
                sock.sendall(_command("PING"))
                return _read_line(sock).startswith(b"+PONG")
        except OSError:
            return False

    def _answers(self) -> bool:
        if self.process is not None and self.process.poll() is not None:
            raise AssertionError(
                f"redis-server exited with {self.process.returncode}:\n{self.log_text()}"
            )
        return self.ping()

    def __enter__(self) -> RedisServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _command(*parts: str) -> bytes:
    encoded = [part.encode() for part in parts]
    out = [b"*%d\r\n" % len(encoded)]
    for part in encoded:
        out.append(b"$%d\r\n%s\r\n" % (len(part), part))
    return b"".join(out)


def _read_line(sock: socket.socket | ssl.SSLSocket) -> bytes:
    data = b""
    while not data.endswith(b"\r\n"):
        chunk = sock.recv(256)
        if not chunk:
            break
        data += chunk
    return data


def _serve(directory: str) -> None:
    server = RedisServer(Path(directory)).start()
    print(server.url, flush=True)
    try:
        while server.running:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


if __name__ == "__main__":
    _serve(sys.argv[1])


def store_settings(url: str, **overrides: Any) -> StoreSettings:
    """Store settings for a test: ``url``, a key prefix of its own, short bounds.

    Every field is explicit, so that no CPGM_STORE_* variable leaks in.
    """
    values: dict[str, Any] = {
        "url": url,
        "username": None,
        "password": None,
        "tls_ca_file": None,
        "prefix": f"test-{uuid.uuid4().hex[:12]}:",
        "connect_timeout_s": 0.5,
        "timeout_s": 1.0,
        "health_interval_s": 0.05,
        "retry_after_s": 1,
        "follow_block_ms": 200,
        "log_keep": 10_000,
        "max_record_bytes": 1 << 20,
    }
    values.update(overrides)
    return StoreSettings(**values)
