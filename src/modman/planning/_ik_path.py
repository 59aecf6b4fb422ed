"""Compiled (numba) kernels of the Cartesian planner: Newton IK along a sampled path, the path
speed profile and the accuracy of the executed trajectory.

The IK takes the steps described in :mod:`modman.planning.cartesian`: at each sample,
``dq = J^+ e`` with ``J^+`` the pseudo-inverse of the task Jacobian (angular rows scaled by
``rho``, linear rows at the tool point, from the space Jacobian of
:func:`modman.kinematics.compiled.one_config`) until the error is below ``tol``, seeded with the
previous solution plus the predicted step ``J^+ J d`` (``d`` the previous step: its task-space
motion, in the row space as a Newton step would be). The orientation error is
:func:`modman.ik.compiled.rotation_log`, the IK solver's own.
``J^+ e`` is solved through the Cholesky factor of the smaller Gram matrix
(``J J^T`` for a redundant or square task, ``J^T J`` for fewer joints than task rows: the
minimum-norm, or least-squares, solution that the SVD gives for a full-rank ``J``), and the
smallest singular value is the square root of that Gram matrix's smallest eigenvalue, computed
once per sample at the solution by inverse iteration seeded with the previous sample's
eigenvector (cyclic Jacobi where the matrix is singular to working precision). LAPACK's SVD of a
6x7 matrix costs 20 us from numba, ten times a Newton step. The kernel stops at the first sample
that fails a check and returns a status code for the caller to explain:

- 0 done; 1 singular (``value`` = smallest singular value); 2 no convergence (``value`` =
  residual); 3 joint ``j`` outside its limits (``value`` = its angle); 4 joint ``j`` jumps
  (``value`` = the step).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modman.ik.compiled import gram, mul_transposed, rotation_log
from modman.kinematics.compiled import one_config
from modman.planning._hermite_kernel import at

__all__ = ["accuracy", "ik_path", "min_eigenvalue", "speed_profile"]


@njit(cache=True)
def min_eigenvalue(G, A):  # type: ignore[no-untyped-def]
    """Smallest eigenvalue of the symmetric ``G (r, r)`` by cyclic Jacobi rotations (scratch ``A``)."""
    r = G.shape[0]
    scale = 0.0
    for p in range(r):
        for q in range(r):
            A[p, q] = G[p, q]
            scale += G[p, q] * G[p, q]
    for _ in range(60):  # quadratic convergence: 6x6 takes 5 to 8 sweeps
        off = 0.0
        for p in range(r - 1):
            for q in range(p + 1, r):
                off += A[p, q] * A[p, q]
        if off <= 1e-32 * scale:
            break
        for p in range(r - 1):
            for q in range(p + 1, r):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(r):  # A R: columns p and q
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(r):  # R^T (A R): rows p and q
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
    low = A[0, 0]
    for p in range(1, r):
        low = min(low, A[p, p])
    return low


@njit(cache=True)
def _cholesky(G, L):  # type: ignore[no-untyped-def]
    """Lower Cholesky factor ``L`` of the symmetric ``G (r, r)``; False if ``G`` is not positive
    definite to working precision (a pivot below 1e-14 of the diagonal's largest entry)."""
    r = G.shape[0]
    top = 0.0
    for i in range(r):
        top = max(top, G[i, i])
    for i in range(r):
        for j in range(i + 1):
            acc = G[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 1e-14 * top:
                    return False
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    return True


@njit(cache=True)
def _solve(L, b, y):  # type: ignore[no-untyped-def]
    """``y = (L L^T)^-1 b``."""
    r = L.shape[0]
    for i in range(r):  # L z = b
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * y[k]
        y[i] = acc / L[i, i]
    for i in range(r - 1, -1, -1):  # L^T y = z
        acc = y[i]
        for k in range(i + 1, r):
            acc -= L[k, i] * y[k]
        y[i] = acc / L[i, i]


@njit(cache=True)
def _smallest_eigenvalue(G, L, v, w):  # type: ignore[no-untyped-def]
    """Smallest eigenvalue of ``G = L L^T`` by inverse iteration from the unit vector ``v``, which
    is left at its eigenvector: seeded with the previous sample's, two or three iterations do.

    The Rayleigh quotient's error is ``(lambda_2 - lambda_1) sin^2`` of the vector's error, so it
    is accurate whether the gap is large (fast convergence) or small (small error)."""
    r = G.shape[0]
    previous = np.inf
    for _ in range(100):
        _solve(L, v, w)
        norm = 0.0
        for i in range(r):
            norm += w[i] * w[i]
        norm = np.sqrt(norm)
        for i in range(r):
            v[i] = w[i] / norm
        estimate = 1.0 / norm
        if abs(estimate - previous) <= 1e-14 * estimate:
            break
        previous = estimate
    quotient = 0.0
    for i in range(r):
        acc = 0.0
        for k in range(r):
            acc += G[i, k] * v[k]
        quotient += v[i] * acc
    return quotient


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
    r = min(m, n)
    wide = m <= n  # J J^T (m x m): minimum norm; else J^T J (n x n): least squares
    Jt = np.empty((m, n))
    err = np.empty(m)
    G = np.empty((r, r))
    A = np.empty((r, r))
    L = np.empty((r, r))
    b = np.empty(r)
    y = np.empty(r)
    ev = np.full(r, 1.0 / np.sqrt(r))  # the smallest eigenvector of G, carried along the path
    Rc = np.empty((3, 3))
    Rerr = np.empty((3, 3))
    residual = 0.0
    ahead = np.zeros(n)  # the predicted step to the next sample
    u = np.empty(r)
    dq = np.empty(n)  # a Newton step
    for k in range(K):
        for j in range(n):
            cur[j] += ahead[j]
        converged = False
        for _ in range(max_iter):
            one_config(cur, idx, Cs, 1, M, T, J)
            o = T[e]
            px, py, pz = o[3], o[7], o[11]
            for rr in range(3):
                for c in range(3):
                    Rc[rr, c] = o[4 * rr + c]
            off = 0
            if not position_only:
                # orientation error in the world frame: log(R_ref R^T)
                for rr in range(3):
                    for c in range(3):
                        Rerr[rr, c] = (
                            R_ref[k, rr, 0] * Rc[c, 0]
                            + R_ref[k, rr, 1] * Rc[c, 1]
                            + R_ref[k, rr, 2] * Rc[c, 2]
                        )
                wx, wy, wz, _ = rotation_log(
                    Rerr[0, 0],
                    Rerr[0, 1],
                    Rerr[0, 2],
                    Rerr[1, 0],
                    Rerr[1, 1],
                    Rerr[1, 2],
                    Rerr[2, 0],
                    Rerr[2, 1],
                    Rerr[2, 2],
                )
                err[0], err[1], err[2] = rho * wx, rho * wy, rho * wz
                for rr in range(3):
                    for j in range(n):
                        Jt[rr, j] = rho * J[e, rr, j]
                off = 3
            err[off], err[off + 1], err[off + 2] = p_ref[k, 0] - px, p_ref[k, 1] - py, p_ref[k, 2] - pz
            for j in range(n):
                wx, wy, wz = J[e, 0, j], J[e, 1, j], J[e, 2, j]
                # velocity of the tool point: v + w x p
                Jt[off, j] = J[e, 3, j] + wy * pz - wz * py
                Jt[off + 1, j] = J[e, 4, j] + wz * px - wx * pz
                Jt[off + 2, j] = J[e, 5, j] + wx * py - wy * px
            gram(Jt, m, n, G)
            residual = 0.0
            for rr in range(m):
                residual = max(residual, abs(err[rr]))
            factored = _cholesky(G, L)
            if residual < tol and factored:
                smin = np.sqrt(max(_smallest_eigenvalue(G, L, ev, y), 0.0))
                sigma_out[k] = smin
                if smin < min_sigma:
                    return 1, k, 0, smin
                converged = True
                break
            if wide:
                for rr in range(m):
                    b[rr] = err[rr]
            else:
                mul_transposed(Jt, m, n, err, b)
            if not factored:  # rank deficient to working precision: at a singularity
                smin = np.sqrt(max(min_eigenvalue(G, A), 0.0))
                sigma_out[k] = smin
                return 1, k, 0, smin
            _solve(L, b, y)
            if wide:
                mul_transposed(Jt, m, n, y, dq)
                for j in range(n):
                    cur[j] += dq[j]
            else:
                for j in range(n):
                    cur[j] += y[j]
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
        if k > 0:
            # predict the next step: the last one's task-space motion, mapped back by the
            # pseudo-inverse at this sample (J^+ J d: the row-space part of the step d), so the
            # seed moves as a Newton step would and keeps the minimum-norm redundancy resolution;
            # one Newton step per sample fewer
            for j in range(n):
                ahead[j] = cur[j] - q_out[k - 1, j]
            if wide:
                for rr in range(m):
                    acc = 0.0
                    for j in range(n):
                        acc += Jt[rr, j] * ahead[j]
                    u[rr] = acc
                _solve(L, u, y)
                mul_transposed(Jt, m, n, y, ahead)
    return 0, 0, 0, 0.0


@njit(cache=True)
def speed_profile(cap, acc, ds, v):  # type: ignore[no-untyped-def]
    """Fill ``v (K,)``: the largest speed under ``cap (K,)``, from rest to rest, with the path
    acceleration between samples ``k`` and ``k + 1`` (``ds[k]`` apart) at most
    ``min(acc[k], acc[k + 1])``."""
    K = cap.shape[0]
    for k in range(K):
        v[k] = cap[k]
    v[0] = v[K - 1] = 0.0
    for k in range(1, K):  # forward: accelerate from rest
        v[k] = min(v[k], np.sqrt(v[k - 1] ** 2 + 2.0 * min(acc[k - 1], acc[k]) * ds[k - 1]))
    for k in range(K - 2, -1, -1):  # backward: brake to rest
        v[k] = min(v[k], np.sqrt(v[k + 1] ** 2 + 2.0 * min(acc[k], acc[k + 1]) * ds[k]))
    return 0


@njit(cache=True)
def accuracy(knots, q, qd, t, seg, v_max, idx, Cs, n_ee, e, p_ref, R_ref, max_accel):  # type: ignore[no-untyped-def]
    """The executed trajectory against the reference, at times ``t (T,)`` in intervals ``seg``.

    The joints are the Hermite trajectory through ``knots (K,)``, ``q, qd (K, n)``; the reference
    ``p_ref (T, 3)`` and ``R_ref (T, 3, 3)`` (or ``(1, 3, 3)``: one orientation throughout).
    Fills ``max_accel (n,)`` with the largest ``|qdd|`` and returns ``(max_dev, mean_dev,
    max_angle, max |qd| / v_max)`` for end effector ``e``.
    """
    n = q.shape[1]
    M = np.empty((max(n, 1), 12))
    T = np.empty((n_ee, 16))
    J = np.empty((n_ee, 6, n))
    qk, qdk, qddk = np.empty(n), np.empty(n), np.empty(n)
    rel = np.empty((3, 3))
    worst = total = angle = ratio = 0.0
    for j in range(n):
        max_accel[j] = 0.0
    one_R = R_ref.shape[0] == 1
    for k in range(t.shape[0]):
        at(knots, q, qd, t[k], seg[k], qk, qdk, qddk)
        for j in range(n):
            ratio = max(ratio, abs(qdk[j]) / v_max[j])
            max_accel[j] = max(max_accel[j], abs(qddk[j]))
        one_config(qk, idx, Cs, 0, M, T, J)
        o = T[e]
        dx, dy, dz = o[3] - p_ref[k, 0], o[7] - p_ref[k, 1], o[11] - p_ref[k, 2]
        d = np.sqrt(dx * dx + dy * dy + dz * dz)
        worst = max(worst, d)
        total += d
        Rk = R_ref[0] if one_R else R_ref[k]
        for r in range(3):  # R_ref^T R
            for c in range(3):
                rel[r, c] = Rk[0, r] * o[c] + Rk[1, r] * o[4 + c] + Rk[2, r] * o[8 + c]
        _, _, _, th = rotation_log(
            rel[0, 0], rel[0, 1], rel[0, 2], rel[1, 0], rel[1, 1], rel[1, 2], rel[2, 0], rel[2, 1], rel[2, 2]
        )
        angle = max(angle, th)
    return worst, total / max(t.shape[0], 1), angle, ratio
