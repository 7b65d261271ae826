"""Checks shared by the parameter classes: every bad value becomes :class:`InvalidInput`."""

from __future__ import annotations

import numpy as np

from cpgm.errors import InvalidInput


def number(name: str, value: object) -> float:
    """``value`` as a float, or :class:`InvalidInput` naming the parameter (bools refused)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InvalidInput(f"{name} must be a number", **{name: repr(value)})
    return float(value)
