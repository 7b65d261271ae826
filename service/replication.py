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
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from service.errors import StoreUnavailable
from service.metrics import ServiceMetrics
from service.shared_store import Record, SharedStore, StoreCorrupt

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
    """Keeps the names of ``names`` at the store's newest version (see the module doc).

    ``on_applied`` is called (on a thread of the follower) after versions were applied,
    to keep the named maps within their memory budget.
    """

    def __init__(
        self,
        store: SharedStore,
        names: HeldNames,
        metrics: ServiceMetrics | None = None,
        on_applied: Callable[[], None] | None = None,
    ) -> None:
        self.store = store
        self.names = names
        self.metrics = metrics
        self.on_applied = on_applied
        self._lock = threading.Lock()
        self._stale: set[str] = set()
        self._failed: dict[str, str] = {}
        self._loading: dict[str, asyncio.Lock] = {}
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
        """Names held here that the store may have newer versions of (being caught up)."""
        with self._lock:
            return sorted(self._stale)

    def failed(self) -> dict[str, str]:
        """Names whose newest version could not be applied here, and why."""
        with self._lock:
            return dict(self._failed)

    def details(self) -> dict[str, Any]:
        """What ``/readyz`` says of the follower."""
        return {
            "caught_up": self.ready,
            "catching_up": self.stale(),
            "unapplied": self.failed(),
        }

    def before_read(self, name: str) -> None:
        """The read gate: return once ``name`` is held at the store's newest version.

        Called on a worker before a read of ``name``'s latest version. Raises
        :class:`StoreUnavailable` when the store has a newer version that could not be
        applied within the bound. Nothing is asked while Redis is known to be away.
        """
        if not self.store.available:
            return
        try:
            head = self.store.head(name)
        except StoreUnavailable:
            return  # just went away: what is held is the newest anyone can have
        except StoreCorrupt as exc:
            raise StoreUnavailable(
                f"map {name!r} cannot be read from the shared store: {exc}",
                self.store.settings.retry_after_s,
            ) from None
        if head is None or head.version <= self.names.held().get(name, 0):
            return
        if self.metrics is not None:
            self.metrics.store_read_catch_ups.inc()
        self.load(name)
        held = self.names.held().get(name, 0)
        if held < head.version:
            reason = self.failed().get(name, "see the service's log")
            raise StoreUnavailable(
                f"map {name!r} could not catch up with the shared store (version "
                f"{head.version}, {held} held here): {reason}",
                self.store.settings.retry_after_s,
            )

    def load(self, name: str) -> bool:
        """Bring ``name`` to the store's newest version now (bounded); whether it is held.

        Called on a worker; :class:`StoreUnavailable` when Redis is away or the name's
        versions cannot be applied (the reason is in :meth:`failed` and the log).
        """
        bound = self.store.settings.connect_timeout_s + 4 * self.store.settings.timeout_s

        async def load() -> bool:
            try:
                await self._catch_up_name(name)
            except StoreUnavailable:
                raise
            except Exception as exc:
                self._count_failure(name, exc)
                raise StoreUnavailable(
                    f"map {name!r} could not be read from the shared store: {exc}",
                    self.store.settings.retry_after_s,
                ) from None
            return name in self.names.held()

        return self.store.run(load(), bound)

    def _mark_stale(self, names: Sequence[str]) -> None:
        with self._lock:
            self._stale.update(names)

    def _store_changed(self, available: bool) -> None:
        # On the store's loop. Only a return makes names stale: while Redis is
        # away, no replica can append, so what is held is the newest there is.
        if available:
            self._mark_stale(list(self.names.held()))
            self._wake.set()

    # ------------------------------------------------------------------ life
    def start(self) -> None:
        self._task = self.store.submit(self._run())

    def wait_ready(self, stop: threading.Event) -> bool:
        """Wait for :attr:`ready` (or ``stop``); whether it is ready."""
        while not self.ready:
            if stop.wait(0.02):
                return False
        return True

    def close(self) -> None:
        """Stop following."""
        if self._task is not None:
            self._task.cancel()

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
            self._mark_stale(sorted(set(await self.store.anames()) | set(self.names.held())))
        behind = 0
        for name in self.stale():
            try:
                behind += await self._catch_up_name(name)
            except StoreUnavailable:
                raise
            except Exception as exc:
                self._count_failure(name, exc)
            with self._lock:
                self._stale.discard(name)
        if self.metrics is not None:
            self.metrics.store_log_behind.set(behind)
        if self._preload:
            log.info(
                "store: caught up",
                extra={"versions_applied": behind, "unapplied": sorted(self.failed())},
            )
        self._preload = False
        self._ready = True

    async def _catch_up_name(self, name: str) -> int:
        """Apply the records of ``name`` newer than the version held; how many versions that was.

        One catch-up of a name at a time (the gate of many plans, the background).
        """
        lock = self._loading.setdefault(name, asyncio.Lock())
        async with lock:
            head = await self.store.ahead(name)
            held = self.names.held().get(name, 0)
            if head is None or head.version <= held:
                self._applied(name)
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
            self._applied(name)
            return head.version - held

    async def _follow_once(self) -> None:
        failed = self.failed()
        positions = {n: v for n, v in self.names.held().items() if n not in failed}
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
                # Not followed any more (its records would come back at once); reads of
                # it try again through the gate, and answer STORE_UNAVAILABLE meanwhile.
                self._count_failure(name, exc)

    async def _apply(self, name: str, records: Sequence[Record]) -> int:
        for record in records:
            said = _version_of(record.data)
            if said != record.version:
                raise StoreCorrupt(
                    f"log entry {record.version} of {name!r} holds a record of version {said}",
                    f"{self.store.settings.prefix}log:{name}",
                )
        version = await asyncio.to_thread(
            self.names.apply_records, name, [record.data for record in records]
        )
        now = time.time()
        if self.metrics is not None:
            for record in records:
                stamped = _time_unix(record.data)
                if stamped is not None:
                    self.metrics.store_log_lag_seconds.observe(max(0.0, now - stamped))
        if self.on_applied is not None:
            await asyncio.to_thread(self.on_applied)
        return version

    def _applied(self, name: str) -> None:
        with self._lock:
            self._failed.pop(name, None)

    def _count_failure(self, name: str, exc: BaseException) -> None:
        reason = f"{type(exc).__name__}: {str(exc)[:300]}"
        with self._lock:
            self._failed[name] = reason
        log.error(
            "store: could not apply a version from the shared store",
            extra={"map_name": name, "error": reason},
        )
        if self.metrics is not None:
            self.metrics.store_requests.labels("apply", "corrupt").inc()


def _fields(data: bytes) -> dict[str, Any]:
    try:
        value = json.loads(data)
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}


def _version_of(data: bytes) -> int | None:
    value = _fields(data).get("version")
    return value if isinstance(value, int) else None


def _time_unix(data: bytes) -> float | None:
    value = _fields(data).get("time_unix")
    return float(value) if isinstance(value, int | float) else None
