"""Run the service under uvicorn (what ``cpgm serve`` does), with a prompt, clean stop.

On SIGTERM or SIGINT uvicorn stops accepting connections and lets requests in
flight finish. The process is gone ``shutdown_grace_s`` later at the latest:

- searches still running shortly before then (half the grace, or one second,
  before its end) are cancelled: they answer OVERLOADED (retry elsewhere) instead
  of holding the process up to their own timeout, and the process exits with
  status 0;
- if a worker is still busy when the grace ends (a stuck worker, which obeys no
  deadline, or a CPGM build longer than the grace), the process does not wait for
  it: it logs so and exits at once with status :data:`EXIT_WORKER_BUSY`. Worker
  threads cannot be stopped from outside, and the interpreter would otherwise wait
  for them at exit for ever.
"""

from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
import uuid
from collections.abc import Callable
from types import FrameType

import uvicorn
from fastapi import FastAPI

from service.api import create_app
from service.errors import ServiceError, describe
from service.http_protocol import protocol_class
from service.logs import configure_logging
from service.runtime import ServiceRuntime
from service.settings import Settings

__all__ = ["EXIT_WORKER_BUSY", "serve"]

log = logging.getLogger("cpgm.service")

EXIT_WORKER_BUSY = 4
"""The exit status when ``shutdown_grace_s`` ran out with a worker still busy."""
_CANCEL_BEFORE_END_S = 1.0
"""Searches are cancelled this long (at most half the grace) before the grace ends."""
_SWITCH_INTERVAL_S = 0.001


class _PlanningServer(uvicorn.Server):
    def __init__(self, config: uvicorn.Config, app: FastAPI, grace_s: float) -> None:
        super().__init__(config)
        self._app = app
        self._grace_s = grace_s

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        if not self.should_exit:
            cancel_at = self._grace_s - min(_CANCEL_BEFORE_END_S, self._grace_s / 2)
            for delay, action in ((cancel_at, self._cancel_searches), (self._grace_s, self._end)):
                timer = threading.Timer(delay, action)
                timer.daemon = True  # it must not keep the process alive itself
                timer.start()
        super().handle_exit(sig, frame)

    def _runtime(self) -> ServiceRuntime | None:
        runtime: ServiceRuntime | None = getattr(self._app.state, "runtime", None)
        return runtime

    def _cancel_searches(self) -> None:
        runtime = self._runtime()
        if runtime is not None:
            runtime.service.shutdown()

    def _end(self) -> None:
        """The grace is over: a worker still busy now is not waited for."""
        runtime = self._runtime()
        busy_s = 0.0 if runtime is None else runtime.pool.longest_running_s()
        if busy_s > 0.0:
            log.error(
                "shutdown grace over with a worker still busy: exiting without it",
                extra={"busy_s": round(busy_s, 3), "exit_status": EXIT_WORKER_BUSY},
            )
            logging.shutdown()
            os._exit(EXIT_WORKER_BUSY)


def serve(settings: Settings | None = None) -> None:
    """Serve HTTP and zenoh until SIGTERM or SIGINT."""
    settings = settings or Settings()
    configure_logging(settings.log_level, settings.log_format)
    # Workers run Python between their GIL-free kernels; the event loop thread waits up
    # to one switch interval for the GIL each time it needs it. 1 ms instead of 5 ms
    # keeps /healthz fast while every worker is busy (docs/reliability.md).
    sys.setswitchinterval(_SWITCH_INTERVAL_S)
    app = create_app(settings)
    config = uvicorn.Config(
        app,
        host=settings.http.host,
        port=settings.http.port,
        loop="uvloop",
        http=protocol_class(settings.http, _refuser(app)),
        timeout_keep_alive=settings.http.keep_alive_timeout_s,  # type: ignore[arg-type]
        lifespan="on",
        log_config=None,
        access_log=False,
        # uvicorn cancels the requests still in flight then; _PlanningServer ends it all.
        timeout_graceful_shutdown=math.ceil(settings.shutdown_grace_s),
    )
    # After a graceful shutdown uvicorn re-raises the SIGTERM/SIGINT it caught, to
    # the handler that was there before it: with the default one the process would
    # die "killed by SIGTERM" (-15) after stopping cleanly. Exit 0 instead.
    for stop_signal in (signal.SIGINT, signal.SIGTERM):
        signal.signal(stop_signal, _exit_cleanly)
    _PlanningServer(config, app, settings.shutdown_grace_s).run()


def _refuser(app: FastAPI) -> Callable[[ServiceError], bytes]:
    """What the HTTP protocol answers a request it refuses with, counted like any request."""

    def refuse(error: ServiceError) -> bytes:
        runtime: ServiceRuntime | None = getattr(app.state, "runtime", None)
        if runtime is None:
            return describe(error).json()
        reply = runtime.service.reject_unmatched(
            error, transport="http", request_id=uuid.uuid4().hex
        )
        return reply.body

    return refuse


def _exit_cleanly(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(0)
