"""Compiled kernels: the CPGM's layers, the A* search, what a path becomes, why none exists.

Everything here runs in numba's nopython mode with ``nogil=True``, so that
several searches run on several threads, and ``cache=True``, so that a process
loads machine code from disk instead of compiling it again. Each module ends
with the typed Python entry points that fix the argument types, so that one
specialisation of each kernel serves every call (``cpgm.warmup`` compiles
exactly those).

- :mod:`cpgm._kernels.clock`: the monotonic clock the search reads for its deadline.
- :mod:`cpgm._kernels.layers`: distances, zones and probabilities of a CPGM.
- :mod:`cpgm._kernels.search`: the A* over the padded search costs.
- :mod:`cpgm._kernels.path`: a found path's cells, poses and metrics, and its smoothed path.
- :mod:`cpgm._kernels.regions`: why two cells do not connect (separate regions, or a
  passage too narrow).
"""

from __future__ import annotations

from typing import Any

import numpy.typing as npt

__all__ = ["readonly"]


def readonly(array: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """A read-only view: numba types read-only arrays apart, and the CPGM layers are read-only.

    Passing every input through it gives each kernel one specialisation. An array that
    is read-only already is returned as it is.
    """
    if not array.flags.writeable:
        return array
    view = array.view()
    view.setflags(write=False)
    return view
