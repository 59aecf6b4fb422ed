"""Compiled (numba) Newton IK along a sampled path, seeded sample to sample.

The same steps as the readable description in :mod:`modman.planning.cartesian`: at each sample,
``dq = J^+ e`` with ``J^+`` from the SVD of the task Jacobian (angular rows scaled by ``rho``,
linear rows at the tool point, from the space Jacobian of
:func:`modman.kinematics.compiled.one_config`) until the error is below ``tol``. The kernel stops at
the first sample that fails a check and returns a status code for the caller to explain:

- 0 done; 1 singular (``value`` = smallest singular value); 2 no convergence (``value`` =
  residual); 3 joint ``j`` outside its limits (``value`` = its angle); 4 joint ``j`` jumps
  (``value`` = the step).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modman.kinematics.compiled import one_config

__all__ = ["ik_path", "rotation_vector"]


@njit(cache=True)
def rotation_vector(R):  # type: ignore[no-untyped-def]
    """Rotation vector ``(3,)`` of a rotation matrix ``R (3, 3)`` (angle in [0, pi])."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    c = min(1.0, max(-1.0, 0.5 * (tr - 1.0)))
    angle = np.arccos(c)
    out = np.empty(3)
    vx, vy, vz = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    if angle < 1e-6:
        out[0], out[1], out[2] = 0.5 * vx, 0.5 * vy, 0.5 * vz
        return out
    if np.pi - angle > 1e-4:
        k = angle / (2.0 * np.sin(angle))
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
        return out
    # near pi: the axis from the largest diagonal entry of (R + I) / 2, its sign from R - R^T
    d0, d1, d2 = R[0, 0], R[1, 1], R[2, 2]
    if d0 >= d1 and d0 >= d2:
        x = np.sqrt(max(0.5 * (d0 + 1.0), 0.0))
        y, z = (R[0, 1] + R[1, 0]) / (4.0 * x), (R[0, 2] + R[2, 0]) / (4.0 * x)
        sgn = 1.0 if vx >= 0.0 else -1.0
    elif d1 >= d2:
        y = np.sqrt(max(0.5 * (d1 + 1.0), 0.0))
        x, z = (R[0, 1] + R[1, 0]) / (4.0 * y), (R[1, 2] + R[2, 1]) / (4.0 * y)
        sgn = 1.0 if vy >= 0.0 else -1.0
    else:
        z = np.sqrt(max(0.5 * (d2 + 1.0), 0.0))
        x, y = (R[0, 2] + R[2, 0]) / (4.0 * z), (R[1, 2] + R[2, 1]) / (4.0 * z)
        sgn = 1.0 if vz >= 0.0 else -1.0
    norm = np.sqrt(x * x + y * y + z * z)
    out[0], out[1], out[2] = sgn * angle * x / norm, sgn * angle * y / norm, sgn * angle * z / norm
    return out


@njit(cache=True)
def ik_path(  # type: ignore[no-untyped-def]
    q0,
    idx,
    Cs,
    n_ee,
    e,
    p_ref,
    R_ref,
    lower,
    upper,
    position_only,
    rho,
    tol,
    max_iter,
    min_sigma,
    max_step,
    q_out,
    sigma_out,
):
    """Solve every sample of ``p_ref (K, 3)``, ``R_ref (K, 3, 3)``; returns ``(status, k, j, value)``."""
    n = q0.shape[0]
    K = p_ref.shape[0]
    M = np.empty((max(n, 1), 12))
    T = np.empty((n_ee, 16))
    J = np.empty((n_ee, 6, n))
    cur = q0.copy()
    m = 3 if position_only else 6
    Jt = np.empty((m, n))
    err = np.empty(m)
    Rc = np.empty((3, 3))
    Rerr = np.empty((3, 3))
    residual = 0.0
    for k in range(K):
        converged = False
        for _ in range(max_iter):
            one_config(cur, idx, Cs, 1, M, T, J)
            o = T[e]
            px, py, pz = o[3], o[7], o[11]
            for r in range(3):
                for c in range(3):
                    Rc[r, c] = o[4 * r + c]
            off = 0
            if not position_only:
                # orientation error in the world frame: log(R_ref R^T)
                for r in range(3):
                    for c in range(3):
                        Rerr[r, c] = (
                            R_ref[k, r, 0] * Rc[c, 0] + R_ref[k, r, 1] * Rc[c, 1] + R_ref[k, r, 2] * Rc[c, 2]
                        )
                w = rotation_vector(Rerr)
                for r in range(3):
                    err[r] = rho * w[r]
                    for j in range(n):
                        Jt[r, j] = rho * J[e, r, j]
                off = 3
            err[off], err[off + 1], err[off + 2] = p_ref[k, 0] - px, p_ref[k, 1] - py, p_ref[k, 2] - pz
            for j in range(n):
                wx, wy, wz = J[e, 0, j], J[e, 1, j], J[e, 2, j]
                # velocity of the tool point: v + w x p
                Jt[off, j] = J[e, 3, j] + wy * pz - wz * py
                Jt[off + 1, j] = J[e, 4, j] + wz * px - wx * pz
                Jt[off + 2, j] = J[e, 5, j] + wx * py - wy * px
            U, S, Vt = np.linalg.svd(Jt, False)
            smin = S[S.shape[0] - 1]  # min(m, n) values: an arm with fewer joints uses them all
            sigma_out[k] = smin
            if smin < min_sigma:
                return 1, k, 0, smin
            residual = 0.0
            for r in range(m):
                residual = max(residual, abs(err[r]))
            if residual < tol:
                converged = True
                break
            y = (U.T @ err) / S
            cur += Vt.T @ y
        if not converged:
            return 2, k, 0, residual
        for j in range(n):
            if cur[j] < lower[j] - 1e-9 or cur[j] > upper[j] + 1e-9:
                return 3, k, j, cur[j]
        if k > 0:
            for j in range(n):
                if abs(cur[j] - q_out[k - 1, j]) > max_step:
                    return 4, k, j, abs(cur[j] - q_out[k - 1, j])
        for j in range(n):
            q_out[k, j] = cur[j]
    return 0, 0, 0, 0.0
