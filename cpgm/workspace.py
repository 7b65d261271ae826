"""The search's reusable work arrays, and one finished search on them."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from cpgm._kernels import search as search_kernel

__all__ = ["Search", "SearchWorkspace"]


class SearchWorkspace:
    """The search's work arrays, reused from one search to the next.

    Cells carry a generation stamp instead of being cleared, so a search on a
    map of a size seen before allocates no per-cell array. A workspace serves
    one search at a time: keep one per thread. :meth:`cancel`, called from any
    thread, stops the search running on it within a few thousand expansions.
    """

    def __init__(self, *, initial_heap: int = 4096) -> None:
        self._control = np.zeros(2, np.int64)
        self._initial_heap = max(int(initial_heap), 9)  # room for one expansion's pushes
        self._arrays = search_kernel.SearchArrays.allocate(0, self._initial_heap, self._control)
        self._generation = 1

    @property
    def nbytes(self) -> int:
        """Bytes held by the work arrays."""
        return self._arrays.nbytes

    @property
    def cell_capacity(self) -> int:
        """Padded cells the per-cell arrays hold now."""
        return self._arrays.cells

    @property
    def heap_capacity(self) -> int:
        """Entries the open list holds before it grows."""
        return int(self._arrays.heap_key.shape[0])

    @property
    def cancelled(self) -> bool:
        return bool(self._control[search_kernel.CONTROL_CANCELLED])

    def cancel(self) -> None:
        """Stop the search running on this workspace, and any later one, with :class:`Cancelled`."""
        self._control[search_kernel.CONTROL_CANCELLED] = 1

    def resume(self) -> None:
        """Undo :meth:`cancel`: later searches on this workspace run again."""
        self._control[search_kernel.CONTROL_CANCELLED] = 0

    def search(
        self,
        grid: search_kernel.SearchGrid,
        query: search_kernel.SearchQuery,
        timeout_ms: float | None,
    ) -> Search:
        """Run one search; the result knows how to trace its paths while this workspace lasts."""
        generation = self._prepare(grid.costs.size)
        # time.monotonic_ns reads the kernel's clock (CLOCK_MONOTONIC) without a kernel call.
        self._control[search_kernel.CONTROL_DEADLINE] = (
            0 if timeout_ms is None else time.monotonic_ns() + math.ceil(timeout_ms * 1e6)
        )
        started = time.perf_counter()
        status, expanded, end, best, self._arrays = search_kernel.run_search(
            grid, query, self._arrays, generation
        )
        search_ms = (time.perf_counter() - started) * 1e3
        return Search(self, generation, grid, query, status, expanded, end, best, search_ms)

    def _prepare(self, cells: int) -> int:
        """Make room for ``cells`` cells and return the generation of the next search."""
        # Reuse a larger workspace unless it is wastefully larger.
        if not self._arrays.cells >= cells >= self._arrays.cells // 4:
            self._arrays = search_kernel.SearchArrays.allocate(
                cells, self.heap_capacity, self._control
            )
            self._generation = 1
        elif self._generation + 1 >= search_kernel.STAMP_LIMIT:
            self._arrays.state.fill(0)
            self._generation = 1
        generation = self._generation
        self._generation += 2  # the search uses generation (open) and generation + 1 (closed)
        return generation


@dataclass(frozen=True, slots=True)
class Search:
    """One finished search: its outcome, and its paths while its workspace runs no other."""

    workspace: SearchWorkspace
    generation: int
    grid: search_kernel.SearchGrid
    query: search_kernel.SearchQuery
    status: int
    expanded: int
    end: int
    best: int
    search_ms: float

    def path_to(self, cell: int) -> tuple[npt.NDArray[np.int64], float]:
        """Padded cells from the start to ``cell`` (closed by this search), and their cost
        (summed along them as the search summed it)."""
        return search_kernel.trace_cost(self.grid, self.workspace._arrays, self.query, cell)

    def closed(self) -> npt.NDArray[np.bool_]:
        """Per padded cell of the grid: expanded by this search (its cost is then final)."""
        cells = self.grid.costs.size
        stamps = self.workspace._arrays.state[:cells] >> search_kernel.STAMP_SHIFT
        return np.asarray(stamps == self.generation + 1)

    def costs(self) -> npt.NDArray[np.float64]:
        """Per padded cell of the grid: the cost this search reached it with (a copy;
        meaningful where :meth:`closed`). Only a search that kept its costs
        (``SearchQuery.keep_costs``) has them."""
        if not self.query.keep_costs:
            raise ValueError("this search kept no per-cell costs (SearchQuery.keep_costs)")
        return self.workspace._arrays.g[: self.grid.costs.size].copy()

    def nearest_reached(self, radius2: int) -> int:
        return search_kernel.nearest_reached(
            self.grid, self.workspace._arrays, self.generation, self.query, radius2
        )
