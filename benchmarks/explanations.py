"""Why a target is missed, and the decisions past studies backed: all keyed by target id.

:data:`EXPLANATIONS` gives, for a target id, the paragraph the report prints
when that target is missed, written from what the run measured.
:data:`PAST_DECISIONS` are conclusions of studies whose code left the tree
once they had decided something; git history keeps the code. A target missed
without an explanation here gets "see the section's table".
:func:`unknown_references` lists every id named here that no target has;
the suite refuses to run while it is not empty.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from benchmarks.common import Note, Section, stat
from benchmarks.targets import unknown_ids

__all__ = ["EXPLANATIONS", "PAST_DECISIONS", "Explain", "unknown_references"]

Explain = Callable[[Mapping[str, Section]], str]
"""An explanation, from the sections of the run by key."""


def _build_page_faults(sections: Mapping[str, Section]) -> str:
    build = sections.get("build")
    rows = [] if build is None else [v for k, v in build.raw.items() if k.endswith("-4000")]
    if not rows:
        return "see the build table."
    fresh = [float(np.median(r["seconds"]["floor_fresh"])) for r in rows]
    ours = [float(np.median(r["seconds"]["cpgm"])) for r in rows]
    return (
        f"at 4000x4000 the build writes 208 MB of new arrays; merely allocating "
        f"and writing them once (floor, fresh) takes "
        f"{min(fresh) * 1e3:.0f}..{max(fresh) * 1e3:.0f} ms here against "
        f"{min(ours) * 1e3:.0f}..{max(ours) * 1e3:.0f} ms for the whole build: "
        "the kernel pays first-touch page faults of fresh memory (glibc maps "
        "arrays this large with mmap, so every build starts from new pages). "
        "Reusing output buffers, or building into a preallocated Cpgm, would "
        "remove most of it."
    )


def _open_list(_sections: Mapping[str, Section]) -> str:
    return (
        "the open list's heap operations dominate the search (see the past decision on the "
        "indexed heap)."
    )


def _euclidean_expands_more(sections: Mapping[str, Section]) -> str:
    search = sections.get("search")
    ratios = (
        []
        if search is None
        else [
            (name, r["expanded"]["euclidean"] / r["pyastar2d"]["pops"])
            for name, r in search.raw.items()
            if name.endswith(("-1000", "-2000"))
        ]
    )
    if not ratios:
        return _open_list(sections)
    name, worst = max(ratios, key=lambda kv: kv[1])
    return (
        _open_list(sections) + f" The euclidean heuristic also expands more: up to {worst:.2f}x "
        f"pyastar2d's pops ({name}); in open space (P = 0) the octile and pyastar2d's "
        "Chebyshev distances are exact, the euclidean one is not."
    )


def _collision_term(_sections: Mapping[str, Section]) -> str:
    return (
        "the heuristic only sees length (`gamma * dist`, `gamma = mu1`), while the step "
        "cost also carries `mu2 * P`; on the noise maps most passable cells have P > 0 "
        "(see the maps table), so f is dominated by the collision term that neither "
        "heuristic estimates, and the tighter octile distance saves little. On open maps "
        "(the rectangles, where most cells are safe with P = 0) the gain is large. This "
        "is a property of the cost model on dense clutter, not of the implementation; "
        "meeting it there would need a heuristic that bounds `mu2 * P` too (e.g. a "
        "precomputed lower bound of the collision cost to the goal), which the model "
        "does not offer for free."
    )


def _transport_share(transport: str) -> Explain:
    """Of what ``transport`` (a latency row of the service section) adds, the handler's part."""

    def explain(sections: Mapping[str, Section]) -> str:
        service = sections.get("service")
        if service is None or "latency" not in service.raw:
            return "see the service table."
        latency = service.raw["latency"]
        handler = latency["in-process handler"]["add_p50"] * 1e3
        total = latency[transport]["add_p50"] * 1e3
        floor = service.raw.get("zenoh_floor_p50")
        floor_note = (
            ""
            if floor is None or not transport.startswith("zenoh")
            else f" Of that, {floor * 1e3:.2f} ms is zenoh's own round trip for an answer "
            "this size between two processes (the bare query/reply measured in the same "
            "rounds); the rest is the service handing the query from zenoh's callback "
            "thread to a planning worker and back, on two cores shared by server, client "
            "and the in-process contenders."
        )
        return (
            f"of the {total:.2f} ms added at p50, {handler:.2f} ms are spent in the "
            "service's own request handler, measured in-process without any transport "
            "(JSON parse and validation, cache lookup, planning call, encoding the answer), "
            f"and {total - handler:.2f} ms in the transport." + floor_note
        )

    return explain


def _outside_share(transport: str) -> Explain:
    """Of the time ``transport`` adds to the search, the core's, the handler's, its own."""

    def explain(sections: Mapping[str, Section]) -> str:
        service = sections.get("service")
        if service is None or "outside_search_ms" not in service.raw:
            return "see the service table."
        outside = {name: stat(v).median for name, v in service.raw["outside_search_ms"].items()}
        core, handler = outside["in-process cpgm.plan"], outside["in-process handler"]
        total = outside[transport]
        return (
            f"of the {total:.2f} ms median outside the search, {core:.2f} ms are the core's "
            "own (tracing the path back, describing it, smoothing it, its poses: "
            "`cpgm.plan` in-process), "
            f"{handler - core:.2f} ms the request handler's (parse, validation, cache, "
            f"JSON writer) and {total - handler:.2f} ms the transport's, with server, "
            "client and benchmark on the same two shared cores (the figures of one quiet "
            "machine are the lead's to take)."
        )

    return explain


def _two_workers(transport: str) -> Explain:
    """Why a second worker adds what it adds: the machine's cores, and the GIL."""

    def explain(sections: Mapping[str, Section]) -> str:
        service = sections.get("service")
        runs = None if service is None else service.raw.get("two_workers")
        if runs is None or f"{transport} 1 cores_busy" not in runs:
            return "see the service table."

        def median(workers: int, field: str) -> float:
            return stat(runs[f"{transport} {workers} {field}"]).median

        busy, server, search = (median(1, f) for f in ("cores_busy", "server_cpu_ms", "search_ms"))
        clients = median(1, "client_cpu_ms")
        return (
            f"with 1 worker, server and clients already keep {busy:.2f} of the machine's 2 "
            f"cores busy ({server:.2f} ms of the server's CPU per plan, of which {search:.2f} "
            f"ms is the search, and {clients:.2f} ms of the clients'), so a second worker can "
            f"add at most {2 / busy:.2f}x from the machine. And only the searches and the path "
            "kernels run without the GIL: with the rest of the server's CPU (event loop, "
            "handler, answer) under it, a second worker could add at most "
            f"{server / max(server - search, 1e-9):.2f}x on any number of cores. With 2 "
            f"workers the server used {median(2, 'server_cpu_ms'):.2f} ms per plan."
        )

    return explain


def _gil(_sections: Mapping[str, Section]) -> str:
    return (
        "the plans release the GIL only inside the kernels; the rest of cpgm.plan "
        "(checks, path metrics) holds it."
    )


def _table(sections: Mapping[str, Section], key: str, title_start: str) -> list[list[str]]:
    """The rows of the first table of section ``key`` whose title starts so (none: [])."""
    section = sections.get(key)
    if section is None:
        return []
    for table in section.tables:
        if table.title.startswith(title_start):
            return table.rows
    return []


def _per_expansion(sections: Mapping[str, Section]) -> str:
    rows = _table(sections, "heuristics", "Time per expansion")
    pops = [row[6] for row in rows if row[6]]
    anchor = (
        f" pyastar2d's C++ took {min(pops, key=float)}-{max(pops, key=float)} ns per pop in the "
        "same rounds (95-125 on the quiet machine of the first round), so the machine's load "
        "inflates both alike."
        if pops
        else ""
    )
    return (
        "this round did not change the expansion loop: the monotone bucket queue and the "
        "smaller per-cell state that issue 13 suggests are not built (the round went to "
        "the heuristics, landmarks and the path kernels), so the figure is the first round's "
        "kernel measured on a machine shared by other agents." + anchor + " Where the 87-121 "
        "ns go, and a bucket queue, remain to be done."
    )


def _memory_round2(_sections: Mapping[str, Section]) -> str:
    return (
        "neither the cached layers (13 B/cell: zone 1, probability 4, distance 4, padded "
        "search costs 4) nor the search workspace (18 B/cell: g float64 8, stamp int32 4, "
        "heap position int32 4, direction 1, turns 1, plus the heap, 16 B per entry) shrank "
        "in this round. 550 MiB on 4000² needs about 5 B/cell less: g in float32 would lose "
        "the exact optimum on long paths (float32 has 24 bits), the distance layer could be "
        "dropped from the cache and recomputed on demand (4 B/cell, 64 MiB), and the stamp "
        "could be 16-bit with a reset every 65535 searches; none of these is done."
    )


def _gil_round2(sections: Mapping[str, Section]) -> str:
    return (
        "the whole plan now runs compiled after the search (path tracing, description, "
        "poses, smoothing: `cpgm/_kernels/path.py`, nogil), but each `cpgm.plan` call still "
        "holds the GIL for its argument checks and for packing the results into Python "
        "objects (see the held share in the threads table), and the two cores are shared "
        "with other agents: the process calibration in the same rounds is the ceiling this "
        "machine gave at the time."
    )


def _batch(sections: Mapping[str, Section]) -> str:
    rows = _table(sections, "navigation", "Batch of")
    calibration = next((row[3] for row in rows if row[0] == "calibration, 2 processes"), "")
    return (
        "the batch's tasks are shared between the request's worker and the idle ones, and "
        "every plan runs its search and path kernels without the GIL, but a second worker "
        "can only add what the machine gives a second process at the time"
        + (
            f" (the 2-process calibration in the same rounds reached {calibration})"
            if calibration
            else ""
        )
        + ", and what holds the GIL runs on one core whatever the workers. The poses are "
        "now written by a compiled pass (`service/json_answers.py`), no longer as a dict "
        "apiece; a profile of one 100-task batch on this map (cProfile around "
        "`PlanningService.handle`, 1 worker) puts 7 % of its time outside the compiled "
        "kernels (the searches alone 89 %), which caps 2 workers near 1.87x: the rest is "
        "the two searches sharing one memory bus, which only a quiet machine can show."
    )


def _landmarks(sections: Mapping[str, Section]) -> str:
    rows = _table(sections, "heuristics", "Landmarks")
    short = [f"{row[0]} ({row[3]}, {row[6]})" for row in rows]
    return (
        "ALT bounds are only as good as a landmark lying behind the goal as seen from the "
        "start; where the octile search already expands little more than the corridors the "
        "path runs in (open aisles, wide streets), there is little left to cut. Per map "
        f"(fewer expansions, less time): {'; '.join(short) or 'see the table'}."
    )


def _model_heuristic(sections: Mapping[str, Section]) -> str:
    return (
        "the least collision cost per step (`mu2 * p_min`) is the whole gain over the "
        "length term; see the table for each map."
    )


def _shared_machine(_sections: Mapping[str, Section]) -> str:
    return (
        "the build's code for these maps did not change in this round (their windows, 2 to 6 "
        "cells, stay on the window pass); the run shared the machine's 2 cores with other "
        "agents (load average in the header), which inflates absolute times and, when a "
        "round of one contender is preempted, the spread of the ratios. The first round "
        "measured 6.4 ms at 1000x1000 and 8.3x against scipy on a quiet machine."
    )


def _startup_load(_sections: Mapping[str, Section]) -> str:
    return (
        "start-up loads the cached kernels and warms them up on a small map, all CPU-bound "
        "in one process: on a machine whose 2 cores are shared with other agents (load "
        "average in the header) it waits for a core. The first round measured 0.89 s warm on "
        "a quiet machine; nothing in this round's changes runs at start-up but the new path "
        "and layer kernels' warm-up."
    )


EXPLANATIONS: dict[str, Explain] = {
    "build.1000": _shared_machine,
    "build.4000": _build_page_faults,
    "build.vs-scipy": _shared_machine,
    "search.octile-vs-pyastar2d": _open_list,
    "search.euclidean-vs-pyastar2d": _euclidean_expands_more,
    "search.octile-fewer-expansions": _collision_term,
    "threads.two-threads": _gil,
    "threads.gamma1-two-threads": _gil_round2,
    "heuristics.model-vs-euclidean": _model_heuristic,
    "heuristics.landmarks-vs-octile": _landmarks,
    "heuristics.ns-per-expansion": _per_expansion,
    "navigation.batch-two-workers": _batch,
    "memory.peak-rss-4000-round2": _memory_round2,
    "memory.ready-warm": _startup_load,
    "service.http-adds": _transport_share("HTTP POST /plan"),
    "service.zenoh-adds": _transport_share("zenoh query cpgm/plan"),
    "service.http-outside-search": _outside_share("HTTP POST /plan"),
    "service.zenoh-outside-search": _outside_share("zenoh query cpgm/plan"),
    "service.two-workers-http": _two_workers("http"),
    "service.two-workers-zenoh": _two_workers("zenoh"),
}
"""Target id -> the paragraph printed when that target is missed."""

PAST_DECISIONS: tuple[Note, ...] = (
    Note(
        ("search.octile-vs-pyastar2d", "search.euclidean-vs-pyastar2d"),
        '**The open list is an indexed heap** (commit 7c075a7, "A*: indexed heap with '
        "decrease-key and Floyd's pop\"). With the lazy-deletion heap the core had before, "
        "16..50 % of all pops on the 1000x1000 and 2000x2000 maps were stale duplicates, each "
        "paying a full sift-down. The indexed heap (decrease-key, Floyd's pop, branch-free "
        "child choice) takes 0.48..0.80x the lazy heap's time on those maps, with the same "
        "expansions and optimal costs: same-run medians of a profile that timed the core "
        "against a counting copy of the old kernel. The profile and the copy left the tree "
        "once the decision was made (commit 8e5cc3a; "
        "`git log --diff-filter=D -- benchmarks/profile_search.py`).",
    ),
    Note(
        ("build.1000", "search.octile-vs-pyastar2d"),
        "**Kernels compiled for a generic x86-64** (`NUMBA_CPU_NAME=generic`, the image's "
        "default, so that the kernels cached in the image run on any x86-64 node; see "
        "docs/deploy.md). Against kernels compiled for this machine's CPU (AVX-512 capable) "
        "they cost 1.16x on the noise10-1000 CPGM build and 1.02x on its admissible octile "
        "search (commit f575816): medians of three alternating runs in fresh processes, each "
        "with an empty numba cache, by a study that left the tree afterwards (commit 8e5cc3a; "
        "`git log --diff-filter=D -- benchmarks/cpu_target.py`).",
    ),
    Note(
        ("build.1000", "build.4000"),
        "**The build's row pass is chosen by measured cost** (commit 66ee4cd). Below a "
        "window of 24 cells (the look radius, 2 Rw) the build runs the window pass, above 256 "
        "the lower-envelope pass, and in between it times both on alternate rows of the first "
        "16 and keeps the faster. On noise10-2000 at every Rw of 1..64 cells, against each "
        "pass forced through the kernel's private `envelope_from`, the automatic choice took "
        "0.66..1.13x the better pass's time (about 1.0 at most radii; the worst, Rw 36, on a "
        "machine shared by other agents). The study reached into the kernel and left the "
        "tree once the choice was made (`git log -S _forced_pass -- "
        "benchmarks/build.py`).",
    ),
)
"""Conclusions that backed a decision, with the targets they bear on."""


def unknown_references() -> list[str]:
    """Ids named by :data:`EXPLANATIONS` or :data:`PAST_DECISIONS` that no target has."""
    named = list(EXPLANATIONS)
    for decision in PAST_DECISIONS:
        named += decision.about
    return unknown_ids(named)
