"""ServiceRuntime: readiness only after warm-up and declaration; everything closed at the end."""

from __future__ import annotations

import json
import threading

import pytest
import zenoh
from cpgm_client import zenoh_config as client_config

import cpgm
from service.api import create_app
from service.runtime import ServiceRuntime
from tests.support.app import AppClient
from tests.support.bodies import plan_body
from tests.support.net import wait_until
from tests.support.settings import make_settings
from tests.support.zenoh import wait_for_queryable, zenoh_ask, zenoh_replies


def ready_gauge(runtime: ServiceRuntime) -> float | None:
    return runtime.metrics.registry.get_sample_value("cpgm_ready")


def test_not_ready_until_warm_and_declared_then_not_ready_once_closed() -> None:
    runtime = ServiceRuntime(make_settings())
    try:
        assert [t.name for t in runtime.transports] == ["http", "zenoh"]
        assert not runtime.ready
        runtime.open()
        assert not runtime.ready
        assert not any(t.serving for t in runtime.transports)
        assert ready_gauge(runtime) == 0

        runtime.warm_up()
        assert runtime.kernels_warm
        assert all(t.serving for t in runtime.transports)
        assert runtime.ready
        assert ready_gauge(runtime) == 1
    finally:
        runtime.close()
    assert not runtime.ready
    assert not any(t.serving for t in runtime.transports)
    assert ready_gauge(runtime) == 0


def test_without_zenoh_warm_kernels_are_enough() -> None:
    runtime = ServiceRuntime(make_settings(zenoh_enabled=False))
    try:
        runtime.open()
        assert runtime.transport("zenoh") is None
        assert not runtime.ready
        runtime.warm_up()
        assert runtime.ready
    finally:
        runtime.close()


def test_a_warm_up_that_ends_after_close_declares_nothing() -> None:
    runtime = ServiceRuntime(make_settings())
    runtime.open()
    runtime.close()
    runtime.warm_up()  # e.g. the server stopped while compiling
    assert not any(t.serving for t in runtime.transports)
    assert not runtime.ready


def test_readyz_is_503_while_warming_up_and_200_after(monkeypatch: pytest.MonkeyPatch) -> None:
    # Hold the warm-up (as a cold numba cache would, for seconds) to look at the app meanwhile.
    gate = threading.Event()
    real_warmup = cpgm.warmup

    def slow_warmup() -> None:
        gate.wait(30)
        real_warmup()

    monkeypatch.setattr(cpgm, "warmup", slow_warmup)  # runtime calls cpgm.warmup()
    settings = make_settings()
    client = AppClient(create_app(settings))
    try:
        with zenoh.open(client_config(settings.zenoh.listen[0])) as session:
            starting = client.get("/readyz")
            assert starting.status_code == 503
            assert starting.json() == {
                "status": "starting",
                "kernels": False,
                "zenoh": False,
                "ros2": None,
                "named_maps": {"durable": False, "data_dir": None, "names": 0, "unrecovered": []},
                "store": None,
                "stuck_worker": False,
            }
            assert client.get("/healthz").status_code == 200
            # No queryable yet: a query gets no reply rather than a slow one.
            assert zenoh_replies(session, "cpgm/plan", b"{}", timeout_s=1) == []

            gate.set()
            wait_until(lambda: client.get("/readyz").status_code == 200, 30, "/readyz 200")
            assert client.get("/readyz").json() == {
                "status": "ready",
                "kernels": True,
                "zenoh": True,
                "ros2": None,
                "named_maps": {"durable": False, "data_dir": None, "names": 0, "unrecovered": []},
                "store": None,
                "stuck_worker": False,
            }
            wait_for_queryable(session, "cpgm/plan")
            assert zenoh_ask(session, "cpgm/plan", json.dumps(plan_body()).encode()).ok
    finally:
        gate.set()
        client.close()
