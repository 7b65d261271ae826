"""The CPGM layers the textbook way: ``scipy.ndimage.distance_transform_edt`` plus numpy.

This is the construction the build kernel is compared with. It follows
docs/method.md (sections 3 to 5) literally: the Euclidean distance of every cell to the nearest
blocked cell over the whole map, then the zone rules on the squared distances
in cell units (relative tolerance 1e-9, as the core decides them), then the
probabilities. The exponent is evaluated in cell units exactly as the kernel
does (``decay * resolution`` per cell, ``Ri / resolution`` cells), so that the
float32 probabilities can be compared bit for bit. Distances beyond the look
radius ``safe_factor * Rw`` are reported as inf, as :class:`cpgm.Cpgm` does.
It returns the three public layers; the core additionally writes its padded
search costs, which this construction is not charged for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

import cpgm

__all__ = ["ScipyLayers", "build", "compare"]

_TOLERANCE = 1e-9
OBSTACLE, FATAL, DANGER, CAUTION, SAFE = 4, 3, 2, 1, 0


@dataclass(frozen=True)
class ScipyLayers:
    zone: npt.NDArray[np.uint8]
    probability: npt.NDArray[np.float32]
    distance_m: npt.NDArray[np.float32]


def build(
    blocked: npt.NDArray[np.bool_],
    resolution: float,
    robot: cpgm.Robot,
    params: cpgm.CpgmParams | None = None,
) -> ScipyLayers:
    """Zones, probabilities and distances [m] of ``blocked`` (True = obstacle)."""
    params = params or cpgm.CpgmParams()
    if not bool(blocked.any()):
        shape = blocked.shape
        safe_p = 0.0 if params.mode == "exponential" else params.zone_values[2]
        return ScipyLayers(
            np.zeros(shape, np.uint8),
            np.full(shape, safe_p, np.float32),
            np.full(shape, np.inf, np.float32),
        )
    d = ndimage.distance_transform_edt(~blocked)  # [cells], float64, 0 on obstacles
    d2 = d * d
    rw = robot.circumscribed_radius / resolution
    fatal2, danger2, caution2 = (
        (factor * rw) ** 2 * (1.0 + _TOLERANCE)
        for factor in (1.0, params.danger_factor, params.safe_factor)
    )
    zone = np.zeros(blocked.shape, np.uint8)
    zone[d2 <= caution2] = CAUTION
    zone[d2 <= danger2] = DANGER
    zone[d2 <= fatal2] = FATAL
    zone[blocked] = OBSTACLE

    middle = (zone == DANGER) | (zone == CAUTION)
    if params.mode == "exponential":
        probability = np.zeros(blocked.shape, np.float32)
        decay_per_cell = params.decay_for(resolution) * resolution
        ri_cells = robot.inscribed_radius / resolution
        probability[middle] = np.exp(-decay_per_cell * (d[middle] - ri_cells))
    else:
        probability = np.full(blocked.shape, params.zone_values[2], np.float32)
        probability[zone == DANGER] = params.zone_values[0]
        probability[zone == CAUTION] = params.zone_values[1]
    probability[zone >= FATAL] = 1.0

    distance = (d * resolution).astype(np.float32)
    distance[zone == SAFE] = np.inf
    return ScipyLayers(zone, probability, distance)


def compare(cpgm_map: cpgm.Cpgm, reference: ScipyLayers) -> tuple[bool, str]:
    """Whether the core's layers equal the reference: zone and probability exactly,
    distance within float32 rounding where both are finite, inf at the same cells."""
    problems = []
    zone_diff = int(np.count_nonzero(cpgm_map.zone != reference.zone))
    if zone_diff:
        problems.append(f"{zone_diff} zone cells differ")
    probability_diff = int(np.count_nonzero(cpgm_map.probability != reference.probability))
    if probability_diff:
        problems.append(f"{probability_diff} probabilities differ")
    ours, theirs = cpgm_map.distance_m, reference.distance_m
    finite = np.isfinite(ours) & np.isfinite(theirs)
    if bool(np.any(np.isfinite(ours) != np.isfinite(theirs))):
        problems.append("inf distances at different cells")
    if bool(finite.any()):
        spacing = np.spacing(np.abs(theirs[finite]))
        worst = float(np.max(np.abs(ours[finite] - theirs[finite]) / spacing))
        if worst > 1.0:
            problems.append(f"distance off by {worst:.1f} float32 ulps")
    return (not problems, "; ".join(problems) or "identical")
