"""The zenoh side: a session and the queryables ``<prefix>/plan`` and ``<prefix>/maps``.

A query's payload is the same JSON as the HTTP body; the reply is the same JSON
as the HTTP response, or ``reply_err`` with the error body plus ``"status"``.
The callback only hands the query to the worker pool, which answers it and
then drops it (finalising it for the querier). Queryables are declared
``complete=True`` so that a querier can pick any one of several replicas, and
are never undeclared before the session closes, which would break failover.

An optional query attachment is a JSON object ``{"api_key": ..., "request_id": ...}``.
"""

from __future__ import annotations

import functools
import json
import logging
import threading
import uuid
from concurrent.futures import Future
from typing import Any

import zenoh

from service.errors import Overloaded, RequestValidationError
from service.handler import PlanningService, Reply, Route
from service.pool import WorkerPool
from service.settings import Settings

__all__ = ["ZenohNode", "zenoh_config"]

log = logging.getLogger("cpgm.zenoh")

ROUTES: tuple[Route, ...] = ("plan", "maps")


def zenoh_config(settings: Settings) -> zenoh.Config:
    """The session's config: the file ``settings.zenoh_config``, or one built from the settings."""
    if settings.zenoh_config is not None:
        return zenoh.Config.from_file(str(settings.zenoh_config))
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(settings.zenoh_mode))
    if settings.zenoh_mode != "client":
        config.insert_json5("listen/endpoints", json.dumps(settings.zenoh_listen))
    config.insert_json5("connect/endpoints", json.dumps(settings.zenoh_connect))
    config.insert_json5("scouting/multicast/enabled", json.dumps(settings.zenoh_multicast_scouting))
    return config


class ZenohNode:
    """Owns the zenoh session; :meth:`declare` starts serving, :meth:`close` stops."""

    def __init__(self, settings: Settings, service: PlanningService, pool: WorkerPool) -> None:
        self._prefix = settings.zenoh_prefix.rstrip("/")
        self._config = zenoh_config(settings)
        self._service = service
        self._pool = pool
        self._lock = threading.Lock()
        self._session: zenoh.Session | None = None
        self._queryables: list[Any] = []
        self.declared = False

    def open(self) -> None:
        """Open the session (fails at once if, say, the listen port is taken)."""
        self._session = zenoh.open(self._config)
        log.info("zenoh session open", extra={"zid": str(self._session.zid())})

    def declare(self) -> None:
        """Declare the queryables; from now on queries are answered."""
        with self._lock:
            if self._session is None or self._session.is_closed():
                return
            for route in ROUTES:
                key = f"{self._prefix}/{route}"
                self._queryables.append(
                    self._session.declare_queryable(key, self._callback(route, key), complete=True)
                )
            self.declared = True
        log.info(
            "zenoh queryables declared", extra={"keys": [f"{self._prefix}/{r}" for r in ROUTES]}
        )

    def close(self) -> None:
        """Close the session, which undeclares the queryables with it."""
        with self._lock:
            session, self._session = self._session, None
            self.declared = False
            if session is not None:
                session.close()  # type: ignore[no-untyped-call]
            self._queryables.clear()

    def _callback(self, route: Route, key: str) -> Any:
        def on_query(query: zenoh.Query) -> None:
            request_id = uuid.uuid4().hex
            try:
                payload = None if query.payload is None else query.payload.to_bytes()
                api_key, request_id = _read_attachment(query.attachment, request_id)
                answer = self._pool.submit(
                    self._service.handle,
                    route,
                    payload,
                    transport="zenoh",
                    api_key=api_key,
                    request_id=request_id,
                )
                # Reply from a done-callback: it runs after the pool's own, which gives the
                # worker's place back, so a querier that sends its next query as soon as it
                # has this reply is not refused (OVERLOADED) on account of this one.
                answer.add_done_callback(
                    functools.partial(self._answer, query, route, key, request_id)
                )
            except (Overloaded, RequestValidationError) as exc:
                reply = self._service.reject(exc, route, transport="zenoh", request_id=request_id)
                _send(query, key, reply)

        return on_query

    def _answer(
        self, query: zenoh.Query, route: Route, key: str, request_id: str, answer: Future[Reply]
    ) -> None:
        if answer.cancelled():  # dropped from the queue by a shutdown
            reply = self._service.reject(
                Overloaded("the service is shutting down", shutting_down=True),
                route,
                transport="zenoh",
                request_id=request_id,
            )
        else:
            reply = answer.result()  # handle() turns every failure into an error reply
        _send(query, key, reply)


def _read_attachment(attachment: zenoh.ZBytes | None, request_id: str) -> tuple[str | None, str]:
    if attachment is None:
        return None, request_id
    try:
        fields = json.loads(attachment.to_bytes())
        if not isinstance(fields, dict):
            raise TypeError
        api_key = fields.get("api_key")
        request_id = str(fields.get("request_id") or request_id)
    except (ValueError, TypeError) as exc:
        raise RequestValidationError(
            'the query attachment must be a JSON object {"api_key": ..., "request_id": ...}'
        ) from exc
    return (None if api_key is None else str(api_key)), request_id


def _send(query: zenoh.Query, key: str, reply: Reply) -> None:
    """Reply, then drop the query so the querier sees it finished."""
    with query:
        try:
            if reply.ok:
                query.reply(key, reply.body, encoding=zenoh.Encoding.APPLICATION_JSON)
            else:
                query.reply_err(reply.body, encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError:
            log.warning("could not send a zenoh reply (querier gone?)", exc_info=True)
