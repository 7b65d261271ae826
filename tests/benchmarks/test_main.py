"""``python -m benchmarks``: the command line, and a quick run of its cheapest section."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.__main__ import main
from benchmarks.targets import section_targets
from tests.paths import REPO


def test_an_unknown_section_is_refused_before_anything_runs(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["--only", "build,profile", "--output", "-"])
    assert exited.value.code == 2
    assert "unknown sections: profile" in capsys.readouterr().err


def test_a_quick_build_run_writes_a_report_with_every_build_target(tmp_path: Path) -> None:
    # A child process, as make bench runs it; the quick build section takes seconds.
    report = tmp_path / "benchmarks.md"
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--quick", "--only", "build", "--output", report],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    markdown = report.read_text()
    assert "quick smoke run: not fit for claims" in markdown
    assert "## CPGM build" in markdown
    for target_id in section_targets("build"):
        assert f"| `{target_id}` |" in markdown
        assert target_id in done.stdout
    assert "## Past decisions" in markdown


def test_a_quick_run_of_the_round_two_sections_reports_every_target(tmp_path: Path) -> None:
    # Heuristics, landmarks, anchors, batches, smoothing, turns, threads: every figure of the
    # second round is computed here on small maps, so the benchmark code cannot rot.
    report = tmp_path / "benchmarks.md"
    sections = ("heuristics", "navigation", "threads")
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--quick", "--only", ",".join(sections),
         "--output", report],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    markdown = report.read_text()
    for key in sections:
        for target_id in section_targets(key):
            assert f"| `{target_id}` |" in markdown
            assert target_id in done.stdout
    # Same optimal cost wherever two heuristics are compared, and the anchors ran where
    # the bench extra is installed (make test installs the test extra only).
    assert "| no (" not in markdown
    for anchor, module in (("pyastar2d", "pyastar2d"), ("MCP_Geometric", "skimage")):
        if importlib.util.find_spec(module) is not None:
            assert f"{anchor}: measured" in markdown


def test_a_quick_run_of_the_live_section_reports_every_target(tmp_path: Path) -> None:
    # Updates on two map sizes, obstacles for one plan, validation: the code that measures
    # issue 19's figures runs here on small maps, and the updated layers must stay identical.
    report = tmp_path / "benchmarks.md"
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--quick", "--only", "live", "--output", report],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    markdown = report.read_text()
    assert "## Live maps" in markdown
    for target_id in section_targets("live"):
        assert f"| `{target_id}` |" in markdown
    identical = next(line for line in markdown.splitlines() if "| `live.identical` |" in line)
    assert identical.endswith("| identical | met |")


def test_a_quick_run_of_the_round_three_section_reports_every_target(tmp_path: Path) -> None:
    # Round 1's kernel beside today's, pyastar2d in its own process (where installed), no
    # workspace, short plans on 1 and 2 threads, goal fields: all on small maps here.
    report = tmp_path / "benchmarks.md"
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--quick", "--only", "speed", "--output", report],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    markdown = report.read_text()
    for target_id in section_targets("speed"):
        assert f"| `{target_id}` |" in markdown
        assert target_id in done.stdout
    # Same expansions and costs as round 1's kernel, and a field's plans cost the same.
    assert "| NO |" not in markdown
    assert "DIFFER" not in markdown
