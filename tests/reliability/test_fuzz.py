"""The fuzzer in ``make test``: a time-boxed run of :mod:`tests.reliability.fuzz`.

``CPGM_FUZZ_S`` sets the box (default 90 s, shared as ``fuzz.SHARES`` says: HTTP
routes, hostile map files, zenoh keys and attachments); ``make fuzz`` runs the same
for ten minutes.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.reliability.fuzz import SHARES, FuzzReport, _hypothesis, fuzzed_service, run
from tests.support.live import LiveServer

TIME_BOX_S = float(os.environ.get("CPGM_FUZZ_S", "90"))


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    with fuzzed_service(tmp_path_factory.mktemp("fuzz")) as server:
        yield server


def _problems(report: FuzzReport, server: LiveServer) -> list[str]:
    print(report.summary())
    problems = report.problems()
    if "Traceback" in server.log_text():
        problems.append("the server logged a traceback")
    return problems


def test_every_http_route_fuzzed_from_the_openapi_document_gets_no_5xx(
    fuzzed: LiveServer,
) -> None:
    report = run(fuzzed, {"http": TIME_BOX_S * SHARES["http"]})
    assert len(report.cases) == report.operations  # every operation of the document
    assert _problems(report, fuzzed) == []


def test_hostile_map_files_get_a_4xx_that_names_them(fuzzed: LiveServer) -> None:
    report = run(fuzzed, {"files": TIME_BOX_S * SHARES["files"]})
    assert sum(report.cases.values()) >= 20
    assert _problems(report, fuzzed) == []


def test_every_zenoh_key_and_attachment_gets_a_counted_reply(fuzzed: LiveServer) -> None:
    report = run(fuzzed, {"zenoh": TIME_BOX_S * SHARES["zenoh"]})
    assert len(report.cases) == 6  # every queryable
    assert _problems(report, fuzzed) == []


def test_each_round_draws_new_examples_even_under_the_ci_profile() -> None:
    drawn: list[set[int]] = []
    previous = settings.get_current_profile_name()
    settings.load_profile("ci")  # what hypothesis loads by itself wherever CI is set
    try:

        @given(st.integers(0, 2**62))
        @_hypothesis(5)
        def one_round(value: int) -> None:
            drawn[-1].add(value)

        for _ in range(2):
            drawn.append(set())
            one_round()
    finally:
        settings.load_profile(previous)
    assert drawn[0] != drawn[1]
