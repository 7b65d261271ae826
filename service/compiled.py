"""Every compiled function the service runs, loaded (or compiled) in one call.

``cpgm serve`` calls it before it says it is ready, and ``cpgm warmup`` when an
image is built, so that a container never compiles at run time (numba writes
what it compiles to its cache; ``scripts/container-test`` checks that nothing
new appears there).
"""

from __future__ import annotations

import cpgm
from service import json_answers, json_lists

__all__ = ["warm_up"]


def warm_up() -> None:
    """The core's kernels, the body scanner and the answer writer. Blocking."""
    cpgm.warmup()
    json_lists.warm_up()
    json_answers.warm_up()
