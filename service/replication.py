"""Following the shared store: every replica applies the versions the others append.

One :class:`Follower` per service process, on the shared store's event loop.
It keeps the named maps the replica holds at the newest version in the store:

- **Following.** ``XREAD BLOCK`` on the logs of the names held
  (:meth:`HeldNames.held`), from the version held; each record that comes is
  handed, in version order, to :meth:`HeldNames.apply_records` on a thread of
  its own (the incremental update is CPU work; the loop only waits).
- **Catching up.** At start (every name in the store), and each time Redis
  answers again after it was away (the names held), every such name is
  *stale* until its records after the version held are applied. A plan by
  name waits for its name (:meth:`Follower.wait_fresh`, bounded) so that it
  never answers on a version older than one acknowledged before it was asked;
  while Redis is away nothing is stale: plans by name go on with the version
  held (no replica can append a newer one meanwhile).
- **Ready.** :attr:`Follower.ready` is false until the first catch-up is done,
  so that a restarted replica answers by name only once it holds the newest
  versions. A replica that starts while Redis is away is ready at once (it
  serves what it can: inline maps, and by ``map_id`` nothing it does not hold)
  and catches up when Redis returns; readiness, once reached, is never taken
  back by the store: the load balancer keeps it while Redis is away.

Lag: ``cpgm_store_log_lag_seconds`` observes, for each record applied here, the
time since the replica that appended it stamped it (``time_unix``; replicas'
clocks are assumed to agree to a few ms, as NTP keeps them);
``cpgm_store_log_behind`` is the number of versions of held names found in the
store and not yet applied at the last catch-up.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import threading
import time
from collections.abc import Sequence
from typing import Protocol

from service.metrics import ServiceMetrics
from service.shared_store import Record, SharedStore, StoreUnavailable

__all__ = ["Follower", "HeldNames"]

log = logging.getLogger("cpgm.store")

# Records asked per name in one catch-up read; a name further behind takes rounds.
_CATCH_UP_COUNT = 256


class HeldNames(Protocol):
    """The named maps of one replica, as the follower sees them."""

    def held(self) -> dict[str, int]:
        """Name -> the latest version held here."""
        ...

    def apply_records(self, name: str, records: Sequence[bytes]) -> int:
        """Apply ``records`` (in version order, some possibly held already); the version now held.

        Raises when a record cannot be applied (then nothing of it is published).
        """
        ...


class Follower:
    """Keeps the names of ``names`` at the store's newest version (see the module doc)."""

    def __init__(
        self,
        store: SharedStore,
        names: HeldNames,
        metrics: ServiceMetrics | None = None,
    ) -> None:
        self.store = store
        self.names = names
        self.metrics = metrics
        self._lock = threading.Lock()
        self._fresh: dict[str, threading.Event] = {}
        self._wake = asyncio.Event()
        self._preload = True
        self._ready = False
        self._task: concurrent.futures.Future[None] | None = None
        store.on_change(self._store_changed)

    # ----------------------------------------------------------------- state
    @property
    def ready(self) -> bool:
        """The first catch-up is done, or Redis was away when it was due; then for good."""
        if not self._ready and self.store.asked and not self.store.available:
            self._ready = True
        return self._ready

    def stale(self) -> list[str]:
        """Names that plans by name wait for now."""
        with self._lock:
            return sorted(name for name, event in self._fresh.items() if not event.is_set())

    def wait_fresh(self, name: str, timeout_s: float) -> None:
        """Return once ``name`` has caught up; :class:`StoreUnavailable` after ``timeout_s``.

        Called on a worker before a plan by name.
        """
        with self._lock:
            event = self._fresh.get(name)
        if event is None or event.is_set():
            return
        if not event.wait(timeout_s):
            raise StoreUnavailable(
                f"map {name!r} is catching up with the shared store",
                self.store.settings.retry_after_s,
            )

    def _mark_stale(self, names: Sequence[str]) -> None:
        with self._lock:
            for name in names:
                event = self._fresh.get(name)
                if event is None or event.is_set():
                    self._fresh[name] = threading.Event()

    def _mark_fresh(self, name: str) -> None:
        with self._lock:
            event = self._fresh.pop(name, None)
        if event is not None:
            event.set()

    def _store_changed(self, available: bool) -> None:
        # On the store's loop. Only a return makes names stale: while Redis is
        # away, no replica can append, so what is held is the newest there is.
        if available:
            self._mark_stale(list(self.names.held()))
            self._wake.set()

    # ------------------------------------------------------------------ life
    def start(self) -> None:
        self._task = self.store.submit(self._run())

    def close(self) -> None:
        """Stop following and release every waiting plan (they answer with what is held)."""
        if self._task is not None:
            self._task.cancel()
        with self._lock:
            events = list(self._fresh.values())
            self._fresh.clear()
        for event in events:
            event.set()

    async def _run(self) -> None:
        while True:
            try:
                if not self.store.available:
                    await self._sleep()
                    continue
                if self._preload or self.stale():
                    await self._catch_up()
                    continue
                await self._follow_once()
            except asyncio.CancelledError:
                raise
            except StoreUnavailable:
                await self._sleep()
            except Exception:
                log.exception("store: the follower failed; trying again")
                await self._sleep()

    async def _sleep(self) -> None:
        self._wake.clear()
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(self.store.settings.health_interval_s):
                await self._wake.wait()

    async def _catch_up(self) -> None:
        """Bring every stale name (at start: every name in the store) to the newest version."""
        if self._preload:
            wanted = sorted(set(await self.store.anames()) | set(self.names.held()))
            self._mark_stale(wanted)
        behind = 0
        failed = False
        for name in self.stale():
            try:
                behind += await self._catch_up_name(name)
            except StoreUnavailable:
                raise
            except Exception as exc:
                failed = True
                self._count_failure(name, exc)
                continue
            self._mark_fresh(name)
        if self.metrics is not None:
            self.metrics.store_log_behind.set(behind)
        if failed:
            await self._sleep()
            return
        if self._preload:
            log.info("store: caught up", extra={"versions_applied": behind})
        self._preload = False
        self._ready = True

    async def _catch_up_name(self, name: str) -> int:
        """Apply the records of ``name`` newer than the version held; how many versions that was."""
        head = await self.store.ahead(name)
        held = self.names.held().get(name, 0)
        if head is None or head.version <= held:
            return 0
        # Incremental from the version held when the log still has what follows
        # it; otherwise (a name not held, a log trimmed past it) from the newest
        # version whose grid is stored.
        after = held
        records = await self.store.arecords(name, after, _CATCH_UP_COUNT) if held else []
        if not records or records[0].version != held + 1:
            after = max(head.snapshot - 1, 0)
            records = await self.store.arecords(name, after, _CATCH_UP_COUNT)
        while records:
            after = await self._apply(name, records)
            if after >= head.version:
                break
            records = await self.store.arecords(name, after, _CATCH_UP_COUNT)
        return head.version - held

    def load(self, name: str) -> bool:
        """Fetch ``name`` from the store now (a plan by a name not held); whether it is held.

        Called on a worker; :class:`StoreUnavailable` when Redis is away.
        """
        bound = self.store.settings.connect_timeout_s + 4 * self.store.settings.timeout_s

        async def load() -> bool:
            await self._catch_up_name(name)
            return name in self.names.held()

        return self.store.run(load(), bound)

    async def _follow_once(self) -> None:
        positions = self.names.held()
        if not positions:
            await self._sleep()
            return
        records = await self.store.afollow(positions)
        by_name: dict[str, list[Record]] = {}
        for record in records:
            by_name.setdefault(record.name, []).append(record)
        for name, batch in by_name.items():
            try:
                await self._apply(name, batch)
            except StoreUnavailable:
                raise
            except Exception as exc:
                self._count_failure(name, exc)
                # Plans by name wait (then answer STORE_UNAVAILABLE) rather than
                # answer on a version the store has moved past.
                self._mark_stale([name])

    async def _apply(self, name: str, records: Sequence[Record]) -> int:
        version = await asyncio.to_thread(
            self.names.apply_records, name, [record.data for record in records]
        )
        now = time.time()
        if self.metrics is not None:
            for record in records:
                stamped = _time_unix(record.data)
                if stamped is not None:
                    self.metrics.store_log_lag_seconds.observe(max(0.0, now - stamped))
        return version

    def _count_failure(self, name: str, exc: BaseException) -> None:
        log.error(
            "store: could not apply a version from the shared store",
            extra={"map_name": name, "error": str(exc)[:300], "kind": type(exc).__name__},
        )
        if self.metrics is not None:
            self.metrics.store_requests.labels("apply", "corrupt").inc()


def _time_unix(data: bytes) -> float | None:
    try:
        value = json.loads(data).get("time_unix")
    except (ValueError, AttributeError):
        return None
    return float(value) if isinstance(value, int | float) else None
