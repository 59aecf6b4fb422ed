"""The array types of modman's annotations, defined once.

``Array`` is a float64 array, ``IntArray`` an int64 array and ``BoolArray`` a bool array (numpy's
``NDArray``); shapes are stated in the docstrings, as ``q (..., n)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["Array", "BoolArray", "IntArray"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
