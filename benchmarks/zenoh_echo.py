"""A bare zenoh queryable in another process: the floor under the service's zenoh overhead.

The service section times a query to it in the same rounds as its zenoh query
to the service. The child answers every query on :data:`ECHO_KEY` with a fixed
payload as large as the service's answer, from a worker thread, as the service
does; what the service adds on top of this round trip is its own work.

Run as ``python -m benchmarks.zenoh_echo ENDPOINT BYTES`` by
:func:`start_echo_server`; it imports zenoh and the client library only.
"""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import zenoh
from cpgm_client import zenoh_config

from benchmarks.serving import zenoh_endpoint

__all__ = ["ECHO_KEY", "echo", "start_echo_server"]

ECHO_KEY = "floor/echo"
_ROOT = Path(__file__).resolve().parents[1]


def start_echo_server(reply_bytes: int) -> tuple[subprocess.Popen[str], str]:
    """A child process answering :data:`ECHO_KEY` with ``reply_bytes`` bytes; and its endpoint.

    Stop it with ``process.communicate("")``: it serves until its stdin closes.
    """
    endpoint = zenoh_endpoint()
    server = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.zenoh_echo", endpoint, str(reply_bytes)],
        cwd=_ROOT,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert server.stdout is not None
    if server.stdout.readline().strip() != "ready":
        server.kill()
        server.wait(10)
        raise RuntimeError("the zenoh echo server did not start")
    return server, endpoint


def echo(session: zenoh.Session) -> None:
    """One query/reply round trip with the echo server."""
    replies = list(session.get(ECHO_KEY, payload=b"{}", timeout=10))
    if not replies or replies[0].ok is None:
        raise RuntimeError("the zenoh echo server gave no reply")


def _serve(endpoint: str, reply_bytes: int) -> None:
    payload = b"x" * reply_bytes
    pool = ThreadPoolExecutor(1)

    def answer(query: zenoh.Query) -> None:
        with query:
            query.reply(ECHO_KEY, payload)

    with zenoh.open(zenoh_config(mode="peer", listen=endpoint)) as session:
        session.declare_queryable(ECHO_KEY, lambda q: pool.submit(answer, q), complete=True)
        print("ready", flush=True)
        sys.stdin.read()


if __name__ == "__main__":
    _serve(sys.argv[1], int(sys.argv[2]))
