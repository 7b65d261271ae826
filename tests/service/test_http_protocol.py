"""service/http_protocol.py is written against a private part of uvicorn: this says when it moves.

The protocol subclasses uvicorn's ``HttpToolsProtocol``, copies its
``data_received`` and reads its fields. uvicorn does not promise any of that, so
the digests below are those of the methods as the protocol was written against
them (uvicorn 0.57.0); a release that changes one fails here, naming it. Then:
read uvicorn's change, fix ``service/http_protocol.py`` if it needs it, run
tests/reliability (the slowloris and bad-request rows), and record the new digests
and the new upper bound of uvicorn in pyproject.toml.
"""

from __future__ import annotations

import hashlib
import inspect

import uvicorn
from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from service.http_protocol import UVICORN_SURFACE

WRITTEN_AGAINST = {
    "__init__": "630600ea5cd7f6fa",
    "connection_made": "3f7bffe3bd2fb0f3",
    "connection_lost": "c91a4c9bf2e29c55",
    "data_received": "010a7ae59a5d3b1a",
    "on_message_begin": "96d377fdc7c2baef",
    "on_url": "37be44e962b04ca8",
    "on_header": "1e86ebb6cea0458c",
    "on_headers_complete": "2b1bb82f15ff0910",
    "on_body": "dba9c32aeba35b6a",
    "on_message_complete": "1fbad42dc31fc01f",
    "send_400_response": "ae5a4a3782b646fd",
    "_unset_keepalive_if_required": "00a6a4e47214e68e",
    "_should_upgrade": "8fcad1ab8e096739",
    "handle_websocket_upgrade": "d5da377bfc77e588",
    "_unsupported_upgrade_warning": "55bbd2762b189d9a",
}
"""sha256 (first 16 hex digits) of each method's source in uvicorn 0.57.0."""


def test_every_private_method_the_protocol_relies_on_is_recorded() -> None:
    assert set(UVICORN_SURFACE) == set(WRITTEN_AGAINST)


def test_uvicorns_private_http_protocol_is_the_one_the_protocol_was_written_against() -> None:
    changed = []
    for name in UVICORN_SURFACE:
        method = getattr(HttpToolsProtocol, name, None)
        if method is None:
            changed.append(f"{name} is gone")
            continue
        digest = hashlib.sha256(inspect.getsource(method).encode()).hexdigest()[:16]
        if digest != WRITTEN_AGAINST[name]:
            changed.append(f"{name} changed")
    assert not changed, (
        f"uvicorn {uvicorn.__version__}'s HttpToolsProtocol is not the one "
        f"service/http_protocol.py was written against: {', '.join(changed)}. Review the "
        "protocol against it, then record the new digests here (this file's docstring)."
    )
