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
    ) -> None:
        self.log = log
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

    # ------------------------------------------------------------------ writers
    def put(self, name: str, occupancy: cpgm.OccupancyMap) -> Put:
        """``occupancy`` as the next version of ``name`` (its first when the name is new)."""
        entry = self._entry(name, create=True)
        with entry.lock:
            live = entry.live
            if live is not None and live.latest.map_id == occupancy.map_id:
                latest = live.latest
                return Put(name, latest.version, latest.map_id, entry.parent_map_id, False)
            parent = None if live is None else (live.version, live.latest.map_id)
            version = 1 if live is None else live.version + 1
            grid = cpgm.encode_grid(occupancy) if self.log.durable else None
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
        the latest), :class:`cpgm.InvalidInput` (a bad patch): nothing changes then."""
        entry = self._entry(name)
        assert entry.live is not None
        recorded: list[Record] = []

        def commit(update: cpgm.LiveUpdate) -> None:
            version = update.version.version
            snapshot = self.log.durable and version % self.snapshot_every == 0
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

        entry.used = time.monotonic()
        try:
            update = entry.live.update(
                patches,
                base_version=base_version,
                occupied_threshold=occupied_threshold,
                max_vertices=self.max_vertices,
                commit=commit,
            )
        except cpgm.VersionConflict as conflict:
            conflict.details["name"] = name
            raise
        entry.parent_map_id = update.change.parent.map_id
        entry.updated_unix = recorded[0].time_unix if recorded else time.time()
        return update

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
