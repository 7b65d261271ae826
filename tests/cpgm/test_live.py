"""cpgm.live: versions stay whole while read, and spare buffers reused in place stay exact."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpgm import (
    CellPatch,
    CpgmParams,
    InvalidInput,
    LiveMap,
    LiveVersion,
    OccupancyMap,
    Robot,
    VersionConflict,
    build_cpgm,
)
from tests.cpgm import reference
from tests.cpgm.scenes import map_patches
from tests.cpgm.test_updates import assert_bit_identical

ROBOTS = [(Robot.circle(0.3), CpgmParams()), (Robot(0.1, 0.25), CpgmParams(mode="zoned"))]


def open_map(shape: tuple[int, int] = (30, 40), seed: int = 0) -> OccupancyMap:
    rng = np.random.default_rng(seed)
    return OccupancyMap.from_grid((rng.random(shape) < 0.05).astype(np.int8), 0.1)


def check_version(live: LiveMap, version: int | None = None) -> LiveVersion:
    """Every CPGM of the version equals a full build of its map."""
    with live.acquire(version) as held:
        fresh = OccupancyMap.from_grid(
            held.map.cells, held.map.resolution, held.map.origin, held.map.unknown
        )
        assert held.map.map_id == fresh.map_id
        np.testing.assert_array_equal(held.map.blocked, fresh.blocked)
        np.testing.assert_array_equal(held.map.block_counts, fresh.block_counts)
        for cpgm_map in held.cpgms():
            assert_bit_identical(cpgm_map, build_cpgm(fresh, cpgm_map.robot, cpgm_map.params))
        return held


def test_updates_reuse_the_spare_buffers_from_the_second_update_on() -> None:
    live = LiveMap(open_map())
    with live.acquire() as first:
        for robot, params in ROBOTS:
            live.cpgm(first, robot, params)
    copies = []
    for step in range(6):
        patch = CellPatch(step * 5, step * 3, 4, 4, [100 if step % 2 else 0] * 16)
        update = live.update([patch])
        copies.append(update.full_copy)
        assert update.version.version == step + 2
        assert len(update.cpgms) == 2
        check_version(live)
    assert copies == [True] + [False] * 5
    # The version before stays readable until the next update takes its arrays.
    check_version(live, live.version - 1)
    with pytest.raises(KeyError):
        live.acquire(live.version - 2).__enter__()


def test_a_held_version_is_never_written_the_update_copies_instead() -> None:
    live = LiveMap(open_map())
    with live.acquire() as first:
        live.cpgm(first, *ROBOTS[0])
    live.update([CellPatch(0, 0, 3, 3, [100] * 9)])  # version 2
    with live.acquire(1) as held:
        cells, zone = held.map.cells.copy(), held.cpgms()[0].zone.copy()
        update = live.update([CellPatch(10, 10, 5, 5, [100] * 25)])  # would reuse version 1
        assert update.full_copy
        live.update([CellPatch(20, 5, 5, 5, [100] * 25)])  # and again
        np.testing.assert_array_equal(held.map.cells, cells)
        np.testing.assert_array_equal(held.cpgms()[0].zone, zone)
    check_version(live)
    assert live.update([CellPatch(1, 1, 1, 1, [0])]).full_copy is False


def test_bad_input_and_conflicts_consume_no_version() -> None:
    live = LiveMap(open_map())
    latest = live.latest
    with pytest.raises(InvalidInput, match="outside the map"):
        live.update([CellPatch(0, 0, 2, 2, [100] * 4), CellPatch(39, 29, 2, 2, [0] * 4)])
    with pytest.raises(VersionConflict) as conflict:
        live.update([CellPatch(0, 0, 1, 1, [100])], base_version=7)
    assert conflict.value.details == {"latest_version": 1, "base_version": 7}
    assert live.latest is latest
    assert live.update([CellPatch(0, 0, 1, 1, [100])], base_version=1).version.version == 2


def test_a_failed_commit_publishes_nothing() -> None:
    live = LiveMap(open_map())
    live.update([CellPatch(0, 0, 1, 1, [100])])

    def refuse(_: object) -> None:
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        live.update([CellPatch(5, 5, 1, 1, [100])], commit=refuse)
    assert live.version == 2
    assert live.latest.map.cells[5, 5] == 0
    assert live.update([CellPatch(5, 5, 1, 1, [100])]).version.version == 3
    check_version(live)


def test_retired_versions_are_announced() -> None:
    retired: list[int] = []
    live = LiveMap(open_map(), on_retire=lambda version: retired.append(version.version))
    for step in range(3):
        live.update([CellPatch(step, 0, 1, 1, [100])])
    assert retired == [1, 2]
    live.replace(open_map(seed=1))
    assert retired == [1, 2, 3]
    assert live.version == 5


def test_readers_racing_updates_always_see_whole_versions() -> None:
    live = LiveMap(open_map((60, 60)))
    robot, params = ROBOTS[0]
    with live.acquire() as first:
        live.cpgm(first, robot, params)
    stop = threading.Event()
    seen: list[tuple[int, str]] = []
    failures: list[BaseException] = []

    def read() -> None:
        while not stop.is_set():
            try:
                with live.acquire() as held:
                    before = held.map.cells.tobytes(), held.cpgms()[0].zone.tobytes()
                    # A whole version: its CPGM is the build of its grid, and stays so.
                    cpgm_map = held.cpgms()[0]
                    expected = build_cpgm(OccupancyMap(held.map.cells, 0.1), robot, params)
                    assert cpgm_map.zone.tobytes() == expected.zone.tobytes()
                    assert (held.map.cells.tobytes(), cpgm_map.zone.tobytes()) == before
                    seen.append((held.version, held.map_id))
            except BaseException as exc:
                failures.append(exc)
                return

    readers = [threading.Thread(target=read) for _ in range(2)]
    for thread in readers:
        thread.start()
    rng = np.random.default_rng(5)
    for _ in range(40):
        r, c = rng.integers(0, 55, size=2)
        live.update([CellPatch(int(c), int(r), 5, 5, rng.choice([0, 100], size=25))])
    stop.set()
    for thread in readers:
        thread.join()
    assert not failures, failures[0]
    assert len({version for version, _ in seen}) > 1
    check_version(live)


@settings(max_examples=60, deadline=None)
@given(grid=reference.occupancy_grids(max_side=40), data=st.data())
def test_any_sequence_of_updates_and_held_versions_stays_exact(
    grid: np.ndarray, data: st.DataObject
) -> None:
    resolution = data.draw(st.sampled_from([0.1, 0.05]), label="resolution")
    live = LiveMap(OccupancyMap.from_grid(grid, resolution))
    kinds = data.draw(st.lists(st.sampled_from(range(len(ROBOTS))), max_size=2), label="kinds")
    held: list[LiveVersion] = []
    for step in range(data.draw(st.integers(1, 6), label="updates")):
        with live.acquire() as latest:
            for kind in kinds:  # a CPGM may first appear on any version
                if data.draw(st.booleans(), label=f"build {kind} at {step}"):
                    live.cpgm(latest, *ROBOTS[kind])
        hold = data.draw(st.booleans(), label=f"hold {step}")
        context = live.acquire() if hold else None
        if context is not None:
            held.append(context.__enter__())
            snapshot = held[-1].map.cells.copy()
        patches = data.draw(map_patches(live.latest.map.shape, resolution), label=f"patches {step}")
        live.update(patches)
        check_version(live)
        if context is not None:
            np.testing.assert_array_equal(held[-1].map.cells, snapshot)
            context.__exit__(None, None, None)
