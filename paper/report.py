"""``docs/paper.md``, rendered from the tables alone.

:func:`render_markdown` is a pure function of a :class:`~paper.experiments.Tables`
(the committed ``docs/paper/tables.json`` included), so a test can check that
the committed page is exactly what its committed tables give, and that those
are what the code computes. The paper's own numbers come in the same tables
(``published``, from :mod:`paper.published`) and are set beside ours row by row.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from paper.experiments import (
    FIGURE9_PLANNERS,
    Block,
    Row,
    Setting,
    Tables,
    Versus,
    figure8_name,
    figure9_name,
    mu_pair_keys,
)
from paper.protocol import Protocol

__all__ = ["SIDE_BY_SIDE_COLUMNS", "View", "render_markdown", "value_of"]

FIGURES_DIR = "paper"
"""Where the figures are, relative to docs/paper.md."""
FIGURES_FILE = "paper/paper-figures.md"
"""The copy of the paper's published figures, relative to docs/paper.md."""
OUR_MEASURES_NOTE = (
    "The paper's values for these rows are in the side-by-side tables above; it publishes no "
    "expansions, no optimality and no second reading of dangerous nodes."
)
STAND_IN = "‡"
STAND_IN_NOTE = (
    f"{STAND_IN} A stand-in, not the reference's algorithm (see [Table 2](#table-2-and-figure-9-"
    "the-algorithms)): its values are set on the reference's row for the layout only, and no "
    "difference is computed."
)
PAPER_DIGITS = {"length_cm": 2, "search_time_s": 5, "dangerous_pct": 1, "turns": 0}
"""Decimals the paper prints its values with."""


# ---------------------------------------------------------------------- helpers
def _num(value: float | None, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}"


def _signed(value: float, digits: int = 1) -> str:
    return f"{value:+.{digits}f}"


def _change(new: float, old: float) -> str:
    """Relative change of ``new`` against ``old`` [%], signed."""
    if old == 0:
        return "—" if new == 0 else "new"
    return f"{(new - old) / old * 100.0:+.1f} %"


def _change_value(new: float, old: float) -> float:
    return math.nan if old == 0 else (new - old) / old * 100.0


def _paper(value: float, field: str) -> str:
    return f"{value:.{PAPER_DIGITS[field]}f}"


def _table(columns: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return [*lines, ""]


def _range(values: Sequence[float]) -> str:
    return f"{min(values):+.1f} % to {max(values):+.1f} %"


def _arrow(values: Sequence[float], digits: int = 1) -> str:
    return " → ".join(_num(v, digits) for v in values)


def _direction(values: Sequence[float]) -> str:
    """``rises``, ``falls`` or ``is not monotone`` (ties count for either)."""
    steps = [b - a for a, b in itertools.pairwise(values)]
    if all(s >= 0 for s in steps) and any(s > 0 for s in steps):
        return "rises"
    if all(s <= 0 for s in steps) and any(s < 0 for s in steps):
        return "falls"
    return "is flat" if all(s == 0 for s in steps) else "is not monotone"


def value_of(row: Row | Versus | dict[str, Any], name: str) -> float:
    """``row[name]`` for a name chosen at run time (TypedDicts take literal keys only)."""
    values: dict[str, Any] = dict(row)
    return float(values[name])


class View:
    """Look-ups into the tables: blocks by setting and ratio, rows by planner, the paper's rows."""

    def __init__(self, tables: Tables) -> None:
        self.tables = tables
        self.protocol = Protocol.from_dict(tables["protocol"])
        self.labels = {p["key"]: p["label"] for p in tables["planners"]}
        self.planners = {p["key"]: p for p in tables["planners"]}
        self.settings: dict[bool, Setting] = {s["corner_cutting"]: s for s in tables["settings"]}
        self.published: dict[str, Any] = tables["published"]

    def block(self, cutting: bool, ratio: int) -> Block:
        return next(b for b in self.settings[cutting]["blocks"] if b["ratio_percent"] == ratio)

    def state(self, cutting: bool, state: int | str) -> Block:
        return next(b for b in self.settings[cutting]["states"] if b["state"] == state)

    def blocks(self) -> list[tuple[bool, Block]]:
        return [(c, b) for c in (False, True) for b in self.settings[c]["blocks"]]

    def paper_row(self, table: str, key: str, ratio: int = 20) -> dict[str, Any]:
        row = self.find_paper_row(table, key, ratio)
        if row is None:
            raise KeyError(f"the paper's {table} has no row {key} at {ratio} %")
        return row

    def find_paper_row(self, table: str, key: str, ratio: int = 20) -> dict[str, Any] | None:
        for r in self.published[table]:
            if r["key"] == key and r["ratio_percent"] == ratio:
                return dict(r)
        return None

    def paper_series(self, key: str, field: str) -> list[float]:
        """Table 3's values of one of the paper's rows against the obstacle ratio."""
        return [
            float(self.paper_row("table3", key, r)[field]) for r in self.protocol.ratios_percent
        ]

    def series(self, cutting: bool, key: str, field: str) -> list[float]:
        return [
            value_of(View.row(self.block(cutting, r), key), field)
            for r in self.protocol.ratios_percent
        ]

    @staticmethod
    def row(block: Block, key: str) -> Row:
        return next(r for r in block["rows"] if r["planner"] == key)

    @staticmethod
    def versus(block: Block, key: str) -> Versus:
        return next(v for v in block["versus"] if v["planner"] == key)

    @staticmethod
    def trend(block: Block, key: str, baseline: str) -> Versus:
        return next(v for v in block["trends"] if v["planner"] == key and v["baseline"] == baseline)

    @staticmethod
    def has(block: Block, key: str) -> bool:
        return any(r["planner"] == key for r in block["rows"])


def _cutting(cutting: bool) -> str:
    return "with corner cutting" if cutting else "without corner cutting"


def _sum_versus(view: View, key: str, field: str) -> tuple[int, int]:
    """(sum of ``field`` over the blocks where ``key`` is compared, maps compared)."""
    total = maps = 0
    for _, block in view.blocks():
        if View.has(block, key):
            total += int(value_of(View.versus(block, key), field))
            maps += View.row(block, key)["maps"]
    return total, maps


def _changes(view: View, key: str, base: str, field: str) -> list[float]:
    return [
        _change_value(value_of(View.row(b, key), field), value_of(View.row(b, base), field))
        for _, b in view.blocks()
    ]


def _excess(view: View, key: str) -> str:
    """The most, over the blocks, that ``key`` expands beyond what it must [%]."""
    worst = max(
        View.row(b, key)["expanded"] / max(b["bounds"]["must_expand"][key][0], 1.0) - 1.0
        for _, b in view.blocks()
    )
    return f"{100.0 * worst:.1f} %"


def _danger_cut(block: Block, key: str = "method") -> float:
    """How much less of its path ``key`` spends in danger than traditional A*, relative."""
    base = View.row(block, "traditional")["dangerous_pct"]
    return (base - View.row(block, key)["dangerous_pct"]) / max(base, 1e-12)


def _image(name: str, alt: str) -> str:
    return f"![{alt}]({FIGURES_DIR}/{name}.png)"


def _figure_path(view: View, name: str) -> dict[str, Any]:
    return dict(next(p for p in view.tables["figures"]["paths"] if p["name"] == name))


def _caption(path: dict[str, Any]) -> str:
    cuts = path.get("corner_cuts") or 0
    return (
        f"{_num(path['length_cm'], 2)} cm, {path['turns']} turns, "
        f"{path['dangerous_nodes']} danger / {path['grey_nodes']} grey of {path['nodes']} nodes"
        + (f", {cuts} past a corner" if cuts else "")
    )


METRIC_COLUMNS = [
    "length [cm]",
    "time [µs]",
    "dangerous % (danger)",
    "dangerous % (danger + caution)",
    "turns",
    "expanded",
    "optimal",
]


def _metric_cells(row: Row) -> list[str]:
    return [
        _num(row["length_cm"], 2),
        _num(row["time_us"], 1),
        _num(row["dangerous_pct"], 1),
        _num(row["grey_pct"], 1),
        _num(row["turns"], 1),
        _num(row["expanded"], 1),
        f"{row['optimal']}/{row['maps']}",
    ]


def _change_cells(row: Row, base: Row) -> list[str]:
    return [
        _change(row["length_cm"], base["length_cm"]),
        _change(row["time_us"], base["time_us"]),
        _change(row["dangerous_pct"], base["dangerous_pct"]),
        _change(row["grey_pct"], base["grey_pct"]),
        _change(row["turns"], base["turns"]),
        _change(row["expanded"], base["expanded"]),
        "",
    ]


# ------------------------------------------------------------- side by side
SIDE_BY_SIDE_COLUMNS = [
    "p",
    "ours",
    "length, paper [cm]",
    "length, ours [cm]",
    "Δ [cm]",
    "dangerous, paper [%]",
    "dangerous, ours [%]",
    "Δ [pp]",
    "turns, paper",
    "turns, ours",
    "Δ",
    "time, paper [s] (vs trad. A*)",
    "time, ours [µs] (vs trad. A*)",
    "expanded, ours (vs trad. A*)",
]
"""After the first column (the paper's row, headed ``Table N row``). "dangerous, ours" is
the danger-only reading."""


def _versus_cell(value: str, new: float, old: float, baseline: bool) -> str:
    return value if baseline else f"{value} ({_change(new, old)})"


def _side_by_side(view: View, table: str, cutting: bool) -> list[str]:
    """The paper's rows of ``table`` with ours beside them, for one corner-cutting setting."""
    rows = []
    for paper in view.published[table]:
        ratio = int(paper["ratio_percent"])
        block = view.block(cutting, ratio)
        stand_in = paper["key"] in ("ref37", "ref38")
        ours_key = view.published["ours"][paper["key"]]
        ours = View.row(block, ours_key)
        base = View.row(block, "traditional")
        paper_base = view.paper_row(table, "traditional", ratio)
        baseline = paper["key"] == "traditional"

        def delta(mine: float, theirs: float, digits: int, stand_in: bool = stand_in) -> str:
            return "—" if stand_in else _signed(mine - theirs, digits)

        label = view.labels[ours_key] if not stand_in else f"{view.labels[ours_key]} {STAND_IN}"
        rows.append(
            [
                paper["label"],
                f"{ratio} %",
                label,
                _paper(paper["length_cm"], "length_cm"),
                _num(ours["length_cm"], 2),
                delta(ours["length_cm"], paper["length_cm"], 2),
                _paper(paper["dangerous_pct"], "dangerous_pct"),
                _num(ours["dangerous_pct"], 1),
                delta(ours["dangerous_pct"], paper["dangerous_pct"], 1),
                _paper(paper["turns"], "turns"),
                _num(ours["turns"], 1),
                delta(ours["turns"], paper["turns"], 1),
                _versus_cell(
                    _paper(paper["search_time_s"], "search_time_s"),
                    paper["search_time_s"],
                    paper_base["search_time_s"],
                    baseline,
                ),
                _versus_cell(_num(ours["time_us"], 1), ours["time_us"], base["time_us"], baseline),
                _versus_cell(
                    _num(ours["expanded"], 1), ours["expanded"], base["expanded"], baseline
                ),
            ]
        )
    title = {"table1": "Table 1 row", "table2": "Table 2 row", "table3": "Table 3 row"}[table]
    return [
        f"**Side by side, ours {_cutting(cutting)}**",
        "",
        *_table([title, *SIDE_BY_SIDE_COLUMNS], rows),
    ]


def _units_note() -> list[str]:
    return [
        "Δ is ours minus the paper's. The lengths are in the same unit on both sides (cm on "
        "1 cm cells, so cm = cells). The times are not: the paper's are seconds of MATLAB "
        "2020b on an Intel Core i7, ours microseconds of a compiled search on this machine, so "
        "only their changes against traditional A* (in brackets) can be compared; the "
        'expansions, which no machine changes, are ours alone. "dangerous, ours" is the '
        "danger-only reading (path cells in zone danger, here the cells beside an obstacle's "
        "side), the narrower of our two and the nearer to the paper's levels; the paper does "
        "not define its reading further. Turns: ours count the direction changes between "
        "consecutive steps; how the paper counts them is not in its figures file.",
        "",
    ]


# --------------------------------------------------------------------- sections
def _header(view: View) -> list[str]:
    p = view.protocol
    run: dict[str, Any] = view.tables.get("run", {})
    lines = [
        "# The paper's experiments, re-run and set beside the paper's own numbers",
        "",
        "Generated by `python -m paper` (`make paper`) from the package `paper/`; do not edit "
        "by hand. The same run writes the tables as `docs/paper/tables.json`, and "
        "`tests/paper/test_tables.py` (in `make test`) recomputes them for seed "
        f"{p.seed} and fails when anything but a timing differs, so this page cannot drift "
        "from the code. `tests/paper/test_published.py` checks every number of the paper on "
        f"this page against the tables and against [the paper's figures]({FIGURES_FILE}).",
        "",
        'The paper: "Map Construction and Path Planning Method for Mobile Robots Based on '
        'Collision Probability Model", *Symmetry* 2023, 15(10), 1891, '
        "doi:10.3390/sym15101891 (MDPI). Its experiments (section 4.2) compare its improved "
        "A* on the CPGM with traditional A* and with two algorithms of its references [37] "
        "and [38] on random 20 x 20 grid maps; this page runs them on this project's core "
        "(`cpgm/`).",
        "",
    ]
    if run:
        lines += [
            f"- Command: `{run.get('command', '')}`"
            + (" (**quick smoke run: not fit for claims**)" if run.get("quick") else ""),
            f"- Date: {run.get('date', '')}; `python -m paper` took "
            f"{_num(run.get('seconds'), 1)} s (tables, figures and charts)",
            f"- Machine: {run.get('machine', '')}; load average at start "
            f"{run.get('load_start', '')}, at end {run.get('load_end', '')}",
            f"- cpgm {run.get('cpgm', '')}, numpy {run.get('numpy', '')}, "
            f"numba {run.get('numba', '')}",
            "",
        ]
    return lines


def _sources(view: View) -> list[str]:
    pub = view.published
    stated = ", ".join(f"{c['percent']:g} %" for c in pub["abstract"])
    computed = ", ".join(
        f"{_change_value(c['after'], c['before']):+.2f} %" for c in pub["abstract"]
    )
    abstract_holds = all(
        abs(-_change_value(c["after"], c["before"]) - c["percent"]) < 0.005 + 1e-9
        for c in pub["abstract"]
    )

    def unlabelled(table: str, key: str) -> dict[str, Any] | None:
        row = view.find_paper_row(table, key, 20)
        return None if row is None else row | {"label": ""}

    same = all(
        unlabelled(table, key) is not None and unlabelled("table3", key) == unlabelled(table, key)
        for table, keys in (
            ("table1", ("traditional", "method")),
            ("table2", ("traditional", "ref37", "ref38", "method")),
        )
        for key in keys
    )
    return [
        "## The paper's numbers",
        "",
        "Every number of the paper on this page comes from "
        f"[docs/paper/paper-figures.md]({FIGURES_FILE}), the team's copy of the paper's "
        "Tables 1 to 3, its abstract's four percentages, section 4.1's collision states and "
        "section 5's limits, copied from its text (`paper/published.py` holds them as data). "
        "What that file says of the paper's protocol: MATLAB 2020b on Windows 10, an Intel "
        "Core i7 with 8 GB; a 20 x 20 grid of 1 cm cells; zone probabilities 0.8, 0.5 and 0.3; "
        "mu1 = 0.3, mu2 = 0.7 unless a row says otherwise; 10 random maps per obstacle ratio "
        "with the start and goal kept free, averaged. The file gives no robot size, no start "
        "and goal cells, no moves and no definition of a dangerous node.",
        "",
        f"Two facts checked on the paper's own numbers: the abstract's {stated} "
        + ("are" if abstract_holds else "are **not** all")
        + f" the changes of its 20 % row against traditional A* (computed from the row: "
        f"{computed}); and its Table 3 rows at 20 % are "
        + ("" if same else "**not** ")
        + "Tables 1 and 2's rows, number for number.",
        "",
    ]


def _abstract(view: View) -> list[str]:
    p = view.protocol
    rows = []
    fields = {
        "dangerous_pct": ("dangerous_pct", "dangerous nodes [%], ours danger only", 1),
        "length_cm": ("length_cm", "path length [cm]", 2),
        "search_time_s": ("time_us", "search time (paper s, ours µs)", 1),
        "turns": ("turns", "turns", 1),
    }
    for claim in view.published["abstract"]:
        ours_field, name, digits = fields[claim["metric"]]
        paper_change = _change_value(claim["after"], claim["before"])
        cells = [
            f"{claim['claim']} by {claim['percent']:g} %",
            name,
            f"{_paper(claim['before'], claim['metric'])} → "
            f"{_paper(claim['after'], claim['metric'])}",
            f"{paper_change:+.1f} %",
        ]
        for cutting in (False, True):
            block = view.block(cutting, p.figure_ratio)
            old = value_of(View.row(block, "traditional"), ours_field)
            new = value_of(View.row(block, "method"), ours_field)
            ours_change = _change_value(new, old)
            cells += [
                f"{_num(old, digits)} → {_num(new, digits)}",
                f"{ours_change:+.1f} %",
                f"{ours_change - paper_change:+.1f}",
            ]
        rows.append(cells)
    expanded = ["(search effort)", "expanded cells", "not published", "—"]
    for cutting in (False, True):
        block = view.block(cutting, p.figure_ratio)
        old = View.row(block, "traditional")["expanded"]
        new = View.row(block, "method")["expanded"]
        expanded += [f"{_num(old)} → {_num(new)}", _change(new, old), "—"]
    rows.append(expanded)
    return [
        "## The abstract's four percentages, side by side",
        "",
        f"All four are the paper's {p.figure_ratio} % row, traditional A* → this method "
        f"(mu1/mu2 = {p.method_mu[0]:g}/{p.method_mu[1]:g}); ours are the means over our "
        f"{p.maps_per_ratio} maps at {p.figure_ratio} %. Difference: our change minus the "
        "paper's, in percentage points.",
        "",
        *_table(
            [
                "abstract",
                "metric",
                "paper",
                "paper's change",
                "ours, without corner cutting",
                "change",
                "difference [pp]",
                "ours, with corner cutting",
                "change",
                "difference [pp]",
            ],
            rows,
        ),
    ]


# --------------------------------------------------------------------- verdicts
class _Claims:
    """What the verdict rows share: the blocks at the figure's ratio and a few counts."""

    def __init__(self, view: View) -> None:
        self.view = view
        self.p = p = view.protocol
        self.off = view.block(False, p.figure_ratio)
        self.on = view.block(True, p.figure_ratio)
        self.n_blocks = len(view.blocks())
        self.pub = view.published
        self.paper20 = {
            k: view.paper_row("table3", k, p.figure_ratio) for k in ("traditional", "method")
        }
        _, self.maps = _sum_versus(view, "method", "fewer_dangerous")
        self.more_x, _ = _sum_versus(view, "method", "more_expanded")
        self.expanded = _changes(view, "method", "traditional", "expanded")
        self.contenders = ("traditional", "weighted-length", "weighted-method", "method")

    def at(self, field: str, digits: int = 1, key: str = "method") -> str:
        parts = []
        for cutting, block in ((False, self.off), (True, self.on)):
            old = value_of(View.row(block, "traditional"), field)
            new = value_of(View.row(block, key), field)
            parts.append(
                f"{_num(old, digits)} → {_num(new, digits)} ({_change(new, old)}, "
                f"{'no cutting' if not cutting else 'cutting'})"
            )
        return "; ".join(parts)

    def paper_claim(self, metric: str) -> str:
        claim = next(c for c in self.pub["abstract"] if c["metric"] == metric)
        return (
            f"-{claim['percent']:g} % ({_paper(claim['before'], metric)} → "
            f"{_paper(claim['after'], metric)})"
        )


def _verdict_danger(c: _Claims) -> list[list[str]]:
    """Verdict rows: abstract: dangerous nodes."""
    view, p, off, on, n_blocks, paper20, at, paper_claim, maps = (
        c.view,
        c.p,
        c.off,
        c.on,
        c.n_blocks,
        c.paper20,
        c.at,
        c.paper_claim,
        c.maps,
    )
    rows: list[list[str]] = []
    danger = _changes(view, "method", "traditional", "dangerous_pct")
    grey = _changes(view, "method", "traditional", "grey_pct")
    fewer_d, _ = _sum_versus(view, "method", "fewer_dangerous")
    more_d, _ = _sum_versus(view, "method", "more_dangerous")
    bounds_off = off["bounds"]
    paper_trad = paper20["traditional"]
    paper_most = paper_trad["dangerous_pct"] / 100.0 * (paper_trad["length_cm"] + 1.0)
    paper_method = paper20["method"]
    method_most = paper_method["dangerous_pct"] / 100.0 * (paper_method["length_cm"] + 1.0)
    level_verb = "cannot" if method_most < bounds_off["fewest_danger_range"][0] else "can hardly"
    direction = all(c < 0 for c in danger if math.isfinite(c))
    gain_off, gain_on = (
        _change(View.row(b, "method")["dangerous_pct"], View.row(b, "traditional")["dangerous_pct"])
        for b in (off, on)
    )
    paper_gain = _change_value(paper20["method"]["dangerous_pct"], paper_trad["dangerous_pct"])
    shrinking = all(
        _danger_cut(view.block(c, a)) >= _danger_cut(view.block(c, b))
        for c in (False, True)
        for a, b in itertools.pairwise(p.ratios_percent)
    )
    rows.append(
        [
            "abstract",
            "dangerous-node percentage down 69.23 %",
            paper_claim("dangerous_pct"),
            f"danger only at {p.figure_ratio} %: {at('dangerous_pct')}; danger or caution: "
            f"{at('grey_pct')}",
            ("**Direction reproduced, size and level not.** " if direction else "**Mixed.** ")
            + f"Lower than traditional A* in {sum(c < 0 for c in danger)} of {n_blocks} blocks "
            f"(danger only, {_range(danger)}; danger or caution {_range(grey)}); per map fewer "
            f"on {fewer_d}, more on {more_d} of {maps}. The gain at {p.figure_ratio} % is "
            f"{gain_off} without and {gain_on} with corner cutting against the paper's "
            f"{paper_gain:+.1f} %"
            + (", and it shrinks as obstacles multiply" if shrinking else "")
            + f". The paper's levels {level_verb} be had on our maps: its method's "
            f"{_paper(paper_method['dangerous_pct'], 'dangerous_pct')} % of a "
            f"{_paper(paper_method['length_cm'], 'length_cm')} cm path is at most "
            f"{_num(method_most)} nodes (its traditional A*'s at most {_num(paper_most)}), "
            f"while at {p.figure_ratio} % every path has at least "
            f"{bounds_off['fewest_danger_range'][0]} danger cells even on the easiest of our "
            f"maps ({_num(bounds_off['fewest_danger'])} on average for the fewest any path has; "
            "[danger levels](#why-the-danger-levels-differ)).",
        ]
    )
    return rows


def _verdict_length(c: _Claims) -> list[list[str]]:
    """Verdict rows: abstract: length."""
    view, p, off, n_blocks, at, paper_claim, maps = (
        c.view,
        c.p,
        c.off,
        c.n_blocks,
        c.at,
        c.paper_claim,
        c.maps,
    )
    rows: list[list[str]] = []
    lengths = _changes(view, "method", "traditional", "length_cm")
    shorter, _ = _sum_versus(view, "method", "shorter")
    longer, _ = _sum_versus(view, "method", "longer")
    across = View.row(off, "method-cut")["length_cm"]
    four = View.row(off, "traditional-4")["length_cm"]
    same_graph = View.row(off, "traditional")["length_cm"]
    method_off = View.row(off, "method")["length_cm"]
    rows.append(
        [
            "abstract",
            "path length shortened by 19.52 %",
            paper_claim("length_cm"),
            f"length [cm] at {p.figure_ratio} %: {at('length_cm', 2)}",
            "**Not reproducible by construction.** Traditional A* (mu1 1, mu2 0, an admissible "
            "heuristic) returns a shortest path of the graph it searches (checked against "
            "scipy's Dijkstra in `tests/paper`), so no path of the same graph is shorter. "
            f"Measured: {_range(lengths)} over the {n_blocks} blocks; shorter on {shorter} of "
            f"{maps} maps, longer on {longer}. Only across graphs: at {p.figure_ratio} % this "
            f"method with corner cutting is {_change(across, same_graph)} against traditional "
            f"A* without it, and {_change(method_off, four)} against a 4-connected one "
            "([across graphs](#across-graphs)).",
        ]
    )
    return rows


def _verdict_search_time(c: _Claims) -> list[list[str]]:
    """Verdict rows: abstract: search time."""
    view, p, at, paper_claim, maps, more_x, expanded = (
        c.view,
        c.p,
        c.at,
        c.paper_claim,
        c.maps,
        c.more_x,
        c.expanded,
    )
    rows: list[list[str]] = []
    faster, _ = _sum_versus(view, "method", "time_faster")
    worded = view.state(False, "2-worded")
    worded_change = _change(
        View.row(worded, "method")["expanded"], View.row(worded, "traditional")["expanded"]
    )
    rows.append(
        [
            "abstract",
            "search time reduced by 16.8 %",
            paper_claim("search_time_s") + " s",
            f"expanded at {p.figure_ratio} %: {at('expanded')}; time [µs]: {at('time_us')}",
            "**Not reproduced, and not expected.** With `gamma = mu1` the heuristic bounds only "
            "the length part of the cost still to pay, so `f` underestimates far more than "
            "traditional A*'s; A* must expand every cell whose `f` is below the optimal cost "
            f"([expansions](#why-this-method-expands-more)). Expansions {_range(expanded)}, "
            f"more on {more_x} of {maps} maps; faster on {faster} of {maps}. With section "
            f"4.2.1's values read as its words give them, still {worded_change} at "
            f"{p.figure_ratio} % (no corner cutting).",
        ]
    )
    return rows


def _verdict_turns(c: _Claims) -> list[list[str]]:
    """Verdict rows: abstract: turns."""
    view, p, n_blocks, at, paper_claim, maps = c.view, c.p, c.n_blocks, c.at, c.paper_claim, c.maps
    rows: list[list[str]] = []
    turns = _changes(view, "method", "traditional", "turns")
    fewer_t, _ = _sum_versus(view, "method", "fewer_turns")
    more_t, _ = _sum_versus(view, "method", "more_turns")
    rows.append(
        [
            "abstract",
            "turns reduced by 46.67 %",
            paper_claim("turns"),
            f"turns at {p.figure_ratio} %: {at('turns')}",
            f"**{'Reproduced' if all(c < 0 for c in turns) else 'Not reproduced'}.** "
            f"{_range(turns)} over the blocks; fewer in {sum(c < 0 for c in turns)} of "
            f"{n_blocks}, more in {sum(c > 0 for c in turns)}; per map fewer on {fewer_t}, more "
            f"on {more_t} of {maps}. Neither cost counts turns (the core only prefers the way "
            "with fewer turns between ways of equal cost), so they follow from which of many "
            "near-equal paths wins.",
        ]
    )
    return rows


def _verdict_limits(c: _Claims) -> list[list[str]]:
    """Verdict rows: section 5's limits."""
    view, p, off, pub, at, maps, more_x, expanded = (
        c.view,
        c.p,
        c.off,
        c.pub,
        c.at,
        c.maps,
        c.more_x,
        c.expanded,
    )
    rows: list[list[str]] = []
    limits = {int(x["number"]): x["quote"] for x in pub["limits"]}
    rows.append(
        [
            "section 5",
            f'"{limits[1]}"',
            "—",
            "nothing on this page moves; the service's live maps: docs/api.md",
            "**Holds for the method; the service answers it in part, untested here.** The "
            "paper's search plans on one CPGM built from one map. The service keeps named maps "
            "with versions: an update patches the CPGM where it changed instead of rebuilding "
            "it, a plan may carry obstacles of its own (another robot), and a path can be "
            "checked again on the newest version (docs/api.md, Live maps; their cost in "
            "docs/benchmarks.md). It still plans on a snapshot: a moving obstacle is "
            "followed by an update and a new plan, never predicted. No experiment on this page "
            "moves.",
        ]
    )
    model = _changes(view, "method-model", "traditional-model", "expanded")
    mine_off, model_off = View.row(off, "method"), View.row(off, "method-model")
    rows.append(
        [
            "section 5",
            f'"{limits[2]}"',
            "—",
            f"expanded at {p.figure_ratio} %: {at('expanded')}",
            "**Confirmed, and its cause named.** This method expands more cells than "
            f"traditional A* on {more_x} of {maps} maps ({_range(expanded)}), because its "
            "admissible heuristic ignores the collision cost every path pays. The core's "
            f"`model` heuristic (still admissible) expands {_num(model_off['expanded'])} "
            f"instead of {_num(mine_off['expanded'])} at {p.figure_ratio} %, yet "
            f"{_range(model)} against traditional A* with the same heuristic.",
        ]
    )
    return rows


def _verdict_mu_trend(c: _Claims) -> list[list[str]]:
    """Verdict rows: Table 1's trend."""
    view, p, off, on = c.view, c.p, c.off, c.on
    rows: list[list[str]] = []
    pairs = mu_pair_keys(p, "euclidean")
    keys = [key for _, key in pairs]
    names = " → ".join(f"{a:g}" for (a, _), _ in pairs)
    paper1 = [view.paper_row("table1", k) for k in keys]
    ours_len = [View.row(off, k)["length_cm"] for k in keys]
    ours_dng = [View.row(off, k)["dangerous_pct"] for k in keys]
    ours_exp = [View.row(off, k)["expanded"] for k in keys]
    first_last = View.trend(off, keys[-1], keys[0])
    first_last_on = View.trend(on, keys[-1], keys[0])
    paper_len = _direction([r["length_cm"] for r in paper1])
    paper_dng = _direction([r["dangerous_pct"] for r in paper1])
    opposite = {"rises": "falls", "falls": "rises"}
    against = [
        name
        for name, theirs, mine in (
            ("length", paper_len, _direction(ours_len)),
            ("danger", paper_dng, _direction(ours_dng)),
        )
        if opposite.get(theirs) == mine
    ]
    same_way = _direction(ours_len) == paper_len and _direction(ours_dng) == paper_dng
    trend_verdict = (
        f"**Opposite for {' and '.join(against)}.**"
        if against
        else ("**Reproduced.**" if same_way else "**Not reproduced.**")
    )
    rows.append(
        [
            "section 4.2.1",
            "a larger mu1 (smaller mu2) gives a longer, slower, safer path",
            f"mu1 {names}: {_arrow([r['length_cm'] for r in paper1], 2)} cm "
            f"(length {paper_len}); {_arrow([r['search_time_s'] for r in paper1], 4)} s; "
            f"{_arrow([r['dangerous_pct'] for r in paper1])} % (danger {paper_dng})",
            f"no cutting: {_arrow(ours_len, 2)} cm (length {_direction(ours_len)}); "
            f"{_arrow(ours_exp)} expanded ({_direction(ours_exp)}); {_arrow(ours_dng)} % "
            f"(danger {_direction(ours_dng)})",
            trend_verdict
            + " On a fixed map the cheapest path's length cannot grow with mu1, nor its "
            "collision sum S fall: with `w = mu1 / mu2` the cost is proportional to "
            "`w * L + S`, and adding the optimality inequalities of two weights `w < w'` gives "
            "`(w' - w) * (L' - L) <= 0`. Per map, mu1 = "
            f"{pairs[-1][0][0]:g} is longer than {pairs[0][0][0]:g} on {first_last['longer']} "
            f"of {View.row(off, keys[0])['maps']} maps ({first_last_on['longer']} with "
            f"cutting) and shorter on {first_last['shorter']} ({first_last_on['shorter']})."
            + (
                " The paper's lengths rise with mu1, which its own cost function forbids for "
                "optimal paths."
                if paper_len == "rises"
                else ""
            ),
        ]
    )
    return rows


def _verdict_lowest(c: _Claims) -> list[list[str]]:
    """Verdict rows: Table 3: lowest in all four metrics."""
    view, n_blocks, contenders = c.view, c.n_blocks, c.contenders
    rows: list[list[str]] = []
    lowest: dict[str, int] = {}
    for field in ("length_cm", "time_us", "expanded", "dangerous_pct", "turns"):
        lowest[field] = sum(
            value_of(View.row(b, "method"), field)
            <= min(value_of(View.row(b, k), field) for k in contenders)
            for _, b in view.blocks()
        )
    rows.append(
        [
            "section 4.2.3",
            "this method is the lowest of the four algorithms in all four metrics",
            "lowest in every row of Table 3",
            "of traditional A*, stand-ins A and B, this method",
            (
                "**Reproduced.** "
                if all(v == n_blocks for v in lowest.values())
                else "**Only for "
                + ", ".join(
                    {
                        "dangerous_pct": "danger",
                        "length_cm": "length",
                        "turns": "turns",
                        "expanded": "expansions",
                        "time_us": "time",
                    }[k]
                    for k, v in lowest.items()
                    if v == n_blocks
                )
                + ".** "
                if any(v == n_blocks for v in lowest.values())
                else "**Not reproduced.** "
            )
            + "Blocks where this method's mean is the lowest of the four: "
            f"dangerous nodes {lowest['dangerous_pct']} of {n_blocks}, length "
            f"{lowest['length_cm']}, turns {lowest['turns']}, expansions {lowest['expanded']}, "
            f"time {lowest['time_us']}. The stand-ins are not the references' algorithms, so "
            "this judges the claim against traditional A* and the stand-ins only.",
        ]
    )
    return rows


def _verdict_time_with_p(c: _Claims) -> list[list[str]]:
    """Verdict rows: search time rises with p."""
    view, contenders = c.view, c.contenders
    rows: list[list[str]] = []
    rising_time, rising_exp = [], []
    for cutting in (False, True):
        for key in contenders:
            name = f"{view.labels[key].split(':')[0]} ({'cutting' if cutting else 'no cutting'})"
            if _direction(view.series(cutting, key, "time_us")) == "rises":
                rising_time.append(name)
            if _direction(view.series(cutting, key, "expanded")) == "rises":
                rising_exp.append(name)
    paper_rising = sum(
        _direction(view.paper_series(k, "search_time_s")) == "rises"
        for k in ("traditional", "ref37", "ref38", "method")
    )
    trad_exp = view.series(False, "traditional", "expanded")
    rows.append(
        [
            "section 4.2.3",
            "the search time of all four algorithms increases with the obstacle ratio",
            f"rises for {paper_rising} of 4; traditional A* "
            f"{_arrow(view.paper_series('traditional', 'search_time_s'), 4)} s",
            f"traditional A*, no cutting: {_arrow(trad_exp)} expanded; "
            f"{_arrow(view.series(False, 'traditional', 'time_us'))} µs",
            (
                "**Reproduced.** "
                if len(rising_exp) == 2 * len(contenders)
                else "**Not reproduced.** "
            )
            + f"Of our 4 planners x 2 settings the expansions rise with p for {len(rising_exp)}"
            + (f" ({', '.join(rising_exp)})" if rising_exp else "")
            + f", the times (of this loaded run) for {len(rising_time)}. More obstacles "
            "leave fewer free cells to expand, so on a 20 x 20 map the work of "
            + ("most planners" if 2 * len(rising_exp) < 2 * len(contenders) else "some")
            + " peaks and then falls.",
        ]
    )
    return rows


def _verdict_states(c: _Claims) -> list[list[str]]:
    """Verdict rows: section 4.1: states 1 and 3."""
    view = c.view
    rows: list[list[str]] = []
    s1, s2, s3 = (view.state(False, s) for s in (1, 2, 3))
    s3w = view.state(False, "3-written")
    m1, m2, m3, m3w = (View.row(b, "method") for b in (s1, s2, s3, s3w))
    rows.append(
        [
            "section 4.1",
            "state 1 lets the path come too close to obstacles",
            "a judgement, no number",
            f"this method, no cutting, cells beside an obstacle's side: state 1 "
            f"{_num(m1['side_pct'])} %, state 2 {_num(m2['side_pct'])} %",
            (
                "**Agrees, by a little.** "
                if m1["next_pct"] > m2["next_pct"] and m1["side_pct"] > m2["side_pct"]
                else "**Not on these maps.** "
            )
            + f"In state 1 this method's path touches an obstacle with {_num(m1['next_pct'])} % "
            f"of its cells, in state 2 with {_num(m2['next_pct'])} % (state 3: "
            f"{_num(m3['next_pct'])} %). With this robot state 1 has no danger cell, so it "
            "only keeps the path off the 4 cells beside an obstacle at the caution value.",
        ]
    )
    rows.append(
        [
            "section 4.1",
            'state 3 "may result in the planned path not being efficient enough"',
            "a judgement, no number",
            f"this method, no cutting, state 2 → 3 → 3 as written (4 Rw): length "
            f"{_arrow([m2['length_cm'], m3['length_cm'], m3w['length_cm']], 2)} cm; expanded "
            f"{_arrow([m2['expanded'], m3['expanded'], m3w['expanded']])}",
            "**Barely.** Against state 2, state 3 changes the length by "
            f"{_change(m3['length_cm'], m2['length_cm'])} and the expansions by "
            f"{_change(m3['expanded'], m2['expanded'])} "
            f"({_change(m3w['length_cm'], m2['length_cm'])} and "
            f"{_change(m3w['expanded'], m2['expanded'])} for state 3 as section 4.1 writes it): "
            "on these maps the wider zones cost little. See [the collision states]"
            "(#figure-7-the-map-and-the-three-collision-states).",
        ]
    )
    return rows


def _verdict_clearance(c: _Claims) -> list[list[str]]:
    """Verdict rows: not close to the edge or endpoint of an obstacle."""
    p, off, on = c.p, c.off, c.on
    rows: list[list[str]] = []
    t, m = View.row(off, "traditional"), View.row(off, "method")
    tc, mc = View.row(on, "traditional"), View.row(on, "method")
    rows.append(
        [
            "the paper, as issue 23 quotes it",
            '"will not be close to the edge or endpoint of the obstacle"',
            "—",
            f"at {p.figure_ratio} %, this method: least clearance {_num(m['clearance_cm'], 2)} cm "
            f"on average, beside an obstacle on {m['touching']} of {m['maps']} maps; "
            f"{_num(m['next_pct'])} % of its cells touch an obstacle (traditional A* "
            f"{_num(t['next_pct'])} %); with cutting {_num(mc['corner_cuts'])} steps past a "
            f"corner per path (traditional A* {_num(tc['corner_cuts'])})",
            (
                "**Not on these maps.** Every path of both planners passes beside an obstacle "
                "(a clearance of one cell, the least a free cell can have); this method only "
                "does so with fewer of its cells."
                if m["touching"] == m["maps"] and t["touching"] == t["maps"]
                else f"**Partly.** This method's path passes beside an obstacle (a clearance "
                f"of one cell) on {m['touching']} of {m['maps']} maps, traditional A*'s on "
                f"{t['touching']}."
            )
            + " See [clearance](#how-close-to-obstacles).",
        ]
    )
    return rows


def _verdict_expansions_cutting(c: _Claims) -> list[list[str]]:
    """Verdict rows: this page: expansions with corner cutting."""
    view = c.view
    rows: list[list[str]] = []
    ratios_on = [
        View.row(b, "method")["expanded"] / View.row(b, "traditional")["expanded"]
        for b in view.settings[True]["blocks"]
    ]
    rows.append(
        [
            "this page (earlier version)",
            "with corner cutting this method expands "
            f"{min(ratios_on):.2f}-{max(ratios_on):.1f}x the cells of traditional A*",
            "—",
            "see [expansions](#why-this-method-expands-more)",
            "**Explained: the baseline and the heuristic, not the tie-break.** This method "
            "expands about the same number of cells in both settings; traditional A* with "
            "corner cutting expands far fewer (its straight-line heuristic is nearly exact "
            "when diagonal steps may pass corners), hence the larger ratio. Over the blocks "
            f"this method expands at most {_excess(view, 'method')} more cells than any A* "
            "with its heuristic must (`g* + h < C*`, computed apart from the core), "
            f"traditional A* at most {_excess(view, 'traditional')}: no tie-break could "
            "change the ratio much.",
        ]
    )
    return rows


def _verdict_diagonal_inference(c: _Claims) -> list[list[str]]:
    """Verdict rows: the inference that the paper must have allowed diagonal steps."""
    view, p = c.view, c.p
    rows: list[list[str]] = []
    paper_lengths = view.paper_series("traditional", "length_cm")
    ours_off_len = view.series(False, "traditional", "length_cm")
    ours_on_len = view.series(True, "traditional", "length_cm")
    off40 = next(s for s in view.settings[False]["solvable"] if s["ratio_percent"] == 40)
    paper_growth = paper_lengths[-1] / paper_lengths[0]
    nearer = (
        "without"
        if abs(paper_growth - ours_off_len[-1] / ours_off_len[0])
        < abs(paper_growth - ours_on_len[-1] / ours_on_len[0])
        else "with"
    )
    rows.append(
        [
            "this page (earlier version)",
            "the paper's maps at 40 % must have allowed diagonal steps past corners",
            f"traditional A* length x{paper_lengths[-1] / paper_lengths[0]:.2f} from 10 to 40 %",
            f"x{ours_off_len[-1] / ours_off_len[0]:.2f} without cutting, "
            f"x{ours_on_len[-1] / ours_on_len[0]:.2f} with",
            "**Withdrawn.** It rested on 40 % maps being rarely solvable without cutting "
            f"({off40['solvable_in_pool']} of {off40['pool']} here), but maps can be redrawn "
            f"until solvable, as ours are ({off40['tried']} tried for {p.maps_per_ratio}); and "
            f"the paper's lengths grow with p nearer ours {nearer} corner cutting "
            "([the growth with p](#the-growth-with-p)).",
        ]
    )
    return rows


_VERDICTS = (
    _verdict_danger,
    _verdict_length,
    _verdict_search_time,
    _verdict_turns,
    _verdict_limits,
    _verdict_mu_trend,
    _verdict_lowest,
    _verdict_time_with_p,
    _verdict_states,
    _verdict_clearance,
    _verdict_expansions_cutting,
    _verdict_diagonal_inference,
)
"""The verdict table's rows, in order."""


def _verdicts(view: View) -> list[str]:
    p = view.protocol
    claims = _Claims(view)
    rows = [row for verdict in _VERDICTS for row in verdict(claims)]
    return [
        "## Verdicts",
        "",
        "One row per claim: the abstract's four, section 5's two limits, then the other "
        "claims a reader must check. This method is `mu1/mu2 = "
        f"{p.method_mu[0]:g}/{p.method_mu[1]:g}` with the paper's Euclidean heuristic and "
        "`gamma = mu1`; traditional A* is `mu1 = 1, mu2 = 0` on the same map and moves. "
        f"Changes are of the means over {p.maps_per_ratio} maps, traditional A* → this method.",
        "",
        *_table(["source", "claim", "paper", "measured here", "verdict"], rows),
    ]


# --------------------------------------------------------------------- protocol
def _protocol(view: View) -> list[str]:
    p = view.protocol
    robot = p.robot
    zones = p.zone_values
    return [
        "## Protocol",
        "",
        f"- **Maps.** {p.size} x {p.size} cells of {p.resolution_m * 100:g} cm. For obstacle "
        f"ratio p in {', '.join(f'{r} %' for r in p.ratios_percent)}, map i is drawn from "
        f"`numpy.random.default_rng([{p.seed}, p, i])` (p in percent): exactly "
        f"round(p / 100 x {p.size * p.size}) "
        "obstacle cells, uniformly among the cells other than the start and the goal "
        "(`paper/protocol.py`).",
        f"- **Start and goal** at opposite corners, cells {list(p.start)} and {list(p.goal)} "
        "(row 0 is drawn at the bottom, so the start is bottom left, the goal top right): "
        "this page's choice, as the paper's figures file gives no cells.",
        f"- **Robot**: a square of one cell, Ri = {robot.inscribed_radius * 100:g} cm, "
        f"Rw = {robot.circumscribed_radius * 100:.3f} cm (half the cell's diagonal): this "
        "page's choice. With a robot smaller than a cell only obstacle cells are blocked, "
        "as in a plain grid A*; a round robot of radius one cell (Rw = 1 cm) makes every "
        "cell beside an obstacle fatal (Figure 7's last panel).",
        f"- **CPGM**: zoned mode, probabilities {zones[0]:g} / {zones[1]:g} / {zones[2]:g} "
        f"for danger / caution / safe cells (1 for fatal and obstacle), collision state "
        f"{p.collision_state} (`CpgmParams.collision_state({p.collision_state})`: fatal "
        "`D <= Rw`, danger `D <= 1.5 Rw`, caution `D <= 2 Rw`). With this robot that makes "
        "the 4 cells beside an obstacle danger and the 4 diagonal ones caution. How these "
        "values and boundaries compare with the paper's text: [method notes](#method-notes-"
        "checked-against-the-papers-text).",
        f"- **Planners**: this method `mu1/mu2 = {p.method_mu[0]:g}/{p.method_mu[1]:g}`; "
        "Table 1 also "
        + ", ".join(f"{a:g}/{b:g}" for a, b in p.mu_pairs)
        + "; traditional A* `mu1 = 1, mu2 = 0` on the same CPGM (so the same passable cells "
        "and moves). Heuristics: the paper's Euclidean distance (formula 7) for the "
        "comparisons, and this project's default `model` heuristic beside it. "
        "`gamma = mu1` (admissible) unless a row says otherwise. 8-connected moves.",
        "- **Corner cutting off and on**, every table twice: off is the core's default (a "
        "diagonal step needs both orthogonal cells passable); on lets a diagonal step pass "
        "between two blocked cells.",
        f"- **Maps per table**: for each ratio and setting, the first {p.maps_per_ratio} maps "
        "of the ratio's stream that traditional A* can solve with that setting (all planners "
        "share the passable cells and moves, so they solve the same maps). The number of "
        f"maps tried, and how many of the first {p.pool} are solvable, are in "
        "[Solvable maps](#solvable-maps).",
        "- **Metrics** (`cpgm.PathMetrics`), means over the maps: length = `length_m` in cm; "
        "time = `search_ms` (the search alone, no CPGM build), the median of "
        f"{p.repeats} runs per map and planner, runs of all planners interleaved, in µs; "
        "dangerous % in both readings: `dangerous_node_ratio` (path cells in zone danger) "
        "and `danger_or_caution_ratio` (every grey cell: danger or caution, probability "
        f"{zones[0]:g} or {zones[1]:g}), of all path cells, start and goal included; "
        "`turns` (direction changes between steps); `expanded` (cells popped from the open "
        "list); optimal = maps where `metrics.optimal` (the cost is the least possible). "
        "Computed apart from the core (`paper/analysis.py`): the cells of a path beside an "
        "obstacle, its steps past a corner, the fewest danger cells any path has, and the "
        "cells any A* must expand.",
        "",
    ]


# ----------------------------------------------------------------- method notes
def _method_notes(view: View) -> list[str]:
    p = view.protocol
    pub = view.published
    written = {int(s["state"]): s for s in pub["states"]}
    core = {
        1: ("D <= Ri", "Ri < D <= Rw", "Rw < D <= 1.5 Rw", "D > 1.5 Rw"),
        2: ("D <= Rw", "Rw < D <= 1.5 Rw", "1.5 Rw < D <= 2 Rw", "D > 2 Rw"),
        3: ("D <= Rw", "Rw < D <= 2 Rw", "2 Rw < D <= 3 Rw", "D > 3 Rw"),
    }
    verdicts = {
        1: "**differs**: the paper's free zone starts at Rw with no upper bound; the core "
        "puts a caution band from Rw to 1.5 Rw before the safe zone (state 1 as written: "
        "`1-written` below)",
        2: "**agrees** but for the limits: the paper's strict `<` leaves D = 1.5 Rw and "
        "D = 2 Rw in no zone, the core's are inclusive; with this robot every diagonal "
        "neighbour of an obstacle lies at exactly D = 2 Rw (caution here)",
        3: "**differs**: the paper's free zone runs to 4 Rw, the core's caution zone stops "
        "at 3 Rw (state 3 as written: `3-written` below)",
    }
    rows = [
        [
            f"{state}",
            f"{written[state]['fatal']} / {written[state]['dangerous']} / {written[state]['free']}",
            " / ".join(core[state]),
            verdicts[state],
        ]
        for state in (1, 2, 3)
    ]
    values = pub["zone_values"]
    worded = view.state(False, "2-worded")
    mine = view.state(False, 2)
    w_m, w_t, m_m = (
        View.row(worded, "method"),
        View.row(worded, "traditional"),
        View.row(mine, "method"),
    )
    cells = []
    for label, block in (("this project's reading", mine), ("4.2.1's words", worded)):
        for key in ("traditional", "method"):
            r = View.row(block, key)
            cells.append(
                [
                    label,
                    view.labels[key],
                    _num(r["length_cm"], 2),
                    _num(r["dangerous_pct"]),
                    _num(r["side_pct"]),
                    _num(r["next_pct"]),
                    _num(r["turns"]),
                    _num(r["expanded"]),
                ]
            )
    return [
        "## Method notes checked against the paper's text",
        "",
        "**Collision states (section 4.1).** The paper's boundaries as its figures file "
        "quotes them (the readable clauses; Ra is the cell's edge) beside the core's presets "
        "(`CpgmParams.collision_state`, docs/method.md section 4.1). The paper names three "
        "zones, fatal / dangerous / free; the core has fatal / danger / caution / safe, its "
        "caution zone being the paper's free zone of state 2.",
        "",
        *_table(
            [
                "state",
                "paper: fatal / dangerous / free",
                "core: fatal / danger / caution / safe",
                "check",
            ],
            rows,
        ),
        "The paper chooses alpha = 1, beta = 1.5 for the danger zone and alpha = 1.5, "
        "beta = 2 for the free zone, which are the core's state 2 and its defaults.",
        "",
        "**Zone values: section 4.2.1 against section 3.2.2.** Section 4.2.1 gives the "
        f"experiments' probabilities by zone name: {values['fatal']:g} to the fatal zone, "
        f"{values['dangerous']:g} to the dangerous zone, {values['free']:g} to the free zone. "
        "Section 3.2.2 is not quoted in the figures file (issue 23 records that it "
        "disagrees with 4.2.1); what can be checked here is the disagreement with the model "
        "as docs/method.md section 5 transcribes it (formula 4): probability 1 where the "
        "robot would touch an obstacle (the fatal zone, not passable), `exp(-(D - Ri))` in "
        "the bands beyond, 0 past the look radius. The two do not agree: 4.2.1 gives the fatal "
        f"zone {values['fatal']:g}, a finite cost a search may pay, where the model says a "
        f"collision is certain; and it gives the free zone {values['free']:g}, where the "
        "model gives a value that falls to 0. This project reads 4.2.1's three values one "
        f"zone further out, `zone_values = [danger, caution, safe] = [{p.zone_values[0]:g}, "
        f"{p.zone_values[1]:g}, {p.zone_values[2]:g}]`, with fatal cells not passable. Read as "
        f"its words give them (`2-worded`: dangerous {values['dangerous']:g}, free "
        f"{values['free']:g}, 0 beyond 2 Rw; the fatal {values['fatal']:g} has no cell to go to "
        f"with this robot), the {p.figure_ratio} % runs without corner cutting give (the "
        "paper publishes runs of its own reading only, in Tables 1 to 3):",
        "",
        *_table(
            [
                "zone values",
                "planner",
                "length [cm]",
                "dangerous % (danger)",
                "beside an obstacle's side %",
                "touching an obstacle %",
                "turns",
                "expanded",
            ],
            cells,
        ),
        "Traditional A* does not see the values (mu2 = 0). With the worded values this "
        f"method's path is {_change(w_m['length_cm'], m_m['length_cm'])} in length and "
        f"{_signed(w_m['dangerous_pct'] - m_m['dangerous_pct'])} pp in danger-only share "
        "against this project's reading, and it still expands "
        f"{_change(w_m['expanded'], w_t['expanded'])} against traditional A*: no verdict on "
        "this page turns on which reading is taken.",
        "",
    ]


def _inconsistencies(view: View) -> list[str]:
    p = view.protocol
    paper_trad = view.paper_row("table3", "traditional", p.figure_ratio)
    paper_method = view.paper_row("table3", "method", p.figure_ratio)
    most_trad = paper_trad["dangerous_pct"] / 100.0 * (paper_trad["length_cm"] + 1.0)
    most_method = paper_method["dangerous_pct"] / 100.0 * (paper_method["length_cm"] + 1.0)
    bounds = view.block(False, p.figure_ratio)["bounds"]
    return [
        "## The paper's internal inconsistencies",
        "",
        "Each from the paper's own numbers (its figures file) and, where said, this page's runs.",
        "",
        "1. **Table 3's 20 % rows are Tables 1 and 2's rows.** Table 3's rows are means over "
        "10 random maps; Figures 8 and 9 show one map. So either Tables 1 and 2 are those "
        "means too, or Table 3's 20 % rows are the single map of Tables 1 and 2.",
        "2. **The abstract's four percentages come from that one row**: one obstacle ratio of "
        "four, perhaps one map.",
        "3. **A path 19.52 % shorter than traditional A*'s** cannot come from an optimal "
        "length-only A* on the same graph: its path is a shortest one. Either the two "
        "searches ran on different graphs, or the traditional A* was not optimal.",
        "4. **Table 1's lengths rise with mu1**, which the cost function forbids for optimal "
        "paths on one map (and so for means over the same maps): see the verdicts.",
        "5. **Its dangerous-node shares are below what this page's uniform random maps "
        "allow.** Its "
        f"traditional A*'s {_paper(paper_trad['dangerous_pct'], 'dangerous_pct')} % of a "
        f"{_paper(paper_trad['length_cm'], 'length_cm')} cm path is at most "
        f"{_num(most_trad)} nodes (a path of L cm has at most L + 1 nodes), this method's "
        f"{_paper(paper_method['dangerous_pct'], 'dangerous_pct')} % at most "
        f"{_num(most_method)}; at {p.figure_ratio} % every path has at least "
        f"{bounds['fewest_danger_range'][0]} danger cells even on the easiest of our maps, and "
        f"the fewest any path has is {_num(bounds['fewest_danger'])} on average. So the "
        "paper's maps, "
        "robot or reading of a dangerous node differ from any this page can reconstruct "
        "from its figures file.",
        "6. **Section 4.2.1's zone values disagree with the model of section 3** (fatal 0.8 "
        "where a collision is certain; issue 23 records the disagreement with section "
        "3.2.2): see [method notes](#method-notes-checked-against-the-papers-text).",
        "7. **A shorter search with `gamma = mu1`** cannot follow from the method: adding "
        "`mu2 * P` to every step while the heuristic still estimates `mu1 * d` only loosens "
        "the heuristic relative to the cost, and A* then expands more, not less.",
        "",
    ]


# -------------------------------------------------------------------- figure 7
def _states(view: View) -> list[str]:
    p = view.protocol
    figures = view.tables["figures"]
    names = [f"fig7-state{state}" for state in (1, 2, 3)]
    paths = [_figure_path(view, n) for n in names]
    robot1 = _figure_path(view, "fig7-robot1")
    obstacles = _figure_path(view, "fig7a-obstacles")
    written = {int(s["state"]): s for s in view.published["states"]}
    lines = [
        "## Figure 7: the map and the three collision states",
        "",
        f"Map {figures['map_index']} of the {figures['ratio_percent']} % stream, the map of "
        "Figures 7 to 9: of Table 1's maps without corner cutting, the first on which the "
        "three weight pairs take the most distinct paths (distinct paths per map: "
        f"{', '.join(str(d) for d in figures['distinct_paths'])}). Drawn by `paper/figures.py` "
        "with a line around every cell (obstacle black, fatal dark red, danger, caution and "
        "safe lighter and lighter; row 0 at the bottom); each legend lists only what its "
        "picture holds.",
        "",
        *_table(
            [
                "state",
                "paper (section 4.1): fatal / dangerous / free",
                "core: fatal / danger / caution",
                "danger / caution cells of this map",
            ],
            [
                [
                    f"{state}",
                    f"{written[state]['fatal']} / {written[state]['dangerous']} / "
                    f"{written[state]['free']}",
                    core,
                    f"{path['zone_cells']['danger']} / {path['zone_cells']['caution']}",
                ]
                for state, core, path in zip(
                    (1, 2, 3),
                    (
                        "D <= Ri / D <= Rw / D <= 1.5 Rw",
                        "D <= Rw / D <= 1.5 Rw / D <= 2 Rw",
                        "D <= Rw / D <= 2 Rw / D <= 3 Rw",
                    ),
                    paths,
                    strict=True,
                )
            ],
        ),
        "| 7a: the obstacles | state 1 | state 2 | state 3 | state 2, a round robot of "
        "radius one cell |",
        "|---|---|---|---|---|",
        "| "
        + " | ".join(
            _image(n, a)
            for n, a in (
                ("fig7a-obstacles", "Figure 7a: the obstacle map"),
                *((n, n) for n in names),
                ("fig7-robot1", "state 2, round robot of one cell"),
            )
        )
        + " |",
        f"| {obstacles['zone_cells']['obstacle']} obstacle cells, start and goal marked | "
        + " | ".join(
            f"{x['zone_cells']['fatal']} fatal, {x['zone_cells']['danger']} danger, "
            f"{x['zone_cells']['caution']} caution"
            for x in (*paths, robot1)
        )
        + " |",
        "",
        "With this page's robot (a square of one cell, Rw = 0.71 cells) no cell centre but an "
        "obstacle's lies within Rw, so no panel but the last has a fatal cell; state 1's "
        "danger zone (`Ri < D <= Rw`, 0.5 to 0.71 cells) holds no cell centre either, so in "
        "state 1 the danger-only reading is always 0. The last panel's robot (Rw = 1 cell) "
        "makes every cell beside an obstacle fatal.",
        "",
        f"**This method against traditional A* in each state** ({p.figure_ratio} %, "
        f"{p.maps_per_ratio} maps; the Euclidean heuristic). `1-written` and `3-written` are "
        "states 1 and 3 as section 4.1 writes them; `2-worded` is state 2 with section "
        "4.2.1's values given to the zones its words name ([method notes](#method-notes-"
        "checked-against-the-papers-text)). Beside / touching: path cells with an obstacle "
        "among their 4 / 8 neighbours, the same in every state. Must expand: cells with "
        "`g* + h < C*`, which any A* with this heuristic expands. The paper publishes no "
        "numbers per collision state, only its judgements (see the verdicts).",
        "",
    ]
    rows = []
    for cutting in (False, True):
        for block in view.settings[cutting]["states"]:
            base, mine = View.row(block, "traditional"), View.row(block, "method")
            must = block["bounds"]["must_expand"]
            rows.append(
                [
                    f"{block['state']}",
                    "on" if cutting else "off",
                    f"{_num(base['length_cm'], 2)} → {_num(mine['length_cm'], 2)}",
                    f"{_num(base['dangerous_pct'])} → {_num(mine['dangerous_pct'])}",
                    f"{_num(base['side_pct'])} → {_num(mine['side_pct'])}",
                    f"{_num(base['next_pct'])} → {_num(mine['next_pct'])}",
                    f"{_num(base['turns'])} → {_num(mine['turns'])}",
                    f"{_num(base['expanded'])} → {_num(mine['expanded'])}",
                    f"{_num(must['traditional'][0])} → {_num(must['method'][0])}",
                ]
            )
    lines += _table(
        [
            "state",
            "corner cutting",
            "length [cm]",
            "dangerous % (danger)",
            "beside %",
            "touching %",
            "turns",
            "expanded",
            "must expand",
        ],
        rows,
    )
    return lines


# ---------------------------------------------------------------- tables 1-3
def _identical(view: View, names: Sequence[str]) -> list[str]:
    """Sentences naming the pictures of ``names`` that show the very same path as an
    earlier picture (of this figure or an earlier one)."""
    out = []
    for name in names:
        path = _figure_path(view, name)
        other = path.get("same_as")
        if not isinstance(other, str):
            continue
        twin = _figure_path(view, other)
        head = (
            f"`{name}.png` shows the very same cells as `{other}.png`, so the two pictures "
            "are identical"
        )
        if path["planner"] == twin["planner"]:
            out.append(f"{head}: the same planner, drawn again.")
            continue
        same_cost = math.isclose(path["cost"], twin["cost"], rel_tol=1e-9)
        out.append(
            f"{head}: {view.labels[path['planner']]} and {view.labels[twin['planner']]} take "
            "one path on this map"
            + (
                " at one cost (the same weights)."
                if same_cost
                else f"; only its cost differs, {_num(path['cost'], 4)} against "
                f"{_num(twin['cost'], 4)} (each in its own weights)."
            )
        )
    return out


def _figure_grid(view: View, names: Sequence[str], heads: Sequence[str]) -> list[str]:
    return [
        "| " + " | ".join(heads) + " |",
        "|" + "---|" * len(names),
        "| " + " | ".join(_image(n, h) for n, h in zip(names, heads, strict=True)) + " |",
        "| " + " | ".join(_caption(_figure_path(view, n)) for n in names) + " |",
        "",
    ]


def _table1(view: View) -> list[str]:
    p = view.protocol
    lines = [
        "## Table 1 and Figure 8: the weights mu1 / mu2",
        "",
        f"Obstacle ratio {p.figure_ratio} %, means over {p.maps_per_ratio} maps (the same "
        "maps as Table 3's 20 % rows).",
        "",
    ]
    for cutting in (False, True):
        lines += _side_by_side(view, "table1", cutting)
    lines += _units_note()
    for cutting in (False, True):
        block = view.block(cutting, p.figure_ratio)
        rows = [["traditional A*", "Euclidean", *_metric_cells(View.row(block, "traditional"))]]
        for heuristic, name in (("euclidean", "Euclidean"), ("model", "model")):
            for pair, key in mu_pair_keys(p, heuristic):
                rows.append(
                    [f"{pair[0]:g} / {pair[1]:g}", name, *_metric_cells(View.row(block, key))]
                )
        lines += [f"**All our measures, {_cutting(cutting)}**", "", OUR_MEASURES_NOTE, ""]
        lines += _table(["mu1 / mu2", "heuristic", *METRIC_COLUMNS], rows)
    pairs = mu_pair_keys(p, "euclidean")
    trend_rows = []
    for cutting in (False, True):
        block = view.block(cutting, p.figure_ratio)
        for a, b in itertools.combinations(pairs, 2):
            small_key, big_key = a[1], b[1]
            v = View.trend(block, big_key, small_key)
            trend_rows.append(
                [
                    f"{b[0][0]:g} against {a[0][0]:g}",
                    "on" if cutting else "off",
                    f"{v['shorter']} / {v['same_length']} / {v['longer']}",
                    f"{v['fewer_dangerous']} / {v['more_dangerous']}",
                    f"{v['fewer_expanded']} / {v['more_expanded']}",
                ]
            )
    lines += [
        "**The trend, per map** (the larger mu1 against the smaller, counts of maps; the "
        "paper's Table 1 has means only, in the side-by-side tables above):",
        "",
        *_table(
            [
                "mu1",
                "corner cutting",
                "shorter / same / longer",
                "fewer / more dangerous (danger)",
                "fewer / more expanded",
            ],
            trend_rows,
        ),
        "**Figure 8**: the paths of the three weight pairs (Euclidean heuristic) on the "
        "figure map.",
        "",
    ]
    for cutting in (False, True):
        names = [figure8_name(pair[0], cutting) for pair in p.mu_pairs]
        heads = [f"{a:g} / {b:g}, {_cutting(cutting)}" for a, b in p.mu_pairs]
        lines += _figure_grid(view, names, heads)
        lines += [*_identical(view, names), ""]
    return lines


def _table2(view: View) -> list[str]:
    p = view.protocol
    a = view.planners["weighted-length"]["gamma"]
    lines = [
        "## Table 2 and Figure 9: the algorithms",
        "",
        f"Obstacle ratio {p.figure_ratio} %, means over {p.maps_per_ratio} maps. The paper "
        "compares with references [37] (Li C., 2023) and [38] (Likhachev M.), as its "
        "figures file names them; their algorithms are not re-implemented here. Two named "
        "stand-ins take their rows, for what they show, not as those algorithms: **stand-in "
        f"A**, weighted A* on length only (`mu1 = 1, mu2 = 0, gamma = {a:g}`: a heuristic "
        "weighted past admissibility, which trades optimality for fewer expansions), on "
        "[37]'s row; **stand-in B**, this method with `gamma = 1` (its heuristic weighted "
        "as traditional A*'s), on [38]'s.",
        "",
    ]
    for cutting in (False, True):
        lines += _side_by_side(view, "table2", cutting)
    lines += [*_units_note(), STAND_IN_NOTE, ""]
    for cutting in (False, True):
        block = view.block(cutting, p.figure_ratio)
        rows = []
        for key in (
            "traditional",
            "traditional-model",
            "method",
            "method-model",
            "weighted-length",
            "weighted-method",
        ):
            row = View.row(block, key)
            planner = view.planners[key]
            gamma = planner["gamma"] if planner["gamma"] is not None else planner["mu1"]
            rows.append([view.labels[key], f"{gamma:g}", *_metric_cells(row)])
            if planner["baseline"]:
                base = View.row(block, planner["baseline"])
                rows.append(["change", "", *_change_cells(row, base)])
        lines += [f"**All our measures, {_cutting(cutting)}**", "", OUR_MEASURES_NOTE, ""]
        lines += _table(["planner", "gamma", *METRIC_COLUMNS], rows)
    lines += [
        "The change is against traditional A* with the same heuristic (for the stand-ins: "
        "the Euclidean one).",
        "",
        "**Figure 9**: traditional A*, this method and the two stand-ins on the figure map.",
        "",
    ]
    for cutting in (False, True):
        names = [figure9_name(key, cutting) for key in FIGURE9_PLANNERS]
        heads = [f"{view.labels[key]}, {_cutting(cutting)}" for key in FIGURE9_PLANNERS]
        lines += _figure_grid(view, names, heads)
        lines += [*_identical(view, names), ""]
    return lines


def _table3(view: View) -> list[str]:
    p = view.protocol
    lines = [
        "## Table 3 and Figure 10: obstacle ratios",
        "",
        f"Means over {p.maps_per_ratio} maps per ratio; the paper's Euclidean heuristic.",
        "",
    ]
    for cutting in (False, True):
        lines += _side_by_side(view, "table3", cutting)
    lines += [*_units_note(), STAND_IN_NOTE, ""]
    for cutting in (False, True):
        rows = []
        for ratio in p.ratios_percent:
            block = view.block(cutting, ratio)
            base, mine = View.row(block, "traditional"), View.row(block, "method")
            rows.append([f"{ratio} %", "traditional A*", *_metric_cells(base)])
            rows.append([f"{ratio} %", "this method", *_metric_cells(mine)])
            rows.append([f"{ratio} %", "change", *_change_cells(mine, base)])
        lines += [f"**All our measures, {_cutting(cutting)}**", "", OUR_MEASURES_NOTE, ""]
        lines += _table(["ratio", "planner", *METRIC_COLUMNS], rows)
    rows = []
    for cutting, block in view.blocks():
        versus = View.versus(block, "method")
        model = View.versus(block, "method-model")
        rows.append(
            [
                f"{block['ratio_percent']} %",
                "on" if cutting else "off",
                f"{versus['shorter']} / {versus['same_length']} / {versus['longer']}",
                f"{versus['fewer_dangerous']} / {versus['more_dangerous']}",
                f"{versus['fewer_grey']} / {versus['more_grey']}",
                f"{versus['fewer_turns']} / {versus['more_turns']}",
                f"{versus['fewer_expanded']} / {versus['more_expanded']}",
                f"{model['fewer_expanded']} / {model['more_expanded']}",
                f"{versus['time_faster']}",
                _num(versus["time_ratio"], 2),
            ]
        )
    lines += [
        "**Per map**, this method against traditional A* (counts of maps; expansions also "
        "with the model heuristic on both). The paper publishes no per-map numbers.",
        "",
        *_table(
            [
                "ratio",
                "corner cutting",
                "shorter / same / longer",
                "fewer / more dangerous (danger)",
                "fewer / more dangerous (danger + caution)",
                "fewer / more turns",
                "fewer / more expanded",
                "fewer / more expanded, model heuristic",
                "faster",
                "time ratio (median)",
            ],
            rows,
        ),
        "**Figure 10**: the metrics against the obstacle ratio, ours as lines (solid without "
        "corner cutting, dashed with it), the paper's Table 3 values as open squares on a "
        "dotted line. The paper's times are seconds of another machine and language, so they "
        "have their own axis (right); the paper publishes no expansions and sets one "
        "reading of dangerous nodes, drawn over our danger-only panel. The paper's [37] and "
        "[38] rows are in the table above, not drawn.",
        "",
        _image("fig10", "Figure 10: metrics against the obstacle ratio, with the paper's"),
        "",
    ]
    return lines


# ------------------------------------------------------------------- analyses
def _danger_levels(view: View) -> list[str]:
    p = view.protocol
    rows = []
    for cutting, block in view.blocks():
        ratio = block["ratio_percent"]
        b = block["bounds"]
        paper_t = view.paper_row("table3", "traditional", ratio)
        paper_m = view.paper_row("table3", "method", ratio)
        rows.append(
            [
                f"{ratio} %",
                "on" if cutting else "off",
                f"{_paper(paper_t['dangerous_pct'], 'dangerous_pct')} → "
                f"{_paper(paper_m['dangerous_pct'], 'dangerous_pct')}",
                f"{_num(paper_t['dangerous_pct'] / 100 * (paper_t['length_cm'] + 1))} → "
                f"{_num(paper_m['dangerous_pct'] / 100 * (paper_m['length_cm'] + 1))}",
                f"{_num(View.row(block, 'traditional')['dangerous_pct'])} → "
                f"{_num(View.row(block, 'method')['dangerous_pct'])}",
                f"{_num(View.row(block, 'traditional')['dangerous_nodes'])} → "
                f"{_num(View.row(block, 'method')['dangerous_nodes'])}",
                f"{_num(b['fewest_danger'])} ({b['fewest_danger_range'][0]} to "
                f"{b['fewest_danger_range'][1]})",
                _num(b["danger_cells_pct"]),
            ]
        )
    return [
        "## Why the danger levels differ",
        "",
        "The paper's dangerous-node shares are a few percent; ours are tens of percent. The "
        "fewest danger cells any path from start to goal has (a Dijkstra that counts danger "
        "cells, `paper/analysis.py`, checked against scipy's) shows that this is not the "
        "planner: on uniform random maps with this page's robot and zones no path gets near "
        "the paper's levels, because at 20 % more than half of the free cells are beside an "
        f"obstacle's side. The paper's count of nodes is at most its share times (L + 1), L "
        f"its length in cm. Means over the {p.maps_per_ratio} maps of each block; traditional "
        "A* → this method.",
        "",
        *_table(
            [
                "ratio",
                "corner cutting",
                "paper: dangerous %",
                "paper: dangerous nodes, at most",
                "ours: dangerous % (danger)",
                "ours: danger nodes",
                "fewest danger nodes of any path (range over maps)",
                "free cells in zone danger %",
            ],
            rows,
        ),
        "What would bring such levels within reach is not in the paper's figures file: "
        "maps with large open areas rather than uniform random cells, a smaller danger zone, "
        "or a narrower reading of a dangerous node.",
        "",
    ]


def _clearance(view: View) -> list[str]:
    rows = []
    for cutting, block in view.blocks():
        for key in ("traditional", "method"):
            r = View.row(block, key)
            rows.append(
                [
                    f"{block['ratio_percent']} %",
                    "on" if cutting else "off",
                    view.labels[key],
                    _num(r["clearance_cm"], 2),
                    f"{r['touching']} / {r['maps']}",
                    _num(r["side_pct"]),
                    _num(r["next_pct"]),
                    _num(r["corner_cuts"], 1),
                ]
            )
    return [
        "## How close to obstacles",
        "",
        'The claim that the path "will not be close to the edge or endpoint of the '
        'obstacle", measured: the least clearance of the path (`min_clearance_m`, centre to '
        "the nearest obstacle cell's centre), the maps on which it is one cell (beside an "
        "obstacle), the share of its cells beside an obstacle's side (4 neighbours) or "
        "touching one (8 neighbours), and its diagonal steps past an obstacle's corner (only "
        "possible with corner cutting). Means over the maps. The paper gives no number for "
        "this claim.",
        "",
        *_table(
            [
                "ratio",
                "corner cutting",
                "planner",
                "least clearance [cm]",
                "beside an obstacle (maps)",
                "beside %",
                "touching %",
                "steps past a corner",
            ],
            rows,
        ),
    ]


def _expansions(view: View) -> list[str]:
    rows = []
    for cutting, block in view.blocks():
        b = block["bounds"]
        t, m = View.row(block, "traditional"), View.row(block, "method")
        must = b["must_expand"]
        rows.append(
            [
                f"{block['ratio_percent']} %",
                "on" if cutting else "off",
                _num(b["free_cells"], 0),
                f"{_num(t['expanded'])} ({_num(must['traditional'][0])} to "
                f"{_num(must['traditional'][1])})",
                f"{_num(m['expanded'])} ({_num(must['method'][0])} to {_num(must['method'][1])})",
                f"{m['expanded'] / t['expanded']:.2f}",
                f"{100 * m['expanded'] / b['free_cells']:.0f} %",
            ]
        )
    return [
        "## Why this method expands more",
        "",
        "Beside each planner's expansions, the cells any A* with its heuristic must expand "
        "(`g* + h < C*`, whatever the order of ties) to those it may expand (`<= C*`), from "
        "a Dijkstra over the same graph apart from the core (`paper/analysis.py`). This "
        f"method expands at most {_excess(view, 'method')} more than it must, traditional "
        f"A* at most {_excess(view, 'traditional')} (cells at `f = C*`, which the order of "
        "ties decides), so the tie-break is not the cause. This "
        "method must expand most of the map because its heuristic (`mu1 * d`) leaves out the "
        "collision cost that every path here pays; traditional A* with corner cutting must "
        "expand few because its straight-line heuristic is then nearly its cost. The ratio "
        "with corner cutting is large because its denominator is small. The paper publishes "
        "no expansions.",
        "",
        *_table(
            [
                "ratio",
                "corner cutting",
                "free cells",
                "traditional A*: expanded (must to may)",
                "this method: expanded (must to may)",
                "ratio",
                "this method's share of free cells",
            ],
            rows,
        ),
    ]


def _growth(view: View) -> list[str]:
    ratios = view.protocol.ratios_percent
    rows = []
    series = (
        (
            "paper",
            view.paper_series("traditional", "length_cm"),
            view.paper_series("traditional", "turns"),
        ),
        (
            "ours, without corner cutting",
            view.series(False, "traditional", "length_cm"),
            view.series(False, "traditional", "turns"),
        ),
        (
            "ours, with corner cutting",
            view.series(True, "traditional", "length_cm"),
            view.series(True, "traditional", "turns"),
        ),
    )
    for label, length, turns in series:
        rows.append(
            [
                label,
                _arrow(length, 2),
                f"x{length[-1] / length[0]:.2f} (+{length[-1] - length[0]:.2f} cm)",
                _arrow(turns),
                f"x{turns[-1] / turns[0]:.2f}",
            ]
        )
    growth = {
        label: (length[-1] / length[0], turns[-1] / turns[0]) for label, length, turns in series
    }
    paper, no_cut, cut = (
        growth["paper"],
        growth["ours, without corner cutting"],
        growth["ours, with corner cutting"],
    )
    nearer = "without" if abs(paper[0] - no_cut[0]) < abs(paper[0] - cut[0]) else "with"
    turns_between = min(no_cut[1], cut[1]) <= paper[1] <= max(no_cut[1], cut[1])
    return [
        "## The growth with p",
        "",
        f"Traditional A*'s length and turns from {ratios[0]} % to {ratios[-1]} % obstacles, the "
        f"paper's Table 3 beside ours. The paper's length grows x{paper[0]:.2f}, nearer ours "
        f"{nearer} corner cutting (x{no_cut[0]:.2f} without, x{cut[0]:.2f} with)"
        + (
            f"; its turns (x{paper[1]:.2f}) lie between ours and tell the two settings apart "
            "no better."
            if turns_between
            else f"; its turns grow x{paper[1]:.2f}."
        ),
        "",
        *_table(["", "length [cm]", "growth", "turns", "growth"], rows),
    ]


def _solvable(view: View) -> list[str]:
    p = view.protocol
    rows = []
    for ratio in p.ratios_percent:
        cells = [f"{ratio} %"]
        for cutting in (False, True):
            s = next(x for x in view.settings[cutting]["solvable"] if x["ratio_percent"] == ratio)
            cells += [f"{s['solvable_in_pool']} of {s['pool']}", f"{s['tried']}"]
        rows.append(cells)
    return [
        "## Solvable maps",
        "",
        "A map is solvable when a path joins the start to the goal (the same for every planner "
        "of a setting). The paper's figures file says nothing of unsolvable maps.",
        "",
        *_table(
            [
                "ratio",
                "solvable without corner cutting",
                f"maps tried for {p.maps_per_ratio}",
                "solvable with corner cutting",
                f"maps tried for {p.maps_per_ratio}",
            ],
            rows,
        ),
        "Without corner cutting a diagonal step needs both orthogonal cells free, so a map is "
        "solvable exactly when a 4-connected path joins the corners; with corner cutting, "
        "when an 8-connected one does.",
        "",
    ]


def _across(view: View) -> list[str]:
    p = view.protocol
    rows = []
    for ratio in p.ratios_percent:
        block = view.block(False, ratio)
        trad = View.row(block, "traditional")["length_cm"]
        four = View.row(block, "traditional-4")["length_cm"]
        mine = View.row(block, "method")["length_cm"]
        cut = View.row(block, "method-cut")["length_cm"]
        paper_t = view.paper_row("table3", "traditional", ratio)["length_cm"]
        paper_m = view.paper_row("table3", "method", ratio)["length_cm"]
        rows.append(
            [
                f"{ratio} %",
                _change(paper_m, paper_t),
                _num(trad, 2),
                _num(four, 2),
                _num(mine, 2),
                _num(cut, 2),
                _change(mine, trad),
                _change(cut, trad),
                _change(mine, four),
                _change(cut, four),
            ]
        )
    return [
        "## Across graphs",
        "",
        "How a shorter path than traditional A*'s could be measured: by searching different "
        "graphs. On the maps solvable without corner cutting (which every one of these "
        "planners solves), mean lengths [cm], with the paper's change of length (Table 3, "
        "this method against traditional A*) beside ours:",
        "",
        *_table(
            [
                "ratio",
                "paper: this method vs trad.",
                "traditional A*",
                "traditional A*, 4-connected",
                "this method",
                "this method, corner cutting",
                "this method vs trad.",
                "this method (cutting) vs trad.",
                "this method vs trad. 4-conn.",
                "this method (cutting) vs trad. 4-conn.",
            ],
            rows,
        ),
        "Only the comparisons across graphs come near the paper's changes; on the same graph "
        "(the first of our change columns) this method is never shorter. This is what the "
        "numbers allow, not a claim about what the paper did.",
        "",
    ]


def _choose(view: View) -> list[str]:
    p = view.protocol
    off = view.block(False, p.figure_ratio)
    on = view.block(True, p.figure_ratio)
    trad_off, trad_on = View.row(off, "traditional"), View.row(on, "traditional")
    mine_off, model_off = View.row(off, "method"), View.row(off, "method-model")
    weighted = View.row(off, "weighted-method")
    pairs = mu_pair_keys(p, "euclidean")
    first, last = View.row(off, pairs[0][1]), View.row(off, pairs[-1][1])
    return [
        "## What to choose",
        "",
        "- **Corner cutting off** (`corner_cutting=False`, the default) for a robot of real "
        "size: a diagonal step between two blocked cells passes the robot's body over their "
        f"corners. At {p.figure_ratio} % traditional A* with it spends "
        f"{_num(trad_on['dangerous_pct'])} % of its nodes in danger, against "
        f"{_num(trad_off['dangerous_pct'])} % without. Turn it on only to compare with codes "
        "that cut corners.",
        "- **The `model` heuristic** (the default) rather than the paper's Euclidean one: "
        "both are admissible, so both return a least-cost path (equal-cost paths may "
        f"differ by their ties), and it expands {_num(model_off['expanded'])} "
        f"cells instead of {_num(mine_off['expanded'])} at {p.figure_ratio} %.",
        "- **`gamma` left at `mu1`** (`None`). A larger one searches less but throws the "
        f"safety away: stand-in B (`gamma = 1`) expands {_num(weighted['expanded'])} cells "
        f"but {_num(weighted['dangerous_pct'])} % of its nodes are in danger, against "
        f"{_num(mine_off['dangerous_pct'])} % for this method and "
        f"{_num(trad_off['dangerous_pct'])} % for traditional A*.",
        f"- **The weights**: from {p.mu_pairs[0][0]:g}/{p.mu_pairs[0][1]:g} to "
        f"{p.mu_pairs[-1][0]:g}/{p.mu_pairs[-1][1]:g} the length goes "
        f"{_num(first['length_cm'], 2)} → {_num(last['length_cm'], 2)} cm and the danger-only "
        f"reading {_num(first['dangerous_pct'])} → {_num(last['dangerous_pct'])} % (Table 1): "
        "a larger mu2 buys distance from obstacles with length; "
        f"{p.method_mu[0]:g}/{p.method_mu[1]:g} (the paper's choice and the core's default) "
        "lies between.",
        "- **Collision state 2** (the default) or 3 for more room; with a robot smaller "
        "than a cell, state 1 has no danger cells at all.",
        "",
    ]


def _timing(view: View) -> list[str]:
    p = view.protocol
    run: dict[str, Any] = view.tables.get("run", {})
    floor = run.get("search_floor_us")
    return [
        "## Timings",
        "",
        f"A time is the median of {p.repeats} runs of one search (`metrics.search_ms`, the "
        "CPGM build excluded), with the runs of all planners interleaved map by map, and a "
        "table's time the mean of those medians over its maps. They hold for the machine and "
        "the run named at the top of this page: only ratios within one run mean something, "
        "the drift test ignores them, and a faster search kernel will move them while the "
        "expansions stay."
        + (
            f" A search that expands a single cell (start = goal) takes {_num(floor, 1)} µs "
            "here: on 20 x 20 maps much of every time above is the call itself, and the "
            "expansions are the fairer measure of the search's work."
            if floor is not None
            else ""
        ),
        "",
    ]


SECTIONS: tuple[Callable[[View], list[str]], ...] = (
    _header,
    _sources,
    _abstract,
    _verdicts,
    _protocol,
    _method_notes,
    _inconsistencies,
    _states,
    _table1,
    _table2,
    _table3,
    _danger_levels,
    _clearance,
    _expansions,
    _growth,
    _solvable,
    _across,
    _choose,
    _timing,
)


def render_markdown(tables: Tables) -> str:
    """The whole of docs/paper.md."""
    view = View(tables)
    lines: list[str] = []
    for section in SECTIONS:
        lines += section(view)
    return "\n".join(lines).rstrip() + "\n"
