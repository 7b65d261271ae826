"""The ``cpgm`` command: ``plan`` on map files, ``warmup``, and ``serve`` as a real process."""

from __future__ import annotations

import base64
import csv
import dataclasses
import json
import math
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
import zenoh
from cpgm_client import zenoh_config as client_config
from PIL import Image
from pydantic import TypeAdapter

import cpgm
from cpgm.rendering import ZONE_GREYS
from service import models
from service.cli import EXIT_CODES, Exit, main
from service.cli.failures import EXIT_OF_CODE
from service.errors import ERROR_TABLE
from tests.paths import MOVINGAI_MAP, MOVINGAI_SCEN, REPO
from tests.support.app import READY_TIMEOUT_S
from tests.support.bodies import long_plan, open_map, plan_body
from tests.support.checks import metric_value
from tests.support.live import LiveServer, clean_environment, command
from tests.support.mapfiles import floor_map, write_pgm, write_yaml
from tests.support.net import free_port, wait_until
from tests.support.zenoh import wait_for_queryable, zenoh_ask, zenoh_replies

README = (REPO / "README.md").read_text()


def scenarios(count: int) -> list[tuple[tuple[int, int], tuple[int, int], float]]:
    """``count`` scenarios spread over the file: (start, goal) as (row, col), optimal length."""
    lines = [line.split("\t") for line in MOVINGAI_SCEN.read_text().splitlines()[1:] if line]
    picked = lines[:: max(1, len(lines) // count)][:count]
    # Columns: bucket, map, width, height, start x, start y, goal x, goal y, optimal length.
    return [((int(f[5]), int(f[4])), (int(f[7]), int(f[6])), float(f[8])) for f in picked]


# ------------------------------------------------------------------ cpgm plan / render
CLI_TIMEOUT_S = 300


def cli(*args: str, cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    """``cpgm ARGS`` as a real process, run by this interpreter in ``cwd``."""
    return subprocess.run(
        [*command(*args)],
        cwd=cwd,
        env=clean_environment(**env),
        capture_output=True,
        text=True,
        timeout=CLI_TIMEOUT_S,
        check=False,
    )


def ok(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    return result.stdout


def room_map(directory: Path, name: str = "map") -> tuple[Path, np.ndarray]:
    """A 5 m x 3 m room at 0.05 m (100 x 60 cells, origin 0) with a border wall and an
    inner wall (column 50) open between map rows 40 and 49; the grid, row 0 at the bottom."""
    grid = np.zeros((60, 100), np.int8)
    grid[[0, -1], :] = 1
    grid[:, [0, -1]] = 1
    grid[:, 50] = 1
    grid[40:50, 50] = 0
    image = np.where(grid[::-1] == 1, 0, 254).astype(np.uint8)  # top pixel row = last map row
    write_pgm(directory / f"{name}.pgm", image.tolist())
    yaml_path = write_yaml(directory / f"{name}.yaml", f"{name}.pgm", resolution=0.05)
    return yaml_path, grid


def split_movingai(directory: Path) -> Path:
    """Two halves that no path joins: a full wall in column 2."""
    path = directory / "split.map"
    path.write_text("type octile\nheight 3\nwidth 5\nmap\n..@..\n..@..\n..@..\n")
    return path


def test_plan_on_a_movingai_map_finds_the_benchmarks_optimal_lengths(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # A point robot with mu1 = 1 (mu2 then 0) is plain shortest-path A*: the benchmark's optimum.
    for start, goal, optimal in scenarios(8):
        code = main(
            [
                "plan",
                str(MOVINGAI_MAP),
                "--start",
                *map(str, start),
                "--goal",
                *map(str, goal),
                "--radius",
                "0",
                "--mu1",
                "1",
                "--json",
            ]
        )
        out, err = capsys.readouterr()
        assert code == 0, err
        document = json.loads(out)
        cells = document["path"]["cells"]
        assert cells[0] == list(start)
        assert cells[-1] == list(goal)
        assert document["metrics"]["length_cells"] == pytest.approx(optimal, abs=1e-6)
        assert document["metrics"]["cost"] == pytest.approx(optimal, abs=1e-6)
        assert document["metrics"]["optimal"] is True
        # MovingAI: resolution 1 m, origin 0: a pose is the cell centre.
        first = document["path"]["poses"][0]
        assert (first["x"], first["y"]) == (start[1] + 0.5, start[0] + 0.5)


def test_json_is_the_apis_plan_response_and_the_cores_plan(tmp_path: Path) -> None:
    yaml_path, grid = room_map(tmp_path)
    out = ok(
        cli(
            "plan",
            yaml_path.name,
            "--start-xy",
            "0.325",
            "0.325",
            "--goal",
            "54",
            "94",
            "--radii",
            "0.1",
            "0.15",
            "--mode",
            "zoned",
            "--mu2",
            "0.6",
            "--heuristic",
            "octile",
            "--corner-cutting",
            "--via",
            "45",
            "30",
            "--goal-yaw",
            "1.5",
            "--format",
            "json",
            "--layers",
            "zone",
            cwd=tmp_path,
        )
    )
    document = json.loads(out)
    TypeAdapter(models.PlanResponse).validate_python(document)  # the API's answer, field for field

    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.05)
    cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot(0.1, 0.15), cpgm.CpgmParams(mode="zoned"))
    params = cpgm.PlannerParams(
        mu1=0.4, mu2=0.6, heuristic=cpgm.Heuristic.OCTILE, corner_cutting=True
    )
    expected = cpgm.plan(cpgm_map, (6, 6), (54, 94), params, via=[(45, 30)], goal_yaw=1.5)
    assert document["map_id"] == occupancy.map_id
    assert document["cpgm_id"] == cpgm_map.cpgm_id
    assert document["path"]["cells"] == expected.cells.tolist()
    assert document["path"]["cells"][0] == [6, 6]
    assert [45, 30] in document["path"]["cells"]
    assert document["path"]["poses"][-1]["yaw"] == pytest.approx(1.5)
    assert [c for c in document["path"]["cells"] if c[1] == 50]
    assert all(40 <= row < 50 for row, col in document["path"]["cells"] if col == 50)
    timings = {"build_ms", "search_ms"}
    got, want = document["metrics"], dataclasses.asdict(expected.metrics)
    plain = timings | {"legs", "zone_counts", "smoothed"}
    assert {k: v for k, v in got.items() if k not in plain} == {
        k: v for k, v in want.items() if k not in plain
    }
    assert got["zone_counts"] == want["zone_counts"]
    assert got["smoothed"] == want["smoothed"]
    assert [{k: v for k, v in leg.items() if k != "search_ms"} for leg in got["legs"]] == [
        {k: v for k, v in leg.items() if k != "search_ms"} for leg in want["legs"]
    ]
    assert got["build_ms"] > 0
    zone = document["layers"]["zone"]
    assert zone["dtype"] == "uint8"
    assert zone["shape"] == [60, 100]
    layer = np.frombuffer(base64.b64decode(zone["data"]), np.uint8).reshape(60, 100)
    np.testing.assert_array_equal(layer, cpgm_map.zone)


def test_csv_has_one_row_per_pose_and_output_writes_the_file(tmp_path: Path) -> None:
    # A MovingAI map at 0.5 m per cell with its origin moved: poses follow both.
    out = ok(
        cli(
            "plan",
            str(MOVINGAI_MAP),
            "--resolution",
            "0.5",
            "--origin",
            "10",
            "-2",
            "0",
            "--start",
            "0",
            "0",
            "--goal",
            "31",
            "31",
            "--radius",
            "0.25",
            "--format",
            "csv",
            "--output",
            "path.csv",
            cwd=tmp_path,
        )
    )
    assert out == ""
    rows = list(csv.DictReader((tmp_path / "path.csv").read_text().splitlines()))
    occupancy = cpgm.read_movingai(MOVINGAI_MAP, 0.5)
    occupancy = cpgm.OccupancyMap(occupancy.cells, 0.5, cpgm.Pose2D(10.0, -2.0, 0.0))
    expected = cpgm.plan(cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.25)), (0, 0), (31, 31))
    assert [int(row["index"]) for row in rows] == list(range(len(expected.cells)))
    assert [[int(row["row"]), int(row["col"])] for row in rows] == expected.cells.tolist()
    assert [[float(row[k]) for k in ("x", "y", "yaw")] for row in rows] == expected.poses.tolist()
    assert float(rows[0]["x"]) == 10.0 + 0.25
    assert float(rows[0]["y"]) == -2.0 + 0.25


def test_ros_format_is_a_nav_msgs_path(tmp_path: Path) -> None:
    yaml_path, grid = room_map(tmp_path)
    out = ok(
        cli(
            "plan",
            yaml_path.name,
            "--start",
            "4",
            "4",
            "--goal",
            "54",
            "94",
            "--radius",
            "0.15",
            "--format",
            "ros",
            "--frame-id",
            "odom",
            cwd=tmp_path,
        )
    )
    path = json.loads(out)
    assert path["header"]["frame_id"] == "odom"
    assert set(path["header"]["stamp"]) == {"sec", "nanosec"}
    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.05)
    expected = cpgm.plan(cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.15)), (4, 4), (54, 94))
    assert len(path["poses"]) == len(expected.poses)
    for stamped, (x, y, yaw) in zip(path["poses"], expected.poses.tolist(), strict=True):
        assert stamped["header"]["frame_id"] == "odom"
        position, orientation = stamped["pose"]["position"], stamped["pose"]["orientation"]
        assert (position["x"], position["y"], position["z"]) == (x, y, 0.0)
        assert (orientation["x"], orientation["y"]) == (0.0, 0.0)
        assert orientation["z"] == pytest.approx(math.sin(yaw / 2))
        assert orientation["w"] == pytest.approx(math.cos(yaw / 2))


def test_text_is_a_summary_then_the_path_wrapped(tmp_path: Path) -> None:
    yaml_path, grid = room_map(tmp_path)
    args = ("plan", yaml_path.name, "--start", "4", "4", "--goal", "54", "94", "--radius", "0.15")
    out = ok(cli(*args, cwd=tmp_path, COLUMNS="60"))
    lines = out.splitlines()
    heads = [line.split()[0] for line in lines[:6]]
    assert heads == ["map", "robot", "path", "safety", "smoothed", "timings"]
    assert "100 x 60 cells" in lines[0]
    assert "0.05 m" in lines[0]
    assert re.search(r"kernels_ms \d+\.\d  build_ms \d+\.\d  search_ms \d+\.\d", lines[5])
    assert lines[6].startswith("cells")
    assert "row 0 at the bottom" in lines[6]
    wrapped = lines[7:]
    assert len(wrapped) > 1
    assert all(len(line) <= 60 for line in wrapped)
    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.05)
    expected = cpgm.plan(cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.15)), (4, 4), (54, 94))
    assert " ".join(wrapped).split() == [f"{r},{c}" for r, c in expected.cells.tolist()]
    assert f"{expected.metrics.nodes} cells" in lines[2]

    quiet = ok(cli(*args, "--quiet", cwd=tmp_path)).splitlines()
    assert quiet == [line for line in quiet if not line.startswith(("cells", "  "))]
    assert [line.split()[0] for line in quiet] == heads


def test_png_of_the_plan_is_the_cores_picture(tmp_path: Path) -> None:
    yaml_path, grid = room_map(tmp_path)
    ok(
        cli(
            "plan",
            yaml_path.name,
            "--start",
            "4",
            "4",
            "--goal",
            "54",
            "94",
            "--radius",
            "0.15",
            "--png",
            "plan.png",
            "--layer",
            "probability",
            "--max-size-px",
            "300",
            "-q",
            cwd=tmp_path,
        )
    )
    with Image.open(tmp_path / "plan.png") as picture:
        assert picture.format == "PNG"
        drawn = np.asarray(picture.convert("RGB"))
    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.05)
    cpgm_map = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.15))
    expected = cpgm.plan(cpgm_map, (4, 4), (54, 94))
    scale = cpgm.fit_scale(cpgm_map.shape, 300)
    assert scale == 3.0
    want = np.asarray(cpgm.render_image(cpgm_map, expected, layer="probability", scale=scale))
    np.testing.assert_array_equal(drawn, want)


def test_render_draws_a_layer_and_answers_the_maps_body(tmp_path: Path) -> None:
    yaml_path, grid = room_map(tmp_path)
    out = ok(
        cli(
            "render",
            yaml_path.name,
            "--radius",
            "0.15",
            "--collision-state",
            "1",
            "--png",
            "cpgm.png",
            "--no-legend",
            "--format",
            "json",
            cwd=tmp_path,
        )
    )
    document = json.loads(out)
    TypeAdapter(models.MapsResponse).validate_python(document)
    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.05)
    cpgm_map = cpgm.build_cpgm(
        occupancy, cpgm.Robot.circle(0.15), cpgm.CpgmParams.collision_state(1)
    )
    assert document["cpgm_id"] == cpgm_map.cpgm_id
    assert document["zone_counts"] == cpgm_map.zone_counts()
    with Image.open(tmp_path / "cpgm.png") as picture:
        pixels = np.asarray(picture.convert("RGB"))
    # No legend, 10 px per cell, y up: cell [r, c] at pixel (59 - r) * 10 + 5, c * 10 + 5.
    assert pixels.shape == (600, 1000, 3)
    for row, col in ((10, 50), (44, 50), (44, 49), (30, 25), (1, 1), (3, 3)):
        grey = ZONE_GREYS[int(cpgm_map.zone[row, col])]
        assert (pixels[(59 - row) * 10 + 5, col * 10 + 5] == grey).all(), (row, col)
    assert (pixels[(59 - 10) * 10 + 5, 50 * 10 + 5] == 0).all()  # the inner wall is black


def test_render_of_the_occupancy_needs_no_robot_and_reads_the_yaml_overrides(
    tmp_path: Path,
) -> None:
    # The floor map: thresholds from its YAML; --negate and --unknown free override them.
    yaml_path, _ = floor_map(tmp_path)
    out = ok(
        cli(
            "render",
            yaml_path.name,
            "--layer",
            "occupancy",
            "--png",
            "map.png",
            "--negate",
            "--unknown",
            "free",
            "--format",
            "json",
            cwd=tmp_path,
        )
    )
    settings = cpgm.MapServerSettings(
        resolution=0.1, origin=(-1.0, -0.5, 0.0), negate=True, free_thresh=0.196
    )
    expected = cpgm.map_from_image(tmp_path / "floor.pgm", settings, unknown="free")
    document = json.loads(out)
    assert document["map_id"] == expected.map_id
    assert document["cell_counts"] == expected.counts()
    assert document["origin"] == {"x": -1.0, "y": -0.5, "yaw": 0.0}
    with Image.open(tmp_path / "map.png") as picture:
        assert picture.format == "PNG"


def serpentine_movingai(directory: Path, size: int = 1000) -> Path:
    """One corridor that winds through every row: a search to its end expands ~all cells."""
    rows = []
    for row in range(size + 1):
        if row % 2 == 0:
            rows.append("." * size)
        else:  # a wall, open at the right end and the left end by turns
            gap = size - 1 if (row // 2) % 2 == 0 else 0
            rows.append("".join("." if col == gap else "@" for col in range(size)))
    path = directory / "serpentine.map"
    path.write_text(f"type octile\nheight {size + 1}\nwidth {size}\nmap\n" + "\n".join(rows))
    return path


def error_cases(directory: Path) -> list[tuple[list[str], int, str]]:
    """(arguments, exit status, a piece of the message) of one failure per class."""
    yaml_path, _ = room_map(directory)
    room = yaml_path.name
    bad_image = write_yaml(directory / "bad.yaml", "bad.pgm", resolution=0.05)
    (directory / "bad.pgm").write_text("not an image")
    lost = write_yaml(directory / "lost.yaml", "gone.pgm", resolution=0.05)
    (directory / "broken.map").write_text("type octile\nheight 2\nwidth 3\nmap\n...\n")
    write_yaml(directory / "flat.yaml", "map.pgm", resolution=-0.05)
    write_yaml(directory / "thresholds.yaml", "map.pgm", resolution=0.05, free_thresh=0.9)
    split = split_movingai(directory).name
    winding = serpentine_movingai(directory).name
    go = ["--start", "4", "4", "--goal", "54", "94"]
    return [
        (["plan", room, *go], 2, "one of the arguments --radius --radii --footprint"),
        (["plan", room, *go, "--radius", "0.1", "--resolution", "1"], 2, "--resolution is for"),
        (["plan", str(MOVINGAI_MAP), *go, "--radius", "0", "--negate"], 2, "map_server setting"),
        (["plan", room, *go, "--radius", "0.1", "--colour", "red"], 2, "unrecognized arguments"),
        (
            ["plan", "map.pgm", *go, "--radius", "0.1"],
            3,
            "map.pgm is an image: pass the map's YAML",
        ),
        (["plan", "nope.yaml", *go, "--radius", "0.1"], 3, "cannot read nope.yaml"),
        (["plan", lost.name, *go, "--radius", "0.1"], 3, "names the image gone.pgm"),
        (["plan", bad_image.name, *go, "--radius", "0.1"], 3, "not an image"),
        (["plan", "broken.map", *go, "--radius", "0.1"], 3, "does not match its height"),
        (["plan", "flat.yaml", *go, "--radius", "0.1"], 3, "flat.yaml: resolution: Input should"),
        (
            ["plan", "thresholds.yaml", *go, "--radius", "0.1"],
            3,
            "thresholds.yaml: map thresholds must satisfy 0 <= free_thresh <= occupied_thresh",
        ),
        (["plan", room, *go, "--radii", "0.3", "0.1"], 4, "VALIDATION_ERROR: robot radii"),
        (
            ["plan", room, *go, "--radius", "0.1", "--mu1", "0.5", "--mu2", "0.7"],
            4,
            "mu1 + mu2 must equal 1",
        ),
        (["plan", room, *go, "--radius", "-1"], 4, "--radius: Input should be greater"),
        (["plan", room, *go, "--footprint", "1,1", "2,2", "3,1"], 4, "must contain the robot"),
        (["render", room, "--radius", "0.1", "--decay", "0", "--png", "x.png"], 4, "--decay"),
        (
            ["plan", room, "--start", "4", "4", "--goal-xy", "9", "1", "--radius", "0.1"],
            5,
            "GOAL_OUT_OF_BOUNDS: goal point (9.0, 1.0) is outside the map, which spans x 0..5 m",
        ),
        (
            ["plan", room, "--start", "4", "4", "--goal", "30", "50", "--radius", "0.1"],
            5,
            "GOAL_BLOCKED: goal cell [30, 50] is in zone obstacle; the nearest passable cell",
        ),
        (
            ["plan", room, "--start", "1", "1", "--goal", "30", "30", "--radius", "0.1"],
            5,
            "START_BLOCKED: start cell [1, 1] is in zone fatal",
        ),
        (
            ["plan", split, "--start", "0", "0", "--goal", "0", "4", "--radius", "0"],
            6,
            "NO_PATH: no passable path from [0, 0] to [0, 4]: they lie in separate regions",
        ),
        (
            ["plan", room, "--start", "30", "25", "--goal", "30", "75", "--radius", "0.3"],
            6,
            "NO_PATH: no passable path from [30, 25] to [30, 75]: the robot is too wide",
        ),
        (
            ["plan", room, *go, "--radius", "0.1", "--max-expansions", "5"],
            7,
            "EXPANSION_LIMIT: search stopped after 5 expansions",
        ),
        (
            ["plan", room, *go, "--radius", "0.1", "-o", "no/such/dir/out.txt"],
            8,
            "cannot write the output no/such/dir/out.txt",
        ),
        (
            ["render", room, "--radius", "0.1", "--png", "no/such/dir/x.png"],
            8,
            "cannot write the picture",
        ),
        (
            [
                "plan",
                winding,
                "--start",
                "0",
                "0",
                "--goal",
                "1000",
                "0",
                "--radius",
                "0",
                "--timeout-ms",
                "1",
            ],
            7,
            "TIMEOUT: search stopped after 1.0 ms",
        ),
        (["maps", "--url", f"http://127.0.0.1:{free_port()}"], 9, "cannot reach the service"),
    ]


@pytest.fixture(scope="module")
def error_files(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, list[tuple[list[str], int, str]]]:
    directory = tmp_path_factory.mktemp("cli-errors")
    return directory, error_cases(directory)


@pytest.mark.parametrize("index", range(26))
def test_each_error_class_has_its_exit_status_and_one_line(
    error_files: tuple[Path, list[tuple[list[str], int, str]]], index: int
) -> None:
    directory, cases = error_files
    assert len(cases) == 26
    args, status, message = cases[index]
    result = cli(*args, cwd=directory)
    assert result.returncode == status, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == ""
    assert len(result.stderr.splitlines()) == 1, result.stderr
    assert result.stderr.startswith(f"cpgm {args[0]}: ")
    assert message in result.stderr, result.stderr


def test_maps_lists_what_a_running_service_cached(live_server: LiveServer, tmp_path: Path) -> None:
    built = httpx.post(
        f"{live_server.url}/maps",
        json={
            "map": {"grid": [[0, 0, 0, 0], [0, 1, 1, 0]], "resolution": 0.25},
            "robot": {"inscribed_radius": 0.1, "circumscribed_radius": 0.2},
        },
        timeout=30,
    ).json()
    map_id, cpgm_id = built["map_id"], built["cpgm_id"]
    url = ("--url", live_server.url)

    listed = json.loads(ok(cli("maps", *url, "--format", "json", cwd=tmp_path)))
    assert listed == httpx.get(f"{live_server.url}/maps", timeout=10).json()
    assert map_id in [entry["map_id"] for entry in listed["maps"]]
    text = ok(cli("maps", *url, cwd=tmp_path))
    assert f"{map_id}  4 x 2 at 0.25 m, 1 CPGMs" in text
    assert f"cpgm {cpgm_id[:12]}  Ri 0.1 m, Rw 0.2 m, exponential" in text

    info = json.loads(ok(cli("maps", map_id, *url, "--format", "json", cwd=tmp_path)))
    assert info == httpx.get(f"{live_server.url}/maps/{map_id}", timeout=10).json()
    text = ok(cli("maps", map_id, *url, cwd=tmp_path))
    assert "cells     free 6, occupied 2, unknown 0" in text
    assert f"cpgm      {cpgm_id}" in text

    missing = cli("maps", "f" * 64, *url, cwd=tmp_path)
    assert missing.returncode == Exit.SERVICE
    assert "MAP_NOT_FOUND" in missing.stderr
    assert "Traceback" not in missing.stderr


def test_every_exit_status_is_tested_and_documented(
    error_files: tuple[Path, list[tuple[list[str], int, str]]],
    capsys: pytest.CaptureFixture[str],
) -> None:
    tested = {status for _, status, _ in error_files[1]}
    assert tested == {int(code) for code in Exit} - {Exit.OK, Exit.INTERNAL, Exit.INTERRUPTED}
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    help_text = capsys.readouterr().out
    section = README.split("## Command line", 1)[1].split("\n## ", 1)[0]
    documented = dict(re.findall(r"^\| (\d+) \| (.+) \|$", section, re.M))
    assert documented == {str(int(code)): when for code, when in EXIT_CODES}
    assert {int(code) for code, _ in EXIT_CODES} == {int(code) for code in Exit}
    for code, when in EXIT_CODES:
        assert f"{int(code):>3}  {when}" in help_text
    assert "Row 0 is the map's bottom row" in help_text


def test_the_readme_command_line_examples_run(tmp_path: Path) -> None:
    section = README.split("## Command line", 1)[1].split("\n## ", 1)[0]
    examples = [
        line.split()[1:]
        for block in re.findall(r"```bash\n(.*?)```", section, re.S)
        for line in block.splitlines()
        if line.startswith("cpgm ")
    ]
    assert len(examples) >= 4
    room_map(tmp_path)  # the examples' map.yaml
    (tmp_path / "tests").symlink_to(REPO / "tests")
    for args in examples:
        ok(cli(*args, cwd=tmp_path))
    for written in ("plan.json", "path.png", "cpgm.png"):
        assert (tmp_path / written).stat().st_size > 0


def test_plan_on_a_ros_yaml_and_pgm_through_the_console_script(tmp_path: Path) -> None:
    yaml_path, grid = floor_map(tmp_path)
    # World points: x = -1.0 + (col + 0.5) * 0.1, y = -0.5 + (row + 0.5) * 0.1.
    start_xy, goal_xy = (-0.85, -0.35), (-0.05, 0.05)  # cells [1, 1] and [5, 9]
    script = Path(sys.executable).parent / "cpgm"
    argv = [str(script)] if script.exists() else list(command())
    result = subprocess.run(
        [
            *argv,
            "plan",
            str(yaml_path),
            "--start-xy",
            *map(str, start_xy),
            "--goal-xy",
            *map(str, goal_xy),
            "--radius",
            "0.0",
            "--json",
        ],
        cwd=tmp_path,
        env=clean_environment(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)

    occupancy = cpgm.OccupancyMap.from_grid(grid, 0.1, (-1.0, -0.5, 0.0))
    expected = cpgm.plan(cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.0)), (1, 1), (5, 9))
    assert document["map_id"] == occupancy.map_id
    assert document["path"]["cells"] == expected.cells.tolist()
    assert document["path"]["cells"][0] == [1, 1]
    assert document["path"]["cells"][-1] == [5, 9]
    # The unknown patch (map rows 4-5, columns 7-8) counts as an obstacle: never entered.
    assert not [c for c in document["path"]["cells"] if c[0] >= 4 and 7 <= c[1] <= 8]
    # The wall (map column 4) is crossed only at the gap: image row 4 from the top = map row 1.
    assert [cell for cell in document["path"]["cells"] if cell[1] == 4] == [[1, 4]]
    for pose, (row, col) in zip(document["path"]["poses"], document["path"]["cells"], strict=True):
        assert pose["x"] == pytest.approx(-1.0 + (col + 0.5) * 0.1)
        assert pose["y"] == pytest.approx(-0.5 + (row + 0.5) * 0.1)


def test_warmup_command() -> None:
    result = subprocess.run(
        [*command("warmup")],
        cwd=REPO,
        env=clean_environment(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert "kernels ready" in result.stdout


# ------------------------------------------------------------------ cpgm serve
def test_sigterm_stops_the_server_promptly_with_its_zenoh_session_closed(tmp_path: Path) -> None:
    server = LiveServer(tmp_path)
    try:
        server.wait_ready()
        with zenoh.open(client_config(server.endpoint)) as session:
            wait_for_queryable(session, "cpgm/plan")
            assert zenoh_ask(session, "cpgm/plan", json.dumps(plan_body()).encode()).ok
            code = server.stop(timeout_s=10)
            assert code == 0, server.log_text()
            # The process is gone and its session with it: a query now finds nobody.
            assert zenoh_replies(session, "cpgm/plan", b"{}", timeout_s=2) == []
    finally:
        if server.process.poll() is None:
            server.process.kill()
    messages = [record.get("msg") for record in server.log_records()]
    assert "Application shutdown complete." in messages
    # Both ports are free again.
    with zenoh.open(client_config(mode="peer", listen=server.endpoint)):
        pass


def test_readyz_is_503_until_a_cold_start_has_compiled_the_kernels(tmp_path: Path) -> None:
    # An empty numba cache: the kernels compile for seconds after HTTP is up.
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    server = LiveServer(tmp_path, env={"NUMBA_CACHE_DIR": str(cache)})
    try:
        server.wait_listening()
        starting = server.get("/readyz")
        assert starting.status_code == 503
        assert starting.json()["status"] == "starting"
        assert starting.json()["kernels"] is False
        # Compiling every kernel from nothing takes about a minute on 2 idle cores.
        server.wait_ready(timeout_s=4 * READY_TIMEOUT_S)
        assert server.get("/readyz").json() == {
            "status": "ready",
            "kernels": True,
            "zenoh": True,
            "ros2": None,
            "named_maps": {"durable": False, "data_dir": None, "names": 0, "unrecovered": []},
            "store": None,
            "stuck_worker": False,
        }
        assert any(cache.rglob("*.nbi")), "the kernels were not compiled into the empty cache"
    finally:
        # SIGINT (Ctrl-C) stops it as cleanly as SIGTERM.
        code = server.stop(timeout_s=10, sig=signal.SIGINT)
    assert code == 0, server.log_text()


def test_sigterm_during_a_long_search_stops_at_once(tmp_path: Path) -> None:
    # A plan long by construction (65 legs of ~4 M expansions) on a map built
    # beforehand, so that the worker is searching once it has the plan; its timeout
    # is a minute a leg. SIGTERM cancels it.
    server = LiveServer(tmp_path)
    size = 2000
    robot = {"radius": 0.0}
    answers: list[int] = []
    try:
        server.wait_ready()
        upload = httpx.post(
            f"{server.url}/maps", json={"map": open_map(size), "robot": robot}, timeout=60
        )
        assert upload.status_code == 200, upload.text
        body = {"map_id": upload.json()["map_id"], "robot": robot, **long_plan(size)}
        asking = threading.Thread(
            target=lambda: answers.append(
                httpx.post(f"{server.url}/plan", json=body, timeout=60).status_code
            )
        )
        asking.start()
        wait_until(
            lambda: metric_value(server.get("/metrics").text, "cpgm_pool_admitted") >= 1,
            30,
            "the plan to start",
        )
        stopped = time.monotonic()
        code = server.stop(timeout_s=10)
        took = time.monotonic() - stopped
        asking.join(30)
    finally:
        if server.process.poll() is None:
            server.process.kill()
    assert code == 0, server.log_text()
    assert took < 8, f"SIGTERM took {took:.1f} s with a search running"
    # The cancelled request is answered (OVERLOADED, retry elsewhere) or cut off.
    assert answers in ([503], []), (answers, server.log_text()[-3000:])


def test_a_taken_zenoh_port_fails_the_start_at_once(
    live_server: LiveServer, tmp_path: Path
) -> None:
    clash = LiveServer(tmp_path, env={"CPGM_ZENOH_LISTEN": json.dumps([live_server.endpoint])})
    try:
        code = clash.process.wait(60)
    finally:
        if clash.process.poll() is None:
            clash.process.kill()
            clash.process.wait(10)
    assert code != 0
    live_server.assert_running()  # the first server is not disturbed
    assert live_server.get("/readyz").status_code == 200


def test_the_console_script_is_installed() -> None:
    assert shutil.which("cpgm", path=str(Path(sys.executable).parent)) is not None


def test_an_errors_exit_status_is_its_codes() -> None:
    codes = {code for code, _ in ERROR_TABLE.values()}
    assert set(EXIT_OF_CODE) <= codes
    # Every way a plan itself fails has its own status (a cancel is the service's shutdown).
    for kind, (code, _) in ERROR_TABLE.items():
        if issubclass(kind, cpgm.PlanningError | cpgm.InvalidInput) and kind is not cpgm.Cancelled:
            assert EXIT_OF_CODE[code] not in (Exit.OK, Exit.INTERNAL), code
    # Each code the table of exit statuses names is answered with that status.
    for status, when in EXIT_CODES:
        for code in set(re.findall(r"\b[A-Z][A-Z_]+\b", when)) & codes:
            assert EXIT_OF_CODE[code] == status, (code, status)


def test_plan_takes_obstacles_for_that_plan_and_maps_reads_a_named_map(
    live_server: LiveServer, tmp_path: Path
) -> None:
    yaml_path, grid = room_map(tmp_path)
    common = (
        "plan",
        yaml_path.name,
        "--start",
        "6",
        "6",
        "--goal",
        "6",
        "94",
        "--radius",
        "0.1",
        "--format",
        "json",
    )
    plain = json.loads(ok(cli(*common, cwd=tmp_path)))
    row, col = plain["path"]["cells"][len(plain["path"]["cells"]) // 4]  # a robot stands there
    x, y = (col + 0.5) * 0.05, (row + 0.5) * 0.05
    blocked = json.loads(ok(cli(*common, "--obstacle", str(x), str(y), "0.1", cwd=tmp_path)))
    cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(grid, 0.05), cpgm.Robot.circle(0.1))
    around = cpgm.with_obstacles(cpgm_map, [cpgm.CirclePatch(x, y, 0.1)])
    assert blocked["path"]["cells"] == cpgm.plan(around, (6, 6), (6, 94)).cells.tolist()
    assert blocked["path"]["cells"] != plain["path"]["cells"]
    assert blocked["map_id"] == plain["map_id"]  # the map's own id: obstacles are this plan's

    kept = httpx.post(
        f"{live_server.url}/maps",
        json={
            "map": {"grid": [[0, 0, 0], [0, 1, 0]], "resolution": 0.5},
            "name": "cli-floor",
            "robot": {"radius": 0.1},
        },
        timeout=30,
    ).json()
    text = ok(cli("maps", "cli-floor", "--url", live_server.url, cwd=tmp_path))
    assert text.startswith("name      cli-floor, version 1\n")
    assert f"map       {kept['map_id']}" in text
