"""Named maps with CPGM_DATA_DIR: a real ``cpgm serve`` SIGKILLed during a stream of updates
loses no acknowledged version and leaves no torn file; without it, /readyz says memory only."""

from __future__ import annotations

import base64
import signal
import threading
from pathlib import Path

import httpx
import numpy as np

import cpgm
from service.versions import FileLog, Record
from tests.support.live import LiveServer

GRID = np.zeros((60, 80), np.int8).tolist()


def serve(log_dir: Path, data_dir: Path) -> LiveServer:
    server = LiveServer(log_dir, env={"CPGM_DATA_DIR": str(data_dir), "CPGM_SNAPSHOT_EVERY": "7"})
    server.wait_ready()
    return server


def updates_until_killed(server: LiveServer) -> dict[int, str]:
    """Version -> map_id of every update the server acknowledged before its SIGKILL, sent
    one after another from another thread; the kill comes after 40 of them."""
    acknowledged: dict[int, str] = {}
    enough = threading.Event()

    def stream() -> None:
        with httpx.Client(base_url=server.url, timeout=10) as client:
            for step in range(100_000):
                x, y = step % 75, (step * 7) % 55
                patch = {"x": x, "y": y, "width": 5, "height": 5, "data": [100 * (step % 2)] * 25}
                try:
                    answer = client.post("/maps/floor/updates", json={"patches": [patch]})
                except httpx.HTTPError:
                    return  # killed mid-request: not acknowledged
                if answer.status_code != 200:
                    return
                body = answer.json()
                assert body["durable"] is True
                acknowledged[body["version"]] = body["map_id"]
                if len(acknowledged) >= 40:
                    enough.set()

    streamer = threading.Thread(target=stream)
    streamer.start()
    try:
        assert enough.wait(120), "the updates did not get going"
    finally:
        server.stop(sig=signal.SIGKILL)  # mid-stream: an update may be half written
        streamer.join(30)
    return acknowledged


def whole_records(data_dir: Path) -> dict[int, Record]:
    """Every record file read whole, every stored grid decoded to its record's map."""
    directory = data_dir / "names" / "n-floor"
    records = {int(p.stem): Record.from_bytes(p.read_bytes()) for p in directory.glob("*.json")}
    for grid_path in directory.glob("*.grid"):
        record = records[int(grid_path.stem)]
        decoded = cpgm.decode_grid(grid_path.read_bytes(), max_cells=10_000, map_id=record.map_id)
        assert decoded.shape == (60, 80)
    return records


def grid_of(records: dict[int, Record], latest: int) -> cpgm.OccupancyMap:
    """The map the records' rectangles make, written here with numpy."""
    grid = np.array(GRID, np.int8)
    for version in range(2, latest + 1):
        for entry in records[version].patches:
            values = np.frombuffer(base64.b64decode(entry["data"]), np.int8)
            rows, cols = slice(entry["y"], entry["y"] + 5), slice(entry["x"], entry["x"] + 5)
            grid[rows, cols] = (values >= 65).reshape(5, 5)
    return cpgm.OccupancyMap.from_grid(grid, 0.05)


def test_a_sigkill_during_updates_loses_no_acknowledged_version(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    server = serve(tmp_path, data_dir)
    try:
        ready = server.get("/readyz").json()
        assert ready["named_maps"]["durable"] is True
        assert ready["named_maps"]["data_dir"] == str(data_dir)
        body = {
            "map": {"grid": GRID, "resolution": 0.05},
            "name": "floor",
            "robot": {"radius": 0.1},
        }
        first = httpx.post(f"{server.url}/maps", json=body, timeout=30)
        assert first.status_code == 200, first.text
        acknowledged = {1: first.json()["map_id"], **updates_until_killed(server)}
    finally:
        if server.process.poll() is None:
            server.stop(sig=signal.SIGKILL)
    records = whole_records(data_dir)
    for version, map_id in acknowledged.items():
        assert records[version].map_id == map_id, version

    # A restart finds every acknowledged version, and serves the latest written.
    again = serve(tmp_path, data_dir)
    try:
        latest = max(FileLog(data_dir).records("floor"), key=lambda r: r.version)
        assert latest.version >= max(acknowledged)
        info = again.get("/maps/floor").json()
        assert (info["version"], info["map_id"]) == (latest.version, latest.map_id)
        assert info["map_id"] == grid_of(records, latest.version).map_id
        assert again.get("/readyz").json()["named_maps"] == {
            "durable": True,
            "data_dir": str(data_dir),
            "names": 1,
            "unrecovered": [],
        }
        more = httpx.post(
            f"{again.url}/maps/floor/updates",
            json={
                "patches": [{"x": 0, "y": 0, "width": 1, "height": 1, "data": [100]}],
                "base_version": latest.version,
            },
            timeout=30,
        )
        assert more.status_code == 200, more.text
        assert more.json()["version"] == latest.version + 1
        assert more.json()["parent_map_id"] == latest.map_id
    finally:
        again.stop()


def test_without_a_data_dir_named_maps_are_said_to_live_in_memory_only(
    live_server: LiveServer,
) -> None:
    ready = live_server.get("/readyz").json()
    assert ready["named_maps"]["durable"] is False
    assert ready["named_maps"]["data_dir"] is None
