"""Compiled (numba) core of :func:`modman.planning.trapezoid.plan_joint_move`: checks, profiles, samples.

The equations are those of the module docstring of :mod:`modman.planning.trapezoid`, per joint.
:func:`plan` checks its inputs itself, so that a float64 call needs no Python-level validation:
on any refusal it returns a negative code and the caller re-checks in Python for the message.
"""

from __future__ import annotations

import math

from numba import njit, types

from modman._entry_points import entry_point
from modman.planning._checks import MAX_DURATION

__all__ = ["BAD_INPUT", "ROUNDED_PHASE", "TOO_LONG", "plan", "plan_direct", "profiles", "sample"]

ROUNDED_PHASE = -1.0
"""An acceleration time (or ``T`` minus it) rounds to 0 s: the profile would divide by it."""
BAD_INPUT = -2.0
"""A position is not finite, or a limit is not finite and positive."""
TOO_LONG = -3.0
"""The lower bound on the duration exceeds ``max_duration`` (or overflows)."""


@njit(cache=True)
def profiles(q0, q1, v, a, phase, t_acc, v_peak, acc):  # type: ignore[no-untyped-def]
    """Fill ``t_acc, v_peak, acc (n,)`` (zeros for joints that stay) and return the duration.

    Returns :data:`ROUNDED_PHASE` when a joint's acceleration time (or ``T`` minus it) rounds to
    0 s (limits whose ratios underflow float64), where the profile would divide by zero.
    """
    n = q0.shape[0]
    T = 0.0
    k = -1
    inv_V = 0.0
    inv_A = 0.0
    moving = False
    for i in range(n):
        t_acc[i] = v_peak[i] = acc[i] = 0.0
        D = abs(q1[i] - q0[i])
        if D == 0.0:
            continue
        moving = True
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
        # no joint moves, or every moving joint's duration rounds to 0 (D / a underflows): a
        # zero-length move between different end points would break sample(0) == q_from
        return ROUNDED_PHASE if moving else 0.0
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
            return ROUNDED_PHASE
        s = 1.0 if q1[i] > q0[i] else -1.0
        vp = D / (T - ta)
        t_acc[i] = ta
        v_peak[i] = s * vp
        acc[i] = s * vp / ta
    return T


# One explicit signature: the dispatcher refuses anything but float64 1-D arrays with a TypeError
# (no conversion, no new compilation), which is the planner's first check. The inputs are typed
# read-only, which writeable arrays also match: an IK answer's (read-only) q plans as it is.
_IN = types.Array(types.float64, 1, "A", readonly=True)


@njit(types.float64(_IN, _IN, _IN, _IN, types.boolean, types.Array(types.float64, 2, "C")), cache=True)
def plan(q0, q1, v, a, phase, out):  # type: ignore[no-untyped-def]
    """Check the inputs and fill ``out (7, n)``: rows ``q0, q1, t_acc, v_peak, a, v, a_max``.

    Returns the duration, or one of the negative codes of this module (``out`` then undefined);
    moves longer than :data:`~modman.planning.MAX_DURATION` are refused.
    The duration bound, ``max_i max(D_i / v_i, 2 sqrt(D_i / a_i))``, never exceeds the duration:
    no joint can travel ``D_i`` faster at its speed limit, or from rest to rest at its acceleration
    limit; it is checked before the profiles, whose ``T**2`` and ``D / a`` would overflow.
    """
    n = q0.shape[0]
    if q1.shape[0] != n or v.shape[0] != n or a.shape[0] != n or out.shape[1] != n:
        return BAD_INPUT
    lower = 0.0
    for i in range(n):
        if not (math.isfinite(q0[i]) and math.isfinite(q1[i])):
            return BAD_INPUT
        if not (math.isfinite(v[i]) and v[i] > 0.0 and math.isfinite(a[i]) and a[i] > 0.0):
            return BAD_INPUT
        d = abs(q1[i] - q0[i])
        lower = max(lower, d / v[i], 2.0 * math.sqrt(d / a[i]))
        out[0, i] = q0[i]
        out[1, i] = q1[i]
        out[5, i] = v[i]
        out[6, i] = a[i]
    if not lower <= MAX_DURATION:
        return TOO_LONG
    return profiles(q0, q1, v, a, phase, out[2], out[3], out[4])


plan_direct = entry_point(plan)
""":func:`plan` without the dispatcher's type checks: for callers that pass its exact types."""


@njit(cache=True)
def sample(t, rows, T, q, qd, qdd):  # type: ignore[no-untyped-def]
    """Fill ``q, qd, qdd (m, n)`` at times ``t (m,)`` from ``rows`` of :func:`plan`.

    Outside ``[0, T]`` the end points at rest, bit for bit (``t >= T`` gives ``q1`` itself).
    """
    n = rows.shape[1]
    for k in range(t.shape[0]):
        tk = t[k]
        for i in range(n):
            if tk < 0.0:
                q[k, i], qd[k, i], qdd[k, i] = rows[0, i], 0.0, 0.0
                continue
            if tk >= T:
                q[k, i], qd[k, i], qdd[k, i] = rows[1, i], 0.0, 0.0
                continue
            ta, v, acc = rows[2, i], rows[3, i], rows[4, i]
            rest = T - tk
            if tk < ta:
                q[k, i], qd[k, i], qdd[k, i] = rows[0, i] + 0.5 * acc * tk**2, acc * tk, acc
            elif rest < ta:
                q[k, i], qd[k, i], qdd[k, i] = rows[1, i] - 0.5 * acc * rest**2, acc * rest, -acc
            else:
                q[k, i], qd[k, i], qdd[k, i] = rows[0, i] + v * (tk - 0.5 * ta), v, 0.0
    return 0
