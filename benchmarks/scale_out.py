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
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import redis

import cpgm
from benchmarks import maps
from benchmarks.common import Contender, fmt_ms, interleave, paired_ratio, stat
from benchmarks.serving import free_port, wait_until
from cpgm import decode_grid, encode_grid
from service.settings import StoreSettings
from service.shared_store import SharedStore

__all__ = ["main", "store_figures"]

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


def _ratio(numerator: list[float], denominator: list[float]) -> str:
    ratio = paired_ratio(numerator, denominator)
    return f"{ratio.median:.2f}x [{ratio.q1:.2f}..{ratio.q3:.2f}]"


SECTIONS: dict[str, Callable[[Path, bool], dict[str, Any]]] = {"store": store_figures}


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
