"""Compiled kernels for one configuration, the call of control loops and interactive tools.

The batch kernels in :mod:`modman.kinematics.compiled` compile lazily for whatever array types they
meet. A single call cannot afford that flexibility: the wrapper would have to check ``q``'s type,
shape and dtype in Python before every call, which costs as much as the kinematics. These kernels
are compiled eagerly for exactly the types of the fast path (a C-contiguous float64 ``q (n,)``, the
:class:`~modman.model.JointTree`'s read-only packed arrays, C-contiguous float64 outputs), so
numba's dispatcher does the type check in C and raises :class:`TypeError` for anything else, which
the wrapper answers with the general, validating path. The sizes are checked here, in the kernel.

Every kernel returns a status: 0 done, 1 a non-finite joint value, 2 sizes that do not fit the tree
(``q`` of the wrong length or outputs of the wrong shape). The outputs are meaningful only for 0.

:data:`fk_one_direct` and :data:`fk_jac_one_direct` are the same kernels' compiled entry points,
without numba's dispatcher: its type resolution costs about a quarter of a microsecond, a fifth
of a single call. They do **not** check their argument types (an int64 array would be read as
float64 bits), so a caller passes exactly the signature's types: ``q`` a float64 ``ndarray`` of
one dimension (any strides), the tree's own ``idx`` and ``Cs``, and outputs it allocated itself.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from modman._entry_points import entry_point
from modman.kinematics.compiled import attach, moved_frames, one_config

__all__ = ["BAD_SIZE", "NON_FINITE", "fk_jac_one", "fk_jac_one_direct", "fk_one", "fk_one_direct"]

NON_FINITE = 1
BAD_SIZE = 2

# one signature per kernel: numba passes a writeable q to a read-only parameter at no cost
# q in any layout: the direct entry points need no contiguity test in Python to be memory-safe
_Q = types.Array(types.float64, 1, "A", readonly=True)
_IDX = types.Array(types.int64, 1, "C", readonly=True)
_CS = types.Array(types.float64, 2, "C", readonly=True)
_OUT = types.Array(types.float64, 3, "C")


@njit(types.int64(_Q, _IDX, _CS, _OUT), cache=True, boundscheck=False)
def fk_one(q, idx, Cs, T):  # type: ignore[no-untyped-def]
    """End-effector poses of one configuration: ``q (n,)`` into ``T (n_ee, 4, 4)``; a status."""
    n = q.shape[0]
    m = T.shape[0]
    if idx.shape[0] != 2 * n + m or T.shape[1] != 4 or T.shape[2] != 4:
        return BAD_SIZE
    for j in range(n):
        if not np.isfinite(q[j]):
            return NON_FINITE
    M = np.empty((max(n, 1), 12))
    moved_frames(q, idx, Cs, M)
    T16 = T.reshape((m, 16))
    for e in range(m):
        attach(M, idx[2 * n + e], Cs[n + e], T16[e])
    return 0


@njit(types.int64(_Q, _IDX, _CS, types.int64, _OUT, _OUT), cache=True, boundscheck=False)
def fk_jac_one(q, idx, Cs, mode, T, J):  # type: ignore[no-untyped-def]
    """Poses and Jacobians (``mode`` 1 space, 2 body) of one configuration; a status.

    ``q (n,)`` into ``T (n_ee, 4, 4)`` and ``J (n_ee, 6, n)``.
    """
    n = q.shape[0]
    m = T.shape[0]
    if (
        idx.shape[0] != 2 * n + m
        or T.shape[1] != 4
        or T.shape[2] != 4
        or J.shape[0] != m
        or J.shape[1] != 6
        or J.shape[2] != n
    ):
        return BAD_SIZE
    for j in range(n):
        if not np.isfinite(q[j]):
            return NON_FINITE
    M = np.empty((max(n, 1), 12))
    one_config(q, idx, Cs, mode, M, T.reshape((m, 16)), J)
    return 0


fk_one_direct = entry_point(fk_one)
""":func:`fk_one` without the dispatcher's type checks: for callers that pass its exact types."""
fk_jac_one_direct = entry_point(fk_jac_one)
""":func:`fk_jac_one` without the dispatcher's type checks: for callers that pass its exact types."""
