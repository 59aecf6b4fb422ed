"""Compiled (numba) generalized gravity over a batch of configurations.

The equation of :func:`modman.statics.gravity_torques`, on the reduced joint tree of the compiled
kinematics: each joint's moved frame ``M_j`` has its z axis along the (signed) joint axis and its
origin on it, so ``tau_j = -z_j . ((C_j - M_j o_j) x g)`` for a revolute joint and
``-M_j (z_j . g)`` for a prismatic one, with ``M_j`` the mass and ``C_j`` the first mass moment of
everything the joint carries.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modman.kinematics.compiled import attach, moved_frames

__all__ = ["add_point_mass", "gravity", "joint_torque", "transform_point"]


@njit(cache=True, inline="always")
def joint_torque(a, prismatic, m_sum, sx, sy, sz, gx, gy, gz):  # type: ignore[no-untyped-def]
    """Holding torque (force) of moved frame ``a (12,)`` for mass ``m_sum`` with moment ``s``."""
    zx, zy, zz = a[2], a[6], a[10]
    if prismatic:  # the weight along the axis
        return -m_sum * (zx * gx + zy * gy + zz * gz)
    rx, ry, rz = sx - m_sum * a[3], sy - m_sum * a[7], sz - m_sum * a[11]
    mx, my, mz = ry * gz - rz * gy, rz * gx - rx * gz, rx * gy - ry * gx
    return -(zx * mx + zy * my + zz * mz)


@njit(cache=True, inline="always")
def transform_point(T, x, y, z):  # type: ignore[no-untyped-def]
    """The point ``(x, y, z)`` mapped by the row-major 4x4 ``T (16,)``."""
    return (
        T[0] * x + T[1] * y + T[2] * z + T[3],
        T[4] * x + T[5] * y + T[6] * z + T[7],
        T[8] * x + T[9] * y + T[10] * z + T[11],
    )


@njit(cache=True, inline="always")
def add_point_mass(w, P, k, m, sx, sy, sz):  # type: ignore[no-untyped-def]
    """``(m, s)`` with mass ``w`` at ``P[k]`` added: total mass and first mass moment ``s``.

    Scalars in and out rather than an accumulator array: they stay in registers.
    """
    return m + w, sx + w * P[k, 0], sy + w * P[k, 1], sz + w * P[k, 2]


@njit(cache=True)
def gravity(q, idx, Cs, link_parent, C_link, mass, com, carries, mask, m_pay, off_pay, g, out):  # type: ignore[no-untyped-def]
    """``out (B, n)``: holding torques of ``q (B, n)``; links ``(L,)``, payloads ``(E,)``."""
    B, n = q.shape
    L = mass.shape[0]
    E = m_pay.shape[0]
    M = np.empty((max(n, 1), 12))
    T = np.empty(16)
    P = np.empty((L, 3))
    PE = np.empty((E, 3))
    gx, gy, gz = g[0], g[1], g[2]
    for b in range(B):
        moved_frames(q[b], idx, Cs, M)
        for k in range(L):
            attach(M, link_parent[k], C_link[k], T)
            P[k, 0], P[k, 1], P[k, 2] = transform_point(T, com[k, 0], com[k, 1], com[k, 2])
        for e in range(E):
            attach(M, idx[2 * n + e], Cs[n + e], T)
            PE[e, 0], PE[e, 1], PE[e, 2] = transform_point(T, off_pay[e, 0], off_pay[e, 1], off_pay[e, 2])
        for j in range(n):
            m_sum = sx = sy = sz = 0.0
            for k in range(L):
                if carries[j, k]:
                    m_sum, sx, sy, sz = add_point_mass(mass[k], P, k, m_sum, sx, sy, sz)
            for e in range(E):
                if mask[e, j]:
                    m_sum, sx, sy, sz = add_point_mass(m_pay[e], PE, e, m_sum, sx, sy, sz)
            out[b, j] = joint_torque(M[j], idx[n + j], m_sum, sx, sy, sz, gx, gy, gz)
