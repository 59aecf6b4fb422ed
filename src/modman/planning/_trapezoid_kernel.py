"""Compiled (numba) core of :func:`modman.planning.trapezoid.plan_joint_move`: the profiles.

The equations are those of the module docstring of :mod:`modman.planning.trapezoid`, per joint.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["profiles"]


@njit(cache=True)
def profiles(q0, q1, v, a, phase, t_acc, v_peak, acc):  # type: ignore[no-untyped-def]
    """Fill ``t_acc, v_peak, acc (n,)`` (zeros for joints that stay) and return the duration.

    Returns -1.0 when a joint's acceleration time (or ``T`` minus it) rounds to 0 s (limits whose ratios
    underflow float64), where the profile would divide by zero; the caller raises the error.
    """
    n = q0.shape[0]
    T = 0.0
    k = -1
    inv_V = 0.0
    inv_A = 0.0
    for i in range(n):
        D = abs(q1[i] - q0[i])
        if D == 0.0:
            continue
        if phase:
            # one normalised profile s(t) in [0, 1], with 1/V = max D/v and 1/A = max D/a
            inv_V = max(inv_V, D / v[i])
            inv_A = max(inv_A, D / a[i])
        else:
            # time-optimal duration of the joint alone: trapezoid, or triangle when too short
            Ti = D / v[i] + v[i] / a[i] if v[i] * v[i] / a[i] <= D else 2.0 * math.sqrt(D / a[i])
            if Ti > T:
                T = Ti
                k = i
    if phase:
        if inv_V == 0.0:
            return 0.0
        if inv_A <= inv_V * inv_V:
            common = inv_A / inv_V
            T = inv_V + common
        else:
            T = 2.0 * math.sqrt(inv_A)
            common = T / 2.0
    elif k < 0:
        return 0.0
    else:
        # the slowest joint has a single feasible profile; the others copy its shape if they can
        Dk = abs(q1[k] - q0[k])
        common = (2.0 * Dk / a[k]) / (T + math.sqrt(max(T * T - 4.0 * Dk / a[k], 0.0)))
    for i in range(n):
        D = abs(q1[i] - q0[i])
        if D == 0.0:
            continue
        if phase:
            ta = common
        else:
            # durations-T profiles over D: ta in [lo, hi] keeps |a| <= amax and |v| <= vmax;
            # lo is the stable root of ta (T - ta) = D / a
            lo = (2.0 * D / a[i]) / (T + math.sqrt(max(T * T - 4.0 * D / a[i], 0.0)))
            hi = max(min(T / 2.0, T - D / v[i]), lo)
            ta = min(max(common, lo), hi)
        if not (ta > 0.0 and T - ta > 0.0):
            return -1.0
        s = 1.0 if q1[i] > q0[i] else -1.0
        vp = D / (T - ta)
        t_acc[i] = ta
        v_peak[i] = s * vp
        acc[i] = s * vp / ta
    return T
