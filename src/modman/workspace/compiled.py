"""Compiled (numba) per-sample workspace metrics: the numbers of :mod:`modman.workspace.metrics`.

One pass per joint sample: FK and the body Jacobian (the core's
:func:`modman.kinematics.compiled.one_config`), the Gram matrix of the selected Jacobian rows, its
eigenvalues by cyclic Jacobi rotations, and from them Yoshikawa's manipulability and the
condition number. Kernels are cached on disk.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from modman.kinematics.compiled import one_config

__all__ = ["jacobi_eigenvalues", "sample_metrics", "sample_metrics_parallel"]

RANK_TOL = 1e-12  # as modman.workspace.metrics.RANK_TOL
# output columns per sample
PX, PY, PZ, AX, AY, AZ, MANIP, COND = range(8)
N_OUT = 8


@njit(cache=True, boundscheck=False)
def jacobi_eigenvalues(G, d, ev):  # type: ignore[no-untyped-def]
    """Eigenvalues ``ev[:d]`` of the symmetric ``G[:d, :d]`` (overwritten), by cyclic Jacobi."""
    for _ in range(50):
        off = 0.0
        diag = 0.0
        for i in range(d):
            diag += G[i, i] * G[i, i]
            for k in range(i + 1, d):
                off += G[i, k] * G[i, k]
        if off <= 1e-26 * diag:  # off-diagonal below ~1e-13 of the spectrum: converged
            break
        for p in range(d - 1):
            for r in range(p + 1, d):
                apr = G[p, r]
                if apr * apr <= 1e-34 * diag:
                    continue
                theta = (G[r, r] - G[p, p]) / (2.0 * apr)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                # the rotation zeroes G[p, r]; only rows and columns p and r change
                G[p, p] -= t * apr
                G[r, r] += t * apr
                G[p, r] = 0.0
                G[r, p] = 0.0
                for k in range(d):
                    if k != p and k != r:
                        gkp = G[k, p]
                        gkr = G[k, r]
                        G[k, p] = G[p, k] = c * gkp - s * gkr
                        G[k, r] = G[r, k] = s * gkp + c * gkr
    for i in range(d):
        ev[i] = G[i, i]


@njit(cache=True, boundscheck=False)
def _one(q, idx, Cs, ee, r0, r1, M, T, J, G, ev, out):  # type: ignore[no-untyped-def]
    one_config(q, idx, Cs, 2, M, T, J)
    t = T[ee]
    out[PX], out[PY], out[PZ] = t[3], t[7], t[11]
    out[AX], out[AY], out[AZ] = t[2], t[6], t[10]
    n = q.shape[0]
    rows = r1 - r0
    Je = J[ee]
    if rows <= n:
        d = rows
        for i in range(rows):
            for k in range(i + 1):
                s = 0.0
                for c in range(n):
                    s += Je[r0 + i, c] * Je[r0 + k, c]
                G[i, k] = s
                G[k, i] = s
    else:
        d = n
        for i in range(n):
            for k in range(i + 1):
                s = 0.0
                for r in range(r0, r1):
                    s += Je[r, i] * Je[r, k]
                G[i, k] = s
                G[k, i] = s
    if d == 0:
        out[MANIP], out[COND] = 0.0, np.inf
        return
    jacobi_eigenvalues(G, d, ev)
    hi = 0.0
    for i in range(d):
        hi = max(hi, ev[i])
    prod = 1.0
    lo = np.inf
    for i in range(d):
        lam = ev[i] if ev[i] > RANK_TOL * hi else 0.0
        prod *= lam
        lo = min(lo, lam)
    out[MANIP] = math.sqrt(prod)
    out[COND] = math.sqrt(hi / lo) if lo > 0.0 else np.inf


@njit(cache=True, boundscheck=False)
def sample_metrics(q, idx, Cs, ee, r0, r1, n_ee, out):  # type: ignore[no-untyped-def]
    """Per sample of ``q (N, n)``: ``out (N, 8)`` = position, approach axis, manipulability,
    condition number of end effector ``ee``, over the body-Jacobian rows ``r0 .. r1-1``."""
    n = q.shape[1]
    M = np.empty((max(n, 1), 12))
    T = np.empty((n_ee, 16))
    J = np.empty((n_ee, 6, n))
    G = np.empty((max(6, n), max(6, n)))
    ev = np.empty(max(6, n))
    for b in range(q.shape[0]):
        _one(q[b], idx, Cs, ee, r0, r1, M, T, J, G, ev, out[b])


@njit(cache=True, boundscheck=False, parallel=True)
def sample_metrics_parallel(q, idx, Cs, ee, r0, r1, n_ee, out, chunks):  # type: ignore[no-untyped-def]
    """As :func:`sample_metrics`, split into ``chunks`` contiguous parts run in parallel."""
    N = q.shape[0]
    n = q.shape[1]
    for k in prange(chunks):
        M = np.empty((max(n, 1), 12))
        T = np.empty((n_ee, 16))
        J = np.empty((n_ee, 6, n))
        G = np.empty((max(6, n), max(6, n)))
        ev = np.empty(max(6, n))
        for b in range(k * N // chunks, (k + 1) * N // chunks):
            _one(q[b], idx, Cs, ee, r0, r1, M, T, J, G, ev, out[b])
