"""The service's handler, in this process, for ``cpgm plan`` and ``cpgm render``.

The commands build the request the API takes and send it through the very
handler the transports use (:meth:`PlanningService.handle`), so that the
command line and the API cannot disagree on a default, a check or an answer.
Only the limits differ: the maps are the user's own files, on the user's own
machine, so no cell, body, answer or time limit applies.
"""

from __future__ import annotations

import contextlib
import json
import logging
import uuid
from collections.abc import Iterator
from typing import Any

import cpgm
from service.cli.arguments import in_options, validation_message
from service.cli.failures import EXIT_OF_CODE, CliFailure, Exit
from service.errors import ErrorInfo
from service.handler import JSON, Call, PlanningService
from service.metrics import ServiceMetrics
from service.settings import Settings, ZenohSettings
from service.store import MapStore

__all__ = ["LocalService", "failure_of"]

_UNLIMITED = 2**62
_MAX_TIMEOUT_MS = 24 * 3600e3
"""``--timeout-ms`` is the user's to choose: the service's cap does not apply."""


class LocalService:
    """A :class:`PlanningService` with no limits, no API key and no transport."""

    def __init__(self, *, debug: bool = False) -> None:
        settings = Settings(
            zenoh=ZenohSettings(enabled=False),
            api_key=None,
            workers=1,
            cache_bytes=_UNLIMITED,
            max_body_bytes=_UNLIMITED,
            max_response_bytes=_UNLIMITED,
            max_cells=_UNLIMITED,
            max_json_values=_UNLIMITED,
            max_via_points=_UNLIMITED,
            max_timeout_ms=_MAX_TIMEOUT_MS,
        )
        metrics = ServiceMetrics()
        self.store = MapStore(settings.cache_bytes, metrics)
        self.handler = PlanningService(settings, self.store, metrics)
        self._debug = debug

    def ask(
        self,
        route: str,
        body: dict[str, Any],
        *,
        upload: cpgm.OccupancyMap | None = None,
        path: dict[str, str] | None = None,
    ) -> Any:
        """The answer of operation ``route`` to ``body`` (JSON, or a PNG's bytes); its
        failure as a :class:`CliFailure`."""
        call = Call(
            route,
            "cli",
            uuid.uuid4().hex,
            body=json.dumps(body).encode(),
            upload=upload,
            path=path or {},
        )
        with _request_log(self._debug):
            reply = self.handler.handle(call)
        if reply.error is not None:
            raise failure_of(reply.error)
        return json.loads(reply.body) if reply.media_type == JSON else reply.body


@contextlib.contextmanager
def _request_log(debug: bool) -> Iterator[None]:
    """The handler's request log while it answers: its line for each request is the
    service's, not the command line's; a failure of the handler itself (logged with its
    traceback) goes to stderr with ``--debug``."""
    log = logging.getLogger("cpgm.request")
    saved = log.propagate, list(log.handlers), log.level
    log.propagate = False
    log.handlers[:] = [logging.StreamHandler() if debug else logging.NullHandler()]
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.propagate, log.handlers[:] = saved[0], saved[1]
        log.setLevel(saved[2])


def failure_of(error: ErrorInfo) -> CliFailure:
    """The exit status of an error (its code's) and its message, naming options, not fields."""
    status = EXIT_OF_CODE.get(error.code, Exit.INTERNAL)
    if status is Exit.INTERNAL:
        detail = error.details.get("type", error.code)
        return CliFailure(
            status,
            f"internal error: {detail}: {error.message} (run again with --debug for the "
            "traceback, and please report it)",
        )
    errors = error.details.get("errors")
    message = validation_message(errors) if errors else in_options(error.message)
    return CliFailure(status, f"{error.code}: {message}")
