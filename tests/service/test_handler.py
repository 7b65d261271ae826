"""PlanningService: the one handler behind both transports, used directly."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cpgm
from service.cache import Outcome
from service.handler import Call, PlanningService, Reply, Route
from service.metrics import ServiceMetrics
from service.store import MapStore
from tests.support.bodies import plan_body, small_grid
from tests.support.checks import Json
from tests.support.settings import make_settings


def make_service(cache_bytes: int = 1 << 30, **overrides: object) -> PlanningService:
    metrics = ServiceMetrics()
    return PlanningService(
        make_settings(zenoh_enabled=False, **overrides), MapStore(cache_bytes, metrics), metrics
    )


def handle(
    service: PlanningService,
    body: Json | bytes | None,
    route: Route = "plan",
    transport: str = "http",
    api_key: str | None = None,
    map_id: str | None = None,
) -> tuple[Reply, Json]:
    raw = body if body is None or isinstance(body, bytes) else json.dumps(body).encode()
    path = {} if map_id is None else {"map_id": map_id}
    reply = service.handle(Call(route, transport, "test", api_key=api_key, body=raw, path=path))
    return reply, json.loads(reply.body)


def test_a_plan_is_the_cores_plan() -> None:
    reply, body = handle(make_service(), plan_body(robot={"radius": 0.05}))
    assert reply.ok
    assert reply.status == 200
    cpgm_map = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(small_grid(), 0.1), cpgm.Robot.circle(0.05)
    )
    expected = cpgm.plan(cpgm_map, (0, 0), (5, 7))
    assert body["path"]["cells"] == expected.cells.tolist()
    assert body["metrics"]["cost"] == pytest.approx(expected.metrics.cost)
    assert body["cpgm_id"] == cpgm_map.cpgm_id


def test_a_failure_is_answered_alike_whichever_transport_asked() -> None:
    # The transport encodes it: zenoh adds "status" (tested with the transports).
    service = make_service()
    http, http_body = handle(service, plan_body(goal={"cell": [9, 9]}), transport="http")
    zenoh, zenoh_body = handle(service, plan_body(goal={"cell": [9, 9]}), transport="zenoh")
    assert http.status == zenoh.status == 422
    assert not http.ok
    assert http.error is not None
    assert http.error == zenoh.error
    assert http_body == zenoh_body
    assert set(http_body) == {"error"}
    assert json.loads(http.error.json(status=422)) == {**http_body, "status": 422}


def test_the_api_key_is_compared_exactly() -> None:
    service = make_service(api_key="k3y")
    assert handle(service, plan_body(), api_key="k3y")[0].status == 200
    for wrong in (None, "", "k3", "k3y ", "K3Y"):
        assert handle(service, plan_body(), api_key=wrong)[1]["error"]["code"] == "UNAUTHORIZED"


def test_the_body_limit_applies_to_every_transport() -> None:
    service = make_service(max_body_bytes=100)
    reply, body = handle(service, b"{" + b" " * 200 + b"}", transport="zenoh")
    assert reply.status == 413
    assert body["error"]["details"] == {"bytes": 202, "max_bytes": 100}


def test_map_info_of_an_unknown_map_is_map_not_found() -> None:
    reply, body = handle(make_service(), None, route="map_info", map_id="0" * 64)
    assert reply.status == 404
    assert body["error"]["code"] == "MAP_NOT_FOUND"


def test_map_info_checks_the_key_before_the_id() -> None:
    service = make_service(api_key="k3y")
    assert handle(service, None, route="map_info", map_id="z z")[0].status == 401
    assert handle(service, None, route="map_info", map_id="z z", api_key="k3y")[0].status == 422


class BrokenStore(MapStore):
    """A store whose builds fail unexpectedly (say, a bug or a full disk)."""

    def find_or_build(
        self, cpgm_id: str, occupancy: cpgm.OccupancyMap, build: Callable[[], cpgm.Cpgm]
    ) -> tuple[cpgm.Cpgm, Outcome]:
        raise RuntimeError("/var/lib/cpgm: no space left on device")


def test_an_unexpected_failure_is_a_500_that_leaks_nothing_and_is_logged(
    caplog: pytest.LogCaptureFixture,
) -> None:
    metrics = ServiceMetrics()
    service = PlanningService(make_settings(), BrokenStore(1 << 20, metrics), metrics)
    with caplog.at_level(logging.ERROR, logger="cpgm.request"):
        reply, body = handle(service, plan_body(), transport="zenoh")
    assert reply.status == 500
    assert body == {
        "error": {
            "code": "INTERNAL_ERROR",
            "message": "internal error",
            "details": {"type": "RuntimeError"},
        }
    }
    [record] = [r for r in caplog.records if r.levelno == logging.ERROR]
    assert record.exc_info is not None
    assert "no space left" in str(record.exc_info[1])


# ------------------------------------------------------- cache invariants
GRIDS = [
    small_grid(),
    [row[::-1] for row in small_grid()],
    [[0] * 8 for _ in range(6)],
    [[1 if (r + c) % 5 == 0 else 0 for c in range(8)] for r in range(6)],
]
RADII = [0.0, 0.05, 0.1]


def _pair_bytes() -> int:
    """The bytes of the biggest map plus one of its CPGMs."""
    sizes = []
    for grid in GRIDS:
        occupancy = cpgm.OccupancyMap.from_grid(grid, 0.1)
        for radius in RADII:
            cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(radius))
            sizes.append(occupancy.nbytes + cpgm_map.nbytes)
    return max(sizes)


PAIR_BYTES = _pair_bytes()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    budget_pairs=st.integers(1, 6),
    requests=st.lists(
        st.tuples(st.integers(0, len(GRIDS) - 1), st.integers(0, len(RADII) - 1), st.booleans()),
        min_size=1,
        max_size=25,
    ),
)
def test_every_cached_cpgm_has_its_map_cached_too(
    budget_pairs: int, requests: list[tuple[int, int, bool]]
) -> None:
    # With room for at least one map and CPGM, eviction never strands a CPGM without its
    # map, so a map_id the service just answered with can always be planned on again.
    service = make_service(cache_bytes=budget_pairs * PAIR_BYTES)
    store = service.store
    known: dict[int, str] = {}
    for grid_index, radius_index, by_id in requests:
        robot = {"radius": RADII[radius_index]}
        if by_id and grid_index in known:
            body: Json = {"map_id": known[grid_index], "robot": robot}
        else:
            body = {"map": {"grid": GRIDS[grid_index], "resolution": 0.1}, "robot": robot}
        reply, answer = handle(service, body, route="maps")
        if reply.status == 404:
            # Only a map evicted since it was last used may be missing.
            assert known[grid_index] not in {m.map_id for m in store.maps()}
            continue
        assert reply.status == 200, answer
        known[grid_index] = answer["map_id"]
        maps = {occupancy.map_id for occupancy in store.maps()}
        assert answer["map_id"] in maps
        for cpgm_map in store.cpgms():
            assert cpgm_map.map.map_id in maps
        assert store.nbytes <= store.max_bytes
