"""The IK algorithm in readable numpy, vectorised over the batch: the reference for the kernels.

Every target runs the same loop as :mod:`modman.ik.compiled`, written here as one state machine
over the whole batch (each round evaluates every unfinished target once):

1. An attempt starts from ``q0`` (first attempt, when given), else from the seed-table entry
   nearest the targets (first attempt, :func:`seed_start`), else from a random configuration
   (:func:`random_start`); it is wrapped by whole turns and, for ``dls``, clamped into the limits
   (:func:`project`).
2. Each iteration evaluates FK and the body Jacobian, the task residual ``e`` and its rows ``A``
   (:func:`residual`). The target is solved when every position and orientation error is within
   tolerance and ``q`` is within limits.
3. Otherwise the attempt ends after ``max_iterations`` steps or, for ``dls``, when ``|e|^2`` has not
   fallen below ``stall_ratio`` times its best for ``stall_iterations`` steps while a joint is
   held at a limit (three times as many steps when none is); else it steps (:func:`dls_step` or
   :func:`nr_step`) with the posture motion ``z`` (:func:`posture`).
   A restart of a tree keeps the joints that move only targets already within tolerance
   (:func:`keep_solved`), so every attempt need not succeed on every chain at once.
4. When every attempt fails, the best configuration seen is returned (within limits first, then
   the smallest ``|e|^2``).

Arguments are packed as for the kernels (see :mod:`modman.ik.compiled`), but targets are
``(B, k, 4, 4)`` and FK comes from :func:`modman.kinematics.fk_and_jacobian` with the numpy backend.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from modman import so3
from modman.ik.layout import (
    DLS,
    HAS_Q0,
    HAS_REST,
    LAMBDA_MIN,
    LAMBDA_SCALE,
    LOWER,
    MAX_ITER,
    METHOD,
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
from modman.ik.seeds import cell_keys
from modman.kinematics import fk_and_jacobian
from modman.model import Model

__all__ = [
    "at_limit",
    "axis_error",
    "dls_step",
    "keep_solved",
    "nr_step",
    "posture",
    "project",
    "random_start",
    "random_unit",
    "residual",
    "rotation_log",
    "seed_start",
    "solve",
    "step",
]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix(x: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """The splitmix64 finalizer (wrapping uint64 arithmetic)."""
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))  # type: ignore[no-any-return]


def random_unit(seed: int, attempt: IntArray, j: IntArray) -> Array:
    """Uniform numbers in [0, 1), each a function of (seed, attempt, joint) only.

    ``attempt`` and ``j`` broadcast against each other. Independent of the target, so a target
    gets the same restarts alone or anywhere in a batch.
    """
    one = np.uint64(1)
    x = _mix(np.full(np.broadcast_shapes(np.shape(attempt), np.shape(j)), seed, np.uint64) + _GOLDEN)
    x = _mix(x + (np.asarray(attempt, np.uint64) + one) * _GOLDEN)
    x = _mix(x + (np.asarray(j, np.uint64) + one) * _GOLDEN)
    return (x >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def random_start(seed: int, attempt: IntArray, joint: Array) -> Array:
    """``(R, n)`` uniform random configurations, one per ``attempt (R,)``.

    Even attempts draw from the middle half of each joint range (starts away from the limits
    converge more often), odd ones from the whole range (targets near a limit).
    """
    n = joint.shape[1]
    u = random_unit(seed, attempt[:, None], np.arange(n)[None, :])
    spread = np.where(attempt % 2 == 0, START_SPREAD, 1.0)[:, None]
    lo, hi = joint[LOWER], joint[UPPER]
    return 0.5 * (lo + hi) + (u - 0.5) * spread * (hi - lo)  # type: ignore[no-any-return]


def seed_start(
    target: Array,
    ee: IntArray,
    kind: IntArray,
    frame: Array,
    seeds: tuple[Array, Array, IntArray, IntArray, float],
) -> tuple[Array, BoolArray]:
    """First guesses from the seed table for targets ``(R, k, 4, 4)`` (see :mod:`modman.ik.seeds`).

    Returns ``q (R, n)`` and whether each row found an entry in its cell (else its ``q`` is 0).
    """
    table_q, poses, keys, order, cell = seeds
    out = np.zeros((len(target), table_q.shape[1]))
    found = np.zeros(len(target), dtype=bool)
    if len(table_q) == 0:
        return out, found
    key = cell_keys(target[:, 0, :3, 3], cell)
    lo = np.searchsorted(keys[ee[0]], key, side="left")
    hi = np.searchsorted(keys[ee[0]], key, side="right")
    for b in range(len(target)):
        rows = order[ee[0], lo[b] : hi[b]]
        if len(rows) == 0:
            continue
        d = np.zeros(len(rows))
        for i in range(len(ee)):
            R_c = poses[rows, ee[i]].reshape(-1, 3, 4)[:, :, :3]
            p_c = poses[rows, ee[i]].reshape(-1, 3, 4)[:, :, 3]
            G = target[b, i]
            d += np.sum((p_c - G[:3, 3]) ** 2, axis=1)
            if kind[i] == POSE:
                d += SEED_WEIGHT * (3.0 - np.einsum("kij,ij->k", R_c, G[:3, :3]))
            elif kind[i] != POSITION:
                a = frame[i, 0]
                d += SEED_WEIGHT * 2.0 * (1.0 - (R_c @ a) @ (G[:3, :3] @ a))
        out[b] = table_q[rows[np.argmin(d)]]
        found[b] = True
    return out, found


def keep_solved(errs: Array, dep: NDArray[np.bool_], fp: Array) -> BoolArray:
    """``(R, n)`` True for joints that move only targets already within tolerance.

    ``errs (R, k, 2)`` are the targets' errors at the current ``q``; ``dep (k, n)`` is True where
    target ``i``'s end effector depends on joint ``j``. Restarts of a tree keep these joints, so
    chains that converged stay converged while the others start afresh.
    """
    unsolved = (errs[:, :, 0] > fp[TOL_P]) | (errs[:, :, 1] > fp[TOL_O])  # (R, k)
    return ~np.any(unsolved[:, :, None] & dep[None, :, :], axis=1)  # type: ignore[no-any-return]


def at_limit(q: Array, joint: Array) -> BoolArray:
    """``(R,)`` True where some joint of ``q (R, n)`` is at (or beyond) one of its limits."""
    return np.any((q <= joint[LOWER]) | (q >= joint[UPPER]), axis=1)  # type: ignore[no-any-return]


def project(q: Array, joint: Array, clamp: bool) -> tuple[Array, BoolArray]:
    """Wrap revolute joints to the turn nearest the middle of their range, clamp if asked.

    Returns ``(q, inside)``: the projected ``(R, n)`` and whether each row is within limits.
    """
    lo, hi = joint[LOWER], joint[UPPER]
    c = 0.5 * (lo + hi)
    w = q - c
    wrapped = c + w - 2.0 * np.pi * np.floor((w + np.pi) / (2.0 * np.pi))
    q = np.where(joint[REVOLUTE] != 0.0, wrapped, q)
    if clamp:
        return np.minimum(np.maximum(q, lo), hi), np.ones(q.shape[0], dtype=bool)
    return q, np.all((q >= lo) & (q <= hi), axis=1)


def rotation_log(R: Array) -> tuple[Array, Array]:
    """Rotation vectors ``(R, 3)`` and angles ``(R,)`` of rotation matrices ``(R, 3, 3)``."""
    cos = np.clip(0.5 * (R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0), -1.0, 1.0)
    vee = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    theta = np.arctan2(0.5 * np.sqrt(np.einsum("ij,ij->i", vee, vee)), cos)
    return so3.log(R), theta


def axis_error(a: Array, t: Array, u: Array) -> tuple[Array, Array]:
    """Rotation vectors turning unit axis ``a (3,)`` onto axes ``t (R, 3)``, and their angles.

    The rotation is about ``a x t``; when ``t = -a`` it is about ``u`` (normal to ``a``).
    """
    c = np.cross(a, t)
    s = np.sqrt(np.einsum("ij,ij->i", c, c))
    theta = np.arctan2(s, t @ a)
    safe = np.where(s > 1e-300, s, 1.0)
    w = np.where((s > 1e-300)[:, None], c * (theta / safe)[:, None], 0.0)
    flipped = (s <= 1e-300) & (t @ a < 0.0)
    w = np.where(flipped[:, None], u[None, :] * theta[:, None], w)
    return w, theta


def residual(
    T: Array, J: Array, target: Array, ee: IntArray, kind: IntArray, frame: Array
) -> tuple[Array, Array, Array, Array, Array, Array]:
    """Task residuals and their Jacobian rows, in end-effector frames.

    Args:
        T: ``(R, n_ee, 4, 4)`` end-effector poses.
        J: ``(R, n_ee, 6, n)`` body Jacobians.
        target: ``(R, k, 4, 4)`` target poses.
        ee: ``(k,)`` end-effector index of each target.
        kind: ``(k,)`` task kind of each target (pose, position, axis).
        frame: ``(k, 3, 3)`` axis frames ``(a, u, v)`` of the axis tasks.

    Returns:
        ``e (R, m)``, ``A (R, m, n)``, ``|e|^2 (R,)``, the largest position error (m) and
        orientation error (rad) over the targets, each ``(R,)``, and every target's two errors
        ``(R, k, 2)``.
    """
    rows_e: list[Array] = []
    rows_A: list[Array] = []
    R_rows = T.shape[0]
    errs = np.zeros((R_rows, len(ee), 2))
    for i in range(len(ee)):
        Ti, Ji, Gi = T[:, ee[i]], J[:, ee[i]], target[:, i]
        Rt = np.swapaxes(Ti[:, :3, :3], 1, 2)
        d = Gi[:, :3, 3] - Ti[:, :3, 3]
        errs[:, i, 0] = np.sqrt(np.einsum("ij,ij->i", d, d))
        if kind[i] != POSITION:
            R_err = Rt @ Gi[:, :3, :3]
            if kind[i] == POSE:
                w, theta = rotation_log(R_err)
                rows_e.append(w)
                rows_A.append(Ji[:, :3])
            else:
                a, u, v = frame[i]
                w, theta = axis_error(a, R_err @ a, u)
                basis = np.stack([u, v])  # (2, 3)
                rows_e.append(w @ basis.T)
                rows_A.append(np.einsum("sk,rkn->rsn", basis, Ji[:, :3]))
            errs[:, i, 1] = theta
        rows_e.append(np.einsum("rij,rj->ri", Rt, d))
        rows_A.append(Ji[:, 3:])
    e = np.concatenate(rows_e, axis=1)
    A = np.concatenate(rows_A, axis=1)
    pmax, omax = errs.max(axis=1, initial=0.0).T
    return e, A, np.einsum("ij,ij->i", e, e), pmax, omax, errs


def step(A: Array, e: Array, lam: Array, z: Array) -> Array:
    """Damped least-squares steps ``dq = z + A^T (A A^T + lam I)^-1 (e - A z)``, ``(R, n)``.

    Solved in the smaller space: for ``m > n`` as ``z + (A^T A + lam I)^-1 A^T (e - A z)``.
    """
    m, n = A.shape[1], A.shape[2]
    r = e - np.einsum("rmn,rn->rm", A, z)
    At = np.swapaxes(A, 1, 2)
    if m <= n:
        G = A @ At + lam[:, None, None] * np.eye(m)
        return z + np.einsum("rnm,rm->rn", At, np.linalg.solve(G, r[..., None])[..., 0])  # type: ignore[no-any-return]
    G = At @ A + lam[:, None, None] * np.eye(n)
    return z + np.linalg.solve(G, np.einsum("rnm,rm->rn", At, r)[..., None])[..., 0]  # type: ignore[no-any-return]


def dls_step(q: Array, A: Array, e: Array, sq: Array, z: Array, joint: Array, fp: Array) -> Array:
    """Damped least-squares updates ``(R, n)`` with limit locking and step limiting.

    ``lambda = scale * |e|^2 / 2 + lambda_min``. Joints at a limit that the step pushes outward are
    locked (their column of ``A`` and their ``z`` zeroed) and the step is solved again; then the
    step is scaled so no joint moves more than ``max_step``.
    """
    lam = fp[LAMBDA_SCALE] * 0.5 * sq + fp[LAMBDA_MIN]
    A, z = A.copy(), z.copy()
    dq = step(A, e, lam, z)
    for _ in range(q.shape[1]):
        push = ((q <= joint[LOWER]) & (dq < 0.0)) | ((q >= joint[UPPER]) & (dq > 0.0))
        rows = np.flatnonzero(push.any(axis=1))
        if len(rows) == 0:
            break
        A[rows] *= ~push[rows, None, :]
        z[rows] = np.where(push[rows], 0.0, z[rows])
        dq[rows] = step(A[rows], e[rows], lam[rows], z[rows])
    big = np.abs(dq).max(axis=1, initial=0.0)
    scale = np.where(big > fp[STEP_MAX], fp[STEP_MAX] / np.where(big > 0.0, big, 1.0), 1.0)
    return dq * scale[:, None]  # type: ignore[no-any-return]


def nr_step(A: Array, e: Array, z: Array) -> Array:
    """Newton-Raphson updates ``dq = z + A^+ (e - A z)``, ``(R, n)`` (Moore-Penrose, minimum norm).

    Always by the SVD here; the kernel takes the same pseudo-inverse from a Cholesky factorisation
    when ``A`` is well conditioned (equal to rounding).
    """
    r = e - np.einsum("rmn,rn->rm", A, z)
    return z + np.einsum("rnm,rm->rn", np.linalg.pinv(A, rcond=PINV_RCOND), r)  # type: ignore[no-any-return]


def posture(q: Array, joint: Array, fp: Array, ip: IntArray) -> Array:
    """The posture motions ``gain * (rest - q)``, ``(R, n)``; zero without a rest posture."""
    if not ip[HAS_REST]:
        return np.zeros_like(q)
    return fp[NULL_GAIN] * (joint[REST] - q)  # type: ignore[no-any-return]


def solve(
    model: Model,
    targets: Array,
    q0: Array,
    ee: IntArray,
    kind: IntArray,
    frame: Array,
    dep: NDArray[np.bool_],
    seeds: tuple[Array, Array, IntArray, IntArray, float],
    joint: Array,
    fp: Array,
    ip: IntArray,
) -> tuple[Array, Array, IntArray]:
    """Solve a batch of targets ``(B, k, 4, 4)``.

    Returns:
        ``q (B, n)``, ``(B, 3)`` position error, orientation error and ``|e|^2``, and ``(B, 3)``
        success (0/1), iterations (steps over all attempts) and attempts.
    """
    B, n = targets.shape[0], model.dof
    dls = ip[METHOD] == DLS
    q = np.zeros((B, n))
    inside = np.zeros(B, dtype=bool)
    attempt = np.zeros(B, dtype=np.int64)
    it = np.zeros(B, dtype=np.int64)
    stall_sq = np.full(B, np.inf)
    stalled = np.zeros(B, dtype=np.int64)
    total = np.zeros(B, dtype=np.int64)
    best_in = np.zeros(B, dtype=bool)
    best = np.full((B, 3), np.inf)  # position error, orientation error, |e|^2
    qbest = np.zeros((B, n))
    out_q = np.zeros((B, n))
    out_f = np.zeros((B, 3))
    out_i = np.zeros((B, 3), dtype=np.int64)
    done = np.zeros(B, dtype=bool)

    def start(rows: IntArray, keep: BoolArray | None = None) -> None:
        first = attempt[rows] == 0
        q_start = random_start(int(ip[SEED]), attempt[rows], joint)
        if keep is not None:  # restarts of a tree keep the chains already solved
            q_start = np.where(keep, q[rows], q_start)
        if first.any() and ip[HAS_Q0]:
            q_start[first] = q0[rows[first]] if len(q0) > 1 else q0[0]
        elif first.any():
            seeded, found = seed_start(targets[rows[first]], ee, kind, frame, seeds)
            pick = np.flatnonzero(first)[found]
            q_start[pick] = seeded[found]
        q[rows], inside[rows] = project(q_start, joint, dls)
        it[rows] = 0
        stall_sq[rows] = np.inf
        stalled[rows] = 0

    start(np.arange(B))
    while not done.all():
        act = np.flatnonzero(~done)
        T, J = fk_and_jacobian(model, q[act], frame="body", backend="numpy")
        e, A, sq, pe, oe, errs = residual(T, J, targets[act], ee, kind, frame)
        ins = inside[act]
        better = (ins & ~best_in[act]) | ((ins == best_in[act]) & (sq < best[act, 2]))
        b = act[better]
        best_in[b] = ins[better]
        best[b] = np.stack([pe, oe, sq], axis=1)[better]
        qbest[b] = q[b]

        solved = (pe <= fp[TOL_P]) & (oe <= fp[TOL_O]) & ins
        s = act[solved]
        out_q[s], out_f[s] = q[s], np.stack([pe, oe, sq], axis=1)[solved]
        out_i[s] = np.stack([np.ones(len(s), np.int64), total[s], attempt[s] + 1], axis=1)
        done[s] = True

        going = ~solved
        end = going & (it[act] == ip[MAX_ITER])
        check = going & ~end
        improved = sq < fp[PROGRESS] * stall_sq[act]
        reset, worse = check & improved, check & ~improved
        stall_sq[act[reset]] = sq[reset]
        stalled[act[reset]] = 0
        stalled[act[worse]] += 1
        # stalled at a limit: give up soon; stalled elsewhere (a slow valley): later
        held = at_limit(q[act], joint)
        end |= worse & (stalled[act] >= ip[PATIENCE]) & (held | (stalled[act] >= 3 * ip[PATIENCE]))

        move = going & ~end
        r = act[move]
        if len(r):
            total[r] += 1
            z = posture(q[r], joint, fp, ip)
            if dls:
                dq = dls_step(q[r], A[move], e[move], sq[move], z, joint, fp)
            else:
                dq = nr_step(A[move], e[move], z)
            q[r], inside[r] = project(q[r] + dq, joint, dls)
            it[r] += 1

        ending = act[end]
        more = attempt[ending] < ip[RESTARTS]
        failed = ending[~more]
        out_q[failed], out_f[failed] = qbest[failed], best[failed]
        out_i[failed] = np.stack(
            [np.zeros(len(failed), np.int64), total[failed], attempt[failed] + 1], axis=1
        )
        done[failed] = True
        again = ending[more]
        attempt[again] += 1
        keep = keep_solved(errs[end][more], dep, fp) if len(ee) > 1 else None
        start(again, keep)
    return out_q, out_f, out_i
