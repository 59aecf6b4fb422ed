"""The compiled entry point of an eagerly compiled kernel: the single calls' fast path.

A kernel compiled for one explicit signature (``@njit(sig)``) has one overload; its entry point
calls the machine code without numba's dispatcher, whose type resolution costs about a quarter of
a microsecond. The entry point does **not** check its argument types (an int64 array is read as
float64 bits, a 2-D array as its first column), so its callers test dtype and ndim first
(:func:`modman.kinematics.forward_kinematics`, :func:`modman.planning.plan_joint_move`).
"""

from __future__ import annotations

from typing import Any

__all__ = ["entry_point"]


def entry_point(kernel: Any) -> Any:
    """The compiled entry point of ``kernel``, a numba dispatcher with exactly one signature."""
    (compiled,) = kernel.overloads.values()
    return compiled.entry_point
