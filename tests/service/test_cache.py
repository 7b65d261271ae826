"""ByteLRUCache: LRU by bytes, single-flight builds, errors reaching waiters, metrics."""

from __future__ import annotations

import random
import threading
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import cast

import pytest

from service.cache import ByteLRUCache, Outcome
from service.metrics import ServiceMetrics
from tests.support.net import wait_until


class Recorder:
    """A CacheListener that remembers every event and the last reported size."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.events: Counter[tuple[str, str]] = Counter()
        self.nbytes: int | None = None
        self.entries: dict[str, int] = {}

    def cache_event(self, kind: str, event: str, count: int = 1) -> None:
        with self._lock:
            self.events[(kind, event)] += count

    def cache_size(self, nbytes: int, entries: dict[str, int]) -> None:
        with self._lock:
            self.nbytes = nbytes
            self.entries = dict(entries)

    def count(self, kind: str, event: str) -> int:
        with self._lock:
            return self.events[(kind, event)]


def builder(value: object, nbytes: int) -> Callable[[], tuple[object, int]]:
    return lambda: (value, nbytes)


# ------------------------------------------------------------------- LRU by bytes
def test_the_least_recently_used_entry_goes_first_when_bytes_run_out() -> None:
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(100, recorder)
    cache.put(("map", "a"), "A", 40)
    cache.put(("map", "b"), "B", 40)
    assert cache.get(("map", "a")) == "A"  # now b is the least recently used
    cache.put(("map", "c"), "C", 40)  # 120 > 100: one entry must go

    assert ("map", "b") not in cache
    assert ("map", "a") in cache
    assert ("map", "c") in cache
    assert cache.nbytes == 80
    assert len(cache) == 2
    assert cache.keys("map") == ["a", "c"]
    assert recorder.count("map", "eviction") == 1
    assert recorder.nbytes == 80
    assert recorder.entries == {"map": 2}


def test_eviction_counts_bytes_not_entries() -> None:
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(100, recorder)
    for name in "abcde":
        cache.put(("cpgm", name), name, 10)
    cache.put(("cpgm", "big"), "big", 75)  # needs 35 more bytes than the 50 free: a, b, c go

    assert cache.keys("cpgm") == ["d", "e", "big"]
    assert cache.nbytes == 95
    assert recorder.count("cpgm", "eviction") == 3


def test_kinds_share_one_budget_and_are_listed_apart() -> None:
    cache: ByteLRUCache[object] = ByteLRUCache(100)
    cache.put(("map", "m"), "M", 30)
    cache.get_or_build(("cpgm", "c1"), builder("C1", 30))
    cache.get_or_build(("cpgm", "c2"), builder("C2", 30))
    assert cache.keys("map") == ["m"]
    assert cache.keys("cpgm") == ["c1", "c2"]
    assert cache.values("cpgm") == ["C1", "C2"]
    cache.get_or_build(("cpgm", "c3"), builder("C3", 30))  # the map is the oldest entry
    assert cache.keys("map") == []
    assert cache.nbytes == 90


def test_a_value_larger_than_the_budget_is_returned_but_not_kept() -> None:
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(100, recorder)
    cache.put(("map", "small"), "small", 10)
    value, outcome = cache.get_or_build(("cpgm", "huge"), builder("huge", 101))
    assert (value, outcome) == ("huge", "miss")
    assert ("cpgm", "huge") not in cache
    assert ("map", "small") in cache  # nothing was evicted to make room in vain
    assert cache.nbytes == 10
    assert recorder.count("cpgm", "uncacheable") == 1
    assert recorder.count("map", "eviction") == 0


def test_a_zero_byte_budget_keeps_nothing() -> None:
    cache: ByteLRUCache[object] = ByteLRUCache(0)
    assert cache.put(("map", "a"), "A", 1) == "A"
    assert len(cache) == 0
    assert cache.get(("map", "a")) is None


def test_put_keeps_the_value_already_cached() -> None:
    cache: ByteLRUCache[object] = ByteLRUCache(100)
    first = ["first"]
    assert cache.put(("map", "a"), first, 10) is first
    assert cache.put(("map", "a"), ["second"], 10) is first
    assert cache.nbytes == 10


def test_get_counts_hits_and_misses_and_refreshes_recency() -> None:
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(20, recorder)
    cache.put(("map", "a"), "A", 10)
    cache.put(("map", "b"), "B", 10)
    assert cache.get(("map", "nope")) is None
    assert cache.get(("map", "a")) == "A"
    cache.put(("map", "c"), "C", 10)
    assert cache.keys("map") == ["a", "c"]
    assert recorder.count("map", "hit") == 1
    assert recorder.count("map", "miss") == 1


def test_put_of_a_cached_key_refreshes_recency_without_counting_a_hit() -> None:
    # What the handler relies on to keep a map at least as fresh as its CPGMs.
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(20, recorder)
    cache.put(("map", "a"), "A", 10)
    cache.put(("map", "b"), "B", 10)
    assert cache.put(("map", "a"), "another A", 10) == "A"
    cache.put(("map", "c"), "C", 10)
    assert cache.keys("map") == ["a", "c"]
    assert cache.nbytes == 20
    assert recorder.count("map", "hit") == 0
    assert recorder.count("map", "miss") == 0


def test_clear_empties_the_cache_and_reports_it() -> None:
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(100, recorder)
    cache.put(("map", "a"), "A", 10)
    cache.get_or_build(("cpgm", "b"), builder("B", 10))
    cache.clear()
    assert len(cache) == 0
    assert cache.nbytes == 0
    assert recorder.nbytes == 0
    assert recorder.entries == {}


def test_get_or_build_builds_once_and_then_hits() -> None:
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(100, recorder)
    calls = []

    def build() -> tuple[object, int]:
        calls.append(1)
        return "value", 10

    assert cache.get_or_build(("cpgm", "k"), build) == ("value", "miss")
    assert cache.get_or_build(("cpgm", "k"), build) == ("value", "hit")
    assert len(calls) == 1
    assert recorder.count("cpgm", "miss") == 1
    assert recorder.count("cpgm", "hit") == 1
    assert recorder.nbytes == 10
    assert recorder.entries == {"cpgm": 1}


# ------------------------------------------------------------------ single flight
def test_concurrent_requests_for_one_key_build_it_once() -> None:
    waiters = 7
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(1000, recorder)
    release = threading.Event()
    builds: list[str] = []

    def build() -> tuple[object, int]:
        builds.append(threading.current_thread().name)
        release.wait(30)
        return "cpgm", 10

    with ThreadPoolExecutor(waiters + 1) as threads:
        first = threads.submit(cache.get_or_build, ("cpgm", "k"), build)
        wait_until(lambda: len(builds) == 1, 10, "the first build to start")
        others = [threads.submit(cache.get_or_build, ("cpgm", "k"), build) for _ in range(waiters)]
        # Every other caller must be waiting on the build in flight before it ends.
        wait_until(lambda: recorder.count("cpgm", "coalesced") == waiters, 10, "the waiters")
        assert not first.done()
        assert not any(other.done() for other in others)
        release.set()
        results = [first.result(30), *(other.result(30) for other in others)]

    assert len(builds) == 1
    assert results[0] == ("cpgm", "miss")
    assert results[1:] == [("cpgm", "hit")] * waiters
    assert recorder.count("cpgm", "miss") == 1
    assert cache.nbytes == 10


def test_a_failed_build_reaches_every_waiter_and_is_not_cached() -> None:
    waiters = 5
    recorder = Recorder()
    cache: ByteLRUCache[object] = ByteLRUCache(1000, recorder)
    release = threading.Event()
    started = threading.Event()

    class BuildFailed(Exception):
        pass

    def failing_build() -> tuple[object, int]:
        started.set()
        release.wait(30)
        raise BuildFailed("no memory for this map")

    with ThreadPoolExecutor(waiters + 1) as threads:
        first = threads.submit(cache.get_or_build, ("cpgm", "k"), failing_build)
        assert started.wait(10)
        others = [
            threads.submit(cache.get_or_build, ("cpgm", "k"), failing_build) for _ in range(waiters)
        ]
        wait_until(lambda: recorder.count("cpgm", "coalesced") == waiters, 10, "the waiters")
        release.set()
        for future in [first, *others]:
            with pytest.raises(BuildFailed, match="no memory"):
                future.result(30)

    assert ("cpgm", "k") not in cache
    assert cache.nbytes == 0
    # The failure is not remembered: the next request builds again, and may succeed.
    assert cache.get_or_build(("cpgm", "k"), builder("ok", 10)) == ("ok", "miss")


def test_builds_of_different_keys_run_in_parallel() -> None:
    cache: ByteLRUCache[object] = ByteLRUCache(1000)
    both_inside = threading.Barrier(2, timeout=10)

    def build(name: str) -> Callable[[], tuple[object, int]]:
        def run() -> tuple[object, int]:
            both_inside.wait()  # deadlocks (BrokenBarrierError) if builds are serialised
            return name, 10

        return run

    with ThreadPoolExecutor(2) as threads:
        a = threads.submit(cache.get_or_build, ("cpgm", "a"), build("a"))
        b = threads.submit(cache.get_or_build, ("cpgm", "b"), build("b"))
        assert a.result(20) == ("a", "miss")
        assert b.result(20) == ("b", "miss")


def test_a_put_during_a_build_of_the_same_key_keeps_the_byte_count_right() -> None:
    cache: ByteLRUCache[object] = ByteLRUCache(100)
    release = threading.Event()
    started = threading.Event()

    def build() -> tuple[object, int]:
        started.set()
        release.wait(30)
        return "built", 30

    with ThreadPoolExecutor(1) as threads:
        building = threads.submit(cache.get_or_build, ("cpgm", "k"), build)
        assert started.wait(10)
        cache.put(("cpgm", "k"), "put", 30)
        release.set()
        building.result(30)

    assert len(cache) == 1
    assert cache.nbytes == 30
    cache.clear()
    assert cache.nbytes == 0


def test_the_cache_stays_consistent_under_concurrent_use() -> None:
    # Values carry their own size, so the byte count can be checked from the contents.
    budget = 500
    cache: ByteLRUCache[object] = ByteLRUCache(budget)
    outcomes: Counter[Outcome] = Counter()
    lock = threading.Lock()

    def worker(seed: int) -> None:
        rng = random.Random(seed)
        for _ in range(300):
            name = rng.randrange(40)
            size = 10 + name  # one size per key
            key = ("cpgm", str(name))
            value, outcome = cache.get_or_build(key, builder((name, size), size))
            assert value == (name, size)
            with lock:
                outcomes[outcome] += 1
            if rng.random() < 0.2:
                # Same keys as the builds: put() may race get_or_build() of that key.
                other = rng.randrange(40)
                cache.put(("cpgm", str(other)), (other, 10 + other), 10 + other)

    with ThreadPoolExecutor(8) as threads:
        for future in [threads.submit(worker, seed) for seed in range(8)]:
            future.result(60)

    held = [cast(tuple[int, int], value)[1] for value in cache.values("cpgm")]
    assert cache.nbytes == sum(held)
    assert cache.nbytes <= budget
    assert outcomes["hit"] + outcomes["miss"] == 8 * 300


# ---------------------------------------------------------------------- metrics
def test_service_metrics_export_cache_events_and_size() -> None:
    metrics = ServiceMetrics()
    cache: ByteLRUCache[object] = ByteLRUCache(100, metrics)
    cache.put(("map", "m"), "M", 60)
    cache.get(("map", "m"))
    cache.get(("map", "x"))
    cache.get_or_build(("cpgm", "c"), builder("C", 30))
    cache.get_or_build(("cpgm", "c"), builder("C", 30))
    cache.get_or_build(("cpgm", "d"), builder("D", 30))  # evicts the map (oldest)
    cache.get_or_build(("cpgm", "e"), builder("E", 500))

    def sample(name: str, **labels: str) -> float | None:
        return metrics.registry.get_sample_value(name, labels)

    assert sample("cpgm_cache_events_total", kind="map", event="hit") == 1
    assert sample("cpgm_cache_events_total", kind="map", event="miss") == 1
    assert sample("cpgm_cache_events_total", kind="map", event="eviction") == 1
    assert sample("cpgm_cache_events_total", kind="cpgm", event="miss") == 3
    assert sample("cpgm_cache_events_total", kind="cpgm", event="hit") == 1
    assert sample("cpgm_cache_events_total", kind="cpgm", event="uncacheable") == 1
    assert sample("cpgm_cache_bytes") == 60
    assert sample("cpgm_cache_entries", kind="cpgm") == 2
    assert sample("cpgm_cache_entries", kind="map") == 0
    text = metrics.render().decode()
    assert 'cpgm_cache_events_total{event="eviction",kind="map"} 1.0' in text


def test_a_reservation_evicts_until_the_rest_fits_and_bounds_what_is_kept() -> None:
    cache: ByteLRUCache[str] = ByteLRUCache(100)
    for name in "abc":
        cache.put(("map", name), name, 30)
    cache.reserve(50)  # named maps now hold 50 bytes: 50 remain for the LRU
    assert cache.keys("map") == ["c"]
    assert cache.nbytes == 30
    assert cache.put(("map", "d"), "d", 60) == "d"  # returned, not kept: 60 + 50 > 100
    assert cache.keys("map") == ["c"]
    cache.reserve(0)
    cache.put(("map", "d"), "d", 60)
    assert cache.keys("map") == ["c", "d"]
