"""Admission: the one way a request reaches the handler, whichever transport carried it.

Every transport does the same things in the same order, by calling :class:`Admission`:

1. :meth:`~Admission.begin` makes the call: the request id is cleaned (the
   caller's own when it is short and plain), the caller's deadline becomes the
   call's;
2. :meth:`~Admission.check`, before a byte of the body is read or copied: the
   API key (a wrong key costs no upload), then the body's declared size
   (over ``CPGM_MAX_BODY_BYTES``: ``PAYLOAD_TOO_LARGE``);
3. the transport reads the body its own way, bounded by :meth:`~Admission.check_size`;
4. :meth:`~Admission.submit` hands the call to the worker pool, or refuses it with
   ``OVERLOADED`` when the pool is full;
5. a refusal at any step is answered with :meth:`~Admission.refuse` (counted and
   logged as the call's operation).

A transport that has its body at once (zenoh, a ROS bridge) calls ``begin`` then
:meth:`~Admission.admit`, which is steps 2 to 4. HTTP, whose body streams in on the
event loop, calls ``check`` and ``submit`` around its own read.

Besides, :class:`BodyBudget` bounds the bytes of the bodies held at once, across
every connection: a request declares its size (``Content-Length``) and reserves it
before a byte of the body is read; when the reservation does not fit, the request
is refused at once with ``OVERLOADED`` (503, ``Retry-After``) and its body is never
read. A chunked body (no ``Content-Length``) reserves as its chunks arrive and is
refused as soon as one does not fit.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Mapping
from concurrent.futures import Future

from service import operations
from service.errors import Overloaded, PayloadTooLarge
from service.handler import Call, PlanningService, Reply
from service.inputs import check_query_size
from service.pool import WorkerPool
from service.request_ids import clean_request_id

__all__ = ["Admission", "BodyBudget"]


class Admission:
    """What every transport calls to turn a request into a call on a worker."""

    def __init__(self, service: PlanningService, pool: WorkerPool) -> None:
        self.service = service
        self.pool = pool
        self.settings = service.settings

    def request_id(self, candidate: object) -> str:
        """``candidate`` as the request's id, when it is short and plain; else a new id."""
        return clean_request_id(candidate, self.settings.max_request_id_length)

    def begin(
        self,
        route: str,
        transport: str,
        *,
        request_id: object = None,
        api_key: str | None = None,
        path: Mapping[str, str] | None = None,
        timeout_ms: float | None = None,
        received: float | None = None,
    ) -> Call:
        """The call of a request whose body is not read yet (nothing is checked yet).

        ``request_id`` is the caller's (cleaned here); ``timeout_ms`` the caller's
        deadline [ms] from ``received`` (``time.monotonic()``; by default now).
        """
        deadline = None
        if timeout_ms is not None:
            deadline = (time.monotonic() if received is None else received) + timeout_ms / 1e3
        return Call(
            route,
            transport,
            self.request_id(request_id),
            api_key=api_key,
            path=path or {},
            deadline=deadline,
        )

    def bare(self, route: str, transport: str) -> Call:
        """A call with only what a refusal needs, for a request refused before
        :meth:`begin` (its attachment unreadable, say): a new request id."""
        return self.begin(route, transport)

    def check(self, call: Call, size: int | None = None) -> None:
        """Before the body: the API key, then the body's declared ``size`` [bytes].

        Raises :class:`~service.errors.Unauthorized` or
        :class:`~service.errors.PayloadTooLarge`: answer them with :meth:`refuse`.
        """
        self.service.authorize(call.api_key)
        if size is None:
            return
        operation = operations.by_name(call.route)
        if operation is not None and operation.method == "GET":
            check_query_size(size)  # its query parameters as JSON: a few fields
        else:
            self.check_size(size)

    def check_size(self, size: int, *, declared: bool = True) -> None:
        """Refuse a body of ``size`` bytes over ``CPGM_MAX_BODY_BYTES``; one that is not
        ``declared`` is refused as soon as what has come of it is over."""
        limit = self.settings.max_body_bytes
        if size > limit:
            raise PayloadTooLarge.body(size if declared else None, limit)

    def submit(self, call: Call) -> Future[Reply]:
        """Answer ``call`` on a worker; :class:`~service.errors.Overloaded` when full."""
        return self.pool.submit(self.service.handle, call)

    def admit(
        self, call: Call, size: int | None, body: Callable[[], bytes] | None
    ) -> Future[Reply]:
        """:meth:`check` and :meth:`submit` ``call`` with ``body()`` as its body, for a
        transport that has the body at once: ``size`` bytes, copied by ``body`` once
        they are known to fit (``None``, ``None``: no body)."""
        self.check(call, size)
        return self.submit(dataclasses.replace(call, body=None if body is None else body()))

    def refuse(self, exc: Exception, call: Call) -> Reply:
        """The reply of a request refused before it reached a worker."""
        return self.service.reject(exc, call)


class BodyBudget:
    """At most ``limit`` body bytes reserved at once."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self._lock = threading.Lock()
        self._reserved = 0
        self.on_change: Callable[[int], None] = lambda reserved: None

    @property
    def reserved(self) -> int:
        return self._reserved

    def reserve(self, nbytes: int) -> None:
        """Hold ``nbytes`` more; :class:`Overloaded` (nothing held) when they do not fit."""
        with self._lock:
            if self._reserved + nbytes > self.limit:
                raise Overloaded(
                    f"request bodies in flight would exceed {self.limit} bytes "
                    "(CPGM_MAX_INFLIGHT_BODY_BYTES): retry shortly",
                    inflight_body_bytes=self._reserved,
                    body_bytes=nbytes,
                    max_inflight_body_bytes=self.limit,
                )
            self._reserved += nbytes
            reserved = self._reserved
        self.on_change(reserved)

    def release(self, nbytes: int) -> None:
        with self._lock:
            self._reserved -= nbytes
            reserved = self._reserved
        self.on_change(reserved)
