"""The collision probability grid map (CPGM): zones and collision probabilities.

Zones (:class:`cpgm.model.Zone`), with ``D`` the distance from a cell's centre to the
centre of the nearest blocked cell and ``Rw`` the circumscribed radius:

==== ======== =====================================  ========
code name     rule                                   passable
==== ======== =====================================  ========
4    obstacle occupied (or unknown as obstacle)      no
3    fatal    D <= Rw                                no
2    danger   Rw < D <= danger_factor * Rw           yes
1    caution  danger_factor * Rw < D <= safe_factor * Rw  yes
0    safe     D > safe_factor * Rw                   yes
==== ======== =====================================  ========

Boundaries are decided on squared distances in cell units with a relative
tolerance of 1e-9, so that a cell at exactly ``D = Rw`` is fatal at any
resolution despite rounding in ``Rw / resolution``.
"""

from __future__ import annotations

import hashlib
import math
import struct
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from cpgm._kernels import path as path_kernel
from cpgm._kernels import regions
from cpgm._kernels.layers import Layers, ZoneRule, build_layers, passable_minima
from cpgm._validate import number
from cpgm.errors import InvalidInput, NoPath
from cpgm.grid import OccupancyMap
from cpgm.model import ZONE_NAMES, Zone
from cpgm.robot import Robot

__all__ = [
    "Cpgm",
    "CpgmMode",
    "CpgmParams",
    "build_cpgm",
    "build_into",
    "make_cpgm_id",
]

CpgmMode: TypeAlias = Literal["exponential", "zoned"]
FatalRadius: TypeAlias = Literal["circumscribed", "inscribed"]

BOUNDARY_TOLERANCE = 1e-9
_CPGM_ID_MAGIC = b"cpgm.cpgm.v2\x00"


@dataclass(frozen=True, slots=True)
class CpgmParams:
    """How probabilities are assigned.

    Attributes
    ----------
    mode : {"exponential", "zoned"}
        ``exponential`` (paper, formula 4): ``P = exp(-decay * (D - Ri))`` in the
        danger and caution zones, 0 in the safe zone. ``zoned`` (the paper's
        experiments): ``P = zone_values[i]`` for danger, caution, safe.
    danger_factor : float
        ``beta``: the danger zone ends at ``danger_factor * Rw``. ``>= 1``.
    safe_factor : float
        The caution zone ends at ``safe_factor * Rw``. ``>= danger_factor``.
    decay : float or None
        Exponential decay rate [1/m]; ``None`` means ``1 / resolution``, so that
        the exponent counts cells as the paper does.
    zone_values : (float, float, float)
        Zoned-mode probabilities of danger, caution and safe cells, each in [0, 1].
    fatal_radius : {"circumscribed", "inscribed"}
        The fatal zone ends at ``Rw`` (default: the robot touches the obstacle
        in some heading) or at ``Ri`` (it does in every heading).
    """

    mode: CpgmMode = "exponential"
    danger_factor: float = 1.5
    safe_factor: float = 2.0
    decay: float | None = None
    zone_values: tuple[float, float, float] = (0.8, 0.5, 0.3)
    fatal_radius: FatalRadius = "circumscribed"

    def __post_init__(self) -> None:
        if self.mode not in ("exponential", "zoned"):
            raise InvalidInput('mode must be "exponential" or "zoned"', mode=self.mode)
        if self.fatal_radius not in ("circumscribed", "inscribed"):
            raise InvalidInput(
                'fatal_radius must be "circumscribed" or "inscribed"',
                fatal_radius=repr(self.fatal_radius),
            )
        danger = number("danger_factor", self.danger_factor)
        safe = number("safe_factor", self.safe_factor)
        if not (math.isfinite(danger) and math.isfinite(safe) and 1.0 <= danger <= safe):
            raise InvalidInput(
                "factors must satisfy 1 <= danger_factor <= safe_factor",
                danger_factor=danger,
                safe_factor=safe,
            )
        decay = None if self.decay is None else number("decay", self.decay)
        if decay is not None and not (math.isfinite(decay) and decay > 0.0):
            raise InvalidInput("decay must be a finite number > 0 [1/m]", decay=decay)
        try:
            values = tuple(number("zone_values", v) for v in self.zone_values)
        except TypeError as exc:
            raise InvalidInput("zone_values must be three numbers") from exc
        if len(values) != 3 or not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in values):
            raise InvalidInput(
                "zone_values must be three probabilities [danger, caution, safe] in [0, 1]",
                zone_values=list(values),
            )
        object.__setattr__(self, "danger_factor", danger)
        object.__setattr__(self, "safe_factor", safe)
        object.__setattr__(self, "decay", decay)
        object.__setattr__(self, "zone_values", values)

    def decay_for(self, resolution: float) -> float:
        """The decay rate [1/m] used on a map of this ``resolution`` [m]."""
        return 1.0 / resolution if self.decay is None else float(self.decay)

    @classmethod
    def collision_state(cls, state: int, **overrides: Any) -> CpgmParams:
        """The zone boundaries of one of the paper's three collision states (section 4.1).

        ===== ========== ============== ==============  =========
        state fatal      danger         caution         safe
        ===== ========== ============== ==============  =========
        1     D <= Ri    D <= Rw        D <= 1.5 Rw     beyond
        2     D <= Rw    D <= 1.5 Rw    D <= 2 Rw       beyond
        3     D <= Rw    D <= 2 Rw      D <= 3 Rw       beyond
        ===== ========== ============== ==============  =========

        State 2 is the method's default. ``overrides`` sets the other
        parameters (``mode``, ``decay``, ``zone_values``); docs/method.md says
        how these boundaries were read from the paper.

        >>> CpgmParams.collision_state(1, mode="zoned").fatal_radius
        'inscribed'
        """
        if state not in COLLISION_STATES:
            raise InvalidInput("collision_state must be 1, 2 or 3", collision_state=repr(state))
        fixed = set(overrides) & {"fatal_radius", "danger_factor", "safe_factor"}
        if fixed:
            raise InvalidInput(
                f"collision_state sets {', '.join(sorted(fixed))}: give one or the other"
            )
        fatal_radius, danger_factor, safe_factor = COLLISION_STATES[state]
        return cls(
            fatal_radius=fatal_radius,
            danger_factor=danger_factor,
            safe_factor=safe_factor,
            **overrides,
        )


COLLISION_STATES: dict[int, tuple[FatalRadius, float, float]] = {
    1: ("inscribed", 1.0, 1.5),
    2: ("circumscribed", 1.5, 2.0),
    3: ("circumscribed", 2.0, 3.0),
}
"""State -> (fatal_radius, danger_factor, safe_factor); see :meth:`CpgmParams.collision_state`."""


def make_cpgm_id(map_id: str, resolution: float, robot: Robot, params: CpgmParams) -> str:
    """SHA-256 hex identifying a CPGM: the map, the robot radii and the parameters.

    Parameters that cannot change the layers are hashed as zeros (the decay in
    zoned mode, the zone values in exponential mode), so equal layers share an id.
    """
    exponential = params.mode == "exponential"
    decay = params.decay_for(resolution) if exponential else 0.0
    values = (0.0, 0.0, 0.0) if exponential else params.zone_values
    digest = hashlib.sha256(_CPGM_ID_MAGIC)
    digest.update(map_id.encode("ascii"))
    digest.update(
        struct.pack(
            "<ddBBdddddd",
            robot.inscribed_radius,
            robot.circumscribed_radius,
            0 if exponential else 1,
            0 if params.fatal_radius == "circumscribed" else 1,
            params.danger_factor,
            params.safe_factor,
            decay,
            *values,
        )
    )
    return digest.hexdigest()


@dataclass(frozen=True, eq=False)
class Cpgm:
    """A collision probability grid map built by :func:`build_cpgm`.

    Attributes
    ----------
    map, robot, params
        What it was built from.
    probability : ndarray of float32, shape (H, W)
        Collision probability; 1 in zones obstacle and fatal.
    zone : ndarray of uint8, shape (H, W)
        Zone codes, see :class:`~cpgm.model.Zone`.
    distance_m : ndarray of float32, shape (H, W)
        ``D`` [m] where ``D <= safe_factor * Rw`` (the look radius); ``inf``
        beyond, where the cell is safe and its exact distance was not needed.
    build_ms : float
        Time the build took [ms].
    """

    map: OccupancyMap
    robot: Robot
    params: CpgmParams
    probability: npt.NDArray[np.float32]
    zone: npt.NDArray[np.uint8]
    distance_m: npt.NDArray[np.float32]
    build_ms: float
    search_costs: npt.NDArray[np.float32] = field(repr=False)
    """Padded ``(H + 2, W + 2)`` copy of ``probability`` with ``inf`` where not passable."""
    known_minima: npt.NDArray[np.float32] | None = field(default=None, repr=False)
    """:attr:`passable_minima` when its maker already has them (an update keeps them
    exact block by block); ``None`` computes them on first use."""

    @property
    def shape(self) -> tuple[int, int]:
        return self.map.shape

    @property
    def decay(self) -> float:
        """Decay rate used [1/m]."""
        return self.params.decay_for(self.map.resolution)

    @cached_property
    def blocked(self) -> npt.NDArray[np.bool_]:
        """Cells that are not passable: zones obstacle and fatal."""
        blocked = self.zone >= Zone.FATAL
        blocked.setflags(write=False)
        return blocked

    @cached_property
    def cpgm_id(self) -> str:
        return make_cpgm_id(self.map.map_id, self.map.resolution, self.robot, self.params)

    @property
    def nbytes(self) -> int:
        """Bytes held by the layers (the map itself not included)."""
        return int(
            self.probability.nbytes
            + self.zone.nbytes
            + self.distance_m.nbytes
            + self.search_costs.nbytes
            + self.zone.size  # the blocked mask, once computed
        )

    def zone_counts(self) -> dict[str, int]:
        """Number of cells in each zone, by name."""
        counts = np.bincount(self.zone.reshape(-1), minlength=len(ZONE_NAMES))
        return {name: int(counts[code]) for code, name in enumerate(ZONE_NAMES)}

    def zone_of(self, row: int, col: int) -> str:
        """Zone name of cell ``[row, col]``."""
        return ZONE_NAMES[int(self.zone[row, col])]

    @cached_property
    def passable_minima(self) -> npt.NDArray[np.float32]:
        """Per 64 x 64 block, the least probability of a passable cell (``inf``: none)."""
        if self.known_minima is not None:
            return self.known_minima
        minima = passable_minima(self.search_costs)
        minima.setflags(write=False)
        return minima

    @cached_property
    def p_min(self) -> float:
        """The least collision probability of a passable cell (0 when none is)."""
        least = float(self.passable_minima.min())
        return least if least <= 1.0 else 0.0

    @cached_property
    def path_grid(self) -> path_kernel.PathGrid:
        """What the path kernels measure a path against."""
        origin = self.map.origin
        return path_kernel.path_grid(
            self.search_costs,
            self.zone,
            self.map.blocked,
            self.map.block_counts,
            self.map.resolution,
            (origin.x, origin.y, origin.yaw),
        )

    def clearance_m(self, cell: tuple[int, int]) -> float:
        """Distance from the centre of ``cell`` to the nearest obstacle cell's [m]."""
        return path_kernel.clearance_cells(self.path_grid, cell) * self.map.resolution

    def nearest_passable(self, cell: tuple[int, int]) -> tuple[int, int] | None:
        """The passable cell nearest ``cell`` (ties: the first in row-major order), or None."""
        passable = self.zone < Zone.FATAL
        height, width = self.shape
        reach = 4
        while True:
            ring = self.nearest_passable_ring(cell, reach * reach, passable)
            if ring:
                return ring[0]
            if reach >= height + width:
                return None
            reach *= 4

    def nearest_passable_ring(
        self,
        cell: tuple[int, int],
        radius2: int,
        passable: npt.NDArray[np.bool_] | None = None,
    ) -> list[tuple[int, int]]:
        """The passable cells nearest ``cell`` within ``sqrt(radius2)`` cells: all of them
        at that least distance, in row-major order (empty when there is none)."""
        if passable is None:
            passable = self.zone < Zone.FATAL
        reach = math.isqrt(max(radius2, 0))
        height, width = self.shape
        r0, r1 = max(cell[0] - reach, 0), min(cell[0] + reach + 1, height)
        c0, c1 = max(cell[1] - reach, 0), min(cell[1] + reach + 1, width)
        rows, cols = np.nonzero(passable[r0:r1, c0:c1])
        d2 = (rows + r0 - cell[0]) ** 2 + (cols + c0 - cell[1]) ** 2
        inside = d2 <= radius2
        if not inside.any():
            return []
        least = d2[inside].min()
        chosen = inside & (d2 == least)
        return [(int(r + r0), int(c + c0)) for r, c in zip(rows[chosen], cols[chosen], strict=True)]

    def no_path_error(
        self,
        start: tuple[int, int],
        goal: tuple[int, int],
        expanded: int,
        motions: int,
        corner_cutting: bool,
    ) -> NoPath:
        """The error of a search that found no way from ``start`` to ``goal``, and why.

        Either the two lie in separate regions (no path joins them even for a
        point robot), or every way between them passes closer to an obstacle
        than the fatal radius: then the widest way's narrowest point says how
        small the robot would have to be.
        """
        blocked = self.map.blocked
        d2 = regions.squared_distances(blocked)
        widest = regions.widest_passage(d2, ~blocked, start, goal, motions, corner_cutting)
        where = f"no passable path from {list(start)} to {list(goal)}"
        if widest < 0:
            return NoPath(
                f"{where}: they lie in separate regions of the map, which no path joins "
                "even for a point robot",
                expanded=expanded,
                reason="separate_regions",
            )
        gap = math.sqrt(widest) * self.map.resolution
        inscribed = self.params.fatal_radius == "inscribed"
        radius = "Ri" if inscribed else "Rw"
        size = self.robot.inscribed_radius if inscribed else self.robot.circumscribed_radius
        return NoPath(
            f"{where}: the robot is too wide for the passages between them; the widest way "
            f"passes {gap:.3g} m from an obstacle, so it needs {radius} below {gap:.3g} m "
            f"(it has {radius} = {size:.3g} m)",
            expanded=expanded,
            reason="too_wide",
            narrowest_gap_m=gap,
            largest_radius_m=gap,
        )


def zone_thresholds(robot: Robot, params: CpgmParams, resolution: float) -> npt.NDArray[np.float64]:
    """Squared upper limits [cells^2] of zones fatal, danger, caution, tolerance included."""
    inscribed = params.fatal_radius == "inscribed"
    fatal = robot.inscribed_radius if inscribed else robot.circumscribed_radius
    rw = robot.circumscribed_radius
    with np.errstate(over="ignore"):  # an absurdly large robot: every limit is inf
        radii = np.array([fatal, params.danger_factor * rw, params.safe_factor * rw]) / resolution
        limits = radii**2 * (1.0 + BOUNDARY_TOLERANCE)
    return np.asarray(limits, dtype=np.float64)


def layer_rule(occupancy: OccupancyMap, robot: Robot, params: CpgmParams) -> tuple[int, ZoneRule]:
    """The window [cells] to which a build's distances are exact, and how distances become
    cell values: what :func:`build_cpgm` and an incremental update both run with."""
    height, width = occupancy.shape
    resolution = occupancy.resolution
    thresholds = zone_thresholds(robot, params, resolution)
    # Beyond H + W cells every obstacle of the map is in reach anyway.
    reach = height + width
    look2 = float(thresholds[2])
    window = reach if look2 >= reach * reach else min(math.isqrt(math.floor(look2)), reach)
    rule = ZoneRule(
        thresholds=thresholds,
        exponential=params.mode == "exponential",
        decay_per_cell=params.decay_for(resolution) * resolution,
        ri_cells=robot.inscribed_radius / resolution,
        zone_values=np.asarray(params.zone_values, dtype=np.float64),
        resolution=resolution,
    )
    return window, rule


def build_cpgm(occupancy: OccupancyMap, robot: Robot, params: CpgmParams | None = None) -> Cpgm:
    """Build the collision probability grid map of ``occupancy`` for ``robot``.

    The distance computation only looks as far as ``safe_factor * Rw``: cells
    farther from every obstacle are safe, and their distance is reported as inf.

    Examples
    --------
    >>> m = OccupancyMap.from_grid([[0, 0, 0, 0, 0, 1]], resolution=1.0)
    >>> c = build_cpgm(m, Robot.circle(2.0), CpgmParams(mode="zoned"))
    >>> c.zone.tolist()  # D = 5, 4, 3, 2, 1, 0 cells
    [[0, 1, 2, 3, 3, 4]]
    >>> [round(p, 3) for p in c.probability[0].tolist()]
    [0.3, 0.5, 0.8, 1.0, 1.0, 1.0]
    """
    params = params or CpgmParams()
    height, width = occupancy.shape
    layers = Layers(
        np.empty((height, width), np.uint8),
        np.empty((height, width), np.float32),
        np.empty((height, width), np.float32),
        np.empty((height + 2, width + 2), np.float32),
    )
    return build_into(occupancy, robot, params, layers)


def build_into(occupancy: OccupancyMap, robot: Robot, params: CpgmParams, layers: Layers) -> Cpgm:
    """:func:`build_cpgm` into the given arrays (``(H, W)`` layers, ``(H + 2, W + 2)`` search
    costs): the CPGM reads them through read-only views, and they must not change while
    it is in use (:mod:`cpgm.live` owns such arrays and reuses them)."""
    started = time.perf_counter()
    window, rule = layer_rule(occupancy, robot, params)
    build_layers(occupancy.blocked, window, rule, layers)
    zone, probability, distance, search = (_readonly(layer) for layer in layers)
    build_ms = (time.perf_counter() - started) * 1e3
    return Cpgm(occupancy, robot, params, probability, zone, distance, build_ms, search)


def _readonly(array: npt.NDArray[Any]) -> npt.NDArray[Any]:
    if not array.flags.writeable:
        return array
    view = array.view()
    view.setflags(write=False)
    return view
