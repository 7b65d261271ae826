"""``python -m tests.reliability.stalled_serve``: ``cpgm serve``, but a picture of a map of
:data:`STALL_SHAPE` never ends.

A fault injected into real work, not a stand-in for what is tested: the test of a
stuck worker needs work that obeys no deadline and no cancel flag, and the service
has none of its own any more (a ``scale=1e-300`` picture was one, in issue 18). Such
a picture blocks its worker for good, as that one did; everything else, the
readiness, the other worker, the shutdown, is ``cpgm serve``'s own.
"""

from __future__ import annotations

import sys
import threading
from typing import Any

import cpgm
from service import cli

STALL_SHAPE = (3, 7)
"""``(rows, cols)`` of the maps whose pictures never end."""


def main() -> int:
    render = cpgm.render

    def stalling_render(source: Any, *args: Any, **kwargs: Any) -> bytes:
        occupancy = getattr(source, "map", source)
        if getattr(occupancy, "shape", None) == STALL_SHAPE:
            threading.Event().wait()  # for ever: no checkpoint, no deadline
        return render(source, *args, **kwargs)

    cpgm.render = stalling_render  # type: ignore[assignment]
    return cli.main(["serve"])


if __name__ == "__main__":
    sys.exit(main())
