"""Real servers for the client's tests, the client over either transport, and the raw wire.

Two ``cpgm serve`` processes serve the whole session: ``server`` wants an API
key and has workers to spare; ``tight_server`` has one worker, no queue and a
cache of a few small maps, so that ``OVERLOADED`` and evictions are easy to cause.
What the client answers is compared with what the service answers when asked
directly (:meth:`Service.ask`).
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import httpx
import numpy as np
import numpy.typing as npt
import pytest
import zenoh
from cpgm_client import Client, HttpTransport, ZenohTransport, zenoh_config
from cpgm_client._protocol import Answer as WireAnswer
from cpgm_client._protocol import Request

from tests.support.app import http_answer
from tests.support.bodies import long_plan
from tests.support.checks import Answer, Json, Transport, metric_value
from tests.support.live import LiveServer
from tests.support.zenoh import QUERY_TIMEOUT_S, wait_for_queryable, zenoh_ask

API_KEY = "robot-7-key"
PREFIX = "cpgm"
TIGHT_CACHE_BYTES = 150_000
"""About two 60 x 60 maps with their CPGMs: a few more uploads evict the first."""

Connect = Callable[..., Client]


@dataclass
class Service:
    """A live server, and the wire as the service answers it without the client."""

    live: LiveServer
    api_key: str | None = None
    _session: zenoh.Session | None = field(default=None, repr=False)

    @property
    def url(self) -> str:
        return self.live.url

    @property
    def endpoint(self) -> str:
        return self.live.endpoint

    def session(self) -> zenoh.Session:
        if self._session is None:
            self._session = zenoh.open(zenoh_config(self.endpoint))
            wait_for_queryable(self._session, f"{PREFIX}/plan")
        return self._session

    def ask(self, transport: Transport, route: str, body: Json | None = None) -> Answer:
        """The service's answer to ``body`` on ``route`` (``maps/<id>``: a GET)."""
        payload = None if body is None else json.dumps(body).encode()
        if transport == "http":
            headers = {"Content-Type": "application/json"}
            if self.api_key is not None:
                headers["X-API-Key"] = self.api_key
            method = "POST" if body is not None else "GET"
            response = httpx.request(
                method, f"{self.url}/{route}", content=payload, headers=headers,
                timeout=QUERY_TIMEOUT_S,
            )  # fmt: skip
            return http_answer(response)
        attachment = None if self.api_key is None else {"api_key": self.api_key}
        return zenoh_ask(self.session(), f"{PREFIX}/{route}", payload, attachment)

    def metric(self, name: str, **labels: str) -> float:
        return metric_value(self.live.get("/metrics").text, name, **labels)

    def requests(self, code: str, route: str = "plan", transport: Transport = "http") -> float:
        """``cpgm_requests_total`` of one outcome."""
        return self.metric("cpgm_requests_total", transport=transport, route=route, code=code)

    def close(self) -> None:
        if self._session is not None:
            self._session.close()  # type: ignore[no-untyped-call]


@contextlib.contextmanager
def serving(log_dir: Path, api_key: str | None = None, **env: str) -> Iterator[Service]:
    """A live server with ``CPGM_*`` settings ``env``; it must exit cleanly at the end."""
    workers = int(env.pop("CPGM_WORKERS", "4"))
    live = LiveServer(log_dir, env=env, workers=workers)
    service = Service(live, api_key)
    try:
        live.wait_ready()
        yield service
    finally:
        service.close()
        code = live.stop()
    assert code == 0, live.log_text()


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """Four workers (a deadline test's search stops just after its caller gives up), and an
    API key."""
    with serving(tmp_path_factory.mktemp("client-server"), API_KEY, CPGM_API_KEY=API_KEY) as s:
        yield s


@pytest.fixture(scope="session")
def tight_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """One worker, no queue, a cache of a few small maps."""
    env = {
        "CPGM_WORKERS": "1",
        "CPGM_QUEUE_LIMIT": "0",
        "CPGM_CACHE_BYTES": str(TIGHT_CACHE_BYTES),
    }
    with serving(tmp_path_factory.mktemp("tight-server"), **env) as s:
        yield s


@pytest.fixture(params=["http", "zenoh"])
def transport(request: pytest.FixtureRequest) -> Transport:
    return cast(Transport, request.param)


def open_transport(service: Service, transport: Transport) -> HttpTransport | ZenohTransport:
    """A blocking transport to ``service``; over zenoh, once its queryables are seen."""
    if transport == "http":
        return HttpTransport(service.url)
    opened = ZenohTransport.open(service.endpoint, prefix=PREFIX)
    # A fresh session learns the queryables asynchronously; the client would retry,
    # but tests that count requests want the first query answered.
    wait_for_queryable(opened.session, f"{PREFIX}/plan")
    return opened


def open_client(service: Service, transport: Transport, **options: Any) -> Client:
    """A client of ``service`` over ``transport``, with the service's API key."""
    options.setdefault("api_key", service.api_key)
    return Client(open_transport(service, transport), **options)


@pytest.fixture
def connect(transport: Transport) -> Iterator[Connect]:
    """``connect(service, **options)``: a client over this test's transport, closed after it."""
    with contextlib.ExitStack() as stack:

        def connect(service: Service, **options: Any) -> Client:
            return stack.enter_context(open_client(service, transport, **options))

        yield connect


class Recording:
    """A transport that keeps what went through it."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.sent: list[Request] = []

    @property
    def endpoints(self) -> int:
        return int(self.inner.endpoints)

    def send(self, request: Request, timeout_s: float) -> WireAnswer:
        self.sent.append(request)
        answer: WireAnswer = self.inner.send(request, timeout_s)
        return answer

    def close(self) -> None:
        self.inner.close()

    def map_fields(self) -> list[str]:
        """For each request: ``map`` (sent inline) or ``map_id``."""
        return ["map" if "map" in (r.body or {}) else "map_id" for r in self.sent]


VOLATILE = frozenset({"cache", "build_ms", "search_ms"})
"""What may differ between two answers to the same request: timings and cache outcomes."""


def stable(value: Any) -> Any:
    """``value`` without :data:`VOLATILE` fields, at any depth."""
    if isinstance(value, dict):
        return {k: stable(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [stable(v) for v in value]
    return value


def square_map(size: int, seed: int) -> npt.NDArray[np.int8]:
    """A ``size`` x ``size`` map with a few obstacles; a different map for each seed."""
    grid = np.zeros((size, size), dtype=np.int8)
    rng = np.random.default_rng(seed)
    grid[rng.integers(1, size - 1, 8), rng.integers(1, size - 1, 8)] = 1
    grid[0, 0] = grid[-1, -1] = 0
    return grid


def busy_plan(size: int = 2000) -> dict[str, Any]:
    """``Client.plan`` arguments of a plan long by construction (:func:`long_plan`: 65
    legs of ``size**2`` expansions each): its caller's deadline, or a disconnect, ends it."""
    slow = long_plan(size)
    return {
        "map": np.zeros((size, size), dtype=np.int8),
        "start": tuple(slow["start"]["cell"]),
        "goal": tuple(slow["goal"]["cell"]),
        "via": [tuple(point["cell"]) for point in slow["via"]],
        "robot": 0.0,
        "planner": slow["planner"],
    }
