"""The zenoh transport: a session and a queryable under ``<prefix>`` for each operation.

The keys are those of :data:`service.operations.OPERATIONS` (``<prefix>/plan``,
``<prefix>/maps/<map_id>``...): a parameter of a key is one chunk, declared
``*``. A query's payload is the same JSON as the HTTP body (for an operation
without a body, its query parameters as a JSON object); the reply is the same JSON
as the HTTP response, or ``reply_err`` with the error body plus ``"status"``
(the HTTP code of the same failure). The callback only hands the query to the
worker pool, which answers it and then drops it (finalising it for the
querier). Queryables are declared ``complete=True`` so that a querier can pick
any one of several replicas, and are never undeclared before the session
closes, which would break failover.

Router faults: a session whose router goes away reconnects by itself (zenoh
retries every connect endpoint, from 200 ms up to ``retry_max_ms`` apart) and
declares its queryables again, so a replica serves again once its router is
back, without a restart. A session in client mode that finds no router at start
keeps trying in the background (``/healthz`` answers, ``/readyz`` says 503);
with ``connect_timeout_s`` set it gives up after that long and the process
exits with status :data:`EXIT_NO_ROUTER` for its supervisor to restart it.

An optional query attachment is a JSON object
``{"api_key": ..., "request_id": ..., "timeout_ms": ...}``. ``timeout_ms`` is the
querier's own deadline, in milliseconds from when the service receives the query
(a relative time: the clocks of robot and service need not agree). A query still
queued when it passes is answered ``TIMEOUT`` without being planned, and the
search of one that is running stops at it, whichever leg or task it is on
(:mod:`service.cancel`), so no worker plans for a querier that has given up.
"""

from __future__ import annotations

import functools
import json
import logging
import os
import threading
import time
from concurrent.futures import Future
from typing import Any

import zenoh

from service.admission import Admission
from service.attachments import read_attachment
from service.errors import Overloaded
from service.handler import Call, Reply
from service.operations import OPERATIONS, Operation
from service.settings import ZenohSettings

__all__ = ["EXIT_NO_ROUTER", "ZenohTransport", "session_config"]

log = logging.getLogger("cpgm.zenoh")

EXIT_NO_ROUTER = 3
"""The exit status when a client-mode session found no router in ``connect_timeout_s``."""
_FAIL_FAST_S = 1.0
"""How long :meth:`ZenohTransport.open` waits for the session before letting it connect on
in the background; failures within it (a listen port taken, a bad config) fail the start."""
_RETRY_FIRST_MS = 200


def session_config(settings: ZenohSettings) -> zenoh.Config:
    """The session's config: the file ``settings.config``, or one built from the settings."""
    if settings.config is not None:
        return zenoh.Config.from_file(str(settings.config))
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(settings.mode))
    if settings.mode != "client":
        config.insert_json5("listen/endpoints", json.dumps(settings.listen))
    config.insert_json5("connect/endpoints", json.dumps(settings.connect))
    config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
    retry = {
        "period_init_ms": min(_RETRY_FIRST_MS, settings.retry_max_ms),
        "period_max_ms": settings.retry_max_ms,
        "period_increase_factor": 2,
    }
    config.insert_json5("connect/retry", json.dumps(retry))
    if settings.mode == "client":
        # zenoh's default for a client is to fail at once when no router answers.
        timeout_s = settings.connect_timeout_s
        config.insert_json5(
            "connect/timeout_ms", "-1" if timeout_s is None else str(round(timeout_s * 1e3))
        )
        config.insert_json5("connect/exit_on_failure", "true")
    return config


class ZenohTransport:
    """Owns the zenoh session: :meth:`open` joins the network, :meth:`start` serves."""

    name = "zenoh"

    def __init__(self, settings: ZenohSettings, admission: Admission) -> None:
        self._prefix = settings.prefix.rstrip("/")
        self._config = session_config(settings)
        self._admission = admission
        self._lock = threading.Lock()
        self._session: zenoh.Session | None = None
        self._queryables: list[Any] = []
        self._serving = False
        self._closed = False
        self._settled = threading.Event()  # the session is open, failed, or closed
        self._open_error: Exception | None = None

    @property
    def serving(self) -> bool:
        return self._serving

    @property
    def session(self) -> zenoh.Session | None:
        """The open session (None before it opens or after it closes).

        The ROS 2 transport (:mod:`service.ros2`) declares its node on it.
        """
        return self._session

    def keys(self) -> list[str]:
        return [f"{self._prefix}/{operation.key_expression}" for operation in OPERATIONS]

    def open(self) -> None:
        """Open the session: fails at once if, say, the listen port is taken.

        A client that has found no router yet goes on trying in the background
        (:meth:`start` waits for it); one that gives up ends the process.
        """
        opener = threading.Thread(target=self._open_session, name="cpgm-zenoh-open", daemon=True)
        opener.start()
        opener.join(_FAIL_FAST_S)
        if self._open_error is not None:
            raise self._open_error
        if opener.is_alive():
            log.warning(
                "zenoh: no router reachable yet, still trying",
                extra={"connect": self._config.get_json("connect/endpoints")},
            )

    def _open_session(self) -> None:
        started = time.monotonic()
        try:
            session = zenoh.open(self._config)
        except Exception as exc:
            self._open_error = exc
            self._settled.set()
            if time.monotonic() - started >= _FAIL_FAST_S and not self._closed:
                # open() has returned: nobody is left to raise this to.
                log.critical(
                    "zenoh: gave up reaching a router; exiting for the supervisor to restart",
                    extra={"error": str(exc), "exit_status": EXIT_NO_ROUTER},
                )
                logging.shutdown()
                os._exit(EXIT_NO_ROUTER)
            return
        with self._lock:
            closed = self._closed
            if not closed:
                self._session = session
        if closed:
            session.close()  # type: ignore[no-untyped-call]
        else:
            self._admission.service.metrics.zenoh_routers.set_function(self._routers)
            log.info("zenoh session open", extra={"zid": str(session.zid())})
        self._settled.set()

    def _routers(self) -> float:
        session = self._session
        if session is None or session.is_closed():
            return 0.0
        return float(len(list(session.info.routers_zid())))

    def start(self) -> None:
        """Declare the queryables (once the session is open); from now on queries are answered."""
        self._settled.wait()
        with self._lock:
            if self._session is None or self._session.is_closed():
                return
            for operation in OPERATIONS:
                key = f"{self._prefix}/{operation.key_expression}"
                self._queryables.append(
                    self._session.declare_queryable(
                        key, self._callback(operation, key), complete=True
                    )
                )
            self._serving = True
        log.info("zenoh queryables declared", extra={"keys": self.keys()})

    def close(self) -> None:
        """Close the session, which undeclares the queryables with it."""
        with self._lock:
            session, self._session = self._session, None
            self._closed = True
            self._serving = False
            self._settled.set()
            if session is not None:
                session.close()  # type: ignore[no-untyped-call]
            self._queryables.clear()

    def _callback(self, operation: Operation, declared: str) -> Any:
        admission = self._admission

        def on_query(query: zenoh.Query) -> None:
            # A reply goes on a key the query asked for: the declared one, or for one
            # with parameters the query's own (a wildcard there only gets an error reply).
            key = str(query.key_expr) if operation.parameters else declared
            received = time.monotonic()
            call = admission.bare(operation.name, self.name)
            try:
                attachment = read_attachment(query.attachment)  # untrusted: 422 when malformed
                call = admission.begin(
                    operation.name,
                    self.name,
                    request_id=attachment.request_id,
                    api_key=attachment.api_key,
                    path=operation.key_parameters(key, self._prefix),
                    timeout_ms=attachment.timeout_ms,
                    received=received,
                )
                payload = query.payload
                answer = admission.admit(
                    call,
                    None if payload is None else len(payload),
                    None if payload is None else payload.to_bytes,
                )
                # Reply from a done-callback: it runs after the pool's own, which gives the
                # worker's place back, so a querier that sends its next query as soon as it
                # has this reply is not refused (OVERLOADED) on account of this one.
                answer.add_done_callback(functools.partial(self._answer, query, key, call))
            except Exception as exc:  # a ServiceError; anything else is a 500, answered too
                # Every query gets a reply, and is counted: zenoh would drop it silently.
                _send(query, key, admission.refuse(exc, call))

        return on_query

    def _answer(self, query: zenoh.Query, key: str, call: Call, answer: Future[Reply]) -> None:
        if answer.cancelled():  # dropped from the queue by a shutdown
            reply = self._admission.refuse(
                Overloaded("the service is shutting down", shutting_down=True), call
            )
        else:
            reply = answer.result()  # handle() turns every failure into an error reply
        _send(query, key, reply)


def _send(query: zenoh.Query, key: str, reply: Reply) -> None:
    """Reply, then drop the query so the querier sees it finished."""
    with query:
        try:
            if reply.error is None:
                encoding = zenoh.Encoding(reply.media_type)
                query.reply(key, reply.body, encoding=encoding)
            else:
                body = reply.error.json(status=reply.status)
                query.reply_err(body, encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError:
            log.warning("could not send a zenoh reply (querier gone?)", exc_info=True)
