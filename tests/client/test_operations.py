"""The client's own table of operations is the service's (the client cannot import it)."""

from __future__ import annotations

from cpgm_client._protocol import OPERATIONS as CLIENT_OPERATIONS

from service.operations import by_name


def test_each_operation_the_client_uses_is_served_where_the_client_asks() -> None:
    assert CLIENT_OPERATIONS
    for route, (method, path, key) in CLIENT_OPERATIONS.items():
        served = by_name(route)
        assert served is not None, f"the service has no operation {route!r}"
        assert (method, path, key) == (served.method, served.path, served.key), route
