"""The protocol of the paper's section 4.2.3 as this project reads it, and its maps.

Each obstacle ratio ``p`` has its own endless stream of maps: map ``index`` of
ratio ``p`` is drawn from ``numpy.random.default_rng([seed, p, index])``, so any
map can be rebuilt on its own, and adding a ratio or a map changes no other.
A map has exactly ``round(p * H * W)`` obstacle cells, drawn uniformly among
the cells other than the start and the goal (which stay free).

>>> protocol = Protocol()
>>> grid = obstacle_grid(protocol, 20, 0)
>>> int(grid.sum()), grid.shape, int(grid[protocol.start]), int(grid[protocol.goal])
(80, (20, 20), 0, 0)
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

import cpgm

__all__ = ["VARIANTS", "Protocol", "State", "costmap", "obstacle_grid", "occupancy"]

Cell = tuple[int, int]
State = int | str
"""A collision state 1, 2 or 3 (the core's presets), or the name of a variant."""

VARIANTS: dict[str, tuple[str, float, float, tuple[float, float, float] | None]] = {
    "1-written": ("inscribed", 1.0, 1.0, None),
    "3-written": ("circumscribed", 2.0, 4.0, None),
    "2-worded": ("circumscribed", 1.5, 2.0, (0.5, 0.3, 0.0)),
}
"""Readings of the paper's text that differ from the core's presets, by name:
``(fatal_radius, danger_factor, safe_factor, zone_values or None for the protocol's)``.

- ``1-written``: state 1 as section 4.1 writes it, free (safe here) from ``Rw`` on,
  with no band between ``Rw`` and ``1.5 Rw``;
- ``3-written``: state 3 as section 4.1 writes it, its free zone out to ``4 Rw``
  (the core's preset stops the caution zone at ``3 Rw``);
- ``2-worded``: state 2 with section 4.2.1's values given to the zones its words name:
  0.5 to the dangerous zone, 0.3 to the free zone (``1.5 Rw`` to ``2 Rw``, caution
  here) and 0, formula 4's value, beyond ``2 Rw``. Its 0.8 for the fatal zone has
  no cell to go to: with this robot no cell centre but an obstacle's lies within Rw.
"""


@dataclass(frozen=True, slots=True)
class Protocol:
    """Everything the experiments depend on; the tables are a function of it alone.

    Attributes
    ----------
    seed : int
        Base seed of every map stream.
    size : int
        Maps are ``size x size`` cells.
    resolution_m : float
        Cell edge [m]: 1 cm.
    ratios_percent : tuple of int
        Obstacle ratios [% of all cells].
    maps_per_ratio : int
        Solvable maps per ratio and corner-cutting setting that the tables average.
    pool : int
        Maps per ratio whose solvability is counted (the solvable-maps table).
    figure_ratio : int
        The ratio of Tables 1 and 2 and of Figures 7 to 9 [%].
    inscribed_m, circumscribed_m : float
        The robot: a square exactly one cell in size, ``Ri`` half a cell and ``Rw``
        half its diagonal [m].
    collision_state : int
        The collision state (1, 2 or 3, :meth:`cpgm.CpgmParams.collision_state`)
        of every table but the one comparing the states.
    zone_values : (float, float, float)
        Zoned probabilities of danger, caution and safe cells.
    method_mu : (float, float)
        ``mu1, mu2`` of "this method" in Tables 2 and 3.
    mu_pairs : tuple of (float, float)
        The weights Table 1 compares.
    start, goal : (int, int)
        ``(row, col)`` of the endpoints: opposite corners (row 0 is drawn at the bottom).
    repeats : int
        Timed runs of each search; a time is their median.
    """

    seed: int = 1891
    size: int = 20
    resolution_m: float = 0.01
    ratios_percent: tuple[int, ...] = (10, 20, 30, 40)
    maps_per_ratio: int = 10
    pool: int = 200
    figure_ratio: int = 20
    inscribed_m: float = 0.005
    circumscribed_m: float = 0.005 * math.sqrt(2.0)
    collision_state: int = 2
    zone_values: tuple[float, float, float] = (0.8, 0.5, 0.3)
    method_mu: tuple[float, float] = (0.3, 0.7)
    mu_pairs: tuple[tuple[float, float], ...] = ((0.2, 0.8), (0.3, 0.7), (0.4, 0.6))
    start: Cell = (0, 0)
    goal: Cell = (19, 19)
    repeats: int = 15

    def __post_init__(self) -> None:
        for cell in (self.start, self.goal):
            if not all(0 <= v < self.size for v in cell):
                raise ValueError(f"endpoint {cell} is outside the {self.size}x{self.size} map")
        if self.figure_ratio not in self.ratios_percent:
            raise ValueError("figure_ratio must be one of ratios_percent")

    @classmethod
    def quick(cls, seed: int = 1891) -> Protocol:
        """A smoke run: 3 maps per ratio, a pool of 40, one timed run. Not fit for claims."""
        return cls(seed=seed, maps_per_ratio=3, pool=40, repeats=1)

    @property
    def robot(self) -> cpgm.Robot:
        return cpgm.Robot(self.inscribed_m, self.circumscribed_m)

    def cpgm_params(self, state: State | None = None) -> cpgm.CpgmParams:
        """The zoned CPGM of collision ``state`` or of a variant (default: the protocol's)."""
        if isinstance(state, str):
            fatal_radius, danger, safe, values = VARIANTS[state]
            return cpgm.CpgmParams(
                mode="zoned",
                fatal_radius="inscribed" if fatal_radius == "inscribed" else "circumscribed",
                danger_factor=danger,
                safe_factor=safe,
                zone_values=self.zone_values if values is None else values,
            )
        return cpgm.CpgmParams.collision_state(
            self.collision_state if state is None else state,
            mode="zoned",
            zone_values=self.zone_values,
        )

    def with_repeats(self, repeats: int) -> Protocol:
        return replace(self, repeats=repeats)

    def as_dict(self) -> dict[str, Any]:
        """The protocol as JSON values (tuples become lists)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Protocol:
        """The inverse of :meth:`as_dict`."""
        fields: dict[str, Any] = dict(values)
        fields["ratios_percent"] = tuple(fields["ratios_percent"])
        fields["zone_values"] = tuple(fields["zone_values"])
        fields["method_mu"] = tuple(fields["method_mu"])
        fields["mu_pairs"] = tuple(tuple(pair) for pair in fields["mu_pairs"])
        fields["start"] = tuple(fields["start"])
        fields["goal"] = tuple(fields["goal"])
        return cls(**fields)


def obstacle_grid(protocol: Protocol, ratio_percent: int, index: int) -> npt.NDArray[np.int8]:
    """Map ``index`` of the stream of ``ratio_percent``: ``(size, size)`` of 0 free, 1 occupied."""
    cells = protocol.size * protocol.size
    endpoints = {protocol.start[0] * protocol.size + protocol.start[1]}
    endpoints.add(protocol.goal[0] * protocol.size + protocol.goal[1])
    candidates = np.array([i for i in range(cells) if i not in endpoints], np.int64)
    count = round(ratio_percent / 100.0 * cells)
    rng = np.random.default_rng([protocol.seed, ratio_percent, index])
    # Sorting uniform doubles rather than Generator.choice: random() is the part of
    # numpy's generator least likely to change between releases.
    order = np.argsort(rng.random(candidates.size), kind="stable")
    grid = np.zeros(cells, np.int8)
    grid[candidates[order[:count]]] = 1
    return grid.reshape(protocol.size, protocol.size)


def occupancy(protocol: Protocol, ratio_percent: int, index: int) -> cpgm.OccupancyMap:
    return cpgm.OccupancyMap.from_grid(
        obstacle_grid(protocol, ratio_percent, index), resolution=protocol.resolution_m
    )


def costmap(
    protocol: Protocol, ratio_percent: int, index: int, state: State | None = None
) -> cpgm.Cpgm:
    """The CPGM of map ``index`` of ``ratio_percent`` in collision ``state`` (or a variant)."""
    return cpgm.build_cpgm(
        occupancy(protocol, ratio_percent, index), protocol.robot, protocol.cpgm_params(state)
    )
