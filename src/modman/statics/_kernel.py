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

__all__ = ["gravity", "joint_torque"]


@njit(cache=True, inline="always")
def joint_torque(a, prismatic, m_sum, sx, sy, sz, gx, gy, gz):  # type: ignore[no-untyped-def]
    """Holding torque (force) of moved frame ``a (12,)`` for mass ``m_sum`` with moment ``s``."""
    zx, zy, zz = a[2], a[6], a[10]
    if prismatic:  # the weight along the axis
        return -m_sum * (zx * gx + zy * gy + zz * gz)
    rx, ry, rz = sx - m_sum * a[3], sy - m_sum * a[7], sz - m_sum * a[11]
    mx, my, mz = ry * gz - rz * gy, rz * gx - rx * gz, rx * gy - ry * gx
    return -(zx * mx + zy * my + zz * mz)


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
            cx, cy, cz = com[k, 0], com[k, 1], com[k, 2]
            P[k, 0] = T[0] * cx + T[1] * cy + T[2] * cz + T[3]
            P[k, 1] = T[4] * cx + T[5] * cy + T[6] * cz + T[7]
            P[k, 2] = T[8] * cx + T[9] * cy + T[10] * cz + T[11]
        for e in range(E):
            attach(M, idx[2 * n + e], Cs[n + e], T)
            cx, cy, cz = off_pay[e, 0], off_pay[e, 1], off_pay[e, 2]
            PE[e, 0] = T[0] * cx + T[1] * cy + T[2] * cz + T[3]
            PE[e, 1] = T[4] * cx + T[5] * cy + T[6] * cz + T[7]
            PE[e, 2] = T[8] * cx + T[9] * cy + T[10] * cz + T[11]
        for j in range(n):
            m_sum = 0.0
            sx = sy = sz = 0.0
            for k in range(L):
                if carries[j, k]:
                    m_sum += mass[k]
                    sx += mass[k] * P[k, 0]
                    sy += mass[k] * P[k, 1]
                    sz += mass[k] * P[k, 2]
            for e in range(E):
                if mask[e, j]:
                    m_sum += m_pay[e]
                    sx += m_pay[e] * PE[e, 0]
                    sy += m_pay[e] * PE[e, 1]
                    sz += m_pay[e] * PE[e, 2]
            out[b, j] = joint_torque(M[j], idx[n + j], m_sum, sx, sy, sz, gx, gy, gz)
