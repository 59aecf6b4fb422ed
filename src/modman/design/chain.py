"""A skeleton as the joint tree of the compiled kernels, and the batched IK of a task's goals on it.

A serial skeleton's world screws ``S_j`` and tool frame ``M`` at ``q = 0`` fix its forward
kinematics (product of exponentials), so the packed tree of :class:`~modman.model.JointTree` that
the compiled kinematics and IK kernels take can be built from them directly, without building a
:class:`~modman.model.Model`: with ``F_j`` a frame whose z axis is joint ``j``'s axis and whose
origin lies on it, ``exp([S_j] t) = F_j Z(t) F_j^-1``, so ``C_0 = F_0``, ``C_j = F_{j-1}^-1 F_j``
and ``C_ee = F_{n-1}^-1 M``. The kernels then compute the same poses and Jacobians as on the model
(the tests compare both), in a fraction of the model's build time.

The IK is :mod:`modman.ik`'s damped least squares kernel (``solve_batch``, packed as
:func:`modman.ik.solve` packs it), all goals of a kind in one call, with random starts: the seed
table of ``start="nearest"`` samples 4,096 configurations per model, which costs several times
the IK of a task's few goals (see docs/design.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman import se3
from modman.design.skeleton import Skeleton
from modman.design.task import Task
from modman.ik.layout import LOWER, REVOLUTE, UPPER
from modman.ik.options import SolverOptions
from modman.ik.task import TaskMask
from modman.model import axis_frames

__all__ = ["Chain", "chain_of", "solve_goals"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
LIMIT_TOL = 1e-9
"""rad or m: a goal solution may lie this far outside a joint limit (as ``Model.within_limits``)."""


def _ro(a: Any, dtype: Any = np.float64) -> Any:
    out = np.ascontiguousarray(a, dtype=dtype)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Chain:
    """The packed joint tree of a serial skeleton (see the module docstring).

    Attributes:
        idx: ``(2 n + 1,)`` ``[parent | prismatic | ee_parent]``.
        Cs: ``(n + 1, 16)`` row-major ``[C | C_ee]``.
        seg_C: ``(n + 1, 16)`` for each segment ``s`` (the body moved by joints ``1..s``), the
            constant that ``attach(moved_frames, s - 1, seg_C[s])`` turns into the motion of that
            body relative to ``q = 0``: ``F_{s-1}^-1`` (identity for ``s = 0``). A point ``p`` of
            the skeleton (world, ``q = 0``) on segment ``s`` is at that motion times ``p``.
        joint: ``(4, n)`` the IK kernels' joint table: lower, upper, rest (0), revolute flag.
    """

    idx: IntArray
    Cs: Array
    seg_C: Array
    joint: Array

    @property
    def dof(self) -> int:
        """Number of joints."""
        return (len(self.idx) - 1) // 2


def chain_of(sk: Skeleton) -> Chain:
    """The packed joint tree of a skeleton."""
    n = sk.dof
    S = sk.screws
    F = axis_frames(S)
    F_inv = se3.inverse(F) if n else np.zeros((0, 4, 4))
    C = np.empty((n + 1, 4, 4))
    if n:
        C[0] = F[0]
        C[1:n] = F_inv[:-1] @ F[1:]
        C[n] = F_inv[-1] @ sk.M
    else:
        C[0] = sk.M
    prismatic = (np.abs(S[:, :3]).sum(axis=1) == 0.0).astype(np.int64)
    idx = np.concatenate([np.arange(n) - 1, prismatic, [n - 1]]).astype(np.int64)
    seg_C = np.empty((n + 1, 4, 4))
    seg_C[0] = np.eye(4)
    seg_C[1:] = F_inv
    joint = np.zeros((4, n))
    joint[LOWER], joint[UPPER], joint[REVOLUTE] = sk.lower, sk.upper, 1.0 - prismatic
    return Chain(
        idx=_ro(idx, np.int64),
        Cs=_ro(C.reshape(n + 1, 16)),
        seg_C=_ro(seg_C.reshape(n + 1, 16)),
        joint=_ro(joint),
    )


@lru_cache(maxsize=64)
def _packed_options(
    tol_position: float, tol_orientation: float, max_iterations: int, restarts: int, seed: int
) -> tuple[Array, IntArray]:
    opts = SolverOptions(
        tol_position=tol_position,
        tol_orientation=tol_orientation,
        max_iterations=max_iterations,
        restarts=restarts,
        start="random",
        seed=seed,
    )
    fp, ip = opts.packed(has_q0=False, has_rest=False)
    return _ro(fp), _ro(ip, np.int64)


@lru_cache(maxsize=16)
def _mask(kind: str) -> tuple[IntArray, Array]:
    code = {"pose": 0, "position": 1, "axis": 2}[kind]
    return _ro([code], np.int64), _ro(TaskMask(kind).frame().reshape(1, 3, 3))  # type: ignore[arg-type]


@lru_cache(maxsize=32)
def _no_seeds(n: int) -> tuple[Any, ...]:
    """The empty seed table (random starts only) and the unused first guess, for ``n`` joints."""
    return (
        (
            _ro(np.zeros((0, n))),
            _ro(np.zeros((0, 1, 12))),
            _ro(np.zeros((1, 0)), np.int64),
            _ro(np.zeros((1, 0)), np.int64),
            1.0,
        ),
        _ro(np.zeros((1, n))),
        _ro(np.ones((1, n)), np.bool_),
        _ro([0], np.int64),
    )


def _kernels() -> Any:
    from modman.ik import compiled

    return compiled


@dataclass(frozen=True, eq=False)
class _Goals:
    """What the IK of a task's goals needs apart from the chain, packed once per task."""

    groups: tuple[tuple[IntArray, Array, IntArray, Array, Array, IntArray], ...]
    tol_position: Array
    tol_orientation: Array  # inf where the goal is position-only


def _goals(task: Task) -> _Goals:
    groups = []
    kinds: dict[str, list[int]] = {}
    for i, g in enumerate(task.goals):
        kinds.setdefault(g.kind, []).append(i)
    targets = task.targets()
    for kind, members in kinds.items():
        goals = [task.goals[i] for i in members]
        fp, ip = _packed_options(
            min(g.tol_position for g in goals),
            min(g.tol_orientation for g in goals),
            task.ik.max_iterations,
            task.ik.restarts,
            task.search.seed,
        )
        code, frames = _mask(kind)
        T = _ro(targets[members].reshape(len(members), 1, 16))
        groups.append((_ro(members, np.int64), T, code, frames, fp, ip))
    return _Goals(
        groups=tuple(groups),
        tol_position=_ro([g.tol_position for g in task.goals]),
        tol_orientation=_ro([math.inf if g.position_only else g.tol_orientation for g in task.goals]),
    )


def solve_goals(chain: Chain, task: Task) -> tuple[Array, NDArray[np.bool_], NDArray[np.bool_], str]:
    """Batched IK of every goal on a chain: what :func:`modman.design.checks.solve_goals` returns
    for the same assembly's model (``q (n_goals, n)``, ``reached``, ``within``, why not)."""
    n = chain.dof
    G = len(task.goals)
    packed: _Goals = task.derived("chain.goals", lambda: _goals(task))
    q = np.zeros((G, n))
    err = np.empty((G, 3))
    seeds, q0, dep, ee = _no_seeds(n)
    solve = _kernels().solve_batch
    for members, T, code, frames, fp, ip in packed.groups:
        B = len(members)
        out_q, out_f, out_i = np.empty((B, n)), np.empty((B, 3)), np.empty((B, 3), dtype=np.int64)
        solve(
            T,
            q0,
            ee,
            code,
            frames,
            dep,
            seeds,
            chain.idx,
            chain.Cs,
            chain.joint,
            fp,
            ip,
            1,
            out_q,
            out_f,
            out_i,
        )
        q[members] = out_q
        err[members] = out_f
    lower, upper = chain.joint[LOWER], chain.joint[UPPER]
    within = np.all((q >= lower - LIMIT_TOL) & (q <= upper + LIMIT_TOL), axis=1)
    pos_err, ori_err = err[:, 0], err[:, 1]
    ok = (pos_err <= packed.tol_position) & (
        (ori_err <= packed.tol_orientation) | np.isinf(packed.tol_orientation)
    )
    why = ""
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        g = task.goals[i]
        why = f"IK misses goal {g.name!r}: position error {pos_err[i]:.2e} m"
        if not g.position_only:
            why += f", orientation error {ori_err[i]:.2e} rad"
    return q, ok, within, why
