"""Maps, CPGMs, landmark tables and goal fields in one byte budget: the typed face of the
service's cache.

A map is kept at least as fresh as its CPGMs, so that a cached CPGM's
``map_id`` always resolves: the LRU evicts a CPGM before its map. Landmark tables and
goal fields are entries of their own, keyed by what they were built for (the
CPGM's id among it), least recently used first like the rest: a plan that uses one
marks it used. One that outlives its CPGM serves again once that CPGM is rebuilt
(the same map, robot and parameters give the same ``cpgm_id``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import cpgm
import cpgm.fields
from service.cache import ByteLRUCache, CacheListener, Outcome

__all__ = ["MapStore"]

Entry = cpgm.OccupancyMap | cpgm.Cpgm | cpgm.Landmarks | cpgm.GoalField
E = TypeVar("E", cpgm.Cpgm, cpgm.Landmarks, cpgm.GoalField)


class MapStore:
    """Occupancy maps by ``map_id`` and CPGMs by ``cpgm_id``, LRU within ``max_bytes``."""

    def __init__(self, max_bytes: int, listener: CacheListener | None = None) -> None:
        self._cache: ByteLRUCache[Entry] = ByteLRUCache(max_bytes, listener)

    @property
    def nbytes(self) -> int:
        return self._cache.nbytes

    @property
    def max_bytes(self) -> int:
        return self._cache.max_bytes

    def __len__(self) -> int:
        return len(self._cache)

    def map(self, map_id: str) -> cpgm.OccupancyMap | None:
        """The cached map (now most recently used), or ``None``."""
        entry = self._cache.get(("map", map_id))
        return entry if isinstance(entry, cpgm.OccupancyMap) else None

    def remember(self, occupancy: cpgm.OccupancyMap) -> tuple[cpgm.OccupancyMap, Outcome]:
        """The cached map equal to ``occupancy`` (``hit``), or ``occupancy`` itself, now cached."""
        known = self.map(occupancy.map_id)
        if known is not None:
            return known, "hit"
        kept = self._cache.put(("map", occupancy.map_id), occupancy, occupancy.nbytes)
        return (kept if isinstance(kept, cpgm.OccupancyMap) else occupancy), "miss"

    def find_or_build(
        self, cpgm_id: str, occupancy: cpgm.OccupancyMap, build: Callable[[], cpgm.Cpgm]
    ) -> tuple[cpgm.Cpgm, Outcome]:
        """The CPGM ``cpgm_id`` of ``occupancy``, built once by ``build`` when not cached.

        Concurrent calls for the same missing CPGM wait for one build.
        """

        entry, outcome = self._built("cpgm", cpgm_id, build, cpgm.Cpgm)
        # put, not a lookup: inserting the CPGM may just have evicted the map.
        self._cache.put(("map", occupancy.map_id), occupancy, occupancy.nbytes)
        return entry, outcome

    def find_or_build_landmarks(
        self, cpgm_map: cpgm.Cpgm, params: cpgm.PlannerParams, build: Callable[[], cpgm.Landmarks]
    ) -> tuple[cpgm.Landmarks, Outcome]:
        """The landmark tables of ``cpgm_map`` for ``params``, built once by ``build``."""
        return self._built(
            "landmarks", _joined(cpgm.Landmarks.key(cpgm_map, params)), build, cpgm.Landmarks
        )

    def goal_field(self, key: cpgm.fields.FieldKey) -> cpgm.GoalField | None:
        """The cached goal field built for ``key`` (:meth:`cpgm.GoalField.key`), or ``None``."""
        entry = self._cache.get(("field", _joined(key)))
        return entry if isinstance(entry, cpgm.GoalField) else None

    def find_or_build_goal_field(
        self, key: cpgm.fields.FieldKey, build: Callable[[], cpgm.GoalField]
    ) -> tuple[cpgm.GoalField, Outcome]:
        """The goal field built for ``key``, built once by ``build`` when not cached."""
        return self._built("field", _joined(key), build, cpgm.GoalField)

    def _built(
        self, kind: str, key: str, build: Callable[[], E], entry_type: type[E]
    ) -> tuple[E, Outcome]:
        """The entry ``kind/key``, built once by ``build`` when not cached."""

        def built() -> tuple[Entry, int]:
            made = build()
            return made, made.nbytes

        entry, outcome = self._cache.get_or_build((kind, key), built)
        if not isinstance(entry, entry_type):
            raise TypeError(f"cache key {kind}/{key} holds a {type(entry).__name__}")
        return entry, outcome

    def maps(self) -> list[cpgm.OccupancyMap]:
        """The cached maps, least recently used first."""
        return [
            entry for entry in self._cache.values("map") if isinstance(entry, cpgm.OccupancyMap)
        ]

    def cpgms(self) -> list[cpgm.Cpgm]:
        """The cached CPGMs, least recently used first."""
        return [entry for entry in self._cache.values("cpgm") if isinstance(entry, cpgm.Cpgm)]

    def cpgm_by_id(self, cpgm_id: str) -> cpgm.Cpgm | None:
        """The cached CPGM (now most recently used), or ``None``."""
        entry = self._cache.get(("cpgm", cpgm_id))
        return entry if isinstance(entry, cpgm.Cpgm) else None

    def cpgm_ids(self, map_id: str) -> list[str]:
        """Ids of the cached CPGMs of map ``map_id``, least recently used first."""
        return [cpgm_map.cpgm_id for cpgm_map in self.cpgms() if cpgm_map.map.map_id == map_id]

    def clear(self) -> None:
        self._cache.clear()

    def reserve(self, nbytes: int) -> None:
        """Keep ``nbytes`` of the budget for the named maps (held outside the LRU)."""
        self._cache.reserve(nbytes)


def _joined(key: tuple[object, ...]) -> str:
    return ":".join(str(part) for part in key)
