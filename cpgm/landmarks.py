"""Landmark tables for the ``"landmarks"`` heuristic (ALT), built once per CPGM and weights.

A table holds, for every cell, the least cost between it and one landmark under
the symmetric step cost ``w(a, b) = mu1 * k + mu2 * (P(a) + P(b)) / 2``. The
search's own cost differs from ``w`` along any path only by
``mu2 * (P(end) - P(begin)) / 2``, so the tables give exact, admissible and
consistent bounds on it (docs/method.md has the proof). Building them is one
exhaustive search per landmark, by the same kernel as planning.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cpgm._kernels import search as search_kernel
from cpgm.costmap import Cpgm
from cpgm.errors import InvalidInput
from cpgm.params import PlannerParams
from cpgm.workspace import SearchWorkspace

__all__ = ["Landmarks", "build_landmarks"]


@dataclass(frozen=True, eq=False)
class Landmarks:
    """Cost-to-go tables of a few landmarks, for one CPGM, weights and move set."""

    cpgm_id: str
    mu1: float
    mu2: float
    motions: int
    corner_cutting: bool
    cells: npt.NDArray[np.int64]
    """``(L, 2)`` ``[row, col]`` of the landmarks."""
    tables: npt.NDArray[np.float32]
    """``((H + 2) * (W + 2), L)`` symmetric costs from each landmark (``inf`` unreachable),
    cell-major: a node's ``L`` values are adjacent in memory."""
    build_ms: float

    @property
    def nbytes(self) -> int:
        return int(self.tables.nbytes + self.cells.nbytes)

    @staticmethod
    def key(cpgm_map: Cpgm, params: PlannerParams) -> tuple[str, float, float, int, bool, int]:
        """What tables are built for: the CPGM, the weights, the moves and the count."""
        return (
            cpgm_map.cpgm_id,
            params.mu1,
            params.mu2,
            params.motions,
            params.corner_cutting,
            params.landmarks,
        )

    def check(self, cpgm_map: Cpgm, params: PlannerParams) -> None:
        """Raise :class:`InvalidInput` unless these tables serve this CPGM and these parameters."""
        mine = (self.cpgm_id, self.mu1, self.mu2, self.motions, self.corner_cutting)
        if mine != self.key(cpgm_map, params)[:5]:
            raise InvalidInput(
                "these landmark tables were built for another CPGM, other weights or moves"
            )


def build_landmarks(
    cpgm_map: Cpgm, params: PlannerParams, *, workspace: SearchWorkspace | None = None
) -> Landmarks:
    """Tables of ``params.landmarks`` landmarks for planning on ``cpgm_map`` with ``params``.

    Landmarks are spread by farthest-point selection over the region of the
    passable cell nearest the map's centre: the first is the cell farthest
    from it, each next one the cell farthest from every landmark so far.
    Cells outside that region get no bound from the tables (the search falls
    back on the model heuristic there); a map with no passable cell gets none.

    Examples
    --------
    >>> from cpgm import OccupancyMap, PlannerParams, Robot, build_cpgm, plan
    >>> c = build_cpgm(OccupancyMap.from_grid([[0] * 6] * 4), Robot.circle(0.0))
    >>> params = PlannerParams(heuristic="landmarks", landmarks=2)
    >>> tables = build_landmarks(c, params)
    >>> tables.cells.shape
    (2, 2)
    >>> plan(c, (0, 0), (3, 5), params, landmarks=tables).metrics.optimal
    True
    """
    started = time.perf_counter()
    workspace = workspace or SearchWorkspace()
    height, width = cpgm_map.shape
    centre = (height // 2, width // 2)
    seed = cpgm_map.nearest_passable(centre)
    count = params.landmarks if seed is not None else 0  # nothing to plan on: no tables
    costs = cpgm_map.search_costs.reshape(-1)
    padded_width = width + 2
    grid = search_kernel.SearchGrid(costs, np.empty((1, 0), np.float32))
    probability = np.minimum(costs, 1.0).astype(np.float64)

    def table(cell: int) -> npt.NDArray[np.float64]:
        # An exhaustive Dijkstra (no heuristic, no goal) by the planning kernel.
        query = search_kernel.SearchQuery(
            padded_width=padded_width,
            start=cell,
            goal=cell,
            ends=search_kernel.END_NEVER,
            goal_d2=0,
            h_offset=0.0,
            mu1=params.mu1,
            mu2=params.mu2,
            gamma=0.0,
            heuristic=search_kernel.DIJKSTRA,
            p_min=0.0,
            motions=params.motions,
            corner_cutting=params.corner_cutting,
            escape=False,
            fatal_step_cost=0.0,
            prefer_straight=False,  # costs only: which way reached a cell does not matter
            keep_costs=True,
            reopen=False,
            track_nearest=False,
            max_expansions=0,
        )
        search = workspace.search(grid, query, None)
        reached = search.closed()
        symmetric = np.full(costs.size, np.inf)
        # Back from the search's step cost to the symmetric one (see the module docstring).
        shift = params.mu2 * (probability[reached] - probability[cell]) / 2.0
        symmetric[reached] = search.costs()[reached] - shift
        return symmetric

    chosen: list[int] = []
    tables = np.empty((costs.size, count), np.float32)
    if seed is not None:
        nearest = table((seed[0] + 1) * padded_width + seed[1] + 1)
    for landmark in range(count):
        far = int(np.argmax(np.where(np.isfinite(nearest), nearest, -1.0)))
        chosen.append(far)
        distances = table(far)
        tables[:, landmark] = distances
        nearest = distances if landmark == 0 else np.minimum(nearest, distances)
    tables.setflags(write=False)
    rows, cols = np.divmod(np.array(chosen, np.int64), padded_width)
    cells = np.stack([rows - 1, cols - 1], axis=1)
    return Landmarks(
        cpgm_id=cpgm_map.cpgm_id,
        mu1=params.mu1,
        mu2=params.mu2,
        motions=params.motions,
        corner_cutting=params.corner_cutting,
        cells=cells,
        tables=tables,
        build_ms=(time.perf_counter() - started) * 1e3,
    )
