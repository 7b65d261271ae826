"""The state of a running service: store, worker pool, planning service, transports.

Created when the service starts and closed when it stops; the HTTP app's
lifespan owns one.
"""

from __future__ import annotations

import gc
import logging
import threading

import cpgm
from service import json_lists
from service.admission import Admission, BodyBudget
from service.handler import PlanningService
from service.metrics import ServiceMetrics
from service.pool import WorkerPool
from service.settings import Settings
from service.store import MapStore
from service.transport import OPTIONAL, Transport, build_transports

__all__ = ["ServiceRuntime"]

log = logging.getLogger("cpgm.service")


class ServiceRuntime:
    """Everything one service process shares between its transports."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.metrics = ServiceMetrics()
        self.store = MapStore(settings.cache_bytes, self.metrics)
        self.pool = WorkerPool(settings.workers, settings.queue_limit)
        self.pool.on_change = self.metrics.pool_admitted.set
        self.bodies = BodyBudget(settings.max_inflight_body_bytes)
        self.bodies.on_change = self.metrics.inflight_body_bytes.set
        self.service = PlanningService(settings, self.store, self.metrics, self.pool)
        self.admission = Admission(self.service, self.pool)
        self.transports: list[Transport] = build_transports(settings, self.admission)
        self.kernels_warm = False
        self._closed = threading.Event()

    def transport(self, name: str) -> Transport | None:
        """The transport called ``name``, when it is enabled."""
        return next((t for t in self.transports if t.name == name), None)

    def readiness(self) -> dict[str, bool | None]:
        """Whether each optional transport serves (``None``: turned off), by name."""
        return {
            kind.name: None if (transport := self.transport(kind.name)) is None
            else transport.serving
            for kind in OPTIONAL
        }  # fmt: skip

    @property
    def ready(self) -> bool:
        """Kernels compiled and every transport serving."""
        return self.kernels_warm and all(transport.serving for transport in self.transports)

    def open(self) -> None:
        """Open every transport; raises at once if one cannot (port taken, bad config)."""
        for transport in self.transports:
            transport.open()

    def warm_up(self) -> None:
        """Compile or load the kernels, then start every transport. Blocking."""
        cpgm.warmup()
        json_lists.warm_up()
        # Move everything alive after start-up (FastAPI, pydantic, zenoh, numba)
        # out of the collector's reach: otherwise each full collection walks it
        # all, and those collections were the requests' p99 (~50 ms vs ~4 ms).
        gc.collect()
        gc.freeze()
        self.kernels_warm = True
        if not self._closed.is_set():
            for transport in self.transports:
                transport.start()
        if self.ready:
            self.metrics.ready.set(1)
            log.info("ready", extra={"transports": [t.name for t in self.transports]})

    def close(self) -> None:
        """Stop: cancel running searches, close the transports, drop queued work."""
        self._closed.set()
        self.metrics.ready.set(0)
        self.service.shutdown()
        for transport in reversed(self.transports):
            transport.close()
        self.pool.shutdown()
