"""docs/paper.md is exactly what paper.report renders from the committed tables."""

from __future__ import annotations

import json
import re

from paper.report import render_markdown
from tests.paths import REPO

DOC = REPO / "docs" / "paper.md"
TABLES = REPO / "docs" / "paper" / "tables.json"
LARGEST_FIGURE_BYTES = 64 * 1024


def test_the_page_is_rendered_from_the_committed_tables() -> None:
    assert render_markdown(json.loads(TABLES.read_text())) == DOC.read_text(), (
        "docs/paper.md differs from what docs/paper/tables.json renders: run `make paper`"
    )


def test_every_figure_the_page_shows_is_committed_and_small() -> None:
    names = re.findall(r"!\[[^\]]*\]\((paper/[^)]+\.png)\)", DOC.read_text())
    assert len(names) >= 20
    # and no picture is committed that the page does not show
    committed = {f"paper/{f.name}" for f in (REPO / "docs" / "paper").glob("*.png")}
    assert committed == set(names)
    for name in names:
        figure = REPO / "docs" / name
        assert figure.is_file(), name
        assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert figure.stat().st_size <= LARGEST_FIGURE_BYTES, name


def test_no_number_of_the_paper_is_left_out() -> None:
    page = DOC.read_text()
    assert "n/a" not in page
    assert "could not be read" not in page


def test_a_table_of_the_rendering_changes_with_its_data() -> None:
    tables = json.loads(TABLES.read_text())
    block = tables["settings"][0]["blocks"][0]
    row = next(r for r in block["rows"] if r["planner"] == "traditional")
    before = render_markdown(tables)
    row["turns"] = 123.4
    assert "| 123.4 |" in render_markdown(tables)
    assert "| 123.4 |" not in before


def test_a_sentence_follows_the_data() -> None:
    """A verdict's wording is computed, not written in: give Table 1's rows the paper's
    directions and the page stops calling ours opposite to them."""
    tables = json.loads(TABLES.read_text())

    def table1(lengths: tuple[float, float, float], danger: tuple[float, float, float]) -> str:
        for setting in tables["settings"]:
            for block in setting["blocks"]:
                for row in block["rows"]:
                    if row["planner"] in ("mu-0.2", "method", "mu-0.4"):
                        i = ("mu-0.2", "method", "mu-0.4").index(row["planner"])
                        row["length_cm"], row["dangerous_pct"] = lengths[i], danger[i]
        page = render_markdown(tables)
        return next(line for line in page.splitlines() if "a larger mu1 (smaller mu2)" in line)

    assert "**Opposite for length and danger.**" in table1((33.0, 32.5, 32.0), (25.0, 28.0, 30.0))
    assert "**Opposite for length.**" in table1((33.0, 32.5, 32.0), (30.0, 28.0, 25.0))
    row = table1((31.0, 32.0, 33.0), (30.0, 28.0, 25.0))
    assert "**Opposite for" not in row
    assert "**Reproduced.**" in row
