"""Every error code of docs/api.md's table, on both transports, and the one table behind them.

Each failure is sent over HTTP and over zenoh to the same running service: both
must answer ``{"error": {"code", "message", "details"}}`` with the code's HTTP
status, and the zenoh error reply must be the same body plus ``"status"``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import pydantic
import pytest

import cpgm
from service import errors, models
from service.errors import ERROR_TABLE, describe
from tests.service.conftest import StartService
from tests.support.app import ServiceHandle, running_service
from tests.support.bodies import long_plan, open_map, plan_body, small_grid
from tests.support.checks import (
    TRANSPORTS,
    Answer,
    Json,
    Transport,
    assert_error,
    metric_value,
    strict_json,
)
from tests.support.net import wait_until
from tests.support.settings import make_settings
from tests.support.zenoh import zenoh_ask

DOCUMENTED_TABLE = {
    "VALIDATION_ERROR": 422,
    "START_OUT_OF_BOUNDS": 422,
    "GOAL_OUT_OF_BOUNDS": 422,
    "START_BLOCKED": 422,
    "GOAL_BLOCKED": 422,
    "NO_PATH": 422,
    "TIMEOUT": 422,
    "EXPANSION_LIMIT": 422,
    "MAP_NOT_FOUND": 404,
    "VERSION_CONFLICT": 409,
    "PAYLOAD_TOO_LARGE": 413,
    "UNAUTHORIZED": 401,
    "OVERLOADED": 503,
    "STORE_UNAVAILABLE": 503,
}
"""The contract's error table, typed in from docs/api.md (not read from the code)."""

HTTP_ONLY = {
    "NOT_FOUND": 404,
    "METHOD_NOT_ALLOWED": 405,
    "BAD_REQUEST": 400,
    "UNSUPPORTED_MEDIA_TYPE": 415,
    "REQUEST_TIMEOUT": 408,
    "CLIENT_DISCONNECTED": 499,
}
"""Codes only the HTTP server gives: no route, wrong method, an unreadable request, a
body of a content type or encoding the route does not take (zenoh payloads are JSON)."""


def ask_both(
    handle: ServiceHandle, route: str, body: Json | bytes | None, **kwargs: Any
) -> dict[Transport, Answer]:
    assert route in ("plan", "maps")
    return {t: handle.ask(t, route, body, **kwargs) for t in TRANSPORTS}  # type: ignore[arg-type]


def assert_same_error(
    answers: dict[Transport, Answer], code: str, *, same_details: bool = True
) -> Json:
    """Both transports answer ``code`` with its status; zenoh's body is HTTP's plus status."""
    status = DOCUMENTED_TABLE[code]
    details = {t: assert_error(answers[t], code, status) for t in TRANSPORTS}
    http, zenoh = answers["http"].body, answers["zenoh"].body
    if same_details:
        assert zenoh == {**http, "status": status}
    return details["http"]


# ------------------------------------------------------------------ the table
def test_the_table_maps_every_code_to_its_http_status() -> None:
    assert dict(ERROR_TABLE.values()) == DOCUMENTED_TABLE | HTTP_ONLY


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (cpgm.InvalidInput("mu1 + mu2 must equal 1"), "VALIDATION_ERROR"),
        (cpgm.StartOutOfBounds("out"), "START_OUT_OF_BOUNDS"),
        (cpgm.GoalOutOfBounds("out"), "GOAL_OUT_OF_BOUNDS"),
        (cpgm.StartBlocked("blocked", zone="fatal"), "START_BLOCKED"),
        (cpgm.GoalBlocked("blocked", zone="obstacle"), "GOAL_BLOCKED"),
        (cpgm.NoPath("none", expanded=3), "NO_PATH"),
        (cpgm.Timeout("late", expanded=10), "TIMEOUT"),
        (cpgm.ExpansionLimit("many", expanded=10), "EXPANSION_LIMIT"),
        (errors.MapNotFound("gone"), "MAP_NOT_FOUND"),
        (errors.PayloadTooLarge("big"), "PAYLOAD_TOO_LARGE"),
        (errors.Unauthorized("who"), "UNAUTHORIZED"),
        (errors.Overloaded("busy"), "OVERLOADED"),
        (errors.StoreUnavailable("away", 2), "STORE_UNAVAILABLE"),
        (errors.RequestValidationError("not JSON"), "VALIDATION_ERROR"),
    ],
)
def test_describe_maps_each_error_to_its_code_status_and_details(
    error: Exception, code: str
) -> None:
    info = describe(error)
    assert (info.code, info.status) == (code, DOCUMENTED_TABLE[code])
    assert info.message == str(error)
    assert info.body() == {"error": {"code": code, "message": str(error), "details": info.details}}


def test_details_carry_the_cores_fields() -> None:
    info = describe(
        cpgm.GoalBlocked("goal cell [1, 2] is in zone fatal", zone="fatal", cell=[1, 2])
    )
    assert info.details == {"zone": "fatal", "cell": [1, 2]}
    assert describe(cpgm.Timeout("late", expanded=7)).details == {"expanded": 7}


def test_a_subclass_is_looked_up_along_its_mro() -> None:
    class VeryLate(cpgm.Timeout):
        pass

    assert describe(VeryLate("later still", expanded=1)).code == "TIMEOUT"


def test_an_unexpected_exception_is_an_internal_error_that_leaks_nothing() -> None:
    info = describe(KeyError("/secret/path"))
    assert (info.code, info.status) == ("INTERNAL_ERROR", 500)
    assert "secret" not in json.dumps(info.body())
    assert info.details == {"type": "KeyError"}


def test_non_finite_details_become_null_so_the_body_stays_json() -> None:
    error = cpgm.InvalidInput(
        "robot radii must be finite",
        inscribed_radius=float("nan"),
        nested={"bounds": [float("-inf"), 1.5, (float("inf"), 2)]},
    )
    info = describe(error)
    assert info.details == {"inscribed_radius": None, "nested": {"bounds": [None, 1.5, [None, 2]]}}
    for body in (info.json(), info.json(status=info.status)):
        assert strict_json(body)["error"]["details"]["inscribed_radius"] is None


def test_a_footprint_that_overflows_is_a_validation_error_in_valid_json(
    service: ServiceHandle,
) -> None:
    # Finite coordinates whose squares would overflow: refused before any arithmetic.
    huge = 1e200
    body = plan_body(
        robot={"footprint": [[huge, huge], [-huge, huge], [-huge, -huge], [huge, -huge]]}
    )
    details = assert_same_error(ask_both(service, "plan", body), "VALIDATION_ERROR")
    assert all(v is None or math.isfinite(v) for v in details.values() if isinstance(v, float))


def test_overloaded_says_when_to_retry() -> None:
    info = describe(errors.Overloaded("busy", workers=1, queued=0))
    assert info.headers == {"Retry-After": str(errors.Overloaded.retry_after_s)}
    assert info.details["retry_after_s"] == errors.Overloaded.retry_after_s


def test_store_unavailable_says_its_own_retry_after_and_is_no_bug() -> None:
    info = describe(errors.StoreUnavailable("Redis away", 7, store="unavailable"))
    assert (info.code, info.status) == ("STORE_UNAVAILABLE", 503)
    assert info.headers == {"Retry-After": "7"}
    assert info.details == {"retry_after_s": 7, "store": "unavailable"}
    assert not info.internal


def test_schema_errors_list_where_and_why_without_echoing_the_input() -> None:
    with pytest.raises(pydantic.ValidationError) as raised:
        models.PlanRequest.model_validate_json(
            json.dumps(plan_body(start={"cell": [False, 0]}, secret_field="hunter2"))
        )
    info = describe(raised.value)
    assert (info.code, info.status) == ("VALIDATION_ERROR", 422)
    assert "hunter2" not in json.dumps(info.body())
    locations = [tuple(e["loc"]) for e in info.details["errors"]]
    assert ("secret_field",) in locations
    assert ("start", "cell", "cell", 0) in locations
    assert all(set(e) == {"loc", "msg", "type"} for e in info.details["errors"])


def test_a_typo_in_a_point_is_one_error_that_shows_both_forms() -> None:
    with pytest.raises(pydantic.ValidationError) as raised:
        models.PlanRequest.model_validate_json(json.dumps(plan_body(goal={"cel": [5, 7]})))
    info = describe(raised.value)
    assert info.message == "request does not match the schema (1 error)"
    (error,) = info.details["errors"]
    assert error["loc"] == ["goal"]
    assert '{"cell": [row, col]} or {"x": .., "y": ..}' in error["msg"]


# --------------------------------------------------------- VALIDATION_ERROR
def _with(change: Callable[[Json], object], base: Json | None = None) -> Json:
    """A copy of ``base`` (default: a valid plan body) changed in one place."""
    body: Json = json.loads(json.dumps(base or plan_body()))
    change(body)
    return body


@dataclass(frozen=True)
class Invalid:
    body: Json | bytes | None
    loc: tuple[Any, ...] | None = None
    """A location that must be among details.errors (schema errors)."""
    details: Json = field(default_factory=dict)
    """Items that must be in details (errors found after the schema)."""
    route: str = "plan"


HUGE = json.dumps(plan_body()).replace('"resolution": 0.1', '"resolution": 1e400').encode()
NAN = json.dumps(plan_body()).replace('"resolution": 0.1', '"resolution": NaN').encode()
assert HUGE != NAN != json.dumps(plan_body()).encode()

INVALID = {
    "false for an int": Invalid(
        _with(lambda b: b["start"].update(cell=[False, 0])), loc=("start", "cell", "cell", 0)
    ),
    "0 for a bool": Invalid(
        _with(lambda b: b.update(planner={"diagonal": 0})), loc=("planner", "diagonal")
    ),
    "'1' for a float": Invalid(
        _with(lambda b: b["map"].update(resolution="1")), loc=("map", "grid", "resolution")
    ),
    "'5' for an int": Invalid(
        _with(lambda b: b.update(planner={"max_expansions": "5"})),
        loc=("planner", "max_expansions"),
    ),
    "a float for an int": Invalid(
        _with(lambda b: b["goal"].update(cell=[5.0, 7])), loc=("goal", "cell", "cell", 0)
    ),
    "unknown top-level field": Invalid(_with(lambda b: b.update(colour="red")), loc=("colour",)),
    "unknown nested field": Invalid(
        _with(lambda b: b.update(planner={"mu1": 0.3, "mu2": 0.7, "mu3": 0.0})),
        loc=("planner", "mu3"),
    ),
    "mu1 + mu2 != 1": Invalid(
        _with(lambda b: b.update(planner={"mu1": 0.5, "mu2": 0.6})),
        details={"mu1": 0.5, "mu2": 0.6},
    ),
    "Ri > Rw": Invalid(
        _with(lambda b: b.update(robot={"inscribed_radius": 0.3, "circumscribed_radius": 0.2})),
        details={"inscribed_radius": 0.3, "circumscribed_radius": 0.2},
    ),
    "negative radius": Invalid(
        _with(lambda b: b.update(robot={"radius": -0.1})), loc=("robot", "radius", "radius")
    ),
    "footprint around another point": Invalid(
        _with(lambda b: b.update(robot={"footprint": [[1, 1], [2, 1], [2, 2]]}))
    ),
    "ragged grid": Invalid(_with(lambda b: b["map"].update(grid=[[0, 0, 0], [0, 0]]))),
    "grid value other than 0, 1, -1": Invalid(
        _with(lambda b: b["map"].update(grid=[[0, 0], [2, 0]])),
        details={"cell": [1, 0], "value": 2},
    ),
    "data length != width * height": Invalid(
        _with(
            lambda b: b.update(
                map={"data": [0, 0, 0, 0, 0], "width": 3, "height": 2, "resolution": 0.05}
            )
        ),
        details={"length": 5, "width": 3, "height": 2},
    ),
    "base64 data length != width * height": Invalid(
        _with(
            lambda b: b.update(
                map={"data": "AAAAAAA=", "width": 3, "height": 2, "resolution": 0.05}
            )
        ),
        details={"length": 5},
    ),
    "data value out of range": Invalid(
        _with(
            lambda b: b.update(
                map={"data": [0, 0, 0, 0, 0, 101], "width": 3, "height": 2, "resolution": 0.05}
            )
        ),
    ),
    "data not base64": Invalid(
        _with(
            lambda b: b.update(
                map={"data": "not base64!", "width": 3, "height": 2, "resolution": 0.05}
            )
        )
    ),
    "a huge number (infinite as a double)": Invalid(HUGE, loc=("map", "grid", "resolution")),
    "NaN (not JSON, but some encoders write it)": Invalid(NAN, loc=("map", "grid", "resolution")),
    "both map and map_id": Invalid(_with(lambda b: b.update(map_id="0" * 64)), loc=()),
    "neither map nor map_id": Invalid(_with(lambda b: b.pop("map")), loc=()),
    "malformed map_id": Invalid(
        _with(lambda b: (b.pop("map"), b.update(map_id="xyz"))), loc=("map_id",)
    ),
    "unknown layer": Invalid(_with(lambda b: b.update(layers=["cost"])), loc=("layers", 0)),
    "unknown cpgm mode": Invalid(
        _with(lambda b: b.update(cpgm={"mode": "gaussian"})), loc=("cpgm", "mode")
    ),
    "start missing": Invalid(_with(lambda b: b.pop("start")), loc=("start",)),
    "zero resolution": Invalid(
        _with(lambda b: b["map"].update(resolution=0)), loc=("map", "grid", "resolution")
    ),
    "start on /maps": Invalid(
        _with(lambda b: (b.pop("goal"), b.pop("planner", None))), loc=("start",), route="maps"
    ),
    "not JSON": Invalid(b'{"map": {"grid": [[0]]'),
    "JSON but not an object": Invalid(b"[1, 2, 3]", loc=()),
    "empty body": Invalid(b""),
    "no body at all": Invalid(None),
}


@pytest.mark.parametrize("case", INVALID.values(), ids=INVALID.keys())
def test_invalid_requests_are_validation_errors_on_both_transports(
    service: ServiceHandle, case: Invalid
) -> None:
    if case.body is None:
        # HTTP always has a body, if empty; zenoh queries can come without a payload.
        answers = {
            "zenoh": service.ask("zenoh", "plan", None),
            "http": service.ask("http", "plan", b""),
        }
        both = {t: assert_error(a, "VALIDATION_ERROR", 422) for t, a in answers.items()}
        assert both["http"] == both["zenoh"]
        return
    details = assert_same_error(ask_both(service, case.route, case.body), "VALIDATION_ERROR")
    if case.loc is not None:
        assert case.loc in [tuple(e["loc"]) for e in details["errors"]], details
    for name, value in case.details.items():
        assert details[name] == value


def test_a_valid_body_of_each_kind_passes(service: ServiceHandle) -> None:
    # The invalid cases above differ from these in one place only: they fail for that reason.
    assert service.ask("http", "plan", plan_body()).status == 200
    assert (
        service.ask(
            "http", "plan", _with(lambda b: b.update(planner={"mu1": 0.4, "mu2": 0.6}))
        ).status
        == 200
    )
    data = {"data": [0, 0, 0, 0, 0, 100], "width": 3, "height": 2, "resolution": 0.05}
    assert service.ask("http", "plan", plan_body(data, goal={"cell": [1, 1]})).status == 200


def test_a_malformed_attachment_gets_an_error_reply(service: ServiceHandle) -> None:
    assert service.session is not None
    for attachment in (b"not json", b"[1, 2]", b'"api_key"'):
        answer = zenoh_ask(
            service.session, "cpgm/plan", json.dumps(plan_body()).encode(), attachment
        )
        details = assert_error(answer, "VALIDATION_ERROR", 422)
        assert details == {}
        assert "attachment" in answer.body["error"]["message"]


# ---------------------------------------------------------- planning failures
@dataclass(frozen=True)
class Failure:
    body: Json
    code: str
    details: Json = field(default_factory=dict)


# A one-cell gap in a wall: free for a point robot; for Rw = 0.1 m the gap cell is 0.1 m
# from the wall on either side (fatal), the start and goal 0.2 m from it.
GAP = [[0, 0, 0, 0, 0], [0, 0, 0, 0, 0], [1, 1, 0, 1, 1], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]

# small_grid() at 0.1 m/cell:     row 2: cols 2-5 occupied; rows 3-4: col 5 occupied.
FAILURES = {
    "start cell below the grid": Failure(
        plan_body(start={"cell": [6, 0]}), "START_OUT_OF_BOUNDS", {"cell": [6, 0], "shape": [6, 8]}
    ),
    "start cell at a negative column": Failure(
        plan_body(start={"cell": [0, -1]}), "START_OUT_OF_BOUNDS"
    ),
    "start point left of the origin": Failure(
        plan_body(start={"x": -0.05, "y": 0.05}), "START_OUT_OF_BOUNDS", {"cell": [0, -1]}
    ),
    "goal cell right of the grid": Failure(
        plan_body(goal={"cell": [0, 8]}), "GOAL_OUT_OF_BOUNDS", {"cell": [0, 8]}
    ),
    "goal point above the grid": Failure(
        plan_body(goal={"x": 0.05, "y": 0.65}), "GOAL_OUT_OF_BOUNDS", {"cell": [6, 0]}
    ),
    "start on an obstacle": Failure(
        plan_body(start={"cell": [2, 2]}), "START_BLOCKED", {"zone": "obstacle"}
    ),
    # [1, 2] is 0.1 m from the obstacle at [2, 2]: D <= Rw = 0.1 is fatal.
    "start in the fatal zone": Failure(
        plan_body(robot={"radius": 0.1}, start={"cell": [1, 2]}), "START_BLOCKED", {"zone": "fatal"}
    ),
    "goal on an obstacle": Failure(
        plan_body(goal={"cell": [4, 5]}), "GOAL_BLOCKED", {"zone": "obstacle"}
    ),
    "goal point in the fatal zone": Failure(
        plan_body(robot={"radius": 0.1}, goal={"x": 0.45, "y": 0.35}),
        "GOAL_BLOCKED",
        {"zone": "fatal"},
    ),
    "goal behind a wall": Failure(
        plan_body(
            {"grid": [[0, 1, 0], [0, 1, 0], [0, 1, 0]], "resolution": 0.05}, goal={"cell": [0, 2]}
        ),
        "NO_PATH",
        {"reason": "separate_regions"},
    ),
    # The gap cell [2, 2] is 0.1 m from the wall: the robot would need Rw below 0.1 m.
    "gap narrower than the robot": Failure(
        plan_body(
            {"grid": GAP, "resolution": 0.1},
            robot={"inscribed_radius": 0.0, "circumscribed_radius": 0.1},
            goal={"cell": [4, 4]},
        ),
        "NO_PATH",
        {"reason": "too_wide", "narrowest_gap_m": 0.1, "largest_radius_m": 0.1},
    ),
    # Corner to corner takes at least 8 cells on the path, so 3 expansions cannot reach it.
    "expansion limit": Failure(
        plan_body(planner={"max_expansions": 3}),
        "EXPANSION_LIMIT",
        {"max_expansions": 3, "expanded": 3},
    ),
    "unknown map_id": Failure(plan_body(map_id="0" * 64), "MAP_NOT_FOUND", {"map_id": "0" * 64}),
}


@pytest.mark.parametrize("case", FAILURES.values(), ids=FAILURES.keys())
def test_planning_failures_on_both_transports(service: ServiceHandle, case: Failure) -> None:
    details = assert_same_error(ask_both(service, "plan", case.body), case.code)
    for name, value in case.details.items():
        assert details[name] == value, details


def test_the_gap_is_passable_for_a_point_robot(service: ServiceHandle) -> None:
    body = FAILURES["gap narrower than the robot"].body
    answer = service.ask("http", "plan", {**body, "robot": {"radius": 0.0}})
    assert answer.status == 200
    assert [2, 2] in answer.body["path"]["cells"]


def test_an_unknown_map_id_on_maps_and_on_get(service: ServiceHandle) -> None:
    body = {"map_id": "f" * 64, "robot": {"radius": 0.1}}
    assert_same_error(ask_both(service, "maps", body), "MAP_NOT_FOUND")
    response = service.client.get(f"/maps/{'f' * 64}")
    assert response.status_code == 404
    assert response.json()["error"]["code"] == "MAP_NOT_FOUND"


LONG_SIDE = 2000


def test_timeout_on_both_transports(service: ServiceHandle) -> None:
    upload = service.ask("http", "maps", {"map": open_map(LONG_SIDE), "robot": {"radius": 0.0}})
    assert upload.status == 200, upload.body
    body = {
        "map_id": upload.body["map_id"],
        "robot": {"radius": 0.0},
        **long_plan(LONG_SIDE, legs=1, timeout_ms=1.0),
    }
    details = assert_same_error(ask_both(service, "plan", body), "TIMEOUT", same_details=False)
    # Far fewer than the ~4 million cells the whole search would take.
    assert 0 < details["expanded"] < 3_900_000


# --------------------------------------------------------- PAYLOAD_TOO_LARGE
@pytest.fixture(scope="module")
def limited() -> Iterator[ServiceHandle]:
    with running_service(make_settings(max_body_bytes=4096, max_cells=100)) as handle:
        yield handle


def test_a_body_over_the_byte_limit_on_both_transports(limited: ServiceHandle) -> None:
    body = plan_body({"grid": [[0] * 40] * 40, "resolution": 0.05})
    size = len(json.dumps(body).encode())
    assert size > 4096
    details = assert_same_error(ask_both(limited, "plan", body), "PAYLOAD_TOO_LARGE")
    assert details["max_bytes"] == 4096
    assert details["bytes"] == size


def test_a_grid_over_the_cell_limit_on_both_transports(limited: ServiceHandle) -> None:
    grid = [[0] * 10 for _ in range(11)]
    details = assert_same_error(
        ask_both(limited, "plan", plan_body({"grid": grid, "resolution": 0.05})),
        "PAYLOAD_TOO_LARGE",
    )
    assert details == {"cells": 110, "max_cells": 100}
    data = {"data": [0] * 120, "width": 20, "height": 6, "resolution": 0.05}
    details = assert_same_error(
        ask_both(limited, "maps", {"map": data, "robot": {"radius": 0}}), "PAYLOAD_TOO_LARGE"
    )
    assert details == {"cells": 120, "max_cells": 100}


def test_a_grid_at_the_cell_limit_is_accepted(limited: ServiceHandle) -> None:
    body = plan_body(
        {"grid": [[0] * 10 for _ in range(10)], "resolution": 0.05}, goal={"cell": [9, 9]}
    )
    for transport in TRANSPORTS:
        assert limited.ask(transport, "plan", body).status == 200


# -------------------------------------------------------------- UNAUTHORIZED
@pytest.fixture(scope="module")
def keyed() -> Iterator[ServiceHandle]:
    with running_service(make_settings(api_key="s3cret")) as handle:
        yield handle


@pytest.mark.parametrize("route", ["plan", "maps"])
@pytest.mark.parametrize("key", [None, "wrong", "", "s3cret "])
def test_a_missing_or_wrong_key_is_unauthorized_on_both_transports(
    keyed: ServiceHandle, route: str, key: str | None
) -> None:
    body: Json = (
        plan_body()
        if route == "plan"
        else {"map": {"grid": small_grid(), "resolution": 0.1}, "robot": {"radius": 0}}
    )
    assert_same_error(ask_both(keyed, route, body, api_key=key), "UNAUTHORIZED")


def test_the_right_key_is_let_in_on_both_transports(keyed: ServiceHandle) -> None:
    for transport in TRANSPORTS:
        answer = keyed.ask(transport, "plan", plan_body(), api_key="s3cret")
        assert answer.status == 200, answer.body
    map_id = answer.body["map_id"]
    assert keyed.client.get(f"/maps/{map_id}").status_code == 401
    assert keyed.client.get(f"/maps/{map_id}", headers={"X-API-Key": "nope"}).status_code == 401
    assert keyed.client.get(f"/maps/{map_id}", headers={"X-API-Key": "s3cret"}).status_code == 200


def test_the_key_is_checked_before_the_body(keyed: ServiceHandle) -> None:
    # Even a body that is not JSON is refused for its key first: nothing is parsed for strangers.
    assert_same_error(ask_both(keyed, "plan", b"{garbage"), "UNAUTHORIZED")


def test_health_and_metrics_need_no_key(keyed: ServiceHandle) -> None:
    for path in ("/healthz", "/readyz", "/metrics"):
        assert keyed.client.get(path).status_code == 200


# ---------------------------------------------------------------- OVERLOADED
BUSY_MS = 3000.0
"""How long the long plan keeps the only worker busy: its querier's deadline [ms]."""


def test_overloaded_on_both_transports_while_the_only_worker_is_busy(
    start_service: StartService,
) -> None:
    handle = start_service(workers=1, queue_limit=0)
    upload = handle.ask("http", "maps", {"map": open_map(LONG_SIDE), "robot": {"radius": 0.0}})
    assert upload.status == 200
    # Long by construction: only its querier's deadline ends it, BUSY_MS from now.
    long_body = {"map_id": upload.body["map_id"], "robot": {"radius": 0.0}, **long_plan(LONG_SIDE)}
    assert handle.session is not None
    pool = handle.runtime.pool
    with ThreadPoolExecutor(1) as thread:
        running: Future[Answer] = thread.submit(
            zenoh_ask,
            handle.session,
            handle.key("plan"),
            json.dumps(long_body).encode(),
            {"request_id": "long", "timeout_ms": BUSY_MS},
            BUSY_MS / 1e3 + 30,
        )
        wait_until(lambda: pool.admitted == 1 or running.done(), 30, "the long plan to be admitted")
        assert not running.done()

        answers = ask_both(handle, "plan", plan_body())
        on_get = handle.client.get(f"/maps/{upload.body['map_id']}")
        still_running = not running.done()
        long_answer = running.result(BUSY_MS / 1e3 + 60)

    assert still_running, "the long plan ended before the others were refused"
    details = assert_same_error(answers, "OVERLOADED")
    assert details["workers"] == 1
    assert details["queued"] == 0
    retry_after = answers["http"].headers["retry-after"]
    assert retry_after.isdigit()
    assert int(retry_after) >= 1
    assert on_get.status_code == 503
    assert on_get.headers["retry-after"] == retry_after
    # The long plan itself ran until its deadline, and once it is done work is admitted again.
    assert_error(long_answer, "TIMEOUT", 422)
    for transport in TRANSPORTS:
        assert handle.ask(transport, "plan", plan_body()).status == 200
    text = handle.metrics_text()
    assert (
        metric_value(text, "cpgm_requests_total", transport="http", route="plan", code="OVERLOADED")
        == 1
    )
    assert (
        metric_value(
            text, "cpgm_requests_total", transport="zenoh", route="plan", code="OVERLOADED"
        )
        == 1
    )
