"""Figure 10: the metrics against the obstacle ratio, drawn with matplotlib.

The only module of the package that needs matplotlib (the ``docs`` extra, which
``make paper`` installs); nothing else imports it.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib as mpl
from PIL import Image

mpl.use("Agg")  # no display: the charts only ever go to files

import matplotlib.pyplot as plt  # after the backend is chosen

from paper.experiments import Tables
from paper.report import View, value_of

__all__ = ["write_chart"]

PANELS: tuple[tuple[str, str, str | None], ...] = (
    ("length_cm", "path length [cm]", "length_cm"),
    ("time_us", "search time [µs] (median); paper [s] right", "search_time_s"),
    ("dangerous_pct", "dangerous nodes [%], danger only", "dangerous_pct"),
    ("grey_pct", "dangerous nodes [%], danger + caution", None),
    ("turns", "turns", "turns"),
    ("expanded", "expanded cells (paper: none)", None),
)
"""Per panel: our field, the title, and the paper's field drawn over it (None: not drawn)."""
LINES: tuple[tuple[str, str, str], ...] = (
    ("traditional", "traditional A*", "tab:blue"),
    ("method", "this method", "tab:orange"),
)


def _paper_points(tables: Tables, key: str, field: str) -> tuple[list[int], list[float]]:
    """The paper's Table 3 values of ``key`` (its row key) against the obstacle ratio."""
    rows = [r for r in tables["published"]["table3"] if r["key"] == key]
    rows.sort(key=lambda r: int(r["ratio_percent"]))
    return [int(r["ratio_percent"]) for r in rows], [float(r[field]) for r in rows]


def write_chart(tables: Tables, target: Path) -> Path:
    """Six panels, one per metric; ours solid without corner cutting, dashed with it, and
    the paper's published points (Table 3) as open squares on the panels it has."""
    view = View(tables)
    ratios = list(view.protocol.ratios_percent)
    figure, axes = plt.subplots(2, 3, figsize=(10.5, 6.4), dpi=80, sharex=True)
    for axis, (field, title, paper_field) in zip(axes.flat, PANELS, strict=True):
        for key, label, colour in LINES:
            for cutting, style in ((False, "-"), (True, "--")):
                values = [value_of(View.row(view.block(cutting, r), key), field) for r in ratios]
                name = f"{label}, {'with' if cutting else 'no'} corner cutting"
                axis.plot(ratios, values, style, color=colour, marker="o", markersize=3, label=name)
        if paper_field is not None:
            # Seconds of MATLAB are no scale for our microseconds: the paper's times get an
            # axis of their own, on the right.
            where = axis.twinx() if paper_field == "search_time_s" else axis
            for key, label, colour in LINES:
                xs, ys = _paper_points(tables, key, paper_field)
                where.plot(
                    xs,
                    ys,
                    ":",
                    color=colour,
                    marker="s",
                    markersize=6,
                    markerfacecolor="none",
                    label=f"paper: {label}",
                )
            if where is not axis:
                where.tick_params(axis="y", labelsize=8)
        axis.set_title(title, fontsize=10)
        axis.set_xticks(ratios)
        axis.grid(alpha=0.3)
    for axis in axes[-1]:
        axis.set_xlabel("obstacle ratio [%]")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    figure.tight_layout(rect=(0.0, 0.1, 1.0, 1.0))
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    # A palette of 64 colours keeps the antialiased lines and makes the PNG a few
    # times smaller than matplotlib's RGBA one.
    image = Image.open(buffer).convert("RGB").quantize(colors=64)
    target.parent.mkdir(parents=True, exist_ok=True)
    image.save(target, format="PNG", optimize=True)
    return target
