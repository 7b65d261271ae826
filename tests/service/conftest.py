"""Fixtures of the service tests: in-process services, zenoh client sessions, a real server."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh
from cpgm_client import zenoh_config as client_config

import cpgm
from tests.support.app import ServiceHandle, running_service
from tests.support.live import LiveServer
from tests.support.redis import RedisServer
from tests.support.settings import make_settings
from tests.support.zenoh import wait_for_queryable

StartService = Callable[..., ServiceHandle]


@pytest.fixture(scope="session", autouse=True)
def _no_cpgm_environment() -> Iterator[None]:
    """Settings read CPGM_* variables: a developer's own must not change what tests see."""
    with pytest.MonkeyPatch.context() as patch:
        for name in [n for n in os.environ if n.startswith("CPGM_")]:
            patch.delenv(name)
        yield


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernels() -> None:
    """Compile (or load) the kernels once, so that services in this process warm up at once."""
    cpgm.warmup()


@pytest.fixture(scope="module")
def service() -> Iterator[ServiceHandle]:
    """One service for a whole test module: default settings, two workers, zenoh on."""
    with running_service(make_settings()) as handle:
        yield handle


@pytest.fixture
def start_service() -> Iterator[StartService]:
    """Start a service with some settings changed; it is stopped when the test ends."""
    with contextlib.ExitStack() as stack:

        def start(**overrides: Any) -> ServiceHandle:
            return stack.enter_context(running_service(make_settings(**overrides)))

        yield start


@pytest.fixture(scope="session")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """One real ``cpgm serve`` process for the session (two workers)."""
    server = LiveServer(tmp_path_factory.mktemp("live-server"))
    try:
        server.wait_ready()
        yield server
    finally:
        code = server.stop()
    assert code == 0, server.log_text()


@pytest.fixture(scope="session")
def live_session(live_server: LiveServer) -> Iterator[zenoh.Session]:
    """A zenoh client session connected to the real server's embedded peer."""
    with zenoh.open(client_config(live_server.endpoint)) as session:
        for route in ("plan", "maps"):
            wait_for_queryable(session, f"cpgm/{route}")
        yield session


@pytest.fixture(scope="session")
def redis_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RedisServer]:
    """One real ``redis-server`` for the session (AOF on, in a temp dir); tests that
    kill it start their own. Tests keep apart by key prefix (``store_settings``)."""
    with RedisServer(tmp_path_factory.mktemp("redis")) as server:
        yield server
