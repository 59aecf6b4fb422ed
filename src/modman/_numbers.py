"""The one test of "a finite real number" that every file reader and argument check shares."""

from __future__ import annotations

import math
import numbers
from typing import TypeGuard

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import ConfigurationError

__all__ = ["is_finite_real", "positive_number", "real_array", "shown"]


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


def real_array(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """``value`` as a float64 array of any shape, checked to hold real numbers only.

    Strings (which numpy would parse: ``"1.5"``), booleans, complex numbers, ``None`` and ragged
    nestings are rejected; shape and finiteness are left to the caller, whose message says what
    shape it wants.

    Raises:
        ConfigurationError: ``value`` is not an array of real numbers.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value  # the common case: nothing to convert or check

    def bad() -> ConfigurationError:  # built only when raised: the repr of a large array is slow
        return ConfigurationError(f"{name} must be real numbers, got {shown(value)}")

    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise bad() from None
    if raw.dtype.kind == "O" and all(
        isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_) for x in raw.flat
    ):  # e.g. Fraction objects: real, but numpy keeps them as objects
        raw = raw.astype(np.float64)
    if raw.dtype.kind not in "iuf":
        raise bad()
    return np.asarray(raw, dtype=np.float64)


def shown(value: object, width: int = 60) -> str:
    """``repr(value)`` for an error message, at most ``width`` characters; an integer too large
    for ``repr`` (past 4300 digits Python refuses, and raises ValueError) by its size."""
    if isinstance(value, int) and not -(10**18) < value < 10**18:
        return f"an integer of {value.bit_length()} bits"
    return f"{value!r:.{width}}"


def positive_number(value: object, name: str, *, allow_zero: bool = False) -> float:
    """``value`` as a float, checked to be a finite real number > 0 (or >= 0 with ``allow_zero``).

    Any :class:`numbers.Real` is accepted (``np.float32``, ``np.int64``, ...), but not ``bool``:
    ``True`` as a speed is a mistake, not 1 m/s.

    Raises:
        ConfigurationError: ``value`` is not such a number.
    """
    if not (is_finite_real(value) and (value >= 0.0 if allow_zero else value > 0.0)):
        kind = "non-negative" if allow_zero else "positive"
        raise ConfigurationError(f"{name} must be a {kind} number, got {shown(value)}")
    return float(value)
