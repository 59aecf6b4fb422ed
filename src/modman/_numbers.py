"""The one test of "a finite real number" that every file reader and argument check shares."""

from __future__ import annotations

import math
import numbers
from typing import TypeGuard

__all__ = ["is_finite_real"]


def is_finite_real(value: object) -> TypeGuard[float]:
    """True for a finite ``int``, ``float`` or numpy real scalar; False for bools and the rest.

    A 400-digit integer from a YAML or JSON file is not finite as a float: ``math.isfinite``
    raises ``OverflowError`` on it, which here means False.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False
