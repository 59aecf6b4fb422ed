"""Argument checks shared by the planners and their trajectories.

One helper per kind of argument, so that :func:`~modman.planning.plan_joint_move`,
:func:`~modman.planning.plan_cartesian` and both trajectory classes reject the same bad input with
the same one-line :class:`~modman.errors.ConfigurationError`, instead of letting numpy fail later
with a broadcast error, a ``MemoryError`` or a division by zero.
"""

from __future__ import annotations

import math
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError
from modman.typing import Array
from modman.validate import positive_number, real_array, shown

__all__ = [
    "MAX_DURATION",
    "MAX_SAMPLES",
    "RealNumber",
    "limit_array",
    "positive_number",
    "real_array",
    "sample_times",
    "time_grid",
]

RealNumber: TypeAlias = float | np.floating[Any] | np.integer[Any]
"""What the planners take as a number: Python and numpy reals (checked by :func:`positive_number`)."""

MAX_DURATION = 1.0e6
"""s: the longest move or path the planners accept (about 11.6 days). Far beyond any real move, so
longer ones come from limits in the wrong unit; it also keeps the profile arithmetic (``T**2``,
``D / a``) well inside the float64 range."""

MAX_SAMPLES = 2_000_000
"""The most samples :meth:`~modman.planning.JointTrajectory.sampled` (and ``times``) return: 33 min
at 1 kHz. A ``(T, 7)`` float64 array of that many is 112 MB; sampling builds several of them."""


def limit_array(value: ArrayLike, n: int, name: str) -> Array:
    """A speed or acceleration limit, a scalar or ``(n,)``, as a fresh ``(n,)`` positive array.

    Raises:
        ConfigurationError: Not real numbers, a shape other than scalar or ``(n,)``, or a value
            that is not finite and positive.
    """
    try:
        arr = real_array(value, name)
    except ConfigurationError:
        arr = np.zeros(0)  # reported below, with the expected shape
    if arr.ndim == 0 or arr.shape == (1,):
        arr = np.full(n, float(arr.reshape(-1)[0]))
    elif arr.shape == (n,):
        arr = arr.copy()
    else:
        raise ConfigurationError(
            f"{name} must be a positive number or {n} positive numbers, got {shown(value)}"
        )
    if not (np.isfinite(arr).all() and (arr > 0.0).all()):
        raise ConfigurationError(f"{name} must be positive and finite, got {arr.tolist()}")
    return arr


def sample_times(t: ArrayLike) -> Array:
    """Sample times: a finite real scalar or ``(T,)``, as float64 (0-D for a scalar).

    Raises:
        ConfigurationError: Anything else.
    """
    tt = real_array(t, "sample times")
    if tt.ndim > 1:
        raise ConfigurationError(f"sample times must be a scalar or a 1-D array, got shape {tt.shape}")
    if not np.all(np.isfinite(tt)):
        raise ConfigurationError("sample times must be finite numbers (no NaN or inf)")
    return tt


def time_grid(duration: float, rate_hz: object) -> Array:
    """``(T,)`` times ``k / rate_hz`` from 0 up to the first one at or after ``duration``.

    Raises:
        ConfigurationError: ``rate_hz`` is not a positive number, or the grid would have more than
            :data:`MAX_SAMPLES` samples.
    """
    rate = positive_number(rate_hz, "rate_hz")
    intervals = duration * rate  # may be inf: compared before math.ceil, which would overflow
    # at most MAX_SAMPLES - 2 intervals: ceil and the rounding step below add up to 2 samples
    if not intervals <= MAX_SAMPLES - 2:
        raise ConfigurationError(
            f"sampling {duration:.6g} s at rate_hz={rate:g} would give {intervals + 1:.3g} samples, "
            f"more than the limit {MAX_SAMPLES}: lower rate_hz, or sample(t) at chosen times"
        )
    steps = math.ceil(intervals)
    if steps / rate < duration:  # rounding: the last sample must not precede the end
        steps += 1
    return np.arange(steps + 1, dtype=np.float64) / rate
