"""Schemathesis against the ASGI app's own OpenAPI document (bounded).

Every operation gets generated requests, valid and invalid; the app must never
answer 5xx, and every answer must be a documented status, with a documented
content type and a body that matches the documented schema.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, cast

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode
from schemathesis.python import asgi as schemathesis_asgi
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from service.api import create_app
from tests.service.test_http import EXPECTED_STATUSES
from tests.support.net import wait_until
from tests.support.settings import make_settings

CHECKS = [
    schemathesis.checks.not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
]


@pytest.fixture(scope="module")
def api_schema() -> Iterator[Any]:
    # Schemathesis runs the app's lifespan itself; zenoh plays no part in HTTP fuzzing.
    app = create_app(make_settings(zenoh_enabled=False, workers=2, max_cells=250_000))
    try:
        loaded = schemathesis.openapi.from_asgi("/openapi.json", app)  # starts the lifespan
        # not_a_server_error counts /readyz's 503 while warming up: start fuzzing once ready.
        with schemathesis_asgi.get_client(cast(Any, app)) as client:
            wait_until(lambda: client.get("/readyz").status_code == 200, 60, "/readyz 200")
        yield loaded
    finally:
        schemathesis_asgi.shutdown_lifespans()


def test_every_route_is_fuzzed(api_schema: Any) -> None:
    found = {
        (result.ok().path, result.ok().method.lower()) for result in api_schema.get_all_operations()
    }
    assert found == set(EXPECTED_STATUSES)


WITH_INPUT = [
    ("/maps", "post"),
    ("/maps/{name}", "get"),
    ("/maps/{map_id}/image.png", "get"),
    ("/maps/{name}/updates", "post"),
    ("/paths/validate", "post"),
    ("/plan", "post"),
    ("/plan/batch", "post"),
]
"""Operations with a body or parameters: the only ones invalid requests can be made for."""
CASES = [(path, method, GenerationMode.POSITIVE) for path, method in sorted(EXPECTED_STATUSES)] + [
    (path, method, GenerationMode.NEGATIVE) for path, method in WITH_INPUT
]


# Warnings stay errors: schema-valid extreme floats (1e308 radii, huge footprints,
# far-away points) must not make the core warn either.
@pytest.mark.parametrize(
    ("path", "method", "mode"), CASES, ids=[f"{m} {p} {g.value}" for p, m, g in CASES]
)
def test_the_api_answers_as_its_openapi_document_says(
    api_schema: Any, path: str, method: str, mode: GenerationMode
) -> None:
    operation = api_schema[path][method.upper()]
    # /readyz documents its 503 ("still starting"): schemathesis may call it on an
    # app whose lifespan it has just started again, while the kernels load.
    checks = CHECKS[1:] if path == "/readyz" else CHECKS

    @given(case=operation.as_strategy(generation_mode=mode))
    @settings(
        max_examples=30,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    def check(case: Any) -> None:
        case.call_and_validate(checks=checks)

    check()
