"""The paper's own published numbers, as data, so that the page can set them beside ours.

Copied by hand from the paper's text (Tables 1 to 3, the abstract's four
percentages, section 4.1's collision states and section 5's limits), as
``docs/paper/paper-figures.md`` gives them; ``tests/paper/test_published.py``
parses that file on its own and fails when a number here differs from it.

Units are the paper's: lengths in cm on 1 cm cells, search times in seconds of
MATLAB 2020b on an Intel Core i7, dangerous nodes in percent of the path's
nodes (a share the paper does not define further), turns as counts.

>>> [row.length_cm for row in TABLE1]
[38.62, 30.75, 31.08, 33.43]
>>> round(change_pct(ABSTRACT[1].before, ABSTRACT[1].after), 2)
-19.52
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

__all__ = [
    "ABSTRACT",
    "FIGURES_FILE",
    "LIMITS",
    "METRICS",
    "OURS",
    "STAND_INS",
    "STATES",
    "TABLE1",
    "TABLE2",
    "TABLE3",
    "ZONE_VALUES",
    "AbstractClaim",
    "Limit",
    "PublishedRow",
    "StateBounds",
    "as_dict",
    "change_pct",
]

FIGURES_FILE = "paper-figures.md"
"""The copy of the shared file of the paper's figures, in ``docs/paper/``."""

METRICS: tuple[str, ...] = ("length_cm", "search_time_s", "dangerous_pct", "turns")
"""The paper's four metrics, by the names of :class:`PublishedRow`'s fields."""


@dataclass(frozen=True, slots=True)
class PublishedRow:
    """One row of one of the paper's tables."""

    key: str
    """``traditional``, ``mu-0.2``, ``method``, ``mu-0.4``, ``ref37`` or ``ref38``."""
    label: str
    """The row's name as the paper's table writes it."""
    length_cm: float
    search_time_s: float
    dangerous_pct: float
    turns: int
    ratio_percent: int = 20
    """Obstacle ratio [%]; Tables 1 and 2 are the 20 % map(s)."""


@dataclass(frozen=True, slots=True)
class AbstractClaim:
    """One of the abstract's four percentages and the p = 20 % values it comes from."""

    metric: str
    """A field of :class:`PublishedRow`."""
    claim: str
    """What the abstract says, shortened."""
    percent: float
    """The stated reduction [%], positive."""
    before: float
    """Traditional A*'s value."""
    after: float
    """This method's value."""


@dataclass(frozen=True, slots=True)
class StateBounds:
    """One collision state of section 4.1, as written (the readable clauses)."""

    state: int
    fatal: str
    dangerous: str
    free: str


@dataclass(frozen=True, slots=True)
class Limit:
    """One of section 5's own limits (future work), quoted."""

    number: int
    quote: str


def change_pct(before: float, after: float) -> float:
    """Relative change from ``before`` to ``after`` [%], signed."""
    return (after - before) / before * 100.0


TABLE1: tuple[PublishedRow, ...] = (
    PublishedRow("traditional", "traditional A*", 38.62, 0.12453, 7.8, 15),
    PublishedRow("mu-0.2", "this method, mu1 = 0.2, mu2 = 0.8", 30.75, 0.09630, 4.3, 11),
    PublishedRow("method", "this method, mu1 = 0.3, mu2 = 0.7", 31.08, 0.10361, 2.4, 8),
    PublishedRow("mu-0.4", "this method, mu1 = 0.4, mu2 = 0.6", 33.43, 0.11497, 2.1, 9),
)
"""Section 4.2.1, Table 1: the weighting coefficients."""

TABLE2: tuple[PublishedRow, ...] = (
    PublishedRow("traditional", "traditional A*", 38.62, 0.12453, 7.8, 15),
    PublishedRow("ref37", "reference [37] (Li C., 2023)", 33.26, 0.11004, 6.7, 12),
    PublishedRow("ref38", "reference [38] (Likhachev M.)", 36.47, 0.11046, 6.9, 13),
    PublishedRow("method", "this method", 31.08, 0.10361, 2.4, 8),
)
"""Section 4.2.2, Table 2: the algorithms, on Table 1's map."""

TABLE3: tuple[PublishedRow, ...] = (
    PublishedRow("traditional", "traditional A*", 34.57, 0.08761, 6.3, 11, 10),
    PublishedRow("traditional", "traditional A*", 38.62, 0.12453, 7.8, 15, 20),
    PublishedRow("traditional", "traditional A*", 45.18, 0.27164, 12.4, 23, 30),
    PublishedRow("traditional", "traditional A*", 50.09, 0.38542, 18.3, 31, 40),
    PublishedRow("ref37", "reference [37]", 30.81, 0.07732, 5.1, 10, 10),
    PublishedRow("ref37", "reference [37]", 33.26, 0.11004, 6.7, 12, 20),
    PublishedRow("ref37", "reference [37]", 38.07, 0.26458, 9.4, 22, 30),
    PublishedRow("ref37", "reference [37]", 45.93, 0.37946, 16.3, 30, 40),
    PublishedRow("ref38", "reference [38]", 33.19, 0.08845, 5.7, 9, 10),
    PublishedRow("ref38", "reference [38]", 36.47, 0.11046, 6.9, 13, 20),
    PublishedRow("ref38", "reference [38]", 44.84, 0.25431, 10.8, 21, 30),
    PublishedRow("ref38", "reference [38]", 49.33, 0.33546, 17.6, 29, 40),
    PublishedRow("method", "this method", 30.05, 0.06213, 1.1, 6, 10),
    PublishedRow("method", "this method", 31.08, 0.10361, 2.4, 8, 20),
    PublishedRow("method", "this method", 34.16, 0.24687, 5.9, 11, 30),
    PublishedRow("method", "this method", 41.67, 0.33418, 14.3, 15, 40),
)
"""Section 4.2.3, Table 3: the obstacle ratios (10 random maps each, averages)."""

ABSTRACT: tuple[AbstractClaim, ...] = (
    AbstractClaim("dangerous_pct", "dangerous-node percentage decreased", 69.23, 7.8, 2.4),
    AbstractClaim("length_cm", "path length shortened", 19.52, 38.62, 31.08),
    AbstractClaim("search_time_s", "search time reduced", 16.8, 0.12453, 0.10361),
    AbstractClaim("turns", "turns reduced", 46.67, 15, 8),
)
"""The abstract's four percentages, all from the p = 20 % row against traditional A*."""

STATES: tuple[StateBounds, ...] = (
    StateBounds(1, "Ra <= D < Ri", "Ri <= D < Rw", "Rw < D"),
    StateBounds(2, "D <= Rw", "Rw < D < 1.5 Rw", "1.5 Rw < D < 2 Rw"),
    StateBounds(3, "D <= Rw", "Rw < D < 2 Rw", "2 Rw < D < 4 Rw"),
)
"""Section 4.1's three collision states (Figure 7), the readable clauses as written."""

ZONE_VALUES: dict[str, float] = {"fatal": 0.8, "dangerous": 0.5, "free": 0.3}
"""Section 4.2.1's zone probabilities m_i, by the zone names the paper gives them."""

LIMITS: tuple[Limit, ...] = (
    Limit(
        1,
        "Only applicable to static mobile robot navigation scenarios and cannot avoid "
        "dynamic obstacles.",
    ),
    Limit(2, "Still needs to be improved in terms of running speed."),
)
"""Section 5: the paper's own limits (future work)."""

OURS: dict[str, str] = {
    "traditional": "traditional",
    "mu-0.2": "mu-0.2",
    "method": "method",
    "mu-0.4": "mu-0.4",
    "ref37": "weighted-length",
    "ref38": "weighted-method",
}
"""The planner of ours set beside each of the paper's rows. The references' rows get
the stand-ins, which are not the references' algorithms: no difference is computed
for them."""

STAND_INS: frozenset[str] = frozenset({"ref37", "ref38"})


def as_dict() -> dict[str, Any]:
    """Everything above as JSON values, for ``docs/paper/tables.json``."""
    return {
        "table1": [asdict(r) for r in TABLE1],
        "table2": [asdict(r) for r in TABLE2],
        "table3": [asdict(r) for r in TABLE3],
        "abstract": [asdict(c) for c in ABSTRACT],
        "states": [asdict(s) for s in STATES],
        "zone_values": dict(ZONE_VALUES),
        "limits": [asdict(x) for x in LIMITS],
        "ours": dict(OURS),
    }
