"""The record of every version of every named map: in memory, or durable in ``CPGM_DATA_DIR``.

A **record** is one version of one name, as canonical JSON bytes (UTF-8, sorted
keys, no spaces): what another replica needs to apply it incrementally and check
it by ``map_id`` (docs/api.md, "Live maps"; /work/notes/interfaces.md for the
shared store)::

    {"format": "cpgm.version.v1", "name": "floor-1", "version": 8, "kind": "update",
     "parent_version": 7, "parent_map_id": "...", "map_id": "...",
     "occupied_threshold": 65, "patches": [...], "changed_cells": 150,
     "changed_bbox": {"x": 10, "y": 20, "width": 30, "height": 5}, "time_unix": ...}

An ``"upload"`` record (a whole map sent under the name) has no patches; its grid
is stored beside it. A log keeps, per name, the records in version order and the
grids of some versions (every upload, and snapshots), so that a name's latest map
is the newest stored grid at or below it with the later records replayed.

:class:`FileLog` lays them out as ``names/n-<name>/<version:010d>.json`` and
``.grid`` (:func:`cpgm.encode_grid`); each file is written under a temporary name
in the same directory, fsynced, linked to its final name (which fails when the
version exists: the atomic version check) and the directory fsynced, before the
caller acknowledges anything. A crash leaves whole files or none.
"""

from __future__ import annotations

import base64
import itertools
import json
import logging
import os
import re
import threading
import time
import uuid
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

import cpgm

__all__ = [
    "FileLog",
    "MemoryLog",
    "Record",
    "VersionLog",
    "patch_from_record",
    "patch_to_record",
    "replay",
]

FORMAT = "cpgm.version.v1"
_VERSION_FILE = re.compile(r"(\d{10})\.(json|grid)")
logger = logging.getLogger("cpgm.versions")


# ------------------------------------------------------------------------ records
def patch_to_record(patch: cpgm.Patch) -> dict[str, Any]:
    """The canonical JSON form of a patch (a rectangle's data as base64 of int8 values)."""
    if isinstance(patch, cpgm.CellPatch):
        data = base64.b64encode(patch.data.astype(np.int8).tobytes()).decode("ascii")
        return {
            "x": patch.x,
            "y": patch.y,
            "width": patch.width,
            "height": patch.height,
            "data": data,
        }
    if isinstance(patch, cpgm.PolygonPatch):
        return {"polygon": patch.points.tolist(), "value": patch.value}
    return {"circle": {"x": patch.x, "y": patch.y, "radius": patch.radius}, "value": patch.value}


def patch_from_record(entry: Mapping[str, Any]) -> cpgm.Patch:
    """The patch of :func:`patch_to_record`'s form."""
    if "polygon" in entry:
        return cpgm.PolygonPatch(entry["polygon"], entry["value"])
    if "circle" in entry:
        circle = entry["circle"]
        return cpgm.CirclePatch(circle["x"], circle["y"], circle["radius"], entry["value"])
    data = base64.b64decode(entry["data"], validate=True)
    return cpgm.CellPatch(entry["x"], entry["y"], entry["width"], entry["height"], data)


def _box(box: cpgm.patches.Box | None) -> dict[str, int] | None:
    if box is None:
        return None
    row0, row1, col0, col1 = box
    return {"x": col0, "y": row0, "width": col1 - col0, "height": row1 - row0}


@dataclass(frozen=True)
class Record:
    """One version of one name, as the log keeps it."""

    name: str
    version: int
    kind: str
    """``"upload"`` or ``"update"``."""
    map_id: str
    parent_version: int | None
    parent_map_id: str | None
    occupied_threshold: int
    patches: tuple[dict[str, Any], ...]
    changed_cells: int
    changed_bbox: dict[str, int] | None
    time_unix: float
    grid_stored: bool = False
    """The version's grid was stored before the record was appended (always for an
    upload); snapshots stored later are known to the log, not to the record."""

    @classmethod
    def upload(
        cls,
        name: str,
        version: int,
        occupancy: cpgm.OccupancyMap,
        parent: tuple[int, str] | None,
    ) -> Record:
        return cls(
            name,
            version,
            "upload",
            occupancy.map_id,
            parent[0] if parent else None,
            parent[1] if parent else None,
            65,
            (),
            0,
            None,
            time.time(),
            grid_stored=True,
        )

    @classmethod
    def update(
        cls,
        name: str,
        version: int,
        change: cpgm.MapChange,
        patches: Sequence[cpgm.Patch],
        occupied_threshold: int,
        grid_stored: bool = False,
    ) -> Record:
        return cls(
            name,
            version,
            "update",
            change.map.map_id,
            version - 1,
            change.parent.map_id,
            occupied_threshold,
            tuple(patch_to_record(p) for p in patches),
            change.changed_cells,
            _box(change.changed_bbox),
            time.time(),
            grid_stored,
        )

    def to_bytes(self) -> bytes:
        body = {
            "format": FORMAT,
            "name": self.name,
            "version": self.version,
            "kind": self.kind,
            "map_id": self.map_id,
            "parent_version": self.parent_version,
            "parent_map_id": self.parent_map_id,
            "occupied_threshold": self.occupied_threshold,
            "patches": list(self.patches),
            "changed_cells": self.changed_cells,
            "changed_bbox": self.changed_bbox,
            "time_unix": self.time_unix,
            "grid_stored": self.grid_stored,
        }
        return json.dumps(body, sort_keys=True, separators=(",", ":")).encode()

    @classmethod
    def from_bytes(cls, raw: bytes) -> Record:
        body = json.loads(raw)
        if body.get("format") != FORMAT:
            raise ValueError(f"not a {FORMAT} record")
        return cls(
            str(body["name"]),
            int(body["version"]),
            str(body["kind"]),
            str(body["map_id"]),
            body["parent_version"],
            body["parent_map_id"],
            int(body["occupied_threshold"]),
            tuple(body["patches"]),
            int(body["changed_cells"]),
            body["changed_bbox"],
            float(body["time_unix"]),
            bool(body["grid_stored"]),
        )

    def patch_objects(self) -> list[cpgm.Patch]:
        return [patch_from_record(entry) for entry in self.patches]


# ---------------------------------------------------------------------------- logs
class VersionLog(Protocol):
    """Where the versions of named maps are recorded (memory, files, a shared store)."""

    @property
    def durable(self) -> bool:
        """Whether an appended record survives the process (said in /readyz details)."""
        ...

    def append(self, record: Record, grid: bytes | None = None) -> None:
        """Record ``record`` (and ``grid``, its version's :func:`cpgm.encode_grid`) for good.

        Raises :class:`cpgm.VersionConflict` unless ``record.version`` is one above the
        name's latest; nothing is recorded then.
        """
        ...

    def put_grid(self, name: str, version: int, grid: bytes) -> None:
        """Store a snapshot of a recorded version's grid (idempotent)."""
        ...

    def latest(self, name: str) -> int:
        """The name's latest version, 0 when it has none."""
        ...

    def names(self) -> list[str]: ...

    def records(self, name: str, after: int = 0) -> list[Record]:
        """The name's records above version ``after``, in order."""
        ...

    def grid(self, name: str, version: int) -> bytes | None:
        """The stored grid of that version, if one was stored."""
        ...

    def locate(self, map_id: str) -> tuple[str, int] | None:
        """A ``(name, version)`` whose map is ``map_id`` (the latest such), or None."""
        ...


class MemoryLog:
    """Records kept in this process only (``CPGM_DATA_DIR`` unset); grids are not kept,
    since the live map holds its latest version anyway."""

    durable = False

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._records: dict[str, list[Record]] = {}
        self._where: dict[str, tuple[str, int]] = {}

    def append(self, record: Record, grid: bytes | None = None) -> None:
        with self._lock:
            records = self._records.setdefault(record.name, [])
            _check_next(record, len(records))
            records.append(record)
            self._where[record.map_id] = (record.name, record.version)

    def locate(self, map_id: str) -> tuple[str, int] | None:
        with self._lock:
            return self._where.get(map_id)

    def put_grid(self, name: str, version: int, grid: bytes) -> None:
        pass

    def latest(self, name: str) -> int:
        with self._lock:
            return len(self._records.get(name, ()))

    def names(self) -> list[str]:
        with self._lock:
            return sorted(self._records)

    def records(self, name: str, after: int = 0) -> list[Record]:
        with self._lock:
            return list(self._records.get(name, ())[after:])

    def grid(self, name: str, version: int) -> bytes | None:
        return None


def _check_next(record: Record, latest: int) -> None:
    if record.version != latest + 1:
        raise cpgm.VersionConflict(
            f"version {record.version} of {record.name!r} is not next: the latest is {latest}",
            latest_version=latest,
            name=record.name,
        )


class FileLog:
    """Records and grids in files under ``root``, each durable before :meth:`append` returns."""

    durable = True

    def __init__(self, root: Path) -> None:
        self.root = root
        self._names = root / "names"
        self._lock = threading.Lock()
        self._names.mkdir(parents=True, exist_ok=True)
        self._latest: dict[str, int] = {}
        self._where: dict[str, tuple[str, int]] = {}
        for directory in sorted(self._names.iterdir()):
            if not directory.name.startswith("n-") or not directory.is_dir():
                continue
            name = directory.name[2:]
            for leftover in directory.glob(".*.tmp"):  # never acknowledged
                leftover.unlink()
            versions = self._versions(directory, "json")
            contiguous = 0
            for version in versions:
                if version != contiguous + 1:
                    logger.error(
                        "named map %r: version %d is missing; serving up to %d",
                        name,
                        contiguous + 1,
                        contiguous,
                    )
                    break
                contiguous = version
            self._latest[name] = contiguous
            for record in self.records(name):
                self._where[record.map_id] = (name, record.version)

    @staticmethod
    def _versions(directory: Path, suffix: str) -> list[int]:
        found = []
        for entry in directory.iterdir():
            match = _VERSION_FILE.fullmatch(entry.name)
            if match and match.group(2) == suffix:
                found.append(int(match.group(1)))
        return sorted(found)

    def _directory(self, name: str) -> Path:
        return self._names / f"n-{name}"

    def append(self, record: Record, grid: bytes | None = None) -> None:
        with self._lock:
            latest = self._latest.get(record.name, 0)
            _check_next(record, latest)
            directory = self._directory(record.name)
            if not directory.exists():
                directory.mkdir()
                _fsync_directory(self._names)
            if grid is not None:
                _write_new(directory, f"{record.version:010d}.grid", grid, replace=True)
            try:
                _write_new(
                    directory, f"{record.version:010d}.json", record.to_bytes(), replace=False
                )
            except FileExistsError:  # another process owns this directory too
                raise cpgm.VersionConflict(
                    f"version {record.version} of {record.name!r} was written by someone else",
                    latest_version=max(self._versions(directory, "json")),
                    name=record.name,
                ) from None
            self._latest[record.name] = record.version
            self._where[record.map_id] = (record.name, record.version)

    def locate(self, map_id: str) -> tuple[str, int] | None:
        with self._lock:
            return self._where.get(map_id)

    def put_grid(self, name: str, version: int, grid: bytes) -> None:
        directory = self._directory(name)
        _write_new(directory, f"{version:010d}.grid", grid, replace=True)

    def latest(self, name: str) -> int:
        with self._lock:
            return self._latest.get(name, 0)

    def names(self) -> list[str]:
        with self._lock:
            return sorted(name for name, latest in self._latest.items() if latest > 0)

    def records(self, name: str, after: int = 0) -> list[Record]:
        latest = self.latest(name)
        directory = self._directory(name)
        return [
            Record.from_bytes((directory / f"{version:010d}.json").read_bytes())
            for version in range(after + 1, latest + 1)
        ]

    def grid(self, name: str, version: int) -> bytes | None:
        path = self._directory(name) / f"{version:010d}.grid"
        try:
            return path.read_bytes()
        except FileNotFoundError:
            return None

    def stored_grids(self, name: str) -> list[int]:
        """The versions of ``name`` whose grid is stored, in order."""
        directory = self._directory(name)
        return self._versions(directory, "grid") if directory.exists() else []


def _fsync_directory(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_new(directory: Path, name: str, data: bytes, *, replace: bool) -> None:
    """Write ``directory / name`` whole and durably: a temporary file, fsynced, then
    renamed (``replace``) or hard-linked, which fails when the file exists."""
    temporary = directory / f".{name}.{uuid.uuid4().hex}.tmp"
    fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        view = memoryview(data)
        while view:
            written = os.write(fd, view)
            view = view[written:]
        os.fsync(fd)
    finally:
        os.close(fd)
    final = directory / name
    try:
        if replace:
            os.replace(temporary, final)
        else:
            os.link(temporary, final)  # FileExistsError: the version is taken
            temporary.unlink()
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    _fsync_directory(directory)


# -------------------------------------------------------------------------- replay
def replay(
    log: VersionLog,
    name: str,
    *,
    max_cells: int,
    stored: Iterable[int] | None = None,
    upto: int | None = None,
) -> tuple[cpgm.OccupancyMap, int]:
    """The map of version ``upto`` of ``name`` (its latest by default) and that version: the
    newest stored grid at or below it, then every later record applied in order, each
    checked by its ``map_id``.

    Records are found by their version, not their place, so a log that keeps only its
    newest records (the shared store trims what precedes its newest stored grid) replays
    as well as a whole one. ``stored``: the versions whose grid is stored, when the log
    knows them (else every record is read to find them).
    """
    wanted = log.latest(name) if upto is None else upto
    if wanted < 1:
        raise KeyError(name)
    everything: list[Record] | None = None
    if stored is not None:
        candidates = sorted((v for v in stored if v <= wanted), reverse=True)
    else:
        everything = [r for r in log.records(name) if r.version <= wanted]
        candidates = [r.version for r in reversed(everything)]
    for version in candidates:
        blob = log.grid(name, version)
        if blob is None:
            continue
        chain = everything if everything is not None else log.records(name, after=version - 1)
        chain = [r for r in chain if version <= r.version <= wanted]
        if not chain or chain[0].version != version:
            continue  # its record is gone: the grid cannot be checked
        occupancy = cpgm.decode_grid(blob, max_cells=max_cells, map_id=chain[0].map_id)
        for previous, record in itertools.pairwise(chain):
            if record.version != previous.version + 1:
                raise ValueError(f"{name!r}: version {previous.version + 1} is missing")
            if record.kind == "upload":
                raise ValueError(f"{name!r} version {record.version}: an upload without its grid")
            change = cpgm.apply_patches(
                occupancy,
                record.patch_objects(),
                occupied_threshold=record.occupied_threshold,
                max_vertices=1 << 30,
            )
            if change.map.map_id != record.map_id:
                raise ValueError(
                    f"{name!r} version {record.version}: replaying its patches gives map "
                    f"{change.map.map_id}, not the recorded {record.map_id}"
                )
            occupancy = change.map
        if chain[-1].version != wanted:
            raise ValueError(f"{name!r}: version {chain[-1].version + 1} is missing")
        return occupancy, wanted
    raise ValueError(f"{name!r}: no stored grid to replay its versions from")
