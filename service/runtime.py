"""The state of a running service: cache, worker pool, planning service, zenoh node.

Created when the service starts and closed when it stops; the HTTP app's
lifespan owns one.
"""

from __future__ import annotations

import gc
import logging
import threading

import cpgm
from service.cache import ByteLRUCache
from service.handler import PlanningService
from service.metrics import ServiceMetrics
from service.pool import WorkerPool
from service.settings import Settings
from service.zenoh_node import ZenohNode

__all__ = ["ServiceRuntime"]

log = logging.getLogger("cpgm.service")


class ServiceRuntime:
    """Everything one service process shares between its transports."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.metrics = ServiceMetrics()
        self.cache = ByteLRUCache(settings.cache_bytes, self.metrics)
        self.pool = WorkerPool(settings.workers, settings.queue_limit)
        self.pool.on_change = self.metrics.pool_admitted.set
        self.service = PlanningService(settings, self.cache, self.metrics)
        self.zenoh = (
            ZenohNode(settings, self.service, self.pool) if settings.zenoh_enabled else None
        )
        self.kernels_warm = False
        self._closed = threading.Event()

    @property
    def ready(self) -> bool:
        """Kernels compiled and, with zenoh enabled, the queryables declared."""
        return self.kernels_warm and (self.zenoh is None or self.zenoh.declared)

    def open(self) -> None:
        """Open the zenoh session; raises at once if it cannot (port taken, bad config)."""
        if self.zenoh is not None:
            self.zenoh.open()

    def warm_up(self) -> None:
        """Compile or load the kernels, then start serving zenoh queries. Blocking."""
        cpgm.warmup()
        # Move everything alive after start-up (FastAPI, pydantic, zenoh, numba)
        # out of the collector's reach: otherwise each full collection walks it
        # all, and those collections were the requests' p99 (~50 ms vs ~4 ms).
        gc.collect()
        gc.freeze()
        self.kernels_warm = True
        if self.zenoh is not None and not self._closed.is_set():
            self.zenoh.declare()
        if self.ready:
            self.metrics.ready.set(1)
            log.info("ready")

    def close(self) -> None:
        """Stop: cancel running searches, close the zenoh session, drop queued work."""
        self._closed.set()
        self.metrics.ready.set(0)
        self.service.shutdown()
        if self.zenoh is not None:
            self.zenoh.close()
        self.pool.shutdown()
