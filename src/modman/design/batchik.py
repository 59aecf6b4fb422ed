"""The IK of a task's goals for a whole batch of placed assemblies, in one compiled call per kind.

:func:`modman.design.chain.solve_goals` calls :mod:`modman.ik`'s kernel once per assembly; the
dispatch of its sixteen packed arguments alone costs about as much as a converged solve. Here a
kernel loops over the assemblies of a :class:`~modman.design.fastskeleton.Placed` batch and calls
the same ``solve_batch`` from compiled code, so the batch pays one dispatch per kind of goal.
Results are the same as one :func:`~modman.design.chain.solve_goals` per assembly (tests).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modman.design.chain import LIMIT_TOL, _goals
from modman.design.fastskeleton import Placed
from modman.design.task import Task
from modman.ik.compiled import solve_batch

__all__ = ["solve_batch_goals"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


def solve_batch_goals(
    placed: Placed, task: Task
) -> tuple[Array, NDArray[np.bool_], NDArray[np.bool_], Array]:
    """IK of every goal for every assembly of a batch.

    Returns:
        ``q (B, n_goals, N)`` (assembly ``b`` uses its first ``n[b]`` columns), ``reached
        (B, n_goals)`` (each goal within its own tolerances), ``within (B, n_goals)`` (the
        solution within the joint limits) and the errors ``(B, n_goals, 2)`` (position, m;
        orientation, rad).
    """
    packed = task.derived("chain.goals", lambda: _goals(task))
    B, N, G = len(placed.genes), placed.screws.shape[1], len(task.goals)
    q = np.zeros((B, G, N))
    err = np.zeros((B, G, 3))
    within = np.ones((B, G), dtype=np.bool_)
    for members, T, code, frames, fp, ip in packed.groups:
        oq, of = np.zeros((B, len(members), N)), np.zeros((B, len(members), 3))
        ok = np.ones((B, len(members)), dtype=np.bool_)
        _solve_many(
            T, code, frames, fp, ip, placed.counts, placed.idx, placed.Cs, placed.joint, LIMIT_TOL, oq, of, ok
        )
        q[:, members], err[:, members], within[:, members] = oq, of, ok
    pos, ori = err[:, :, 0], err[:, :, 1]
    tol_o = packed.tol_orientation
    reached = (pos <= packed.tol_position) & ((ori <= tol_o) | np.isinf(tol_o))
    return q, reached, within, err[:, :, :2]


def why_missed(task: Task, reached: NDArray[np.bool_], err: Array) -> str:
    """The line :func:`~modman.design.chain.solve_goals` gives for one assembly's first missed goal."""
    i = int(np.flatnonzero(~reached)[0])
    g = task.goals[i]
    why = f"IK misses goal {g.name!r}: position error {err[i, 0]:.2e} m"
    if not g.position_only:
        why += f", orientation error {err[i, 1]:.2e} rad"
    return why


@njit(cache=True, boundscheck=False)
def _solve_many(
    T: Array,
    code: IntArray,
    frames: Array,
    fp: Array,
    ip: IntArray,
    counts: IntArray,
    idx: IntArray,
    Cs: Array,
    joint: Array,
    limit_tol: float,
    out_q: Array,
    out_f: Array,
    within: NDArray[np.bool_],
) -> None:  # pragma: no cover - compiled
    Bg = T.shape[0]
    ee = np.zeros(1, dtype=np.int64)
    keys = np.zeros((1, 0), dtype=np.int64)
    poses = np.zeros((0, 1, 12))
    for b in range(counts.shape[0]):
        n = counts[b, 0]
        seeds = (np.zeros((0, n)), poses, keys, keys, 1.0)
        q0 = np.zeros((1, n))
        dep = np.ones((1, n), dtype=np.bool_)
        tree = np.ascontiguousarray(idx[b, : 2 * n + 1])
        C = np.ascontiguousarray(Cs[b, : n + 1])
        jt = np.ascontiguousarray(joint[b, : 4 * n]).reshape((4, n))
        oq = np.empty((Bg, n))
        of = np.empty((Bg, 3))
        oi = np.empty((Bg, 3), dtype=np.int64)
        solve_batch(T, q0, ee, code, frames, dep, seeds, tree, C, jt, fp, ip, 1, oq, of, oi)
        for g in range(Bg):
            for j in range(n):
                out_q[b, g, j] = oq[g, j]
                if oq[g, j] < jt[0, j] - limit_tol or oq[g, j] > jt[1, j] + limit_tol:
                    within[b, g] = False
            out_f[b, g, 0], out_f[b, g, 1], out_f[b, g, 2] = of[g, 0], of[g, 1], of[g, 2]
