"""Compiled (numba) kernels for forward kinematics and Jacobians over the reduced joint tree.

Same equations as :mod:`modman.kinematics.reference`, written as scalar loops over the
:class:`~modman.model.JointTree`: each joint frame is ``F_j = M_parent @ C_j`` and its moved frame
``M_j = F_j @ Rz(q_j)`` (or ``Tz``), so a revolute joint costs one 3x4 product and a rotation of
two columns. Kernels are cached on disk (``cache=True``) so processes do not recompile them, and
compiled ahead of use by :mod:`modman.precompile`. The helpers are inlined (at numba's IR level)
into the kinematics' own kernels only, where it pays (a batch runs about 20% faster): inlining
re-types and re-lowers a body in every caller, and the IK, workspace, statics and planning
kernels, which call them too, compile seconds faster without it (the IK kernels about 3x).

The tree comes packed, to keep the call overhead of a single configuration low:
``idx = [parent (n) | prismatic (n) | ee_parent (n_ee)]`` and ``Cs (n + n_ee, 16)``, the
row-major 4x4 constants ``C`` then ``C_ee``. Frames are stored flat as 12 numbers (3x4 rows).
Modes: 0 forward kinematics only, 1 with the space Jacobian, 2 with the body Jacobian.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit, prange

__all__ = ["attach", "fk_jac", "fk_jac_parallel", "links_kernel", "moved_frames", "one_config"]


def _in_kinematics(expr: object, caller_ir: Any, callee_ir: object) -> bool:
    """numba's per-call-site inlining rule (given the call and both untyped IRs): inline into
    modman.kinematics' own kernels only."""
    return bool(caller_ir.func_id.modname.startswith("modman.kinematics"))


@njit(cache=True, boundscheck=False, inline=_in_kinematics)
def moved_frames(q, idx, Cs, M):  # type: ignore[no-untyped-def]
    """Fill ``M (n, 12)`` with each joint's moved frame ``F_j @ Z(q_j)`` for ``q (n,)``."""
    n = q.shape[0]
    for j in range(n):
        p = idx[j]
        c = Cs[j]
        if p < 0:
            r00, r01, r02, t0 = c[0], c[1], c[2], c[3]
            r10, r11, r12, t1 = c[4], c[5], c[6], c[7]
            r20, r21, r22, t2 = c[8], c[9], c[10], c[11]
        else:
            a = M[p]
            r00 = a[0] * c[0] + a[1] * c[4] + a[2] * c[8]
            r01 = a[0] * c[1] + a[1] * c[5] + a[2] * c[9]
            r02 = a[0] * c[2] + a[1] * c[6] + a[2] * c[10]
            t0 = a[0] * c[3] + a[1] * c[7] + a[2] * c[11] + a[3]
            r10 = a[4] * c[0] + a[5] * c[4] + a[6] * c[8]
            r11 = a[4] * c[1] + a[5] * c[5] + a[6] * c[9]
            r12 = a[4] * c[2] + a[5] * c[6] + a[6] * c[10]
            t1 = a[4] * c[3] + a[5] * c[7] + a[6] * c[11] + a[7]
            r20 = a[8] * c[0] + a[9] * c[4] + a[10] * c[8]
            r21 = a[8] * c[1] + a[9] * c[5] + a[10] * c[9]
            r22 = a[8] * c[2] + a[9] * c[6] + a[10] * c[10]
            t2 = a[8] * c[3] + a[9] * c[7] + a[10] * c[11] + a[11]
        th = q[j]
        o = M[j]
        if idx[n + j]:  # prismatic: translate along z
            o[0], o[1], o[2], o[3] = r00, r01, r02, t0 + th * r02
            o[4], o[5], o[6], o[7] = r10, r11, r12, t1 + th * r12
            o[8], o[9], o[10], o[11] = r20, r21, r22, t2 + th * r22
        else:  # revolute: rotate the x and y columns about z
            cs = np.cos(th)
            sn = np.sin(th)
            o[0], o[1], o[2], o[3] = cs * r00 + sn * r01, cs * r01 - sn * r00, r02, t0
            o[4], o[5], o[6], o[7] = cs * r10 + sn * r11, cs * r11 - sn * r10, r12, t1
            o[8], o[9], o[10], o[11] = cs * r20 + sn * r21, cs * r21 - sn * r20, r22, t2


@njit(cache=True, boundscheck=False, inline=_in_kinematics)
def attach(M, p, c, o):  # type: ignore[no-untyped-def]
    """``o (16,) = M[p] @ c`` as a row-major 4x4 (``c`` alone when ``p < 0``)."""
    if p < 0:
        for r in range(16):
            o[r] = c[r]
        return
    a = M[p]
    for r in range(3):
        a0, a1, a2, a3 = a[4 * r], a[4 * r + 1], a[4 * r + 2], a[4 * r + 3]
        o[4 * r] = a0 * c[0] + a1 * c[4] + a2 * c[8]
        o[4 * r + 1] = a0 * c[1] + a1 * c[5] + a2 * c[9]
        o[4 * r + 2] = a0 * c[2] + a1 * c[6] + a2 * c[10]
        o[4 * r + 3] = a0 * c[3] + a1 * c[7] + a2 * c[11] + a3
    o[12], o[13], o[14], o[15] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True, boundscheck=False, inline=_in_kinematics)
def one_config(q, idx, Cs, mode, M, T, J):  # type: ignore[no-untyped-def]
    """FK of one configuration, with Jacobians when ``mode`` is 1 (space) or 2 (body).

    ``q (n,)``, scratch ``M (n, 12)``, ``T (n_ee, 16)``, ``J (n_ee, 6, n)``.
    """
    n = q.shape[0]
    moved_frames(q, idx, Cs, M)
    for e in range(T.shape[0]):
        o = T[e]
        attach(M, idx[2 * n + e], Cs[n + e], o)
        if mode == 0:
            continue
        Je = J[e]
        for r in range(6):
            for k in range(n):
                Je[r, k] = 0.0
        px, py, pz = o[3], o[7], o[11]
        j = idx[2 * n + e]
        while j >= 0:
            a = M[j]
            zx, zy, zz = a[2], a[6], a[10]
            if idx[n + j]:
                wx = wy = wz = 0.0
                vx, vy, vz = zx, zy, zz
            else:
                wx, wy, wz = zx, zy, zz
                ox, oy, oz = a[3], a[7], a[11]
                if mode == 1:  # space: velocity of the point at the world origin, o x w
                    vx = oy * wz - oz * wy
                    vy = oz * wx - ox * wz
                    vz = ox * wy - oy * wx
                else:  # body: velocity of the end-effector origin, w x (p - o)
                    dx, dy, dz = px - ox, py - oy, pz - oz
                    vx = wy * dz - wz * dy
                    vy = wz * dx - wx * dz
                    vz = wx * dy - wy * dx
            if mode == 1:
                Je[0, j], Je[1, j], Je[2, j] = wx, wy, wz
                Je[3, j], Je[4, j], Je[5, j] = vx, vy, vz
            else:  # rotate into the end-effector frame with R^T
                for r in range(3):
                    Je[r, j] = o[r] * wx + o[4 + r] * wy + o[8 + r] * wz
                    Je[3 + r, j] = o[r] * vx + o[4 + r] * vy + o[8 + r] * vz
            j = idx[j]


@njit(cache=True, boundscheck=False)
def fk_jac(q, idx, Cs, mode, T, J):  # type: ignore[no-untyped-def]
    """Serial batch: ``q (B, n)``, ``T (B, n_ee, 16)``, ``J (B, n_ee, 6, n)`` (unused if mode 0).

    Returns the number of non-finite joint values (the outputs are then meaningless), so the
    caller can reject NaN input without a separate pass over ``q``.
    """
    M = np.empty((max(q.shape[1], 1), 12))
    bad = 0
    for b in range(q.shape[0]):
        for j in range(q.shape[1]):
            if not np.isfinite(q[b, j]):
                bad += 1
        one_config(q[b], idx, Cs, mode, M, T[b], J[b] if mode else J[0])
    return bad


@njit(cache=True, boundscheck=False, parallel=True)
def fk_jac_parallel(q, idx, Cs, mode, T, J, chunks):  # type: ignore[no-untyped-def]
    """As :func:`fk_jac`, the batch split into ``chunks`` contiguous parts run in parallel."""
    B = q.shape[0]
    for k in prange(chunks):
        M = np.empty((max(q.shape[1], 1), 12))
        for b in range(k * B // chunks, (k + 1) * B // chunks):
            one_config(q[b], idx, Cs, mode, M, T[b], J[b] if mode else J[0])


@njit(cache=True, boundscheck=False)
def links_kernel(q, idx, Cs, link_parent, C_link, T):  # type: ignore[no-untyped-def]
    """Link-element poses: ``q (B, n)``, ``C_link (n_links, 16)``, ``T (B, n_links, 16)``."""
    M = np.empty((max(q.shape[1], 1), 12))
    for b in range(q.shape[0]):
        moved_frames(q[b], idx, Cs, M)
        for k in range(link_parent.shape[0]):
            attach(M, link_parent[k], C_link[k], T[b, k])
