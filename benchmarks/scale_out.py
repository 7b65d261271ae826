"""Figures of the shared store and of replicas sharing it (docs/deploy.md, "Figures").

    .venv/bin/python -m benchmarks.scale_out              # every figure
    .venv/bin/python -m benchmarks.scale_out --only store # the store alone
    .venv/bin/python -m benchmarks.scale_out --quick      # a smoke run, not for claims

Everything runs on this machine against real processes on loopback ports: a
``redis-server`` (AOF on, ``appendfsync always``),
and for the replica figures real ``cpgm serve`` processes. Each figure has its
baseline measured in the same run, interleaved round by round, and is reported
as medians with their spread, so that a loaded machine shows as spread rather
than as a wrong ratio.

``store``:
    - the fetch of a 4096 x 4096 map (``rects20``, 20 % occupied): the Redis
      read (``GETRANGE``) and the check (decompress, cells, map_id), against
      the check alone on bytes already in memory;
    - one append of a version (the Lua script) with ``appendfsync always``
      against the same on a server with ``everysec``: what the durability costs.

``replicas`` (three ``cpgm serve``, one worker each, sharing the redis-server):
    - propagation: an update acknowledged by replica 3, then a plan by name on
      replica 1 (which must use it), the time from the acknowledgment to that
      plan's answer, p50 and p99, against the same plan on replica 3 itself
      (no propagation), interleaved update by update;
    - resident memory of each replica (``/proc``) after the runs;
    - plans/s by ``map_id`` over HTTP from 6 client threads on 1 replica, and
      spread over 3, interleaved round by round. On 2 cores, 3 replicas cannot
      be 3 times one: the figure says what a shared store costs, not how far a
      fleet scales.
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import redis

import cpgm
from benchmarks import maps
from benchmarks.common import Contender, fmt_ms, interleave, paired_ratio, percentile, stat
from benchmarks.serving import ServeProcess, free_port, wait_until
from cpgm import decode_grid, encode_grid
from service.settings import StoreSettings
from service.shared_store import SharedStore

__all__ = ["main", "replica_figures", "store_figures"]

MAX_CELLS = 4096 * 4096


class RedisServer:
    """Debian's ``redis-server`` (scripts/ensure-redis) on a loopback port, AOF in ``directory``.

    ``appendfsync always`` as deployed, unless ``extra`` says otherwise.
    """

    def __init__(self, directory: Path, extra: dict[str, str] | None = None) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.url = f"redis://127.0.0.1:{self.port}/0"
        options = {"appendonly": "yes", "appendfsync": "always", "save": "", **(extra or {})}
        args = ["redis-server", "--port", str(self.port), "--bind", "127.0.0.1"]
        args += ["--dir", str(directory), "--logfile", str(directory / "redis.log")]
        for name, value in options.items():
            args += [f"--{name}", value]
        self.args = args
        self.process: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> RedisServer:
        self.process = subprocess.Popen(self.args, stdin=subprocess.DEVNULL)
        client = redis.Redis(port=self.port, socket_timeout=1)

        def answers() -> bool:
            try:
                return bool(client.ping())
            except redis.RedisError:
                return False

        try:
            wait_until(answers, 30, f"redis-server on port {self.port}")
        finally:
            client.close()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.process is not None:
            self.process.terminate()
            self.process.wait(10)


def _open(server: RedisServer, **overrides: Any) -> SharedStore:
    settings = StoreSettings(
        url=server.url, prefix="bench:", timeout_s=10.0, health_interval_s=0.1, **overrides
    )
    store = SharedStore(settings, max_cells=MAX_CELLS)
    store.start(wait_s=10)
    if not store.available:
        raise RuntimeError(f"redis at {server.url} does not answer: {store.status()}")
    return store


def store_figures(workdir: Path, quick: bool) -> dict[str, Any]:
    """The fetch of a 4096² map and the cost of ``appendfsync always``."""
    size = 512 if quick else 4096
    grid, _, _ = maps.make_grid("rects20", size)
    occupancy = cpgm.OccupancyMap.from_grid(grid, resolution=maps.RESOLUTION_M)
    blob = encode_grid(occupancy)
    map_id = occupancy.map_id
    repeats = 3 if quick else 15
    out: dict[str, Any] = {"map": f"rects20 {size} x {size}", "encoded_bytes": len(blob)}
    with (
        RedisServer(workdir / "always") as always,
        RedisServer(workdir / "everysec", extra={"appendfsync": "everysec"}) as everysec,
    ):
        strict, lax = _open(always), _open(everysec)
        try:
            strict.put_grid(map_id, blob)

            def fetch() -> None:
                got = strict.load_map(map_id)
                assert got is not None

            def check_only() -> None:
                decode_grid(blob, max_cells=MAX_CELLS, map_id=map_id)

            def read_only() -> None:
                assert strict.get_grid(map_id) is not None

            times = interleave(
                [
                    Contender("fetch", fetch),
                    Contender("read", read_only),
                    Contender("check", check_only),
                ],
                repeats,
                1,
            )
            out["fetch_ms"] = fmt_ms(stat(times["fetch"]))
            out["read_ms"] = fmt_ms(stat(times["read"]))
            out["check_ms"] = fmt_ms(stat(times["check"]))
            out["fetch_over_check"] = _ratio(times["fetch"], times["check"])

            versions = {"always": 0, "everysec": 0}
            record = json.dumps({"format": "cpgm.version.v1", "pad": "x" * 200}).encode()

            def appender(store: SharedStore, key: str) -> Callable[[], None]:
                def append() -> None:
                    versions[key] += 1
                    store.append("bench", versions[key], record, map_id, grid_stored=False)

                return append

            appends = interleave(
                [
                    Contender("always", appender(strict, "always")),
                    Contender("everysec", appender(lax, "everysec")),
                ],
                20 if quick else 400,
                5,
            )
            out["append_always_ms"] = fmt_ms(stat(appends["always"]), digits=3)
            out["append_everysec_ms"] = fmt_ms(stat(appends["everysec"]), digits=3)
            out["always_over_everysec"] = _ratio(appends["always"], appends["everysec"])
        finally:
            strict.close()
            lax.close()
    return out


def _replicas(server: RedisServer, workdir: Path, count: int) -> list[ServeProcess]:
    env = {
        "CPGM_STORE_URL": server.url,
        "CPGM_STORE_PREFIX": "bench-replicas:",
        "CPGM_STORE_HEALTH_INTERVAL_S": "0.2",
        "CPGM_ZENOH_ENABLED": "false",
        "CPGM_LOG_LEVEL": "WARNING",
    }
    workdir.mkdir(parents=True, exist_ok=True)
    started = [ServeProcess(workdir, env=env, workers=1) for _ in range(count)]
    try:
        for replica in started:
            replica.wait_ready()
    except BaseException:
        for replica in started:
            replica.stop()
        raise
    return started


def _post(replica: ServeProcess, path: str, body: dict[str, Any]) -> dict[str, Any]:
    response = replica.http.post(path, json=body)
    answer: dict[str, Any] = response.json()
    if response.status_code != 200:
        raise RuntimeError(f"{path} on {replica.url}: {response.status_code} {answer}")
    return answer


def _rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for process {pid}")


def replica_figures(workdir: Path, quick: bool) -> dict[str, Any]:
    """Propagation of updates between replicas, RSS per replica, plans/s on 1 and 3."""
    out: dict[str, Any] = {}
    with RedisServer(workdir / "redis") as server:
        replicas = _replicas(server, workdir, 3)
        try:
            out["propagation"] = _propagation(replicas, 20 if quick else 200)
            out["plans_per_s"] = _throughput(replicas, quick)
            out["rss_mib"] = [round(_rss_mib(r.process.pid), 1) for r in replicas]
        finally:
            for replica in replicas:
                replica.stop()
    return out


def _propagation(replicas: list[ServeProcess], updates: int) -> dict[str, Any]:
    r1, _, r3 = replicas
    size = 64
    grid = [[0] * size for _ in range(size)]
    robot = {"radius": 0.05}
    _post(r1, "/maps", {"map": {"grid": grid, "resolution": 0.05}, "robot": robot, "name": "bench"})
    by_name = {"map_name": "bench", "robot": robot, "start": {"cell": [1, 1]}}
    by_name["goal"] = {"cell": [size - 2, size - 2]}
    step = itertools.count()

    def seen_on(reader: ServeProcess) -> Callable[[], float]:
        def run() -> float:
            index = next(step)
            x, value = index % (size - 4) + 2, 100 * ((index // (size - 4) + 1) % 2)
            patch = {"x": x, "y": size // 2, "width": 1, "height": 1, "data": [value]}
            version = _post(r3, "/maps/bench/updates", {"patches": [patch]})["version"]
            acknowledged = time.perf_counter()
            while True:
                plan = _post(reader, "/plan", by_name)
                if plan["map_version"] >= version:
                    return time.perf_counter() - acknowledged

        return run

    elsewhere, same = seen_on(r1), seen_on(r3)
    for fn in (elsewhere, same, elsewhere, same):
        fn()  # warm-up: CPGMs built on both
    seconds: dict[str, list[float]] = {"replica_1": [], "replica_3": []}
    for index in range(updates):
        order = [("replica_1", elsewhere), ("replica_3", same)]
        for key, fn in order if index % 2 == 0 else reversed(order):
            seconds[key].append(fn())
    return {
        "updates": updates,
        "seen_on_replica_1_ms": _percentiles(seconds["replica_1"]),
        "seen_on_replica_3_ms": _percentiles(seconds["replica_3"]),
        "replica_1_over_replica_3": _ratio(seconds["replica_1"], seconds["replica_3"]),
    }


def _percentiles(seconds: list[float]) -> dict[str, float]:
    return {
        "p50": round(percentile(seconds, 50) * 1e3, 2),
        "p99": round(percentile(seconds, 99) * 1e3, 2),
    }


def _throughput(replicas: list[ServeProcess], quick: bool) -> dict[str, Any]:
    size = 128 if quick else 256
    grid, start, goal = maps.make_grid("rects20", size)
    robot = {"radius": 0.1}
    stored = _post(
        replicas[0],
        "/maps",
        {"map": {"grid": grid.tolist(), "resolution": maps.RESOLUTION_M}, "robot": robot},
    )
    body = {"map_id": stored["map_id"], "robot": robot}
    body |= {"start": {"cell": list(start)}, "goal": {"cell": list(goal)}}
    for replica in replicas:
        _post(replica, "/plan", body)  # fetched from the store, its CPGM built
    plans, threads = (24 if quick else 120), 6
    # httpx clients are thread-safe: one per replica, its connections pooled.
    clients = {r.url: httpx.Client(base_url=r.url, timeout=60) for r in replicas}

    def one(urls: list[str], index: int) -> None:
        url = urls[index % len(urls)]
        response = clients[url].post("/plan", json=body)
        if response.status_code != 200:
            raise RuntimeError(f"plan on {url}: {response.status_code} {response.text[:300]}")

    def rate(urls: list[str]) -> Callable[[], None]:
        def run() -> None:
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(lambda i: one(urls, i), range(plans)))

        return run

    try:
        times = interleave(
            [
                Contender("one", rate([replicas[0].url])),
                Contender("three", rate([r.url for r in replicas])),
            ],
            3 if quick else 7,
            1,
        )
    finally:
        for client in clients.values():
            client.close()
    per_s = {key: [plans / t for t in values] for key, values in times.items()}
    return {
        "map": f"rects20 {size} x {size}, by map_id, {threads} client threads, {plans} per round",
        "one_replica": round(stat(per_s["one"]).median, 1),
        "three_replicas": round(stat(per_s["three"]).median, 1),
        "three_over_one": _ratio(times["one"], times["three"]),
    }


def _ratio(numerator: list[float], denominator: list[float]) -> str:
    ratio = paired_ratio(numerator, denominator)
    return f"{ratio.median:.2f}x [{ratio.q1:.2f}..{ratio.q3:.2f}]"


SECTIONS: dict[str, Callable[[Path, bool], dict[str, Any]]] = {
    "store": store_figures,
    "replicas": replica_figures,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.scale_out", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="small sizes: a smoke run")
    parser.add_argument("--only", default="", help=f"comma-separated: {', '.join(SECTIONS)}")
    args = parser.parse_args(argv)
    chosen = [s for s in args.only.split(",") if s] or list(SECTIONS)
    unknown = sorted(set(chosen) - set(SECTIONS))
    if unknown:
        parser.error(f"unknown sections: {', '.join(unknown)}")
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="cpgm-scale-out-") as workdir:
        for name in chosen:
            results[name] = SECTIONS[name](Path(workdir) / name, args.quick)
            print(json.dumps({name: results[name]}, indent=2), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
