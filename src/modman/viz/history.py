"""Fixed-capacity time series for the live plots and the end-effector trail."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["TimeSeries"]


class TimeSeries:
    """The last ``capacity`` samples ``(t, values (width,))``, oldest first.

    Example::

        s = TimeSeries(300, 6)
        s.append(0.01, q)
        t, q = s.data()          # (k,), (k, 6)
    """

    def __init__(self, capacity: int, width: int) -> None:
        self._t = np.zeros(capacity)
        self._v = np.zeros((capacity, width))
        self._n = 0
        self._head = 0

    @property
    def width(self) -> int:
        """Values per sample."""
        return int(self._v.shape[1])

    def __len__(self) -> int:
        return self._n

    def clear(self) -> None:
        """Forget every sample."""
        self._n = self._head = 0

    def append(self, t: float, values: ArrayLike) -> None:
        """Add a sample, dropping the oldest when full."""
        cap = len(self._t)
        self._t[self._head] = t
        self._v[self._head] = values
        self._head = (self._head + 1) % cap
        self._n = min(self._n + 1, cap)

    def data(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Copies of the times ``(k,)`` and values ``(k, width)``, oldest first."""
        cap = len(self._t)
        idx = (np.arange(self._n) + self._head - self._n) % cap
        return self._t[idx].copy(), self._v[idx].copy()
