"""The robot's size as the CPGM sees it: an inscribed and a circumscribed radius."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cpgm._validate import number
from cpgm.errors import InvalidInput

__all__ = ["Robot"]

_FOOTPRINT_LIMIT_M = 1e6


@dataclass(frozen=True, slots=True)
class Robot:
    """Inscribed radius ``Ri`` and circumscribed radius ``Rw`` [m], ``0 <= Ri <= Rw``.

    Examples
    --------
    >>> Robot.circle(0.2)
    Robot(inscribed_radius=0.2, circumscribed_radius=0.2)
    >>> Robot.from_footprint([(-0.3, -0.2), (0.3, -0.2), (0.3, 0.2), (-0.3, 0.2)])
    Robot(inscribed_radius=0.2, circumscribed_radius=0.3605551275463989)
    """

    inscribed_radius: float
    circumscribed_radius: float

    def __post_init__(self) -> None:
        ri = number("inscribed_radius", self.inscribed_radius)
        rw = number("circumscribed_radius", self.circumscribed_radius)
        if not (math.isfinite(ri) and math.isfinite(rw)):
            raise InvalidInput(
                "robot radii must be finite", inscribed_radius=ri, circumscribed_radius=rw
            )
        if not 0.0 <= ri <= rw:
            raise InvalidInput(
                "robot radii must satisfy 0 <= inscribed_radius <= circumscribed_radius",
                inscribed_radius=ri,
                circumscribed_radius=rw,
            )
        object.__setattr__(self, "inscribed_radius", ri + 0.0)
        object.__setattr__(self, "circumscribed_radius", rw + 0.0)

    @classmethod
    def circle(cls, radius: float) -> Robot:
        """A round robot of ``radius`` [m]: ``Ri = Rw = radius``."""
        return cls(radius, radius)

    @classmethod
    def from_footprint(cls, points: Sequence[Sequence[float]]) -> Robot:
        """Radii of a footprint polygon given in the robot frame [m].

        ``Ri`` is the smallest distance from the origin to the polygon's edges and
        ``Rw`` the largest distance to its vertices. The polygon needs at least 3
        vertices, a non-zero area, and must contain the origin (the robot's
        reference point); the origin may lie on an edge, which gives ``Ri = 0``.
        """
        try:
            vertices = np.asarray(points, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidInput("footprint must be a list of [x, y] points") from exc
        if vertices.ndim != 2 or vertices.shape[1] != 2:
            raise InvalidInput("footprint must be a list of [x, y] points")
        if vertices.shape[0] < 3:
            raise InvalidInput("footprint needs at least 3 points", points=len(vertices))
        if not bool(np.all(np.isfinite(vertices))):
            raise InvalidInput("footprint points must be finite")
        if float(np.abs(vertices).max()) > _FOOTPRINT_LIMIT_M:
            # Also keeps the area and distance arithmetic below from overflowing.
            raise InvalidInput(
                f"footprint points must lie within {_FOOTPRINT_LIMIT_M:g} m of the origin"
            )
        starts, ends = vertices, np.roll(vertices, -1, axis=0)
        twice_area = float(np.sum(starts[:, 0] * ends[:, 1] - ends[:, 0] * starts[:, 1]))
        if abs(twice_area) <= 1e-12:
            raise InvalidInput("footprint polygon has zero area")
        edge_distance = _origin_to_segments(starts, ends)
        ri = float(edge_distance.min())
        if ri > 1e-12 and not _contains_origin(starts, ends):
            raise InvalidInput("footprint polygon must contain the robot's origin (0, 0)")
        rw = float(np.hypot(vertices[:, 0], vertices[:, 1]).max())
        return cls(ri, rw)


def _origin_to_segments(
    starts: np.ndarray[tuple[int, int], np.dtype[np.float64]],
    ends: np.ndarray[tuple[int, int], np.dtype[np.float64]],
) -> np.ndarray[tuple[int], np.dtype[np.float64]]:
    """Distance from (0, 0) to each segment ``starts[i] -> ends[i]``."""
    edge = ends - starts
    length2 = np.einsum("ij,ij->i", edge, edge)
    t = np.where(
        length2 > 0, -np.einsum("ij,ij->i", starts, edge) / np.where(length2 > 0, length2, 1.0), 0.0
    )
    closest = starts + np.clip(t, 0.0, 1.0)[:, None] * edge
    return np.asarray(np.hypot(closest[:, 0], closest[:, 1]))


def _contains_origin(
    starts: np.ndarray[tuple[int, int], np.dtype[np.float64]],
    ends: np.ndarray[tuple[int, int], np.dtype[np.float64]],
) -> bool:
    """Even-odd ray casting along +x from the origin."""
    y0, y1 = starts[:, 1], ends[:, 1]
    crosses = (y0 > 0.0) != (y1 > 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = starts[:, 0] + (0.0 - y0) * (ends[:, 0] - starts[:, 0]) / (y1 - y0)
    return bool(np.count_nonzero(crosses & (x_at > 0.0)) % 2 == 1)
