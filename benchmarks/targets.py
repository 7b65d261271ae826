"""The suite's targets, by id, and the check that every note names one of them.

An id is ``<section>.<name>`` and stays put when a target's wording changes:
the explanations of missed targets (:data:`benchmarks.report.EXPLANATIONS`), the
notes a section adds while it runs, and the past decisions
(:data:`benchmarks.report.PAST_DECISIONS`) name targets by id, never by text.
A section reports each of its targets exactly once
(:meth:`benchmarks.common.Section.target`); one it does not report shows up in
the report as lost, and the run fails.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = ["TARGETS", "section_targets", "unknown_ids"]

TARGETS: dict[str, str] = {
    "build.1000": "build 1000x1000 in at most 10 ms",
    "build.4000": "build 4000x4000 in at most 250 ms",
    "build.vs-scipy": "at least 8x faster than the scipy construction at 1000x1000 and above",
    "build.identical": "layers identical to the scipy construction",
    "search.octile-vs-pyastar2d": (
        "octile heuristic at most the time of pyastar2d at 1000 and 2000 (ratio <= 1.0), "
        "exact optimum"
    ),
    "search.euclidean-vs-pyastar2d": "euclidean heuristic at most 1.6x pyastar2d at 1000 and 2000",
    "search.vs-python": "at least 30x faster than the pure-Python baseline (octile, same cost)",
    "search.expansions-reported": "expansions reported for every row",
    "search.octile-fewer-expansions": (
        "octile expands at least 1.5x fewer nodes than euclidean, same optimal cost"
    ),
    "speed.round1-kernel": (
        "today's search kernel at most the round-1 kernel's time (commit 09246e2) on the same "
        "plans, same process, same expansions and costs"
    ),
    "speed.ns-per-expansion": (
        "at most 100 ns per expansion (rects20-1000 octile, Nav2 warehouse plans)"
    ),
    "speed.vs-pyastar2d": (
        "at most 0.8x pyastar2d's time on rects20-1000 and the Nav2 warehouse map, each side "
        "in its own process"
    ),
    "speed.no-workspace": "cpgm.plan without a workspace as fast as with one (at most 1.05x)",
    "speed.short-plan": "a 40-cell plan on a cached 1000x1000 map in at most 60 us (cpgm.plan)",
    "speed.short-plan-two-threads": (
        "40-cell plans: 2 threads at least 1.7x the throughput of 1 (calibration beside it)"
    ),
    "speed.goal-field": (
        "a plan answered from a goal field: search_ms at least 30x less than the plain plan's "
        "on the Nav2 warehouse map, same cost"
    ),
    "repeated.weighted-1000": "weighted A* (gamma = 1) on 1000x1000 in at most 3 ms per plan",
    "repeated.no-per-call-alloc": "no per-cell arrays allocated per call",
    "threads.two-threads": (
        "2 threads give at least 1.6x the throughput of 1 when the calibration shows 2 cores"
    ),
    "threads.gamma1-two-threads": (
        "gamma = 1 on a cached 1000x1000 map: 2 threads give at least 1.7x the throughput of 1 "
        "(2 processes on a compiled busy loop beside it)"
    ),
    "heuristics.model-vs-euclidean": (
        "default heuristic vs the previous default (euclidean), zoned, maps >= 1000x1000: "
        "at least 2x fewer expansions, same optimal cost, optimal true"
    ),
    "heuristics.landmarks-vs-octile": (
        "landmarks (8) vs octile on cached warehouse, maze and MovingAI city maps: at least 5x "
        "fewer expansions and 3x less time, same optimal cost"
    ),
    "heuristics.ns-per-expansion": "time per expansion on the benchmark maps at most 70 ns",
    "heuristics.anchors": "pyastar2d and scikit-image MCP_Geometric in the same tables",
    "navigation.batch-two-workers": (
        "100 tasks on a cached 1000x1000 map: 2 workers give at least 1.7x the batch "
        "throughput of 1"
    ),
    "navigation.smoothing-cost": (
        "describing and smoothing a path cost at most 20 % of search_ms at 1000x1000"
    ),
    "navigation.turns": "turns before and after the straight-on tie-break: report them",
    "service.http-adds": "HTTP adds at most 5 ms at p50",
    "ros2.action-round-trip": (
        "a Nav2 action's round trip (send_goal + get_result) over the embedded zenoh peer at "
        "most 3x the JSON cpgm/plan query on the same map, same path"
    ),
    "service.zenoh-adds": "zenoh adds at most 2 ms at p50",
    "service.http-outside-search": (
        "HTTP: wall time minus search_ms at most 1.5 ms median for a 1000-pose answer"
    ),
    "service.zenoh-outside-search": (
        "zenoh: wall time minus search_ms at most 1.5 ms median for a 1000-pose answer"
    ),
    "service.two-workers-http": (
        "one replica, 2 workers: at least 1.7x the plans/s of 1 worker over HTTP, clients in "
        "another process (calibration beside it)"
    ),
    "service.two-workers-zenoh": (
        "one replica, 2 workers: at least 1.7x the plans/s of 1 worker over zenoh, clients in "
        "another process (calibration beside it)"
    ),
    "service.plan-throughput": (
        "POST /plan on a cached 64x64 map: at least 800 requests/s, no errors"
    ),
    "wire.base64-1000": "base64 layer (1000x1000) at most 20 ms each way",
    "memory.peak-rss-4000": "peak RSS of building and planning on 4000x4000 at most 1.2 GB",
    "memory.peak-rss-4000-round2": "peak RSS of building and planning on 4000x4000 at most 550 MiB",
    "memory.ready-warm": "start to /readyz 200 with a warm kernel cache at most 2 s",
    "memory.ready-cold": "start to /readyz 200 with a cold cache: report it",
    "live.update-50x": (
        "3 m x 3 m patch on a 2000 x 4000 map (0.05 m, robot radius 0.3 m): the update (patch, "
        "map_id, every layer) at least 50x cheaper than a full rebuild"
    ),
    "live.follows-patch": (
        "update time follows the patch, not the map: on a 4x larger map at most 1.5x the "
        "smaller map's, for each of 3 patch sizes"
    ),
    "live.identical": "every layer after the updates bit-identical to a full build",
    "live.obstacles": (
        "10 robot-sized circles for one plan cost at most 1.3x the same plan without them "
        "(cached 1000 x 1000 map)"
    ),
    "live.validate-1000": "validating a 1000-pose path under 1 ms (core)",
}
"""Every target of the suite: id -> what it asks."""


def section_targets(key: str) -> list[str]:
    """The ids of section ``key``'s targets, in report order."""
    return [target_id for target_id in TARGETS if target_id.split(".", 1)[0] == key]


def unknown_ids(ids: Iterable[str]) -> list[str]:
    """Those of ``ids`` that name no target (an empty list when all of them do)."""
    return sorted({target_id for target_id in ids if target_id not in TARGETS})
