"""A byte-bounded LRU cache that builds each missing value once, however many ask.

Maps are cached by ``map_id`` and CPGMs by ``cpgm_id``, in one cache so that one
byte budget covers both. When several threads ask for the same missing key at
once, the first builds it and the others wait for its result (or its error).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass
from typing import Generic, Literal, Protocol, TypeVar

__all__ = ["ByteLRUCache", "CacheListener", "Outcome"]

Outcome = Literal["hit", "miss"]


class CacheListener(Protocol):
    """Receives cache events, e.g. to export them as metrics."""

    def cache_event(self, kind: str, event: str, count: int = 1) -> None: ...

    def cache_size(self, nbytes: int, entries: dict[str, int]) -> None: ...


class _Silent:
    def cache_event(self, kind: str, event: str, count: int = 1) -> None:
        pass

    def cache_size(self, nbytes: int, entries: dict[str, int]) -> None:
        pass


V = TypeVar("V")


@dataclass(slots=True)
class _Entry(Generic[V]):
    value: V
    nbytes: int


Key = tuple[str, str]
"""``(kind, id)``, e.g. ``("map", map_id)``; ``kind`` labels the metrics."""


class ByteLRUCache(Generic[V]):
    """LRU over ``(kind, id)`` keys, holding at most ``max_bytes`` of values of type ``V``.

    A value larger than the whole budget is returned to its caller but not kept.
    Thread-safe; building happens outside the lock.
    """

    def __init__(self, max_bytes: int, listener: CacheListener | None = None) -> None:
        self.max_bytes = max_bytes
        self._listener = listener or _Silent()
        self._lock = threading.Lock()
        self._entries: OrderedDict[Key, _Entry[V]] = OrderedDict()
        self._building: dict[Key, Future[tuple[V, int]]] = {}
        self._bytes = 0
        self._reserved = 0

    @property
    def nbytes(self) -> int:
        return self._bytes

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: Key) -> bool:
        with self._lock:
            return key in self._entries

    def keys(self, kind: str) -> list[str]:
        """Ids of ``kind`` now cached, most recently used last."""
        with self._lock:
            return [ident for k, ident in self._entries if k == kind]

    def values(self, kind: str) -> list[V]:
        """Values of ``kind`` now cached, most recently used last."""
        with self._lock:
            return [entry.value for (k, _), entry in self._entries.items() if k == kind]

    def get(self, key: Key) -> V | None:
        """The cached value (marking it recently used), or ``None``; counts a hit or a miss."""
        with self._lock:
            entry = self._entries.get(key)
            if entry is not None:
                self._entries.move_to_end(key)
        self._listener.cache_event(key[0], "hit" if entry is not None else "miss")
        return None if entry is None else entry.value

    def put(self, key: Key, value: V, nbytes: int) -> V:
        """Insert ``value`` unless ``key`` is already cached; return the cached value."""
        with self._lock:
            existing = self._entries.get(key)
            if existing is not None:
                self._entries.move_to_end(key)
                return existing.value
            self._insert(key, value, nbytes)
        self._report()
        return value

    def get_or_build(self, key: Key, build: Callable[[], tuple[V, int]]) -> tuple[V, Outcome]:
        """The cached value, or the one ``build()`` returns as ``(value, nbytes)``.

        Returns ``(value, "hit")`` when it was cached or another thread was
        already building it, and ``(value, "miss")`` for the thread that built it.
        """
        kind = key[0]
        mine: Future[tuple[V, int]] = Future()
        with self._lock:
            entry = self._entries.get(key)
            pending = None if entry is not None else self._building.get(key)
            if entry is not None:
                self._entries.move_to_end(key)
            elif pending is None:
                self._building[key] = mine
        if entry is not None:
            self._listener.cache_event(kind, "hit")
            return entry.value, "hit"
        if pending is not None:
            self._listener.cache_event(kind, "coalesced")
            return pending.result()[0], "hit"

        self._listener.cache_event(kind, "miss")
        try:
            value, nbytes = build()
        except BaseException as exc:
            with self._lock:
                del self._building[key]
            mine.set_exception(exc)
            raise
        with self._lock:
            del self._building[key]
            self._insert(key, value, nbytes)
        mine.set_result((value, nbytes))
        self._report()
        return value, "miss"

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()
            self._bytes = 0
        self._report()

    def reserve(self, nbytes: int) -> None:
        """Hold ``nbytes`` of the budget for something kept outside the LRU (named maps):
        entries are evicted, least recently used first, until the rest fits."""
        with self._lock:
            self._reserved = max(nbytes, 0)
            self._evict()
        self._report()

    # Called with the lock held.
    def _insert(self, key: Key, value: V, nbytes: int) -> None:
        if nbytes + self._reserved > self.max_bytes:
            self._listener.cache_event(key[0], "uncacheable")
            return
        replaced = self._entries.pop(key, None)
        if replaced is not None:
            # A put() of the key while get_or_build() built it: replace, don't count it twice.
            self._bytes -= replaced.nbytes
        self._entries[key] = _Entry(value, nbytes)
        self._bytes += nbytes
        self._evict()

    def _evict(self) -> None:
        while self._entries and self._bytes + self._reserved > self.max_bytes:
            old_key, old = self._entries.popitem(last=False)
            self._bytes -= old.nbytes
            self._listener.cache_event(old_key[0], "eviction")

    def _report(self) -> None:
        with self._lock:
            nbytes = self._bytes
            entries: dict[str, int] = {}
            for kind, _ in self._entries:
                entries[kind] = entries.get(kind, 0) + 1
        self._listener.cache_size(nbytes, entries)
