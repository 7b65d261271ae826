"""The paper's numbers on docs/paper.md are the paper's: checked against its figures file.

``docs/paper/paper-figures.md`` is the committed copy of the team's file of the
paper's published figures (copied from its text). This test parses it on its own
(not with anything from ``paper/``) and checks, number by number, that
``paper.published``, the ``published`` section of ``docs/paper/tables.json`` and
every side-by-side table of ``docs/paper.md`` hold the same values; and that the
"ours" cells beside them are the committed tables'.
"""

from __future__ import annotations

import copy
import json
import os
import re
from dataclasses import asdict
from pathlib import Path
from typing import Any

import pytest

from paper import published
from paper.report import render_markdown
from tests.paths import REPO

DOC = REPO / "docs" / "paper.md"
TABLES = REPO / "docs" / "paper" / "tables.json"
FIGURES = REPO / "docs" / "paper" / "paper-figures.md"
COLUMNS = {
    "path length (cm)": "length_cm",
    "time (s)": "search_time_s",
    "dangerous nodes (%)": "dangerous_pct",
    "turns": "turns",
}
PAGE_COLUMNS = {
    "length, paper [cm]": "length_cm",
    "dangerous, paper [%]": "dangerous_pct",
    "turns, paper": "turns",
    "time, paper [s] (vs trad. A*)": "search_time_s",
}
OURS_COLUMNS = {
    "length, ours [cm]": ("length_cm", 2),
    "dangerous, ours [%]": ("dangerous_pct", 1),
    "turns, ours": ("turns", 1),
    "expanded, ours (vs trad. A*)": ("expanded", 1),
}

Table = tuple[list[str], list[list[str]]]


# ------------------------------------------------------------------ parsing
def tables_of(text: str) -> list[tuple[str, Table]]:
    """Every markdown table of ``text`` with the last heading or bold line above it."""
    found: list[tuple[str, Table]] = []
    title = ""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#") or (line.startswith("**") and not line.startswith("| ")):
            title = line.strip("#* ").strip()
        if line.startswith("|") and i + 1 < len(lines) and re.match(r"^\|(-+\|)+$", lines[i + 1]):
            header = [c.strip() for c in line.strip("|").split("|")]
            rows = []
            i += 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            found.append((title, (header, rows)))
            continue
        i += 1
    return found


def leading_number(cell: str) -> float:
    match = re.match(r"^[+-]?\d+(?:\.\d+)?", cell)
    assert match, f"no number at the start of {cell!r}"
    return float(match.group(0))


def figures_file() -> dict[str, Any]:
    """The figures file's rows: tables by name, the abstract's claims."""
    out: dict[str, Any] = {"table1": [], "table2": [], "table3": [], "abstract": []}
    for title, (header, rows) in tables_of(FIGURES.read_text()):
        name = title.split(":")[0].strip().lower().replace(" ", "")
        if name.startswith("abstract"):
            for claim, value in rows:
                match = re.match(r"([\d.]+) % \(([\d.]+) -> ([\d.]+)", value)
                assert match, value
                out["abstract"].append(
                    {
                        "claim": claim,
                        "percent": float(match.group(1)),
                        "before": float(match.group(2)),
                        "after": float(match.group(3)),
                    }
                )
            continue
        if name not in ("table1", "table2", "table3"):
            continue
        for row in rows:
            cells = dict(zip(header, row, strict=True))
            entry: dict[str, Any] = {"label": cells["algorithm"]}
            entry["ratio_percent"] = int(cells["p"].rstrip(" %")) if "p" in cells else 20
            for column, field in COLUMNS.items():
                entry[field] = float(cells[column])
            out[name].append(entry)
    return out


def paper_rows() -> dict[str, list[dict[str, Any]]]:
    rows = figures_file()
    assert [len(rows[t]) for t in ("table1", "table2", "table3", "abstract")] == [4, 4, 16, 4]
    return rows


# -------------------------------------------------------------------- tests
def test_the_figures_file_is_the_shared_one() -> None:
    """The committed copy is the team's file, where that file can be found."""
    candidates = [
        Path(os.environ["PAPER_FIGURES"]) if "PAPER_FIGURES" in os.environ else None,
        REPO.parent / "shared" / "paper-figures.md",
        REPO.parent.parent / "shared" / "paper-figures.md",
    ]
    shared = next((c for c in candidates if c is not None and c.is_file()), None)
    if shared is None:
        pytest.skip("the shared paper-figures.md is not beside this checkout")
    assert FIGURES.read_bytes() == shared.read_bytes(), (
        f"docs/paper/paper-figures.md differs from {shared}: copy it and run `make paper`"
    )


def test_the_published_module_holds_the_figures_files_numbers() -> None:
    rows = paper_rows()
    for name, ours in (
        ("table1", published.TABLE1),
        ("table2", published.TABLE2),
        ("table3", published.TABLE3),
    ):
        mine = [
            {k: v for k, v in asdict(r).items() if k != "key"} for r in ours
        ]  # the key is ours, not the paper's
        assert mine == rows[name], name
    for claim, theirs in zip(published.ABSTRACT, rows["abstract"], strict=True):
        assert claim.claim in theirs["claim"]
        assert (claim.percent, claim.before, claim.after) == (
            theirs["percent"],
            theirs["before"],
            theirs["after"],
        )


def test_the_tables_carry_the_published_numbers() -> None:
    committed = json.loads(TABLES.read_text())
    assert committed["published"] == json.loads(json.dumps(published.as_dict()))
    rows = paper_rows()
    for name in ("table1", "table2", "table3"):
        stored = [{k: v for k, v in r.items() if k != "key"} for r in committed["published"][name]]
        assert stored == rows[name], name


def page_problems(page: str, tables: dict[str, Any]) -> list[str]:
    """Every paper cell of the page's side-by-side tables that is not the figures file's,
    and every "ours" cell that is not the tables'; also a paper row left off a table."""
    rows = paper_rows()
    problems = []
    seen: dict[str, int] = {}
    for title, (header, body) in tables_of(page):
        if not header[0].startswith("Table ") or not header[0].endswith(" row"):
            continue
        name = "table" + header[0].split()[1]
        seen[name] = seen.get(name, 0) + 1
        cutting = "with corner cutting" in title
        setting = next(s for s in tables["settings"] if s["corner_cutting"] == cutting)
        labels = {p["label"]: p["key"] for p in tables["planners"]}
        keys = set()
        for row in body:
            cells = dict(zip(header, row, strict=True))
            ratio = int(cells["p"].rstrip(" %"))
            theirs = [r for r in rows[name] if (r["label"], r["ratio_percent"]) == (row[0], ratio)]
            if len(theirs) != 1:
                problems.append(f"{name}: {row[0]!r} at {ratio} % is no row of the paper's")
                continue
            keys.add((row[0], ratio))
            for column, field in PAGE_COLUMNS.items():
                if leading_number(cells[column]) != theirs[0][field]:
                    problems.append(
                        f"{name} {row[0]} {ratio} %: {column} {cells[column]!r}, the paper's "
                        f"figures say {theirs[0][field]}"
                    )
            block = next(b for b in setting["blocks"] if b["ratio_percent"] == ratio)
            key = labels[cells["ours"].rstrip(" ‡")]
            ours = next(r for r in block["rows"] if r["planner"] == key)
            for column, (field, digits) in OURS_COLUMNS.items():
                if abs(leading_number(cells[column]) - ours[field]) > 0.5 * 10**-digits + 1e-9:
                    problems.append(
                        f"{name} {row[0]} {ratio} %: {column} {cells[column]!r}, the tables "
                        f"say {ours[field]}"
                    )
        missing = {(r["label"], r["ratio_percent"]) for r in rows[name]} - keys
        problems += [f"{name}: the paper's row {m} is missing" for m in sorted(missing)]
    for name in ("table1", "table2", "table3"):
        if seen.get(name) != 2:
            problems.append(f"{name}: {seen.get(name, 0)} side-by-side tables, not 2")
    return problems


def test_the_papers_values_on_the_page_are_the_figures_files() -> None:
    problems = page_problems(DOC.read_text(), json.loads(TABLES.read_text()))
    assert not problems, "\n".join(problems[:20])


def test_a_wrong_number_on_the_page_is_found() -> None:
    tables = json.loads(TABLES.read_text())
    wrong = copy.deepcopy(tables)
    row = next(r for r in wrong["published"]["table3"] if r["ratio_percent"] == 30)
    row["turns"] += 1
    problems = page_problems(render_markdown(wrong), tables)
    assert len(problems) == 2, problems  # the row's turns, in both settings
    assert all("turns, paper" in p for p in problems)
    dropped = copy.deepcopy(tables)
    dropped["published"]["table2"].pop(1)
    assert any("missing" in p for p in page_problems(render_markdown(dropped), tables))


def verdict_rows() -> list[dict[str, str]]:
    for title, (header, rows) in tables_of(DOC.read_text()):
        if title == "Verdicts":
            return [dict(zip(header, row, strict=True)) for row in rows]
    raise AssertionError("no verdict table")


def test_the_verdicts_have_one_row_per_claim_of_the_abstract_and_of_section_5() -> None:
    rows = verdict_rows()
    abstract = [r for r in rows if r["source"] == "abstract"]
    assert len(abstract) == len(published.ABSTRACT)
    for claim, row in zip(published.ABSTRACT, abstract, strict=True):
        assert f"{claim.percent:g} %" in row["paper"], row
        assert row["verdict"].startswith("**"), row
    limits = [r for r in rows if r["source"] == "section 5"]
    assert [r["claim"].strip('"') for r in limits] == [x.quote for x in published.LIMITS]
    assert all(r["verdict"].startswith("**") for r in rows)


def test_the_abstracts_table_sets_each_claim_beside_ours() -> None:
    for title, (_header, body) in tables_of(DOC.read_text()):
        if title.startswith("The abstract's four percentages"):
            claims = body[: len(published.ABSTRACT)]
            for claim, row in zip(published.ABSTRACT, claims, strict=True):
                assert row[0].endswith(f"by {claim.percent:g} %")
                change = published.change_pct(claim.before, claim.after)
                assert row[3] == f"{change:+.1f} %"
            return
    raise AssertionError("no table of the abstract's percentages")
