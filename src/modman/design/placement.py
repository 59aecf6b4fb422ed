"""One piece placed on a port frame, compiled: the arithmetic of :func:`~modman.design.skeleton.apply_piece`.

The enumeration places every prefix state's every next module (hundreds of thousands of times
for a few-module inventory); with numpy each placement is a dozen small-array calls, here one
kernel call that fills the module frame, the world screws, the placed points and the quantised
numbers the step's digest and keys are made of.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["place_step"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True, boundscheck=False)
def place_step(
    attach: Array,
    conn: Array,
    X_in: Array,
    T_out: Array,
    screws: Array,
    points: Array,
    n_nodes: int,
    n_caps: int,
    connected: bool,
    W: Array,
    out: Array,
    world_screws: Array,
    world_points: Array,
    quantum: float,
    keys: IntArray,
    out_keys: IntArray,
) -> None:  # pragma: no cover - compiled; every enumeration test runs it
    """Fill ``W`` (``attach @ conn @ X_in``, or ``attach`` for a base: ``connected`` False),
    ``out = W @ T_out``, the screws ``(k, 6)`` and points ``(L + 2c, 3)`` in the world, and the
    digest's numbers ``keys`` quantised on ``quantum`` (``rint(x / quantum)``): screws, mass
    centres, capsule midpoint sums ``a + b``, the six products of ``d = b - a`` (``d d^T``, upper
    triangle), then (connected) the port's z axis and origin; ``out_keys (3, 4)``: ``out[:3]``
    quantised the same way."""
    floats = np.empty(keys.shape[0])
    if connected:
        tmp = np.empty((4, 4))
        for i in range(4):
            for j in range(4):
                s = 0.0
                for k in range(4):
                    s += attach[i, k] * conn[k, j]
                tmp[i, j] = s
        for i in range(4):
            for j in range(4):
                s = 0.0
                for k in range(4):
                    s += tmp[i, k] * X_in[k, j]
                W[i, j] = s
    else:
        W[:, :] = attach
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += W[i, k] * T_out[k, j]
            out[i, j] = s
    tx, ty, tz = W[0, 3], W[1, 3], W[2, 3]
    f = 0
    for j in range(screws.shape[0]):
        o = world_screws[j]
        for r in range(3):
            o[r] = W[r, 0] * screws[j, 0] + W[r, 1] * screws[j, 1] + W[r, 2] * screws[j, 2]
            o[3 + r] = W[r, 0] * screws[j, 3] + W[r, 1] * screws[j, 4] + W[r, 2] * screws[j, 5]
        o[3] += ty * o[2] - tz * o[1]
        o[4] += tz * o[0] - tx * o[2]
        o[5] += tx * o[1] - ty * o[0]
        for r in range(6):
            floats[f] = o[r]
            f += 1
    for p in range(points.shape[0]):
        for r in range(3):
            world_points[p, r] = (
                W[r, 0] * points[p, 0] + W[r, 1] * points[p, 1] + W[r, 2] * points[p, 2] + W[r, 3]
            )
    for p in range(n_nodes):
        for r in range(3):
            floats[f] = world_points[p, r]
            f += 1
    for c in range(n_caps):
        a = world_points[n_nodes + c]
        b = world_points[n_nodes + n_caps + c]
        for r in range(3):
            floats[f] = a[r] + b[r]
            f += 1
    for c in range(n_caps):
        a = world_points[n_nodes + c]
        b = world_points[n_nodes + n_caps + c]
        d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        floats[f], floats[f + 1], floats[f + 2] = d0 * d0, d0 * d1, d0 * d2
        floats[f + 3], floats[f + 4], floats[f + 5] = d1 * d1, d1 * d2, d2 * d2
        f += 6
    if connected:
        for r in range(3):
            floats[f] = attach[r, 2]
            floats[f + 1] = attach[r, 3]
            f += 2
    for i in range(keys.shape[0]):
        keys[i] = np.int64(np.rint(floats[i] / quantum))
    for i in range(3):
        for j in range(4):
            out_keys[i, j] = np.int64(np.rint(out[i, j] / quantum))
