"""Compiled (numba) sampling of :class:`modman.planning.HermiteTrajectory`: the cubic of each
interval in its local power basis, as :class:`scipy.interpolate.CubicHermiteSpline` evaluates it.
"""

from __future__ import annotations

from numba import njit

__all__ = ["at", "sample"]


@njit(cache=True)
def at(knots, q, qd, tk, i, out_q, out_qd, out_qdd):  # type: ignore[no-untyped-def]
    """Fill ``out_q, out_qd, out_qdd (n,)`` at time ``tk`` in interval ``i`` (``0 .. K - 2``).

    ``knots (K,)``, ``q, qd (K, n)``. At or before the start the start point, at or after the end
    the end point, exactly; the velocity and acceleration are 0 outside ``[0, duration]``.
    """
    T = knots[knots.shape[0] - 1]
    h = knots[i + 1] - knots[i]
    x = min(max(tk, 0.0), T) - knots[i]
    for j in range(q.shape[1]):
        slope = (q[i + 1, j] - q[i, j]) / h
        c1 = qd[i, j]
        c2 = (3.0 * slope - 2.0 * c1 - qd[i + 1, j]) / h
        c3 = (c1 + qd[i + 1, j] - 2.0 * slope) / (h * h)
        if tk <= 0.0:
            out_q[j] = q[0, j]
        elif tk >= T:
            out_q[j] = q[q.shape[0] - 1, j]
        else:
            out_q[j] = q[i, j] + x * (c1 + x * (c2 + x * c3))
        if tk < 0.0 or tk > T:
            out_qd[j] = 0.0
            out_qdd[j] = 0.0
        else:
            out_qd[j] = c1 + x * (2.0 * c2 + 3.0 * x * c3)
            out_qdd[j] = 2.0 * c2 + 6.0 * x * c3


@njit(cache=True)
def sample(knots, q, qd, t, seg, out_q, out_qd, out_qdd):  # type: ignore[no-untyped-def]
    """Fill ``out_q, out_qd, out_qdd (m, n)`` at times ``t (m,)`` in the intervals ``seg (m,)``
    (see :func:`at`)."""
    for k in range(t.shape[0]):
        at(knots, q, qd, t[k], seg[k], out_q[k], out_qd[k], out_qdd[k])
    return 0
