"""The client's error classes cover the service's whole error table."""

from __future__ import annotations

import pytest
from cpgm_client import InternalError, Overloaded, PlanningError, ServiceError, StoreUnavailable
from cpgm_client._errors import error_from_wire

import cpgm
import service.errors
from service.errors import ERROR_TABLE, describe


@pytest.mark.parametrize(("code", "status"), sorted(set(ERROR_TABLE.values())))
def test_every_code_of_the_service_has_its_class_and_status(code: str, status: int) -> None:
    exc = error_from_wire({"code": code, "message": "m", "details": {"a": 1}})
    assert isinstance(exc, ServiceError)
    assert not isinstance(exc, InternalError), f"{code} has no class of its own"
    assert (exc.code, exc.status, exc.message, exc.details) == (code, status, "m", {"a": 1})
    assert str(exc) == f"{code}: m"


def test_the_cores_planning_failures_are_planning_errors() -> None:
    for kind, (code, _) in ERROR_TABLE.items():
        # A cancelled search means a service shutting down: OVERLOADED, retried elsewhere.
        if issubclass(kind, cpgm.PlanningError) and kind is not cpgm.Cancelled:
            exc = error_from_wire({"code": code, "message": "m"})
            assert isinstance(exc, PlanningError), code


def test_overloaded_says_how_long_to_wait() -> None:
    info = describe(service.errors.Overloaded("busy"))
    exc = error_from_wire(info.body()["error"], info.status)
    assert isinstance(exc, Overloaded)
    assert exc.retry_after_s == float(info.headers["Retry-After"])


def test_store_unavailable_is_retried_like_overloaded() -> None:
    info = describe(service.errors.StoreUnavailable("Redis away", 3))
    exc = error_from_wire(info.body()["error"], info.status)
    assert isinstance(exc, StoreUnavailable)
    assert isinstance(exc, Overloaded)
    assert exc.retry_after_s == 3.0 == float(info.headers["Retry-After"])


def test_unknown_codes_and_statuses() -> None:
    exc = error_from_wire({"code": "NEW_CODE", "message": "m"}, 418)
    assert isinstance(exc, InternalError)
    assert (exc.code, exc.status) == ("NEW_CODE", 418)
    assert error_from_wire({}, 500).code == "INTERNAL_ERROR"
