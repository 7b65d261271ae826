"""service.named: names, versions recorded before they are published, recovery, conflicts."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

import cpgm
from service.errors import MapNotFound
from service.named import NamedMaps
from service.versions import FileLog, MemoryLog

ROBOT = cpgm.Robot.circle(0.2)


def grid(seed: int = 0) -> cpgm.OccupancyMap:
    rng = np.random.default_rng(seed)
    return cpgm.OccupancyMap.from_grid((rng.random((30, 40)) < 0.05).astype(np.int8), 0.1)


def wall(step: int) -> list[cpgm.Patch]:
    return [cpgm.CellPatch(step % 35, 10, 5, 3, [100] * 15)]


def test_a_name_points_to_its_latest_version() -> None:
    named = NamedMaps(MemoryLog(), max_cells=10_000)
    first = named.put("floor", grid(0))
    assert (first.version, first.created, first.parent_map_id) == (1, True, None)
    again = named.put("floor", grid(0))
    assert (again.version, again.created) == (1, False)  # the same map: no new version
    second = named.put("floor", grid(1))
    assert (second.version, second.parent_map_id) == (2, first.map_id)
    update = named.update("floor", wall(0))
    assert update.version.version == 3
    info = named.info("floor")
    assert (info.version, info.map_id, info.parent_map_id) == (
        3,
        update.version.map_id,
        second.map_id,
    )
    assert named.names() == ["floor"]
    assert named.log.latest("floor") == 3


def test_unknown_names_conflicts_and_bad_patches_change_nothing() -> None:
    named = NamedMaps(MemoryLog(), max_cells=10_000)
    with pytest.raises(MapNotFound, match="no map is named 'floor'"):
        named.update("floor", wall(0))
    named.put("floor", grid())
    with pytest.raises(cpgm.VersionConflict):
        named.update("floor", wall(0), base_version=2)
    with pytest.raises(cpgm.InvalidInput, match="outside the map"):
        named.update("floor", [cpgm.CellPatch(39, 0, 2, 1, [0, 0])])
    assert named.info("floor").version == 1
    assert named.log.latest("floor") == 1
    assert named.update("floor", wall(0), base_version=1).version.version == 2


def test_two_updates_on_one_base_version_give_one_version_and_one_conflict() -> None:
    named = NamedMaps(MemoryLog(), max_cells=10_000)
    named.put("floor", grid())
    start = threading.Barrier(2)
    outcomes: list[str] = []

    def send(step: int) -> None:
        start.wait()
        try:
            named.update("floor", wall(step), base_version=1)
            outcomes.append("ok")
        except cpgm.VersionConflict as conflict:
            outcomes.append(f"conflict {conflict.latest_version}")

    threads = [threading.Thread(target=send, args=(step,)) for step in (3, 9)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(outcomes) == ["conflict 2", "ok"]
    assert named.info("floor").version == 2


def test_a_durable_log_recovers_every_name_at_its_latest_version(tmp_path: Path) -> None:
    named = NamedMaps(FileLog(tmp_path), max_cells=10_000, snapshot_every=4)
    named.put("floor", grid(0))
    named.put("dock", grid(2))
    with named.acquire("floor") as version:
        named.costmap("floor", version, ROBOT, cpgm.CpgmParams())
    for step in range(9):
        named.update("floor", wall(step))
    latest = named.info("floor")
    assert latest.version == 10
    # Every 4th version stored its grid: a restart replays 2 records, not 9.
    assert FileLog(tmp_path).stored_grids("floor") == [1, 4, 8]
    recovered = NamedMaps(FileLog(tmp_path), max_cells=10_000)
    assert recovered.recover() == []
    assert recovered.names() == ["dock", "floor"]
    again = recovered.info("floor")
    assert (again.version, again.map_id, again.parent_map_id) == (
        10,
        latest.map_id,
        latest.parent_map_id,
    )
    with recovered.acquire("floor") as version:
        cpgm_map = recovered.costmap("floor", version, ROBOT, cpgm.CpgmParams())
        assert cpgm_map.map.map_id == latest.map_id
    assert recovered.update("floor", wall(2)).version.version == 11


def test_a_version_no_longer_held_is_not_found() -> None:
    named = NamedMaps(MemoryLog(), max_cells=10_000)
    named.put("floor", grid())
    for step in range(3):
        named.update("floor", wall(step))
    with named.acquire("floor", 3) as held:
        assert held.version == 3
    with (
        pytest.raises(MapNotFound, match="version 2 of map 'floor' is no longer held"),
        named.acquire("floor", 2),
    ):
        pass


def test_trimming_drops_spares_then_cpgms_of_the_least_used_names_never_grids() -> None:
    named = NamedMaps(MemoryLog(), max_cells=10_000)
    for name in ("floor", "dock"):
        named.put(name, grid())
        with named.acquire(name) as version:
            named.costmap(name, version, ROBOT, cpgm.CpgmParams())
        named.update(name, wall(1))
    with named.acquire("dock"):  # dock used last: floor goes first
        pass
    full = named.nbytes
    one_grid = cpgm.patches.GridBuffers.copy_of(grid()).nbytes  # cells, blocked, counts, digests
    spares = named.trim(full - 1)
    assert spares < full
    with named.acquire("floor") as version:
        assert version.cpgms()  # only the spare went
    assert named.trim(0) == 2 * one_grid  # each name's latest grid, nothing else
    with named.acquire("floor") as version:
        assert version.cpgms() == []
        rebuilt = named.costmap("floor", version, ROBOT, cpgm.CpgmParams())
        assert rebuilt.map.map_id == version.map_id
    assert named.update("dock", wall(2)).full_copy  # its spare was dropped


def test_a_new_map_of_the_same_geometry_carries_the_cpgms_over_incrementally() -> None:
    # A ROS map topic publishing the whole map again with a door closed.
    named = NamedMaps(MemoryLog(), max_cells=10_000)
    first = grid(4)
    named.put("floor", first)
    with named.acquire("floor") as version:
        named.costmap("floor", version, ROBOT, cpgm.CpgmParams())
    cells = first.cells.copy()
    cells[5:8, 20:22] = 1
    cells[25, 3] = -1
    closed = cpgm.OccupancyMap(cells, 0.1)
    put = named.put("floor", closed)
    assert (put.version, put.map_id) == (2, closed.map_id)
    with named.acquire("floor") as version:
        (carried,) = version.cpgms()
        built = cpgm.build_cpgm(closed, ROBOT)
        assert carried.zone.tobytes() == built.zone.tobytes()
        assert carried.search_costs.tobytes() == built.search_costs.tobytes()
    # Another geometry is a new map whole: nothing carried.
    other = cpgm.OccupancyMap(cells, 0.05)
    assert named.put("floor", other).version == 3
    with named.acquire("floor") as version:
        assert version.cpgms() == []


def test_a_held_version_is_found_by_its_map_id() -> None:
    named = NamedMaps(MemoryLog(), max_cells=10_000)
    first = named.put("floor", grid())
    second = named.update("floor", wall(1)).version.map_id
    assert named.find(second) == ("floor", 2)
    assert named.find(first.map_id) == ("floor", 1)  # the spare, still held
    named.update("floor", wall(2))
    assert named.find(first.map_id) is None  # its arrays were taken for version 3
    assert named.find("0" * 64) is None
