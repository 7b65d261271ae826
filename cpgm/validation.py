"""Is a path still valid on this CPGM? Nav2's ``IsPathValid``, on cells or world poses.

A point of the path is invalid when it lies outside the map, in zone obstacle or
fatal (where the robot would touch an obstacle), or, with ``max_probability``, on
a cell of higher collision probability. Only the path's points are checked, as
Nav2's ``IsPathValid`` does: a path with gaps between its poses is not checked
in the gaps (the planner's paths step from cell to neighbouring cell).

>>> import cpgm
>>> cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid([[0, 0, 1, 0]]), cpgm.Robot.circle(0.0))
>>> validity = validate_path(cpgm_map, cells=[(0, 0), (0, 1), (0, 2), (0, 3)])
>>> validity.valid, validity.invalid_indices.tolist(), validity.first_invalid
(False, [2], 2)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cpgm.costmap import Cpgm
from cpgm.errors import InvalidInput
from cpgm.model import Zone

__all__ = ["PathValidity", "validate_path"]


@dataclass(frozen=True, eq=False)
class PathValidity:
    """What :func:`validate_path` found.

    Attributes
    ----------
    valid
        No point of the path is invalid.
    invalid_indices
        The indices of the invalid points, in order.
    first_invalid
        The first of them, or ``None``.
    max_probability
        The largest collision probability over the path's points (1 for a point
        outside the map, in zone fatal or obstacle).
    cells
        ``(N, 2)`` ``(row, col)`` of the points (outside the map for some).
    """

    valid: bool
    invalid_indices: npt.NDArray[np.int64]
    first_invalid: int | None
    max_probability: float
    cells: npt.NDArray[np.int64]


def _points(value: npt.ArrayLike, name: str, columns: tuple[int, ...]) -> npt.NDArray[np.float64]:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInput(
            f"path {name} must be a list of numbers, each point of the same length"
        ) from exc
    if array.ndim != 2 or array.shape[1] not in columns or array.shape[0] == 0:
        shape = " or ".join(str(c) for c in columns)
        raise InvalidInput(f"path {name} must be a non-empty list of {shape} numbers each")
    if not bool(np.all(np.isfinite(array))):
        raise InvalidInput(f"path {name} must be finite")
    return array


def validate_path(
    cpgm_map: Cpgm,
    *,
    cells: npt.ArrayLike | None = None,
    poses: npt.ArrayLike | None = None,
    max_probability: float | None = None,
) -> PathValidity:
    """Check a path given as ``cells`` (``(row, col)``) or ``poses`` (``(x, y[, yaw])`` [m]).

    Parameters
    ----------
    cpgm_map
        The CPGM to check against.
    cells, poses
        Exactly one of them: the path's cells, or its world poses (the yaw is not
        used: the CPGM is already the robot's footprint grown round).
    max_probability
        A point on a cell of larger collision probability is invalid too, in [0, 1]
        (compared in the layer's float32 precision).
    """
    if (cells is None) == (poses is None):
        raise InvalidInput("give the path as cells or as poses, not both")
    bad_limit = max_probability is not None and (
        isinstance(max_probability, bool)
        or not isinstance(max_probability, int | float)
        or not 0.0 <= max_probability <= 1.0
    )
    if bad_limit:
        raise InvalidInput("max_probability must be in [0, 1]", max_probability=max_probability)
    if cells is not None:
        rc_float = _points(cells, "cells", (2,))
        if (
            not bool(np.all(rc_float == np.round(rc_float)))
            or float(np.abs(rc_float).max()) > 2.0**62
        ):
            raise InvalidInput("path cells must be integer [row, col] pairs")
        rc = rc_float.astype(np.int64)
    else:
        assert poses is not None
        xy = _points(poses, "poses", (2, 3))
        rc = cpgm_map.map.world_to_cells(xy[:, :2])
    height, width = cpgm_map.shape
    rows, cols = rc[:, 0], rc[:, 1]
    inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    safe_rows, safe_cols = np.where(inside, rows, 0), np.where(inside, cols, 0)
    zone = cpgm_map.zone[safe_rows, safe_cols]
    probability = np.where(inside, cpgm_map.probability[safe_rows, safe_cols], 1.0)
    invalid = ~inside | (zone >= Zone.FATAL)
    if max_probability is not None:
        # In the layer's precision: a cell of P = 0.3 passes max_probability = 0.3.
        invalid |= probability.astype(np.float32) > np.float32(max_probability)
    indices = np.flatnonzero(invalid).astype(np.int64)
    return PathValidity(
        valid=indices.size == 0,
        invalid_indices=indices,
        first_invalid=int(indices[0]) if indices.size else None,
        max_probability=float(probability.max()) if probability.size else math.nan,
        cells=rc,
    )
