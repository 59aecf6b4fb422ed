"""Compiled (numba) IK: damped least squares and Newton-Raphson with restarts, as scalar loops.

Each target is solved on its own (attempts, then iterations) inside one kernel call for the whole
batch, so a batch costs no Python per target; :func:`solve_batch_parallel` splits the batch over
the cores, and :func:`solve_trees` solves the same targets on each tree of a padded batch (the
design search). Forward kinematics and the body Jacobian come from the core's
:func:`modman.kinematics.compiled.one_config`. Kernels are cached on disk.

The arguments are packed by :func:`modman.ik.layout.pack` (the one packing, used by
:func:`modman.ik.solve` and the design search):

- ``targets (B, k, 16)``: row-major target poses of the ``k`` constrained end effectors.
- ``q0 (B0, n)``: first guesses (``B0`` is ``B``, or 1 for one guess shared by the batch; unused
  when ``ip[HAS_Q0]`` is 0).
- ``ee (k,)``, ``kind (k,)``: end-effector index and task kind (0 pose, 1 position, 2 position +
  axis) of each target; ``frame (k, 3, 3)``: per target the tool-frame axis ``a`` and two unit
  vectors ``u, v`` completing it to an orthonormal basis (rows).
- ``dep (k, n)``: 1 where target ``i``'s end effector depends on joint ``j`` (restarts of a tree keep
  the joints of the chains already solved).
- ``seed_q, seed_poses, seed_keys, seed_order, seed_cell``: the seed table of
  :mod:`modman.ik.seeds` for the first attempt without ``q0`` (empty arrays for random starts),
  passed one by one: numba types a tuple argument in Python, which costs microseconds per call.
- ``idx``, ``Cs``: the packed joint tree (:class:`modman.model.JointTree`).
- ``joint (4, n)``: lower limits, upper limits, rest posture, 1.0 for revolute joints.
- ``fp``, ``ip``: float and integer options, indexed by the constants of :mod:`modman.ik.layout`.
- outputs ``out_q (B, n)``, ``out_f (B, 3)`` (position error, orientation error, squared task
  residual) and ``out_i (B, 3)`` (success, iterations, attempts).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from modman.ik.layout import (
    CELL_BITS,
    DLS,
    HAS_Q0,
    HAS_REST,
    LAMBDA_MIN,
    LAMBDA_SCALE,
    LOWER,
    MAX_ITER,
    METHOD,
    NR_FLOOR,
    NULL_GAIN,
    PATIENCE,
    PINV_RCOND,
    POSE,
    POSITION,
    PROGRESS,
    REST,
    RESTARTS,
    REVOLUTE,
    SEED,
    SEED_WEIGHT,
    START_SPREAD,
    STEP_MAX,
    TOL_O,
    TOL_P,
    UPPER,
)
from modman.kinematics.compiled import one_config

__all__ = [
    "at_limit",
    "axis_error",
    "chol_solve",
    "dls_step",
    "gram",
    "keep_solved",
    "mul_transposed",
    "nr_step",
    "posture",
    "project",
    "random_start",
    "random_unit",
    "residual",
    "rotation_log",
    "seed_start",
    "solve_batch_parallel",
    "solve_range",
    "solve_trees",
    "step",
]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TWO_PI = 2.0 * math.pi
_CELL_BITS = CELL_BITS
_CELL_OFFSET = 1 << (CELL_BITS - 1)


@njit(cache=True, boundscheck=False)
def _mix(x):  # type: ignore[no-untyped-def]
    """The splitmix64 finalizer (a bijective 64-bit hash)."""
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


@njit(cache=True, boundscheck=False)
def random_unit(seed, attempt, j):  # type: ignore[no-untyped-def]
    """A uniform number in [0, 1) that depends only on (seed, attempt, joint).

    Counter-based and independent of the target, so a target gets the same restarts alone or
    anywhere in a batch, whatever the split over threads.
    """
    x = _mix(np.uint64(seed) + _GOLDEN)
    x = _mix(x + (np.uint64(attempt) + np.uint64(1)) * _GOLDEN)
    x = _mix(x + (np.uint64(j) + np.uint64(1)) * _GOLDEN)
    return float(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(cache=True, boundscheck=False)
def random_start(seed, attempt, joint, q):  # type: ignore[no-untyped-def]
    """Fill ``q (n,)`` with a uniform random configuration for attempt ``attempt``.

    Even attempts draw from the middle half of each joint range, odd ones from the whole range:
    starts away from the limits are clamped less often on their way, so more of them converge,
    while the odd ones still reach targets whose solutions lie near a limit.
    """
    f = START_SPREAD if attempt % 2 == 0 else 1.0
    for j in range(q.shape[0]):
        lo = joint[LOWER, j]
        hi = joint[UPPER, j]
        q[j] = 0.5 * (lo + hi) + (random_unit(seed, attempt, j) - 0.5) * f * (hi - lo)


@njit(cache=True, boundscheck=False)
def project(q, joint, clamp):  # type: ignore[no-untyped-def]
    """Wrap revolute joints to the turn nearest the middle of their range; clamp if asked.

    The wrap changes a revolute joint by whole turns only (the pose is unchanged).
    Returns True when ``q`` is within the limits.
    """
    inside = True
    for j in range(q.shape[0]):
        lo = joint[LOWER, j]
        hi = joint[UPPER, j]
        if joint[REVOLUTE, j] != 0.0:
            c = 0.5 * (lo + hi)
            w = q[j] - c
            q[j] = c + w - _TWO_PI * math.floor((w + math.pi) / _TWO_PI)
        if clamp:
            q[j] = min(max(q[j], lo), hi)
        elif q[j] < lo or q[j] > hi:
            inside = False
    return inside


@njit(cache=True, boundscheck=False)
def at_limit(q, joint):  # type: ignore[no-untyped-def]
    """True when some joint of ``q`` is at (or beyond) one of its limits."""
    for j in range(q.shape[0]):  # noqa: SIM110  (numba compiles loops, not generator expressions)
        if q[j] <= joint[LOWER, j] or q[j] >= joint[UPPER, j]:
            return True
    return False


@njit(cache=True, boundscheck=False)
def keep_solved(errs, dep, fp, q, keep):  # type: ignore[no-untyped-def]
    """Mark in ``keep (n,)`` the joints that move only targets already within tolerance.

    ``dep (k, n)`` is 1 where target ``i``'s end effector depends on joint ``j``. A restart of a
    tree keeps those joints, so chains that converged stay converged while the others start
    afresh (else every attempt would have to succeed on all chains at once).
    """
    for j in range(q.shape[0]):
        keep[j] = True
    for i in range(errs.shape[0]):
        if errs[i, 0] > fp[TOL_P] or errs[i, 1] > fp[TOL_O]:
            for j in range(q.shape[0]):
                if dep[i, j]:
                    keep[j] = False


@njit(cache=True, boundscheck=False)
def rotation_log(r00, r01, r02, r10, r11, r12, r20, r21, r22):  # type: ignore[no-untyped-def]
    """Rotation vector and angle of a rotation matrix, as :func:`modman.so3.log`."""
    cos = min(max(0.5 * (r00 + r11 + r22 - 1.0), -1.0), 1.0)
    vx = r21 - r12
    vy = r02 - r20
    vz = r10 - r01
    sin = 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz)
    th = math.atan2(sin, cos)
    if cos < -0.99:
        # near pi the skew part vanishes: take the axis from the symmetric part
        s00, s11, s22 = r00 - cos, r11 - cos, r22 - cos
        if s00 >= s11 and s00 >= s22:
            ax, ay, az = s00, 0.5 * (r01 + r10), 0.5 * (r02 + r20)
        elif s11 >= s22:
            ax, ay, az = 0.5 * (r10 + r01), s11, 0.5 * (r12 + r21)
        else:
            ax, ay, az = 0.5 * (r20 + r02), 0.5 * (r21 + r12), s22
        nrm = math.sqrt(ax * ax + ay * ay + az * az)
        sg = -1.0 if ax * vx + ay * vy + az * vz < 0.0 else 1.0
        f = sg * th / nrm
        return ax * f, ay * f, az * f, th
    scale = 0.5 + th * th / 12.0 if th < 1e-6 else th / (2.0 * sin)
    return scale * vx, scale * vy, scale * vz, th


@njit(cache=True, boundscheck=False)
def axis_error(ax, ay, az, tx, ty, tz, ux, uy, uz):  # type: ignore[no-untyped-def]
    """Rotation vector turning unit axis ``a`` onto unit axis ``t`` about ``a x t``, and its angle.

    When ``t = -a`` any axis normal to ``a`` works; ``u`` (normal to ``a``) is taken.
    """
    cx = ay * tz - az * ty
    cy = az * tx - ax * tz
    cz = ax * ty - ay * tx
    s = math.sqrt(cx * cx + cy * cy + cz * cz)
    c = ax * tx + ay * ty + az * tz
    th = math.atan2(s, c)
    if s > 1e-300:
        f = th / s
        return cx * f, cy * f, cz * f, th
    if c < 0.0:
        return ux * th, uy * th, uz * th, th
    return 0.0, 0.0, 0.0, th


@njit(cache=True, boundscheck=False)
def residual(T, J, target, ee, kind, frame, e, A, errs):  # type: ignore[no-untyped-def]
    """Task residual ``e (m,)`` and its Jacobian rows ``A (m, n)``, both in end-effector frames.

    Per target: pose rows ``(w, v)``, position rows ``v``, axis rows ``(u.w, v.w, v)``, where
    ``w`` is the rotation (log) from the current to the target orientation or axis and ``v`` the
    position error ``R^T (p_target - p)``. ``errs (k, 2)`` receives each target's position and
    orientation errors. Returns ``(|e|^2, max position error, max orientation error)``, the errors
    in m and rad over the targets.
    """
    n = A.shape[1]
    pmax = 0.0
    omax = 0.0
    r = 0
    for i in range(ee.shape[0]):
        t = T[ee[i]]
        g = target[i]
        Je = J[ee[i]]
        dx, dy, dz = g[3] - t[3], g[7] - t[7], g[11] - t[11]
        errs[i, 0] = math.sqrt(dx * dx + dy * dy + dz * dz)
        errs[i, 1] = 0.0
        pmax = max(pmax, errs[i, 0])
        k = kind[i]
        if k != POSITION:
            # R_err = R^T G
            e00 = t[0] * g[0] + t[4] * g[4] + t[8] * g[8]
            e01 = t[0] * g[1] + t[4] * g[5] + t[8] * g[9]
            e02 = t[0] * g[2] + t[4] * g[6] + t[8] * g[10]
            e10 = t[1] * g[0] + t[5] * g[4] + t[9] * g[8]
            e11 = t[1] * g[1] + t[5] * g[5] + t[9] * g[9]
            e12 = t[1] * g[2] + t[5] * g[6] + t[9] * g[10]
            e20 = t[2] * g[0] + t[6] * g[4] + t[10] * g[8]
            e21 = t[2] * g[1] + t[6] * g[5] + t[10] * g[9]
            e22 = t[2] * g[2] + t[6] * g[6] + t[10] * g[10]
            if k == POSE:
                wx, wy, wz, th = rotation_log(e00, e01, e02, e10, e11, e12, e20, e21, e22)
                e[r], e[r + 1], e[r + 2] = wx, wy, wz
                for c in range(n):
                    A[r, c] = Je[0, c]
                    A[r + 1, c] = Je[1, c]
                    A[r + 2, c] = Je[2, c]
                r += 3
            else:
                f = frame[i]
                ax, ay, az = f[0, 0], f[0, 1], f[0, 2]
                tx = e00 * ax + e01 * ay + e02 * az
                ty = e10 * ax + e11 * ay + e12 * az
                tz = e20 * ax + e21 * ay + e22 * az
                wx, wy, wz, th = axis_error(ax, ay, az, tx, ty, tz, f[1, 0], f[1, 1], f[1, 2])
                for s in range(2):
                    bx, by, bz = f[1 + s, 0], f[1 + s, 1], f[1 + s, 2]
                    e[r + s] = bx * wx + by * wy + bz * wz
                    for c in range(n):
                        A[r + s, c] = bx * Je[0, c] + by * Je[1, c] + bz * Je[2, c]
                r += 2
            errs[i, 1] = th
            omax = max(omax, th)
        e[r] = t[0] * dx + t[4] * dy + t[8] * dz
        e[r + 1] = t[1] * dx + t[5] * dy + t[9] * dz
        e[r + 2] = t[2] * dx + t[6] * dy + t[10] * dz
        for c in range(n):
            A[r, c] = Je[3, c]
            A[r + 1, c] = Je[4, c]
            A[r + 2, c] = Je[5, c]
        r += 3
    sq = 0.0
    for i in range(r):
        sq += e[i] * e[i]
    return sq, pmax, omax


@njit(cache=True, boundscheck=False)
def chol_solve(G, d, y, floor=0.0):  # type: ignore[no-untyped-def]
    """Solve ``G[:d, :d] x = y[:d]`` in place (``y`` becomes ``x``) for symmetric positive ``G``.

    ``G``'s lower triangle is overwritten by the Cholesky factor, with the reciprocals of its
    diagonal on the diagonal (one division per column instead of one per entry). Returns False
    if a pivot is not above ``floor`` (``G`` not positive definite, or too close to singular).
    """
    for j in range(d):
        s = G[j, j]
        for k in range(j):
            s -= G[j, k] * G[j, k]
        if not s > floor:
            return False
        inv = 1.0 / math.sqrt(s)
        G[j, j] = inv
        for i in range(j + 1, d):
            t = G[i, j]
            for k in range(j):
                t -= G[i, k] * G[j, k]
            G[i, j] = t * inv
    for i in range(d):
        t = y[i]
        for k in range(i):
            t -= G[i, k] * y[k]
        y[i] = t * G[i, i]
    for i in range(d - 1, -1, -1):
        t = y[i]
        for k in range(i + 1, d):
            t -= G[k, i] * y[k]
        y[i] = t * G[i, i]
    return True


@njit(cache=True, boundscheck=False)
def _gram_rows(X, r, k, G):  # type: ignore[no-untyped-def]
    """``G[:r, :r] = X[:r, :k] X[:r, :k]^T``, both triangles."""
    for i in range(r):
        for j in range(i + 1):
            s = 0.0
            for c in range(k):
                s += X[i, c] * X[j, c]
            G[i, j] = G[j, i] = s


@njit(cache=True, boundscheck=False)
def gram(A, m, n, G):  # type: ignore[no-untyped-def]
    """The smaller Gram matrix of ``A[:m, :n]`` into ``G``, both triangles: ``A A^T (m, m)`` when
    ``m <= n`` (a minimum-norm step), else ``A^T A (n, n)`` (least squares)."""
    if m <= n:
        _gram_rows(A, m, n, G)
    else:
        _gram_rows(A.T, n, m, G)


@njit(cache=True, boundscheck=False)
def mul_transposed(A, m, n, y, out):  # type: ignore[no-untyped-def]
    """``out[:n] = A[:m, :n]^T y[:m]``."""
    for c in range(n):
        s = 0.0
        for i in range(m):
            s += A[i, c] * y[i]
        out[c] = s


@njit(cache=True, boundscheck=False)
def step(A, e, m, lam, z, G, y, dq, floor=0.0):  # type: ignore[no-untyped-def]
    """Damped least-squares step ``dq = z + A^T (A A^T + lam I)^-1 (e - A z)`` over ``m`` rows.

    With ``lam > 0`` this is also ``z + (A^T A + lam I)^-1 A^T (e - A z)``, solved in the smaller
    of the two spaces. ``z (n,)`` is the null-space (posture) motion, zero for none. Returns False
    when the factorisation fails (a pivot not above ``floor`` times the largest diagonal entry).
    """
    n = A.shape[1]
    for i in range(m):
        t = e[i]
        for c in range(n):
            t -= A[i, c] * z[c]
        y[i] = t
    gram(A, m, n, G)
    big = 0.0
    for i in range(min(m, n)):
        big = max(big, G[i, i])
        G[i, i] += lam
    if m <= n:
        if not chol_solve(G, m, y, floor * big):
            return False
        for c in range(n):
            dq[c] = z[c]
        for i in range(m):
            yi = y[i]
            for c in range(n):
                dq[c] += A[i, c] * yi
    else:
        mul_transposed(A, m, n, y, dq)
        if not chol_solve(G, n, dq, floor * big):
            return False
        for c in range(n):
            dq[c] += z[c]
    return True


@njit(cache=True, boundscheck=False)
def posture(q, joint, fp, ip, z):  # type: ignore[no-untyped-def]
    """Fill ``z (n,)`` with the posture motion ``gain * (rest - q)``, zero without a rest posture."""
    for j in range(q.shape[0]):
        z[j] = fp[NULL_GAIN] * (joint[REST, j] - q[j]) if ip[HAS_REST] else 0.0


@njit(cache=True, boundscheck=False)
def dls_step(q, A, e, m, sq, z, joint, fp, G, y, dq):  # type: ignore[no-untyped-def]
    """The damped least-squares update ``dq (n,)`` at ``q``; ``A`` and ``z`` are modified.

    ``lambda = scale * sq / 2 + lambda_min``. Joints at a limit that the step pushes outward are
    locked (their column of ``A`` and their ``z`` zeroed) and the step solved again, so the other
    joints make up for them. The step is then scaled so no joint moves more than ``max_step``.
    """
    n = q.shape[0]
    lam = fp[LAMBDA_SCALE] * 0.5 * sq + fp[LAMBDA_MIN]
    for _ in range(n + 1):
        while not step(A, e, m, lam, z, G, y, dq):
            lam = 10.0 * lam + 1e-12  # numerically not positive definite: damp harder
        locked = False
        for j in range(n):
            if (q[j] <= joint[LOWER, j] and dq[j] < 0.0) or (q[j] >= joint[UPPER, j] and dq[j] > 0.0):
                locked = True
                z[j] = 0.0
                for i in range(m):
                    A[i, j] = 0.0
        if not locked:
            break
    big = 0.0
    for j in range(n):
        big = max(big, abs(dq[j]))
    if big > fp[STEP_MAX]:
        f = fp[STEP_MAX] / big
        for j in range(n):
            dq[j] *= f


@njit(cache=True, boundscheck=False)
def nr_step(A, e, m, z, G, y, dq):  # type: ignore[no-untyped-def]
    """The Newton-Raphson update ``dq = z + A^+ (e - A z)`` (Moore-Penrose, minimum norm).

    For a well-conditioned ``A`` (squared singular values all above ``NR_FLOOR`` of the largest)
    the pseudo-inverse is ``A^T (A A^T)^-1`` (or ``(A^T A)^-1 A^T``), exact for full rank and
    solved by Cholesky; otherwise it comes from the SVD, singular values below ``PINV_RCOND`` of
    the largest dropped.
    """
    if step(A, e, m, 0.0, z, G, y, dq, NR_FLOOR):
        return
    n = A.shape[1]
    P = np.linalg.pinv(A[:m], PINV_RCOND)
    for c in range(n):
        s = z[c]
        for i in range(m):
            t = e[i]
            for k in range(n):
                t -= A[i, k] * z[k]
            s += P[c, i] * t
        dq[c] = s


@njit(cache=True, boundscheck=False)
def seed_start(target, ee, kind, frame, sq_table, poses, keys, order, cell, q):  # type: ignore[no-untyped-def]
    """Fill ``q`` with the seed-table entry nearest the targets; False if none shares the cell.

    The table is ``q (K, n), poses (K, n_ee, 12), keys (n_ee, K), order (n_ee, K), cell``, see
    :mod:`modman.ik.seeds`; an empty table (``K = 0``) never matches.
    """
    K = sq_table.shape[0]
    if K == 0:
        return False
    g0 = target[0]
    e0 = ee[0]
    key = np.int64(0)
    for r in range(3):
        i = min(max(math.floor(g0[4 * r + 3] / cell), -_CELL_OFFSET + 1), _CELL_OFFSET - 1) + _CELL_OFFSET
        key = (key << _CELL_BITS) | np.int64(i)
    row = keys[e0]
    lo, hi = 0, K  # first index with row[lo] >= key
    while lo < hi:
        mid = (lo + hi) // 2
        if row[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    best = np.inf
    pick = -1
    k = lo
    while k < K and row[k] == key:
        c = order[e0, k]
        d = 0.0
        for i in range(ee.shape[0]):
            t = poses[c, ee[i]]
            g = target[i]
            for r in range(3):
                dr = t[4 * r + 3] - g[4 * r + 3]
                d += dr * dr
            if kind[i] == POSE:
                tr = 0.0
                for r in range(3):
                    for col in range(3):
                        tr += t[4 * r + col] * g[4 * r + col]
                d += SEED_WEIGHT * (3.0 - tr)
            elif kind[i] != POSITION:
                a = frame[i, 0]
                dot = 0.0
                for r in range(3):
                    ta = t[4 * r] * a[0] + t[4 * r + 1] * a[1] + t[4 * r + 2] * a[2]
                    ga = g[4 * r] * a[0] + g[4 * r + 1] * a[1] + g[4 * r + 2] * a[2]
                    dot += ta * ga
                d += SEED_WEIGHT * 2.0 * (1.0 - dot)
        if d < best:
            best = d
            pick = c
        k += 1
    if pick < 0:
        return False
    for j in range(q.shape[0]):
        q[j] = sq_table[pick, j]
    return True


@njit(cache=True, boundscheck=False)
def _solve_one(  # type: ignore[no-untyped-def]
    b,
    target,
    q0,
    ee,
    kind,
    frame,
    dep,
    seed_q,
    seed_poses,
    seed_keys,
    seed_order,
    seed_cell,
    idx,
    Cs,
    joint,
    fp,
    ip,
    M,
    T,
    J,
    e,
    A,
    G,
    y,
    z,
    dq,
    q,
    qbest,
    errs,
    keep,
    out_q,
    out_f,
    out_i,
):
    """Solve target ``b``: attempts from ``q0`` or the seed table, then from random starts (a
    tree's restarts keep the chains already solved), until one converges.

    Keeps the best configuration seen (within limits first, then smallest residual) for a target
    that no attempt reaches.
    """
    n = q.shape[0]
    m = e.shape[0]
    dls = ip[METHOD] == DLS
    best_in = False
    best_sq = np.inf
    best_p = np.inf
    best_o = np.inf
    total = 0
    attempts = 0
    for attempt in range(ip[RESTARTS] + 1):
        attempts += 1
        if attempt == 0 and ip[HAS_Q0]:
            row = q0[b if q0.shape[0] > 1 else 0]
            for j in range(n):
                q[j] = row[j]
        elif attempt > 0 or not seed_start(
            target, ee, kind, frame, seed_q, seed_poses, seed_keys, seed_order, seed_cell, q
        ):
            if attempt > 0 and ee.shape[0] > 1:
                keep_solved(errs, dep, fp, q, keep)  # errs are those of the last q evaluated
                for j in range(n):
                    dq[j] = q[j]  # dq is free between attempts: it holds the kept values
            random_start(ip[SEED], attempt, joint, q)
            if attempt > 0 and ee.shape[0] > 1:
                for j in range(n):
                    if keep[j]:
                        q[j] = dq[j]
        inside = project(q, joint, dls)
        stall_sq = np.inf
        stalled = 0
        for it in range(ip[MAX_ITER] + 1):
            one_config(q, idx, Cs, 2, M, T, J)
            sq, pe, oe = residual(T, J, target, ee, kind, frame, e, A, errs)
            if (inside and not best_in) or (inside == best_in and sq < best_sq):
                best_in, best_sq, best_p, best_o = inside, sq, pe, oe
                for j in range(n):
                    qbest[j] = q[j]
            if pe <= fp[TOL_P] and oe <= fp[TOL_O] and inside:
                for j in range(n):
                    out_q[b, j] = q[j]
                out_f[b, 0], out_f[b, 1], out_f[b, 2] = pe, oe, sq
                out_i[b, 0], out_i[b, 1], out_i[b, 2] = 1, total, attempts
                return
            if it == ip[MAX_ITER]:
                break
            # an attempt that stops making progress is abandoned for a fresh start
            if sq < fp[PROGRESS] * stall_sq:
                stall_sq = sq
                stalled = 0
            else:
                stalled += 1
                if stalled >= ip[PATIENCE] and (stalled >= 3 * ip[PATIENCE] or at_limit(q, joint)):
                    break
            total += 1
            posture(q, joint, fp, ip, z)
            if dls:
                dls_step(q, A, e, m, sq, z, joint, fp, G, y, dq)
            else:
                nr_step(A, e, m, z, G, y, dq)
            for j in range(n):
                q[j] += dq[j]
            inside = project(q, joint, dls)
    for j in range(n):
        out_q[b, j] = qbest[j]
    out_f[b, 0], out_f[b, 1], out_f[b, 2] = best_p, best_o, best_sq
    out_i[b, 0], out_i[b, 1], out_i[b, 2] = 0, total, attempts


@njit(cache=True, boundscheck=False)
def solve_range(  # type: ignore[no-untyped-def]
    lo, hi, targets, q0, ee, kind, frame, dep, seed_q, seed_poses, seed_keys, seed_order, seed_cell,
    idx, Cs, joint, fp, ip, n_ee, out_q, out_f, out_i,
):  # fmt: skip
    """Solve targets ``lo .. hi-1`` of the batch in turn, with scratch arrays allocated once for them.

    ``solve_range(0, B, ...)`` solves the whole batch (arguments: see the module docstring).
    """
    n = out_q.shape[1]
    m = 0
    for i in range(kind.shape[0]):
        m += 6 if kind[i] == POSE else (3 if kind[i] == POSITION else 5)
    d = max(min(m, n), 1)
    M = np.empty((max(n, 1), 12))
    T = np.empty((n_ee, 16))
    J = np.empty((n_ee, 6, n))
    e = np.empty(m)
    A = np.empty((m, n))
    G = np.empty((d, d))
    y = np.empty(max(m, n))
    z = np.empty(n)
    dq = np.empty(n)
    q = np.empty(n)
    qbest = np.empty(n)
    errs = np.zeros((max(ee.shape[0], 1), 2))
    keep = np.zeros(n, dtype=np.bool_)
    for b in range(lo, hi):
        _solve_one(
            b, targets[b], q0, ee, kind, frame, dep, seed_q, seed_poses, seed_keys, seed_order, seed_cell,
            idx, Cs, joint, fp, ip, M, T, J, e, A, G, y, z, dq, q, qbest, errs, keep, out_q, out_f, out_i,
        )  # fmt: skip


@njit(cache=True, boundscheck=False, parallel=True)
def solve_batch_parallel(  # type: ignore[no-untyped-def]
    targets, q0, ee, kind, frame, dep, seed_q, seed_poses, seed_keys, seed_order, seed_cell, idx, Cs, joint,
    fp, ip, n_ee, out_q, out_f, out_i, chunks,
):  # fmt: skip
    """As ``solve_range(0, B, ...)``, the batch split into ``chunks`` contiguous parts run in parallel."""
    B = targets.shape[0]
    for k in prange(chunks):
        solve_range(
            k * B // chunks, (k + 1) * B // chunks, targets, q0, ee, kind, frame, dep, seed_q, seed_poses,
            seed_keys, seed_order, seed_cell, idx, Cs, joint, fp, ip, n_ee, out_q, out_f, out_i,
        )  # fmt: skip


@njit(cache=True, boundscheck=False)
def solve_trees(  # type: ignore[no-untyped-def]
    targets, ee, kind, frame, counts, idx, Cs, joint, dep, fp, ip, out_q, out_f, out_i
):
    """The same targets on every tree of a padded batch, random starts only.

    ``counts (B, 2)``, ``idx (B, 2 N + E)``, ``Cs (B, N + E, 16)``, ``joint (B, 4 N)``, ``dep
    (B, k, N)``: the padded trees of :func:`modman.ik.layout.pack_trees`; outputs ``out_q (B, G,
    N)`` (tree ``b``'s first ``n_b`` columns written), ``out_f (B, G, 3)``, ``out_i (B, G, 3)``.
    """
    G = targets.shape[0]
    for b in range(counts.shape[0]):
        n = counts[b, 0]
        n_ee = counts[b, 1]
        tree = np.ascontiguousarray(idx[b, : 2 * n + n_ee])
        C = np.ascontiguousarray(Cs[b, : n + n_ee])
        jt = np.ascontiguousarray(joint[b, : 4 * n]).reshape((4, n))
        d = np.ascontiguousarray(dep[b, :, :n])
        seed_q = np.zeros((0, n))
        seed_poses = np.zeros((0, n_ee, 12))
        seed_keys = np.zeros((n_ee, 0), dtype=np.int64)
        q0 = np.zeros((1, n))
        oq = np.empty((G, n))
        of = np.empty((G, 3))
        oi = np.empty((G, 3), dtype=np.int64)
        solve_range(
            0, G, targets, q0, ee, kind, frame, d, seed_q, seed_poses, seed_keys, seed_keys, 1.0, tree, C, jt,
            fp, ip, n_ee, oq, of, oi,
        )  # fmt: skip
        for g in range(G):
            for j in range(n):
                out_q[b, g, j] = oq[g, j]
            for c in range(3):
                out_f[b, g, c] = of[g, c]
                out_i[b, g, c] = oi[g, c]
