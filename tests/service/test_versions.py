"""service.versions: records of named maps' versions, durable files, replay by map_id."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import cpgm
from service.versions import FileLog, MemoryLog, Record, patch_from_record, patch_to_record, replay
from tests.paths import REPO


def first_map() -> cpgm.OccupancyMap:
    return cpgm.OccupancyMap.from_grid(np.zeros((20, 30), np.int8), 0.1)


def chain(log: FileLog | MemoryLog, steps: int) -> list[cpgm.OccupancyMap]:
    """Version 1 an upload, then ``steps`` updates; every version's map."""
    occupancy = first_map()
    log.append(Record.upload("floor", 1, occupancy, None), cpgm.encode_grid(occupancy))
    maps = [occupancy]
    for step in range(steps):
        patches: list[cpgm.Patch] = [
            cpgm.CellPatch(step % 25, 3, 5, 2, [100, 0, -1, 70, 100] * 2),
            cpgm.CirclePatch(1.0 + 0.1 * step, 1.2, 0.25, "unknown"),
            cpgm.PolygonPatch(
                [(0.3, 0.3), (1.5, 0.4), (0.9, 1.1)], "free" if step % 2 else "occupied"
            ),
        ]
        change = cpgm.apply_patches(maps[-1], patches, occupied_threshold=60)
        log.append(Record.update("floor", step + 2, change, patches, 60))
        maps.append(change.map)
    return maps


def test_patches_survive_their_record_form_exactly() -> None:
    patches: list[cpgm.Patch] = [
        cpgm.CellPatch(1, 2, 3, 1, [-1, 0, 100]),
        cpgm.PolygonPatch([(0.1, 0.2), (1.0, 0.2), (0.5, 0.9)], "unknown"),
        cpgm.CirclePatch(0.3, 0.4, 0.123456789, "free"),
    ]
    back = [patch_from_record(json.loads(json.dumps(patch_to_record(p)))) for p in patches]
    occupancy = first_map()
    assert (
        cpgm.apply_patches(occupancy, back).map.map_id
        == cpgm.apply_patches(occupancy, patches).map.map_id
    )
    assert patch_to_record(patches[0])["data"] == "/wBk"  # base64 of the int8 bytes ff 00 64


def test_a_record_is_canonical_json() -> None:
    record = Record.upload("floor", 1, first_map(), None)
    raw = record.to_bytes()
    assert raw == json.dumps(json.loads(raw), sort_keys=True, separators=(",", ":")).encode()
    assert Record.from_bytes(raw) == record
    assert json.loads(raw)["format"] == "cpgm.version.v1"


@pytest.mark.parametrize("durable", [False, True])
def test_versions_are_next_or_refused(tmp_path: Path, durable: bool) -> None:
    log = FileLog(tmp_path) if durable else MemoryLog()
    maps = chain(log, 3)
    assert log.latest("floor") == 4
    assert log.names() == ["floor"]
    assert [r.map_id for r in log.records("floor")] == [m.map_id for m in maps]
    again = Record.upload("floor", 4, first_map(), (3, maps[2].map_id))
    with pytest.raises(cpgm.VersionConflict) as conflict:
        log.append(again)
    assert conflict.value.latest_version == 4
    assert log.latest("floor") == 4
    assert log.latest("other") == 0
    assert log.locate(maps[2].map_id) == ("floor", 3)
    assert log.locate("0" * 64) is None
    if isinstance(log, FileLog):
        assert FileLog(tmp_path).locate(maps[2].map_id) == ("floor", 3)


def test_a_reopened_log_replays_to_the_latest_map(tmp_path: Path) -> None:
    maps = chain(FileLog(tmp_path), 6)
    reopened = FileLog(tmp_path)
    occupancy, version = replay(
        reopened, "floor", max_cells=10_000, stored=reopened.stored_grids("floor")
    )
    assert version == 7
    assert occupancy.map_id == maps[-1].map_id
    # A snapshot shortens the replay and gives the same map.
    reopened.put_grid("floor", 5, cpgm.encode_grid(maps[4]))
    assert reopened.stored_grids("floor") == [1, 5]
    assert replay(reopened, "floor", max_cells=10_000)[0].map_id == maps[-1].map_id


def test_replay_refuses_a_record_that_does_not_give_its_map_id(tmp_path: Path) -> None:
    log = FileLog(tmp_path)
    chain(log, 2)
    path = tmp_path / "names" / "n-floor" / "0000000003.json"
    body = json.loads(path.read_bytes())
    body["patches"][0]["x"] = 7
    path.write_text(json.dumps(body))
    with pytest.raises(ValueError, match="version 3: replaying its patches gives map"):
        replay(FileLog(tmp_path), "floor", max_cells=10_000)


def test_a_gap_or_a_leftover_serves_the_versions_before_it(tmp_path: Path) -> None:
    chain(FileLog(tmp_path), 4)
    directory = tmp_path / "names" / "n-floor"
    (directory / "0000000004.json").unlink()
    (directory / ".0000000006.json.abc.tmp").write_bytes(b"{half")
    reopened = FileLog(tmp_path)
    assert reopened.latest("floor") == 3
    assert not list(directory.glob("*.tmp"))


def test_every_acknowledged_version_survives_a_sigkill_and_no_file_is_torn(tmp_path: Path) -> None:
    # A child appends versions as fast as it can and prints each one once append returned
    # (what the service acknowledges); it is killed mid-stream.
    script = textwrap.dedent(
        f"""
        import sys
        import numpy as np
        import cpgm
        from pathlib import Path
        from service.versions import FileLog, Record
        log = FileLog(Path({str(tmp_path)!r}))
        occupancy = cpgm.OccupancyMap.from_grid(np.zeros((200, 300), np.int8), 0.1)
        log.append(Record.upload("floor", 1, occupancy, None), cpgm.encode_grid(occupancy))
        print(1, occupancy.map_id, flush=True)
        for version in range(2, 100000):
            value = 100 * (version % 2)
            patch = cpgm.CellPatch(version % 290, version % 190, 10, 10, [value] * 100)
            change = cpgm.apply_patches(occupancy, [patch])
            grid = cpgm.encode_grid(change.map) if version % 7 == 0 else None
            log.append(Record.update("floor", version, change, [patch], 65), grid)
            occupancy = change.map
            print(version, occupancy.map_id, flush=True)
        """
    )
    child = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert child.stdout is not None
    acknowledged: dict[int, str] = {}
    deadline = time.monotonic() + 120
    while len(acknowledged) < 40 and time.monotonic() < deadline:
        line = child.stdout.readline()
        if not line:
            break
        number, map_id = line.split()
        acknowledged[int(number)] = map_id
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    child.stdout.close()
    assert len(acknowledged) >= 40, "the child stopped early"
    log = FileLog(tmp_path)
    assert log.latest("floor") >= max(acknowledged)
    records = log.records("floor")
    for record in records:  # every file whole
        assert record.version >= 1
    for acked, map_id in acknowledged.items():
        assert records[acked - 1].map_id == map_id
    occupancy, latest = replay(log, "floor", max_cells=60_000, stored=log.stored_grids("floor"))
    assert occupancy.map_id == records[-1].map_id
    assert latest == log.latest("floor")
