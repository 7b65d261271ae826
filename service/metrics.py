"""Prometheus metrics of one service instance (its own registry, so tests can run several)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

__all__ = ["ServiceMetrics"]

_MS_BUCKETS = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30)


class ServiceMetrics:
    """Request, cache, build, search and pool metrics, exported at ``GET /metrics``."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        r = self.registry
        self.requests = Counter(
            "cpgm_requests", "Requests answered", ["transport", "route", "code"], registry=r
        )
        self.request_seconds = Histogram(
            "cpgm_request_seconds",
            "Time to answer a request",
            ["transport", "route"],
            buckets=_MS_BUCKETS,
            registry=r,
        )
        self.cache_events = Counter(
            "cpgm_cache_events",
            "Cache lookups and changes: hit, miss, coalesced (waited for another build), "
            "eviction, uncacheable",
            ["kind", "event"],
            registry=r,
        )
        self.cache_bytes = Gauge("cpgm_cache_bytes", "Bytes held by the cache", registry=r)
        self.cache_entries = Gauge(
            "cpgm_cache_entries", "Entries in the cache", ["kind"], registry=r
        )
        self.builds = Counter("cpgm_builds", "CPGMs built", registry=r)
        self.build_seconds = Histogram(
            "cpgm_build_seconds", "CPGM build time", buckets=_MS_BUCKETS, registry=r
        )
        self.search_seconds = Histogram(
            "cpgm_search_seconds", "A* search time", buckets=_MS_BUCKETS, registry=r
        )
        self.expanded = Counter("cpgm_expanded_nodes", "Nodes expanded by searches", registry=r)
        self.goal_field_plans = Counter(
            "cpgm_goal_field_plans", "Plans answered from a goal field (no search)", registry=r
        )
        self.pool_admitted = Gauge(
            "cpgm_pool_admitted", "Requests running or waiting for a worker", registry=r
        )
        self.zenoh_routers = Gauge(
            "cpgm_zenoh_routers",
            "Zenoh routers the session is connected to now (0 while it reconnects)",
            registry=r,
        )
        self.inflight_body_bytes = Gauge(
            "cpgm_inflight_body_bytes",
            "Request body bytes admitted and not yet released (CPGM_MAX_INFLIGHT_BODY_BYTES)",
            registry=r,
        )
        self.loop_lag_seconds = Histogram(
            "cpgm_event_loop_lag_seconds",
            "How late the event loop woke for a timer (every 100 ms): time it could not "
            "run, waiting for the GIL or a CPU",
            buckets=_MS_BUCKETS,
            registry=r,
        )
        self.map_updates = Counter(
            "cpgm_map_updates",
            "Updates of named maps: applied, conflict (409), refused (bad input)",
            ["outcome"],
            registry=r,
        )
        self.map_update_seconds = Histogram(
            "cpgm_map_update_seconds",
            "Time an applied update took in the core (patches, map id, every CPGM's band)",
            buckets=_MS_BUCKETS,
            registry=r,
        )
        self.map_update_cells = Histogram(
            "cpgm_map_update_changed_cells",
            "Cells an applied update changed",
            buckets=(0, 1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000),
            registry=r,
        )
        self.named_maps = Gauge("cpgm_named_maps", "Named maps held", registry=r)
        # The shared store (CPGM_STORE_URL); all zero without one.
        self.store_available = Gauge(
            "cpgm_store_available", "1 while the shared store (Redis) answers", registry=r
        )
        self.store_requests = Counter(
            "cpgm_store_requests",
            "Shared store operations: ok, unavailable, corrupt (a value refused), conflict",
            ["op", "outcome"],
            registry=r,
        )
        self.store_seconds = Histogram(
            "cpgm_store_seconds",
            "Time of a shared store operation (get_grid: a fetch; decode_grid: its check)",
            ["op"],
            buckets=_MS_BUCKETS,
            registry=r,
        )
        self.store_lookups = Counter(
            "cpgm_store_lookups",
            "Grids asked of the shared store: hit (found), miss (not there)",
            ["result"],
            registry=r,
        )
        self.store_log_lag_seconds = Histogram(
            "cpgm_store_log_lag_seconds",
            "From a version's append (by any replica) to its use here",
            buckets=_MS_BUCKETS,
            registry=r,
        )
        self.store_log_behind = Gauge(
            "cpgm_store_log_behind",
            "Versions of the names held here that are in the log and not yet applied",
            registry=r,
        )
        self.store_read_catch_ups = Counter(
            "cpgm_store_read_catch_ups",
            "Reads by name that found this replica behind the shared store and caught up first",
            registry=r,
        )
        self.store_write_through = Counter(
            "cpgm_store_write_through",
            "Maps sent inline written to the shared store: written, skipped (store away)",
            ["outcome"],
            registry=r,
        )
        self.ready = Gauge(
            "cpgm_ready", "1 once kernels are warm and queryables declared", registry=r
        )

    # CacheListener
    def cache_event(self, kind: str, event: str, count: int = 1) -> None:
        self.cache_events.labels(kind, event).inc(count)

    def cache_size(self, nbytes: int, entries: dict[str, int]) -> None:
        self.cache_bytes.set(nbytes)
        for kind in ("map", "cpgm", "landmarks", "field"):
            self.cache_entries.labels(kind).set(entries.get(kind, 0))

    def render(self) -> bytes:
        return generate_latest(self.registry)
