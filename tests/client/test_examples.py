"""The examples, run as a robot or a fleet manager would, on a real server.

``http_client.py`` uses the standard library only; ``zenoh_client.py`` and
``fleet_client.py`` use the client library.
"""

from __future__ import annotations

import ast
import contextlib
import io
import json
import re
import subprocess
import sys

import pytest

import cpgm
from tests.client.conftest import Service
from tests.paths import REPO
from tests.support.live import clean_environment
from tests.support.net import free_port

# The problem the examples send: their 6x8 grid at 0.1 m and a 0.1 m robot.
EXAMPLE_GRID = [
    [0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 1, 1, 1, 1, 0, 0],
    [0, 0, 0, 0, 0, 1, 0, 0],
    [0, 0, 0, 0, 0, 1, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0],
]
OCCUPANCY = cpgm.OccupancyMap.from_grid(EXAMPLE_GRID, 0.1)
COSTMAP = cpgm.build_cpgm(OCCUPANCY, cpgm.Robot.circle(0.1))


def expected_cells(
    start: tuple[int, int], goal: tuple[int, int], via: list[tuple[int, int]] | None = None
) -> list[list[int]]:
    cells: list[list[int]] = cpgm.plan(COSTMAP, start, goal, via=via or []).cells.tolist()
    return cells


def run_example(name: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(REPO / "examples" / name), *args],
        cwd=REPO,
        env=clean_environment(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def value(lines: list[str], label: str) -> str:
    return next(line for line in lines if line.startswith(label)).removeprefix(label)


@pytest.mark.parametrize(
    ("example", "where"), [("http_client.py", "--url"), ("zenoh_client.py", "--connect")]
)
def test_a_robot_plans_then_plans_again_by_map_id(
    server: Service, example: str, where: str
) -> None:
    address = server.url if where == "--url" else server.endpoint
    result = run_example(example, where, address, "--api-key", str(server.api_key))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    # The world point (0.35, 0.45) is cell [4, 3].
    assert ast.literal_eval(value(lines, "path: ")) == expected_cells((0, 0), (4, 3))
    assert json.loads(value(lines, "metrics: "))["nodes"] == len(expected_cells((0, 0), (4, 3)))
    cache = ast.literal_eval(value(lines, "by map_id, cache: "))
    assert cache == {"map": "hit", "cpgm": "hit"}


def test_a_fleet_manager_plans_its_robots_in_one_batch(server: Service) -> None:
    dead = f"http://127.0.0.1:{free_port()}"
    args = ("--url", dead, "--url", server.url, "--api-key", str(server.api_key))
    result = run_example("fleet_client.py", *args)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert value(lines, "map_id: ") == OCCUPANCY.map_id
    assert ast.literal_eval(value(lines, "zones: ")) == COSTMAP.zone_counts()
    assert ast.literal_eval(value(lines, "stations: ")) == [[4, 3], [0, 7]]
    assert ast.literal_eval(value(lines, "amr-1 path: ")) == expected_cells((0, 0), (4, 3))
    amr_2 = ast.literal_eval(value(lines, "amr-2 path: "))
    assert amr_2 == expected_cells((5, 0), (0, 7), via=[(5, 7)])
    assert value(lines, "amr-3 failed: ") == "GOAL_BLOCKED"
    # The legs to a station follow its field (the same cells a search finds here); the
    # leg to amr-2's via point is searched.
    assert ast.literal_eval(value(lines, "amr-1 legs along a goal field: ")) == [True]
    assert ast.literal_eval(value(lines, "amr-2 legs along a goal field: ")) == [False, True]


def test_the_examples_fail_loudly_without_a_service_or_its_key(server: Service) -> None:
    nobody = free_port()
    for example, args in [
        ("http_client.py", ("--url", f"http://127.0.0.1:{nobody}")),
        ("zenoh_client.py", ("--connect", f"tcp/127.0.0.1:{nobody}")),
        ("fleet_client.py", ("--url", f"http://127.0.0.1:{nobody}")),
        ("zenoh_client.py", ("--connect", server.endpoint)),  # no API key
        ("fleet_client.py", ("--url", server.url)),
    ]:
        result = run_example(example, *args)
        assert result.returncode != 0, (example, args, result.stdout)
        assert result.stderr, (example, args)


def python_blocks(markdown: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", markdown, re.S)


def test_the_readmes_client_example_plans(tight_server: Service) -> None:
    section = (REPO / "README.md").read_text().split("## Python client", 1)[1].split("\n## ")[0]
    (snippet,) = python_blocks(section)
    assert "http://127.0.0.1:8000" in snippet
    output = io.StringIO()
    with contextlib.redirect_stdout(output):
        exec(snippet.replace("http://127.0.0.1:8000", tight_server.url), {})
    printed = output.getvalue()  # the cells, then the length
    cells = ast.literal_eval(printed[: printed.rindex("]") + 1])
    assert cells[-1] == [2, 3]  # x = 0.175 m, y = 0.125 m at 0.05 m per cell


def test_the_clients_readme_example_is_valid_python() -> None:
    for snippet in python_blocks((REPO / "client" / "README.md").read_text()):
        compile(snippet, "client/README.md", "exec")
