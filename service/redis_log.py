"""Named maps' version log in the shared store: a :class:`~service.versions.VersionLog` on Redis.

What named maps record per name (records, the grids of uploads and snapshots)
goes to Redis through :class:`~service.shared_store.SharedStore`, so that every
replica sees every version. A grid is stored under its map_id before the record
that needs it is appended; the append is the store's one atomic script (the
version check that makes two replicas unable to both write version 8).

Every method may raise :class:`~service.errors.StoreUnavailable` (503
``STORE_UNAVAILABLE``): the caller then publishes and acknowledges nothing.
A record read back that is not what this service writes (wrong name, wrong
version, not a record) raises :class:`~service.shared_store.StoreCorrupt`.

>>> RedisLog.shared
True
"""

from __future__ import annotations

import cpgm
from service.shared_store import AppendConflict, SharedStore, StoreCorrupt
from service.versions import Record

__all__ = ["RedisLog"]

# Records read per round trip: a name's log is read in rounds of this many.
_ROUND = 256


class RedisLog:
    """The version log of named maps in Redis (``CPGM_STORE_URL``)."""

    shared = True
    """Other replicas read this log: every version's grid is stored as a file log stores it
    (uploads, snapshots), whatever :attr:`durable` says."""

    def __init__(self, store: SharedStore) -> None:
        self.store = store

    @property
    def durable(self) -> bool:
        """Redis said ``appendonly yes`` and ``appendfsync always``: an acknowledged version
        is on its disk (a Redis that says otherwise may lose the last second of them)."""
        return self.store.status().durable

    @property
    def available(self) -> bool:
        return self.store.available

    def append(self, record: Record, grid: bytes | None = None) -> None:
        if grid is not None:
            self.store.put_grid(record.map_id, grid)
        try:
            self.store.append(
                record.name,
                record.version,
                record.to_bytes(),
                record.map_id,
                grid_stored=grid is not None,
            )
        except AppendConflict as exc:
            raise cpgm.VersionConflict(
                f"version {record.version} of {record.name!r} is taken: another replica "
                f"wrote it; the latest is {exc.latest}",
                latest_version=exc.latest,
                name=record.name,
            ) from None

    def put_grid(self, name: str, version: int, grid: bytes) -> None:
        record = self._record(name, version)
        if record is None:
            raise KeyError(f"{name!r} has no version {version} in the shared store")
        self.store.put_snapshot(name, version, record.map_id, grid)

    def latest(self, name: str) -> int:
        return self.store.latest(name)

    def names(self) -> list[str]:
        return self.store.names()

    def records(self, name: str, after: int = 0) -> list[Record]:
        out: list[Record] = []
        while True:
            batch = self.store.records(name, after, _ROUND)
            out.extend(self.parse(name, entry.version, entry.data) for entry in batch)
            if len(batch) < _ROUND:
                return out
            after = batch[-1].version

    def grid(self, name: str, version: int) -> bytes | None:
        record = self._record(name, version)
        if record is None:
            return None
        return self.store.get_grid(record.map_id)

    def stored_grids(self, name: str) -> list[int]:
        """The versions of ``name`` whose grid is stored, in order."""
        return self.store.stored(name)

    def locate(self, map_id: str) -> tuple[str, int] | None:
        return self.store.locate(map_id)

    def parse(self, name: str, version: int, data: bytes) -> Record:
        """A record read from the log, checked against where it was found."""
        key = f"{self.store.settings.prefix}log:{name}"
        try:
            record = Record.from_bytes(data)
        except (ValueError, KeyError, TypeError) as exc:
            raise StoreCorrupt(
                f"version {version} of {name!r} is not a record ({exc})", key
            ) from None
        if record.name != name or record.version != version:
            raise StoreCorrupt(
                f"the record at version {version} of {name!r} says {record.name!r} "
                f"version {record.version}",
                key,
            )
        return record

    def _record(self, name: str, version: int) -> Record | None:
        batch = self.store.records(name, version - 1, 1)
        if not batch or batch[0].version != version:
            return None
        return self.parse(name, version, batch[0].data)
