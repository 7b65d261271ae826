"""A live map: versions of one map, each whole and immutable while read, updated in place.

A :class:`LiveMap` holds the latest version of a map (its grid and the CPGMs built
on it) and the previous one. An update writes the previous version's arrays (the
spare buffers): it brings them to the latest version by copying back the
rectangles the last update changed, applies the new patches, recomputes each
CPGM's band (:func:`cpgm.update_cpgm`), and publishes the result by swapping. So
an update costs what its patches and their bands cost, not what the map costs.

Readers take a whole version with :meth:`LiveMap.acquire`; a version's arrays are
never written while anyone holds it. When the spare is still held (a long plan on
the version before last), the update copies the latest version whole into new
arrays instead, and the old ones go when their last reader lets go.

>>> import cpgm
>>> live = LiveMap(cpgm.OccupancyMap.from_grid([[0, 0, 0]]))
>>> with live.acquire() as version:
...     before = live.cpgm(version, cpgm.Robot.circle(0.0), cpgm.CpgmParams())
>>> update = live.update([cpgm.CellPatch(1, 0, 1, 1, [100])])
>>> update.version.version, update.version.map.cells.tolist()
(2, [[0, 1, 0]])
>>> with live.acquire() as version:
...     version.cpgms()[0].zone.tolist()
[[0, 4, 0]]
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from cpgm._kernels.layers import Layers, passable_minima
from cpgm.costmap import Cpgm, CpgmParams, build_into, make_cpgm_id
from cpgm.errors import InvalidInput, VersionConflict
from cpgm.grid import OccupancyMap
from cpgm.patches import (
    DEFAULT_MAX_VERTICES,
    Box,
    GridBuffers,
    MapChange,
    Patch,
    rasterise,
    write,
)
from cpgm.robot import Robot
from cpgm.updates import LayerBuffers, update_cpgm

__all__ = ["CpgmChange", "LiveMap", "LiveUpdate", "LiveVersion", "cpgm_kind"]

_NO_MAP = "0" * 64


def cpgm_kind(resolution: float, robot: Robot, params: CpgmParams) -> str:
    """What a CPGM is apart from its map: its cpgm_id on no map in particular."""
    return make_cpgm_id(_NO_MAP, resolution, robot, params)


@dataclass(eq=False)
class _Arrays:
    """The arrays of one version: its grid and its CPGMs' layers, and who reads them."""

    grid: GridBuffers
    layers: dict[str, LayerBuffers] = field(default_factory=dict)
    readers: int = 0


@dataclass(eq=False)
class LiveVersion:
    """One version of a live map: its number, its map and the CPGMs built on it so far.

    Read it only while it is acquired (:meth:`LiveMap.acquire`): afterwards its
    arrays may be reused for a later version.
    """

    version: int
    map: OccupancyMap
    _cpgms: dict[str, Cpgm]
    _arrays: _Arrays
    _written: tuple[Box, ...] | None
    """Where the grid differs from the previous version's (``None``: not known)."""
    _recomputed: dict[str, tuple[Box, ...]]
    """Per CPGM kind, where its layers differ from the previous version's CPGM."""
    retired: bool = False

    @property
    def map_id(self) -> str:
        return self.map.map_id

    def cpgms(self) -> list[Cpgm]:
        """The CPGMs built on this version so far."""
        return list(self._cpgms.values())

    def find_cpgm(self, robot: Robot, params: CpgmParams) -> Cpgm | None:
        return self._cpgms.get(cpgm_kind(self.map.resolution, robot, params))

    @property
    def nbytes(self) -> int:
        """Bytes of this version's arrays (grid and layers)."""
        return self._arrays.grid.nbytes + sum(b.nbytes for b in self._arrays.layers.values())


@dataclass(frozen=True, eq=False)
class CpgmChange:
    """One CPGM carried from the parent version to the new one."""

    parent: Cpgm
    cpgm: Cpgm
    update_ms: float
    """The copy that brought the spare buffers up to date, plus the band's recomputation [ms]."""


@dataclass(frozen=True, eq=False)
class LiveUpdate:
    """What :meth:`LiveMap.update` made."""

    version: LiveVersion
    change: MapChange
    cpgms: tuple[CpgmChange, ...]
    update_ms: float
    """The whole update: the spare's catch-up, the patches, every CPGM [ms]."""
    full_copy: bool
    """The spare could not be reused (still read, or none yet): the grid was copied whole."""


class LiveMap:
    """The versions of one map. Thread-safe; updates are applied one at a time, in order.

    Parameters
    ----------
    occupancy
        The first version's map (copied: a live map owns every array it writes).
    version
        Its version number.
    on_retire
        Called (under no lock) with each version whose arrays are about to be reused
        or dropped, so that whoever indexed it (a cache by ``map_id``) forgets it.
    """

    def __init__(
        self,
        occupancy: OccupancyMap,
        version: int = 1,
        on_retire: Callable[[LiveVersion], None] | None = None,
    ) -> None:
        self._lock = threading.Lock()  # readers, the two versions, the builds
        self._update_lock = threading.Lock()  # one update (or replacement) at a time
        self._on_retire = on_retire or (lambda _: None)
        self._latest = self._first(occupancy, version)
        self._previous: LiveVersion | None = None
        self._building: dict[tuple[int, str], Future[Cpgm]] = {}

    @staticmethod
    def _first(occupancy: OccupancyMap, version: int) -> LiveVersion:
        grid = GridBuffers.copy_of(occupancy)
        owned = OccupancyMap.derived(
            occupancy,
            grid.cells,
            blocked=grid.blocked,
            block_counts=grid.block_counts,
            tile_digests=grid.tile_digests,
        )
        return LiveVersion(version, owned, {}, _Arrays(grid), None, {})

    # ------------------------------------------------------------------ readers
    @property
    def latest(self) -> LiveVersion:
        """The latest version (acquire it before reading its arrays)."""
        return self._latest

    @property
    def version(self) -> int:
        return self._latest.version

    def held(self) -> list[LiveVersion]:
        """The versions a reader may acquire now: the latest, then the previous one."""
        with self._lock:
            previous = self._previous
            return [self._latest] + (
                [previous] if previous is not None and not previous.retired else []
            )

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays held: the latest version's and the spare's."""
        with self._lock:
            held = [self._latest] + ([self._previous] if self._previous is not None else [])
        return sum(version.nbytes for version in held)

    @contextlib.contextmanager
    def acquire(self, version: int | None = None) -> Iterator[LiveVersion]:
        """Hold the latest version (or version ``version`` while it is still held in
        memory) whole: nothing it holds changes until the block ends.

        Raises ``KeyError`` for a version no longer (or not yet) held.
        """
        with self._lock:
            chosen: LiveVersion | None = self._latest
            if version is not None and version != self._latest.version:
                previous = self._previous
                chosen = previous if previous is not None and previous.version == version else None
            if chosen is None or chosen.retired:
                raise KeyError(version)
            chosen._arrays.readers += 1
        try:
            yield chosen
        finally:
            with self._lock:
                chosen._arrays.readers -= 1

    def cpgm(self, version: LiveVersion, robot: Robot, params: CpgmParams) -> Cpgm:
        """The CPGM of ``version`` for ``robot`` and ``params``, built once (into arrays
        this live map owns) when not there yet. The caller holds ``version``."""
        kind = cpgm_kind(version.map.resolution, robot, params)
        mine: Future[Cpgm] = Future()
        with self._lock:
            if version._arrays.readers <= 0:
                raise InvalidInput("acquire the version before asking for its CPGM")
            found = version._cpgms.get(kind)
            pending = None if found is not None else self._building.get((version.version, kind))
            if found is None and pending is None:
                self._building[(version.version, kind)] = mine
        if found is not None:
            return found
        if pending is not None:
            return pending.result()
        try:
            height, width = version.map.shape
            layers = Layers(
                np.empty((height, width), np.uint8),
                np.empty((height, width), np.float32),
                np.empty((height, width), np.float32),
                np.empty((height + 2, width + 2), np.float32),
            )
            built = build_into(version.map, robot, params, layers)
            minima = passable_minima(layers.search)
            buffers = LayerBuffers(*layers, minima)
            cpgm_map = dataclasses.replace(built, known_minima=_readonly(minima))
        except BaseException as exc:
            with self._lock:
                del self._building[(version.version, kind)]
            mine.set_exception(exc)
            raise
        with self._lock:
            del self._building[(version.version, kind)]
            version._cpgms[kind] = cpgm_map
            version._arrays.layers[kind] = buffers
        mine.set_result(cpgm_map)
        return cpgm_map

    # ------------------------------------------------------------------ writers
    def update(
        self,
        patches: Sequence[Patch],
        *,
        base_version: int | None = None,
        occupied_threshold: int = 65,
        max_vertices: int = DEFAULT_MAX_VERTICES,
        commit: Callable[[LiveUpdate], None] | None = None,
    ) -> LiveUpdate:
        """Apply ``patches`` to the latest version, giving the next one.

        ``base_version``, when given, must be the latest version
        (:class:`~cpgm.errors.VersionConflict` otherwise). ``commit`` is called with
        the prepared update before it is published (to make it durable, say); if it
        raises, nothing is published and the error propagates. Bad patches raise
        :class:`~cpgm.errors.InvalidInput` before anything is written.
        """
        with self._update_lock:
            started = time.perf_counter()
            latest = self._latest
            if base_version is not None and base_version != latest.version:
                raise VersionConflict(
                    f"version {base_version} is not the latest: the latest is {latest.version}",
                    latest_version=latest.version,
                    base_version=base_version,
                )
            prepared = rasterise(
                latest.map,
                patches,
                occupied_threshold=occupied_threshold,
                max_vertices=max_vertices,
            )
            spare = self._take_spare()
            grid, full_copy = self._grid_buffers(latest, spare)
            change = write(prepared, into=grid)
            cpgms: dict[str, Cpgm] = {}
            arrays = _Arrays(grid)
            recomputed: dict[str, tuple[Box, ...]] = {}
            changes: list[CpgmChange] = []
            with self._lock:
                parents = list(latest._cpgms.items())
            for kind, parent in parents:
                copied = time.perf_counter()
                buffers = self._layer_buffers(latest, spare, kind, parent)
                copy_ms = (time.perf_counter() - copied) * 1e3
                result = update_cpgm(parent, change, into=buffers)
                cpgms[kind] = result.cpgm
                arrays.layers[kind] = buffers
                recomputed[kind] = result.recomputed
                changes.append(CpgmChange(parent, result.cpgm, copy_ms + result.update_ms))
            new = LiveVersion(
                latest.version + 1, change.map, cpgms, arrays, change.written, recomputed
            )
            update = LiveUpdate(
                new, change, tuple(changes), (time.perf_counter() - started) * 1e3, full_copy
            )
            if commit is not None:
                commit(update)
            self._publish(new)
            return update

    def replace(
        self, occupancy: OccupancyMap, commit: Callable[[LiveVersion], None] | None = None
    ) -> LiveVersion:
        """A whole new map as the next version (a new upload under the same name)."""
        with self._update_lock:
            new = self._first(occupancy, self._latest.version + 1)
            if commit is not None:
                commit(new)
            self._take_spare()
            self._publish(new)
            return new

    def drop_spare(self) -> bool:
        """Let the previous version go (to free memory); the next update then copies the
        latest whole. False when a reader still holds it (it goes when they let go)."""
        with self._update_lock:
            spare = self._take_spare()
            return spare is not None and spare._arrays.readers == 0

    def drop_cpgms(self) -> int:
        """Let the latest version's CPGMs go (to free memory; they are built again when
        asked for). Readers holding one keep it whole. Returns the bytes let go."""
        with self._update_lock, self._lock:
            latest = self._latest
            freed = sum(b.nbytes for b in latest._arrays.layers.values())
            latest._cpgms.clear()
            latest._arrays.layers.clear()
            if self._previous is not None:
                self._previous._arrays.layers.clear()
        return freed

    # ------------------------------------------------------------------ internals
    def _take_spare(self) -> LiveVersion | None:
        """Retire the previous version (no new reader can take it) and hand it over."""
        with self._lock:
            spare, self._previous = self._previous, None
            if spare is not None:
                spare.retired = True
        if spare is not None:
            self._on_retire(spare)
        return spare

    def _publish(self, new: LiveVersion) -> None:
        with self._lock:
            self._previous, self._latest = self._latest, new

    @staticmethod
    def _reusable(spare: LiveVersion | None) -> bool:
        return spare is not None and spare._arrays.readers == 0

    def _grid_buffers(
        self, latest: LiveVersion, spare: LiveVersion | None
    ) -> tuple[GridBuffers, bool]:
        if spare is None or not self._reusable(spare):
            return GridBuffers.copy_of(latest.map), True
        grid = spare._arrays.grid
        if spare.version == latest.version - 1 and latest._written is not None:
            grid.copy_boxes(latest.map, latest._written)
        else:
            grid.copy_all(latest.map)
        return grid, False

    def _layer_buffers(
        self, latest: LiveVersion, spare: LiveVersion | None, kind: str, parent: Cpgm
    ) -> LayerBuffers:
        if spare is None or not self._reusable(spare) or kind not in spare._arrays.layers:
            return LayerBuffers.copy_of(parent)
        buffers = spare._arrays.layers.pop(kind)
        if spare.version == latest.version - 1 and kind in latest._recomputed:
            buffers.copy_boxes(parent, latest._recomputed[kind])
        else:
            buffers.copy_all(parent)
        return buffers


def _readonly(array: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    view = array.view()
    view.setflags(write=False)
    return view
