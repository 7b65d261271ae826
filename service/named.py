"""Named maps: a name's versions, each recorded before it is published, each read whole.

One :class:`cpgm.LiveMap` per name holds its latest version (and the previous
one, the spare the next update writes); a :class:`~service.versions.VersionLog`
records every version before it is published, so that with ``CPGM_DATA_DIR`` an
acknowledged version survives a restart (:meth:`NamedMaps.recover` replays each
name), and without it the service says it keeps them in memory only.

- :meth:`NamedMaps.put`: a whole map under a name, the next version (the same map
  as the latest is no new version).
- :meth:`NamedMaps.update`: patches applied incrementally to the latest version;
  ``base_version`` checked; bad patches refused before any version is consumed.
- :meth:`NamedMaps.acquire`: a whole version to read (the latest, or one still held).

With a shared store (``CPGM_STORE_URL``, :class:`~service.redis_log.RedisLog`) other
replicas append versions too; the follower (:mod:`service.replication`) hands them to
:meth:`NamedMaps.apply_records`, and :attr:`NamedMaps.before_read` (the follower's read
gate) brings a name to the store's newest version before it is read by name, or
loads a name this replica does not hold yet. A write whose version another replica
took meanwhile catches up and is tried again (no ``base_version``), or is the
conflict it is (``base_version`` given).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

import cpgm
from service.errors import MapNotFound
from service.versions import Record, VersionLog, replay

__all__ = ["NameInfo", "NamedMaps", "Put"]

logger = logging.getLogger("cpgm.named")

_CATCH_UPS = 3
"""Writes tried again after catching up, when another replica took their version."""


class _Diverged(Exception):
    """Applying a record here did not give the map_id it records."""


@dataclass(frozen=True)
class NameInfo:
    """What a name points to: its latest version."""

    name: str
    version: int
    map_id: str
    parent_map_id: str | None
    updated_unix: float


@dataclass(frozen=True)
class Put:
    """What :meth:`NamedMaps.put` did."""

    name: str
    version: int
    map_id: str
    parent_map_id: str | None
    created: bool
    """False when the map was the latest version already (no new version)."""


@dataclass(eq=False)
class _Name:
    live: cpgm.LiveMap | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)
    parent_map_id: str | None = None
    updated_unix: float = 0.0
    used: float = 0.0
    """``time.monotonic()`` of its last read or write: the least recently used go first."""


class NamedMaps:
    """Every named map of this service and the log of their versions.

    Parameters
    ----------
    log
        Where versions are recorded (:class:`~service.versions.MemoryLog`,
        :class:`~service.versions.FileLog`, a shared store).
    max_cells
        Bound on a grid read back from the log.
    max_vertices
        Most points of a polygon patch.
    snapshot_every
        With a durable log, store the whole grid of every n-th version too, so that a
        restart replays at most n - 1 records per name.
    on_retire
        Called with ``(name, version)`` of each version whose arrays are reused or
        dropped (to forget it in a cache by map_id).
    """

    def __init__(
        self,
        log: VersionLog,
        *,
        max_cells: int,
        max_vertices: int = cpgm.patches.DEFAULT_MAX_VERTICES,
        snapshot_every: int = 100,
        on_retire: Callable[[str, cpgm.LiveVersion], None] | None = None,
        before_read: Callable[[str], None] | None = None,
    ) -> None:
        self.log = log
        self.before_read = before_read
        """Called (on the caller's thread) before a read of a name's latest version, and
        before a write to a name not held here: with a shared store, the follower's gate,
        which catches the name up with the store (bounded; raises
        :class:`~service.errors.StoreUnavailable` past its bound)."""
        self.max_cells = max_cells
        self.max_vertices = max_vertices
        self.snapshot_every = snapshot_every
        self._on_retire = on_retire or (lambda _name, _version: None)
        self._lock = threading.Lock()
        self._names: dict[str, _Name] = {}

    # ------------------------------------------------------------------ recovery
    def recover(self) -> list[str]:
        """Load every name the log holds, at its latest version; the names that failed."""
        failed = []
        for name in self.log.names():
            try:
                stored = getattr(self.log, "stored_grids", None)
                occupancy, version = replay(
                    self.log,
                    name,
                    max_cells=self.max_cells,
                    stored=stored(name) if stored is not None else None,
                )
            except (ValueError, KeyError, cpgm.InvalidInput) as exc:
                logger.error("named map %r could not be recovered: %s", name, exc)
                failed.append(name)
                continue
            last = self.log.records(name, after=version - 1)[0]
            entry = self._entry(name, create=True)
            entry.live = self._live(name, occupancy, version)
            entry.parent_map_id, entry.updated_unix = last.parent_map_id, last.time_unix
        return failed

    # ------------------------------------------------------------------ readers
    def names(self) -> list[str]:
        with self._lock:
            return sorted(name for name, entry in self._names.items() if entry.live is not None)

    def info(self, name: str) -> NameInfo:
        entry = self._entry(name)
        assert entry.live is not None
        latest = entry.live.latest
        return NameInfo(
            name, latest.version, latest.map_id, entry.parent_map_id, entry.updated_unix
        )

    @contextlib.contextmanager
    def acquire(self, name: str, version: int | None = None) -> Iterator[cpgm.LiveVersion]:
        """The latest version of ``name`` (or ``version``, while held) to read whole."""
        if version is None and self.before_read is not None:
            self.before_read(name)
        entry = self._entry(name)
        assert entry.live is not None
        entry.used = time.monotonic()
        try:
            held = entry.live.acquire(version)
            current = held.__enter__()
        except KeyError:
            raise MapNotFound(
                f"version {version} of map {name!r} is no longer held here: the latest is "
                f"{entry.live.version}",
                name=name,
                version=version,
                latest_version=entry.live.version,
            ) from None
        try:
            yield current
        finally:
            held.__exit__(None, None, None)

    def costmap(
        self, name: str, version: cpgm.LiveVersion, robot: cpgm.Robot, params: cpgm.CpgmParams
    ) -> cpgm.Cpgm:
        """The CPGM of an acquired version, built once into the name's own arrays."""
        entry = self._entry(name)
        assert entry.live is not None
        return entry.live.cpgm(version, robot, params)

    def find(self, map_id: str) -> tuple[str, int] | None:
        """The ``(name, version)`` of a version held now whose map is ``map_id``."""
        with self._lock:
            lives = [(name, e.live) for name, e in self._names.items() if e.live is not None]
        for name, live in lives:
            for held in live.held():
                if held.map_id == map_id:
                    return name, held.version
        return None

    @property
    def nbytes(self) -> int:
        with self._lock:
            lives = [entry.live for entry in self._names.values() if entry.live is not None]
        return sum(live.nbytes for live in lives)

    def held(self) -> dict[str, int]:
        """Name -> the latest version held here (what the follower follows from)."""
        with self._lock:
            lives = [(name, e.live) for name, e in self._names.items() if e.live is not None]
        return {name: live.version for name, live in lives}

    @property
    def _keeps_grids(self) -> bool:
        # Durable logs and shared ones need the grids: a restart, another replica.
        return self.log.durable or bool(getattr(self.log, "shared", False))

    # ------------------------------------------------------------------ writers
    def put(self, name: str, occupancy: cpgm.OccupancyMap) -> Put:
        """``occupancy`` as the next version of ``name`` (its first when the name is new)."""
        if self.before_read is not None and name not in self.held():
            self.before_read(name)  # held by the store already: its next version
        for attempt in range(_CATCH_UPS + 1):
            try:
                return self._put(name, occupancy)
            except cpgm.VersionConflict:
                # Only a shared log refuses a put: another replica took the version.
                if self.before_read is None or attempt == _CATCH_UPS:
                    raise
                self.before_read(name)
        raise AssertionError("unreachable")

    def _put(self, name: str, occupancy: cpgm.OccupancyMap) -> Put:
        entry = self._entry(name, create=True)
        with entry.lock:
            live = entry.live
            if live is not None and live.latest.map_id == occupancy.map_id:
                latest = live.latest
                return Put(name, latest.version, latest.map_id, entry.parent_map_id, False)
            parent = None if live is None else (live.version, live.latest.map_id)
            version = 1 if live is None else live.version + 1
            grid = cpgm.encode_grid(occupancy) if self._keeps_grids else None
            record = Record.upload(name, version, occupancy, parent)
            if live is None:
                self.log.append(record, grid)
                entry.live = self._live(name, occupancy, version)
            elif (patch := _difference(live.latest.map, occupancy)) is not None:
                # The same geometry: the new map is the latest with one rectangle changed,
                # so its CPGMs are carried over incrementally instead of built again.
                def commit(update: cpgm.LiveUpdate) -> None:
                    if update.version.map_id != occupancy.map_id:  # never: the patch is exact
                        raise RuntimeError(f"{name!r}: the difference did not give the map")
                    self.log.append(record, grid)

                live.update([patch], commit=commit)
            else:
                live.replace(occupancy, commit=lambda _: self.log.append(record, grid))
            entry.parent_map_id = None if parent is None else parent[1]
            entry.updated_unix = record.time_unix
            entry.used = time.monotonic()
            return Put(name, version, occupancy.map_id, entry.parent_map_id, True)

    def update(
        self,
        name: str,
        patches: Sequence[cpgm.Patch],
        *,
        base_version: int | None = None,
        occupied_threshold: int = 65,
    ) -> cpgm.LiveUpdate:
        """Apply ``patches`` to the latest version of ``name``: the next version, recorded
        before it is published. Raises :class:`cpgm.VersionConflict` (``base_version`` not
        the latest), :class:`cpgm.InvalidInput` (a bad patch): nothing changes then.

        With a shared log, a version another replica took first is caught up with and
        the update tried again on the newest version, unless ``base_version`` was given
        and is older than that (the conflict it is); a ``base_version`` newer than the
        version held here is caught up with first."""
        if self.before_read is not None and name not in self.held():
            self.before_read(name)  # a name another replica created
        for attempt in range(_CATCH_UPS + 1):
            try:
                return self._update(name, patches, base_version, occupied_threshold)
            except cpgm.VersionConflict as conflict:
                conflict.details["name"] = name
                if base_version is not None:
                    conflict.details.setdefault("base_version", base_version)
                latest = conflict.details.get("latest_version")
                behind = base_version is None or (isinstance(latest, int) and base_version > latest)
                if self.before_read is None or not behind or attempt == _CATCH_UPS:
                    raise
                self.before_read(name)
        raise AssertionError("unreachable")

    def _update(
        self,
        name: str,
        patches: Sequence[cpgm.Patch],
        base_version: int | None,
        occupied_threshold: int,
    ) -> cpgm.LiveUpdate:
        entry = self._entry(name)
        recorded: list[Record] = []

        def commit(update: cpgm.LiveUpdate) -> None:
            version = update.version.version
            snapshot = self._keeps_grids and version % self.snapshot_every == 0
            grid = cpgm.encode_grid(update.change.map) if snapshot else None
            record = Record.update(
                name,
                version,
                update.change,
                patches,
                occupied_threshold,
                grid_stored=grid is not None,
            )
            self.log.append(record, grid)
            recorded.append(record)

        with entry.lock:  # one writer per name: a local update or the follower's records
            assert entry.live is not None
            entry.used = time.monotonic()
            update = entry.live.update(
                patches,
                base_version=base_version,
                occupied_threshold=occupied_threshold,
                max_vertices=self.max_vertices,
                commit=commit,
            )
            entry.parent_map_id = update.change.parent.map_id
            entry.updated_unix = recorded[0].time_unix if recorded else time.time()
            return update

    # ------------------------------------------------------------------ followers
    def apply_records(self, name: str, records: Sequence[bytes]) -> int:
        """Apply versions of ``name`` that other replicas appended (the follower's hook).

        ``records`` are the log's bytes, in any order, some possibly held already
        (skipped). An update on the version held is applied incrementally (CPGMs
        carried over) and checked by its map_id; anything else (an upload, a gap after
        a trimmed log, a map_id that differs) loads that version's stored grid, or
        replays it from the newest stored grid, each checked by map_id. Returns the
        version now held. Raises (``ValueError``, ``cpgm.InvalidInput``,
        ``StoreUnavailable``) when a version cannot be had; what was applied before
        it stays.
        """
        parsed = sorted((_record_of(name, raw) for raw in records), key=lambda r: r.version)
        entry = self._entry(name, create=True)
        with entry.lock:
            for record in parsed:
                self._apply(name, entry, record)
            return 0 if entry.live is None else entry.live.version

    def rebuild(self, name: str, version: int) -> cpgm.OccupancyMap:
        """The map of ``version`` of ``name`` from the log (an old version asked for by its
        map_id): the newest stored grid at or below it and the records after it."""
        stored = getattr(self.log, "stored_grids", None)
        occupancy, _ = replay(
            self.log,
            name,
            max_cells=self.max_cells,
            stored=stored(name) if stored is not None else None,
            upto=version,
        )
        return occupancy

    def _apply(self, name: str, entry: _Name, record: Record) -> None:
        """Make ``record`` the latest version of ``entry``; the caller holds its lock."""
        live = entry.live
        if live is not None and record.version <= live.version:
            return
        applied = False
        if (
            live is not None
            and record.kind == "update"
            and record.version == live.version + 1
            and record.parent_map_id == live.latest.map_id
        ):
            applied = self._apply_update(name, live, record)
        if not applied:
            occupancy = self._version_map(name, record)
            if live is not None and record.version == live.version + 1:
                patch = _difference(live.latest.map, occupancy)
                if patch is not None:
                    live.update([patch], commit=_expect(record.map_id), max_vertices=1 << 30)
                else:
                    live.replace(occupancy)
            else:  # the first version held here, or past a gap: a new live map
                entry.live = self._live(name, occupancy, record.version)
        entry.parent_map_id = record.parent_map_id
        entry.updated_unix = record.time_unix
        entry.used = time.monotonic()

    def _apply_update(self, name: str, live: cpgm.LiveMap, record: Record) -> bool:
        """``record``'s patches on the version held; False when they do not give its map."""
        try:
            live.update(
                record.patch_objects(),
                occupied_threshold=record.occupied_threshold,
                max_vertices=1 << 30,
                commit=_expect(record.map_id),
            )
        except (_Diverged, cpgm.InvalidInput, ValueError, KeyError, TypeError) as exc:
            logger.warning(
                "named map %r: version %d not applied incrementally (%s); loading it whole",
                name,
                record.version,
                exc,
            )
            return False
        return True

    def _version_map(self, name: str, record: Record) -> cpgm.OccupancyMap:
        """The map of ``record``'s version: its stored grid, else replayed from the log."""
        blob = self.log.grid(name, record.version)
        if blob is not None:
            return cpgm.decode_grid(blob, max_cells=self.max_cells, map_id=record.map_id)
        return self.rebuild(name, record.version)

    def trim(self, budget: int) -> int:
        """Bring the named maps within ``budget`` bytes: first the spare buffers (the next
        update of that name then copies its map whole), then the CPGMs of the least recently
        used names (built again when asked for). The latest grids always stay. Returns the
        bytes still held."""
        with self._lock:
            entries = sorted(
                (e for e in self._names.values() if e.live is not None), key=lambda e: e.used
            )
        held = self.nbytes
        for entry in entries:
            if held <= budget:
                break
            assert entry.live is not None
            entry.live.drop_spare()
            held = self.nbytes
        for entry in entries:
            if held <= budget:
                break
            assert entry.live is not None
            entry.live.drop_cpgms()
            held = self.nbytes
        return held

    # ------------------------------------------------------------------ internals
    def _live(self, name: str, occupancy: cpgm.OccupancyMap, version: int) -> cpgm.LiveMap:
        return cpgm.LiveMap(
            occupancy, version, on_retire=lambda retired: self._on_retire(name, retired)
        )

    def _entry(self, name: str, *, create: bool = False) -> _Name:
        with self._lock:
            entry = self._names.get(name)
            if entry is None and create:
                entry = self._names[name] = _Name()
        if entry is None or (entry.live is None and not create):
            raise MapNotFound(
                f"no map is named {name!r} here: send it with POST /maps and a name",
                name=name,
            )
        return entry


def _record_of(name: str, raw: bytes) -> Record:
    """The record ``raw`` of ``name``; ``ValueError`` when it is none, or another name's."""
    try:
        record = Record.from_bytes(raw)
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"a log entry of {name!r} is not a version record: {exc}") from None
    if record.name != name:
        raise ValueError(f"a log entry of {name!r} is a record of {record.name!r}")
    return record


def _expect(map_id: str) -> Callable[[cpgm.LiveUpdate], None]:
    """A commit hook that refuses an update whose map is not ``map_id``."""

    def check(update: cpgm.LiveUpdate) -> None:
        if update.version.map_id != map_id:
            raise _Diverged(f"gives map {update.version.map_id}, not the recorded {map_id}")

    return check


def _difference(old: cpgm.OccupancyMap, new: cpgm.OccupancyMap) -> cpgm.CellPatch | None:
    """The rectangle of ROS values that turns ``old`` into ``new``, when both have the same
    geometry (else ``None``: a new map whole)."""
    if old.header != new.header:
        return None
    changed = old.cells != new.cells
    rows = np.flatnonzero(changed.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(changed.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    values = new.cells[r0:r1, c0:c1].astype(np.int16) * 100  # 1 -> 100 (occupied)
    values[new.cells[r0:r1, c0:c1] < 0] = -1
    return cpgm.CellPatch(c0, r0, c1 - c0, r1 - r0, values.reshape(-1))
