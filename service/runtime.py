"""The state of a running service: store, worker pool, planning service, transports.

Created when the service starts and closed when it stops; the HTTP app's
lifespan owns one. With ``CPGM_STORE_URL`` it also owns the shared store (Redis)
and the follower that keeps this replica's named maps at the store's newest
versions; named maps are then kept in Redis (``CPGM_DATA_DIR`` is not used for
them), and the replica is ready once the follower's first catch-up is done.
"""

from __future__ import annotations

import gc
import logging
import threading

from service import compiled
from service.admission import Admission, BodyBudget
from service.handler import PlanningService
from service.metrics import ServiceMetrics
from service.named import NamedMaps
from service.pool import WorkerPool
from service.redis_log import RedisLog
from service.replication import Follower
from service.settings import Settings
from service.shared_store import SharedStore
from service.store import MapStore
from service.transport import OPTIONAL, Transport, build_transports
from service.versions import FileLog, MemoryLog, VersionLog

__all__ = ["ServiceRuntime"]

logger = logging.getLogger("cpgm.service")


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
        self.shared = (
            None
            if settings.store.url is None
            else SharedStore(settings.store, max_cells=settings.max_cells, metrics=self.metrics)
        )
        log: VersionLog
        if self.shared is not None:
            log = RedisLog(self.shared)
            if settings.data_dir is not None:
                logger.warning(
                    "CPGM_DATA_DIR is not used for named maps: CPGM_STORE_URL keeps them in Redis"
                )
        else:
            log = MemoryLog() if settings.data_dir is None else FileLog(settings.data_dir)
        self.named = NamedMaps(
            log,
            max_cells=settings.max_cells,
            max_vertices=settings.max_polygon_points,
            snapshot_every=settings.snapshot_every,
        )
        self.unrecovered: list[str] = []
        self.service = PlanningService(
            settings, self.store, self.metrics, self.pool, named=self.named, shared=self.shared
        )
        self.follower = (
            None
            if self.shared is None
            else Follower(self.shared, self.named, self.metrics, self.service.named_changed)
        )
        if self.follower is not None:
            self.named.before_read = self.follower.before_read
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
    def stuck(self) -> bool:
        """A worker has been busy with one request for longer than any request may work:
        it no longer obeys its deadline, and the service would not answer in time."""
        return self.pool.longest_running_s() > self.settings.stuck_after_s

    @property
    def ready(self) -> bool:
        """Kernels compiled, named maps caught up with the shared store (when there is one),
        every transport serving, and no worker stuck."""
        serving = self.kernels_warm and all(transport.serving for transport in self.transports)
        caught_up = self.follower is None or self.follower.ready
        return serving and caught_up and not self.stuck

    def open(self) -> None:
        """Open every transport and the shared store's client; raises at once if one cannot
        (port taken, bad config). Redis need not answer yet: the store keeps trying."""
        for transport in self.transports:
            transport.open()
        if self.shared is not None:
            self.shared.start()

    def named_maps(self) -> dict[str, object]:
        """What ``/readyz`` says of the named maps: where they are kept, how many there are."""
        data_dir = self.settings.data_dir if self.shared is None else None
        return {
            "durable": self.named.log.durable,
            "data_dir": None if data_dir is None else str(data_dir),
            "names": len(self.named.names()),
            "unrecovered": list(self.unrecovered),
        }

    def store_details(self) -> dict[str, object] | None:
        """What ``/readyz`` says of the shared store; ``None`` without one."""
        if self.shared is None or self.follower is None:
            return None
        return {
            "url": self.shared.url,
            **self.shared.status().details(),
            **self.follower.details(),
        }

    def warm_up(self) -> None:
        """Compile or load the kernels, recover the named maps, then start every transport.
        Blocking."""
        compiled.warm_up()
        # Every acknowledged version is back before the service says it is ready: from
        # the shared store (the follower's first catch-up), else from CPGM_DATA_DIR.
        if self.follower is not None:
            self.follower.start()
            if not self.follower.wait_ready(self._closed):
                return
            self.unrecovered = sorted(self.follower.failed())
        else:
            self.unrecovered = self.named.recover()
        self.service.named_changed()
        if self.named.log.durable:
            logger.info("named maps recovered", extra={"names": len(self.named.names()),
                                                    "unrecovered": self.unrecovered})  # fmt: skip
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
            logger.info("ready", extra={"transports": [t.name for t in self.transports]})

    def close(self) -> None:
        """Stop: cancel running searches, close the transports, drop queued work."""
        self._closed.set()
        self.metrics.ready.set(0)
        self.service.shutdown()
        if self.follower is not None:
            self.follower.close()
        for transport in reversed(self.transports):
            transport.close()
        self.pool.shutdown()
        if self.shared is not None:
            self.shared.close()
