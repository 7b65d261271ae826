"""Incremental CPGM updates: after a map change, recompute only the cells it can influence.

A cell's layers are a function of the squared distance to its nearest blocked
cell, cut at the look radius ``safe_factor * Rw``: beyond it the cell is safe
whatever lies there. So when the blocked state changes only inside a box, only
the cells within ``window`` cells of it (the look radius in whole cells) can
change, and computing them exactly needs the blocked cells within ``window``
cells of those: :func:`update_cpgm` runs the very kernel of a full build on the
box grown by ``2 * window`` and keeps the middle (the box grown by ``window``).
The result is bit-identical to :func:`cpgm.build_cpgm` of the new map, layer by
layer, including the padded search costs and the per-block minima behind
``p_min`` (docs/method.md, "Incremental updates", says why).

>>> import cpgm
>>> m = cpgm.OccupancyMap.from_grid([[0] * 6] * 3)
>>> cpgm_map = cpgm.build_cpgm(m, cpgm.Robot.circle(1.0))
>>> change = cpgm.apply_patches(m, [cpgm.CellPatch(0, 0, 1, 1, [100])])
>>> updated = cpgm.update_cpgm(cpgm_map, change).cpgm
>>> bool((updated.zone == cpgm.build_cpgm(change.map, cpgm_map.robot, cpgm_map.params).zone).all())
True
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from cpgm._kernels import layers as layers_kernel
from cpgm.costmap import Cpgm, CpgmParams, layer_rule
from cpgm.errors import InvalidInput
from cpgm.patches import (
    DEFAULT_MAX_VERTICES,
    Box,
    CirclePatch,
    GridBuffers,
    MapChange,
    Patch,
    PolygonPatch,
    apply_patches,
    rasterise,
    write,
)
from cpgm.robot import Robot

__all__ = ["CpgmUpdate", "LayerBuffers", "ObstacleSpace", "update_cpgm", "with_obstacles"]


@dataclass(frozen=True, eq=False)
class LayerBuffers:
    """Writable arrays of one CPGM, which :func:`update_cpgm` writes in place.

    They must hold exactly the parent CPGM's layers (a copy, or a spare buffer
    brought up to date).
    """

    zone: npt.NDArray[np.uint8]
    probability: npt.NDArray[np.float32]
    distance: npt.NDArray[np.float32]
    search: npt.NDArray[np.float32]
    minima: npt.NDArray[np.float32]

    @classmethod
    def copy_of(cls, cpgm_map: Cpgm) -> LayerBuffers:
        return cls(
            cpgm_map.zone.copy(),
            cpgm_map.probability.copy(),
            cpgm_map.distance_m.copy(),
            cpgm_map.search_costs.copy(),
            cpgm_map.passable_minima.copy(),
        )

    def copy_boxes(self, source: Cpgm, boxes: Sequence[Box]) -> None:
        """Bring these buffers from a CPGM that differs from ``source`` only in ``boxes``
        (``(H, W)`` cells; the search costs' padding never changes) to ``source``."""
        for row0, row1, col0, col1 in boxes:
            self.zone[row0:row1, col0:col1] = source.zone[row0:row1, col0:col1]
            self.probability[row0:row1, col0:col1] = source.probability[row0:row1, col0:col1]
            self.distance[row0:row1, col0:col1] = source.distance_m[row0:row1, col0:col1]
            self.search[row0 + 1 : row1 + 1, col0 + 1 : col1 + 1] = source.search_costs[
                row0 + 1 : row1 + 1, col0 + 1 : col1 + 1
            ]
        self.minima[...] = source.passable_minima

    def copy_all(self, source: Cpgm) -> None:
        height, width = source.shape
        self.copy_boxes(source, [(0, height, 0, width)])
        self.search[...] = source.search_costs

    @property
    def nbytes(self) -> int:
        return int(
            self.zone.nbytes
            + self.probability.nbytes
            + self.distance.nbytes
            + self.search.nbytes
            + self.minima.nbytes
        )


@dataclass(frozen=True, eq=False)
class CpgmUpdate:
    """The CPGM of the new map and what the update recomputed."""

    cpgm: Cpgm
    recomputed: tuple[Box, ...]
    """The rectangles of the ``(H, W)`` layers written: the new CPGM differs from the
    parent's nowhere else."""
    update_ms: float


@functools.lru_cache(maxsize=64)
def _plan(
    shape: tuple[int, int], resolution: float, robot: Robot, params: CpgmParams
) -> tuple[int, layers_kernel.ZoneRule, layers_kernel.Lut]:
    """The window, rule and lookup table of a build: computed once per kind of CPGM, since
    the table may hold 65536 classified distances."""
    window, rule = layer_rule(_Shape(shape, resolution), robot, params)  # type: ignore[arg-type]
    return window, rule, layers_kernel.make_lut(window, rule)


class _Shape(NamedTuple):
    """What :func:`cpgm.costmap.layer_rule` reads of a map."""

    shape: tuple[int, int]
    resolution: float


def _rule_and_lut(cpgm_map: Cpgm) -> tuple[int, layers_kernel.ZoneRule, layers_kernel.Lut]:
    return _plan(cpgm_map.shape, cpgm_map.map.resolution, cpgm_map.robot, cpgm_map.params)


def _grown(box: Box, by: int, shape: tuple[int, int]) -> Box:
    return (
        max(box[0] - by, 0),
        min(box[1] + by, shape[0]),
        max(box[2] - by, 0),
        min(box[3] + by, shape[1]),
    )


def _area(box: Box) -> int:
    return (box[1] - box[0]) * (box[3] - box[2])


def _merged(boxes: Sequence[Box], by: int, shape: tuple[int, int]) -> list[Box]:
    """``boxes``, two of them joined into their bounding box wherever their bands
    (grown by ``by``) overlap and the joined band is no larger than the two."""
    result = list(boxes)
    joined = True
    while joined:
        joined = False
        for i in range(len(result)):
            band_i = _grown(result[i], by, shape)
            for j in range(i + 1, len(result)):
                band_j = _grown(result[j], by, shape)
                if (
                    band_i[0] >= band_j[1]
                    or band_j[0] >= band_i[1]
                    or band_i[2] >= band_j[3]
                    or band_j[2] >= band_i[3]
                ):
                    continue
                a, b = result[i], result[j]
                union = (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))
                if _area(_grown(union, by, shape)) <= _area(band_i) + _area(band_j):
                    result[i] = union
                    del result[j]
                    joined = True
                    break
            if joined:
                break
    return result


def update_cpgm(
    cpgm_map: Cpgm,
    change: MapChange,
    *,
    into: LayerBuffers | None = None,
    envelope_from: int = layers_kernel.MEASURED,
) -> CpgmUpdate:
    """The CPGM of ``change.map``, computed from ``cpgm_map`` (the CPGM of ``change.parent``).

    Only the cells within the look radius of a cell whose blocked state changed are
    recomputed; every layer equals :func:`cpgm.build_cpgm` of the new map bit for
    bit. ``into`` holds ``cpgm_map``'s layers, written in place and then owned by the
    new CPGM; ``None`` copies them (O(map) work). ``envelope_from`` chooses the row
    pass as :func:`cpgm._kernels.layers.build_layers` does (tests force each).
    """
    if cpgm_map.map is not change.parent and cpgm_map.map.map_id != change.parent.map_id:
        raise InvalidInput(
            "the change was not made to this CPGM's map",
            cpgm_map_id=cpgm_map.map.map_id,
            parent_map_id=change.parent.map_id,
        )
    started = time.perf_counter()
    buffers = LayerBuffers.copy_of(cpgm_map) if into is None else into
    window, rule, lut = _rule_and_lut(cpgm_map)
    shape = cpgm_map.shape
    out = layers_kernel.Layers(buffers.zone, buffers.probability, buffers.distance, buffers.search)
    recomputed = []
    reach = min(window, shape[0] + shape[1])
    for box in _merged(change.blocked_boxes, 2 * reach, shape):
        inner = layers_kernel.update_layers(
            change.map.blocked, window, rule, lut, out, box, envelope_from
        )
        layers_kernel.passable_minima(buffers.search, buffers.minima, inner)
        recomputed.append(inner)
    update_ms = (time.perf_counter() - started) * 1e3

    def readonly(array: npt.NDArray[np.generic]) -> npt.NDArray[np.generic]:
        view = array.view()
        view.setflags(write=False)
        return view

    updated = Cpgm(
        change.map,
        cpgm_map.robot,
        cpgm_map.params,
        readonly(buffers.probability),  # type: ignore[arg-type]
        readonly(buffers.zone),  # type: ignore[arg-type]
        readonly(buffers.distance),  # type: ignore[arg-type]
        update_ms,
        readonly(buffers.search),  # type: ignore[arg-type]
        known_minima=readonly(buffers.minima),  # type: ignore[arg-type]
    )
    return CpgmUpdate(updated, tuple(recomputed), update_ms)


def with_obstacles(
    cpgm_map: Cpgm,
    obstacles: Sequence[PolygonPatch | CirclePatch],
    max_vertices: int = DEFAULT_MAX_VERTICES,
) -> Cpgm:
    """``cpgm_map`` with ``obstacles`` (their cells occupied) for one plan.

    A copy: ``cpgm_map`` and its map are left as they are. Every obstacle's value is
    taken as ``"occupied"``; an obstacle wholly outside the map is refused, as a patch is.
    """
    occupied = [
        PolygonPatch(o.points, "occupied")
        if isinstance(o, PolygonPatch)
        else CirclePatch(o.x, o.y, o.radius, "occupied")
        for o in obstacles
    ]
    change = apply_patches(cpgm_map.map, occupied, max_vertices=max_vertices)
    return update_cpgm(cpgm_map, change).cpgm


def _occupied(obstacles: Sequence[PolygonPatch | CirclePatch]) -> list[Patch]:
    return [
        PolygonPatch(o.points, "occupied")
        if isinstance(o, PolygonPatch)
        else CirclePatch(o.x, o.y, o.radius, "occupied")
        for o in obstacles
    ]


class ObstacleSpace:
    """Arrays reused by plans with obstacles on the same CPGM: one per thread, as a
    :class:`~cpgm.SearchWorkspace` is.

    :func:`with_obstacles` copies the whole CPGM (17 bytes per cell) for every plan; this
    copies it once, then brings its arrays back to the CPGM by copying the boxes the last
    obstacles changed, so that a plan with obstacles costs what its obstacles' bands
    cost. The CPGM :meth:`apply` returns is valid until the next :meth:`apply` (or
    :meth:`release`) of the same space.

    >>> import cpgm
    >>> grid = cpgm.OccupancyMap.from_grid([[0] * 5] * 3)
    >>> cpgm_map = cpgm.build_cpgm(grid, cpgm.Robot.circle(0.0))
    >>> space = ObstacleSpace()
    >>> space.apply(cpgm_map, [cpgm.CirclePatch(2.5, 1.5, 0.5)]).zone.tolist()[1]
    [0, 0, 4, 0, 0]
    >>> cpgm_map.zone.tolist()[1]
    [0, 0, 0, 0, 0]
    """

    def __init__(self) -> None:
        self._base: Cpgm | None = None
        self._grid: GridBuffers | None = None
        self._layers: LayerBuffers | None = None
        self._written: tuple[Box, ...] = ()
        self._recomputed: tuple[Box, ...] = ()

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays kept (0 until the first :meth:`apply`)."""
        grid = self._grid.nbytes if self._grid is not None else 0
        return grid + (self._layers.nbytes if self._layers is not None else 0)

    def apply(
        self,
        cpgm_map: Cpgm,
        obstacles: Sequence[PolygonPatch | CirclePatch],
        max_vertices: int = DEFAULT_MAX_VERTICES,
    ) -> Cpgm:
        """What :func:`with_obstacles` gives, bit for bit, in this space's arrays."""
        prepared = rasterise(cpgm_map.map, _occupied(obstacles), max_vertices=max_vertices)
        if self._base is not cpgm_map or self._grid is None or self._layers is None:
            self.release()
            self._grid = GridBuffers.copy_of(cpgm_map.map)
            self._layers = LayerBuffers.copy_of(cpgm_map)
            self._base = cpgm_map
        else:
            self._grid.copy_boxes(cpgm_map.map, self._written)
            self._layers.copy_boxes(cpgm_map, self._recomputed)
        self._written, self._recomputed = (), ()
        change = write(prepared, into=self._grid)
        update = update_cpgm(cpgm_map, change, into=self._layers)
        self._written, self._recomputed = change.written, update.recomputed
        return update.cpgm

    def release(self) -> None:
        """Let the arrays go (the next :meth:`apply` copies again)."""
        self._base = self._grid = self._layers = None
        self._written = self._recomputed = ()
