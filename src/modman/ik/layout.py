"""The one packing of the compiled IK kernels' inputs, and the indices of their option arrays.

Everything the kernels of :mod:`modman.ik.compiled` take is built here, for :func:`modman.ik.solve`
and for the design search (many assemblies in one call):

- :func:`pack_tree` packs one :class:`~modman.model.JointTree` with its joint limits,
  :func:`pack_trees` a padded batch of them (a :class:`KernelTree` either way);
- :func:`pack` packs a :class:`KernelTree`, the targets and their task masks, the options, first
  guesses, rest posture and seed table into a :class:`KernelInputs` whose ``args`` are the
  arguments of ``solve_range`` after ``lo, hi`` (one tree) or ``solve_trees`` (a padded batch);
- :func:`run` calls the kernel on a :class:`KernelInputs` (optionally with other targets, so
  that repeated calls pack the rest once) and returns its outputs.

Kept apart from :mod:`modman.ik.compiled` so that packing does not import numba (``run`` imports
it when called). Every packed array is read-only and C-contiguous: numba compiles one
specialisation per combination of array types, and read-only is part of the type.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import modman.kinematics as kinematics
from modman.errors import ConfigurationError
from modman.typing import Array, BoolArray, IntArray
from modman.validate import array, shown

if TYPE_CHECKING:
    from modman.ik.options import SolverOptions
    from modman.ik.seeds import SeedTable
    from modman.model import JointTree

__all__ = ["KernelInputs", "KernelTree", "pack", "pack_tree", "pack_trees", "run"]


# task kinds (TaskMask.kind)
POSE, POSITION, AXIS = 0, 1, 2
# methods
DLS, NR = 0, 1
# float options fp[...]
TOL_P, TOL_O, LAMBDA_MIN, LAMBDA_SCALE, STEP_MAX, NULL_GAIN, PROGRESS = range(7)
N_FP = 7
# integer options ip[...]
METHOD, MAX_ITER, RESTARTS, SEED, PATIENCE, HAS_Q0, HAS_REST = range(7)
N_IP = 7
# joint table rows joint[...]: lower, upper, rest, revolute (1.0) or prismatic (0.0)
LOWER, UPPER, REST, REVOLUTE = range(4)
# even attempts start in this middle share of each joint range, odd ones anywhere in it
START_SPREAD = 0.5
# seed table lookup (modman.ik.seeds): m^2 per unit of the orientation term; bits per cell axis
SEED_WEIGHT = 0.1
CELL_BITS = 21
# pseudo-inverse cut-off of the Newton-Raphson step (relative to the largest singular value)
PINV_RCOND = 1e-12
# Newton-Raphson by Cholesky of the Gram matrix when its pivots stay above this share of its
# largest diagonal entry (condition number below ~1e3, rounding ~1e-10); else by the SVD
NR_FLOOR = 1e-6
# targets from which a one-tree batch runs on all cores (a solve costs tens of microseconds, so
# threads pay off early)
PARALLEL_MIN = 8


def _ro(a: ArrayLike, dtype: Any = np.float64) -> NDArray[Any]:
    """A read-only C-contiguous array (a copy only when needed, the array itself when it is one)."""
    if type(a) is np.ndarray and a.dtype == dtype and not a.flags.writeable and a.flags.c_contiguous:
        return a
    out: NDArray[Any] = np.ascontiguousarray(a, dtype=dtype).view()
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class KernelTree:
    """A joint tree, or a padded batch of ``B`` trees, as the IK kernels take it.

    One tree (``batch`` False) with ``n`` joints and ``n_ee`` end effectors:

    Attributes:
        idx: ``(2 n + n_ee,)`` ``[parent | prismatic | ee_parent]`` (:attr:`JointTree.idx`).
            Batch: ``(B, 2 N + E)``, tree ``b``'s in its first ``2 n_b + e_b`` entries.
        Cs: ``(n + n_ee, 16)`` row-major ``[C | C_ee]`` (:attr:`JointTree.Cs`). Batch:
            ``(B, N + E, 16)``, tree ``b``'s in its first ``n_b + e_b`` rows.
        joint: ``(4, n)`` rows lower limit, upper limit, rest posture (zero), 1.0 for a revolute
            joint. Batch: ``(B, 4 N)``, tree ``b``'s ``(4, n_b)`` table row-major in its first
            ``4 n_b`` entries.
        dep: ``(n_ee, n)`` True where end effector ``e`` depends on joint ``j``. Batch:
            ``(B, E, N)``.
        counts: ``(B, 2)`` joints and end effectors of each tree (``(1, 2)`` for one tree).
        batch: Whether this is a padded batch.
        dof: Joints of the tree (of the largest tree of a batch: ``N``).
        n_ee: End effectors of the tree (of the tree with the most: ``E``).
    """

    idx: IntArray
    Cs: Array
    joint: Array
    dep: BoolArray
    counts: IntArray
    batch: bool
    dof: int = field(init=False)
    n_ee: int = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "dof", int(self.counts[:, 0].max(initial=0)))
        object.__setattr__(self, "n_ee", int(self.counts[:, 1].max(initial=0)))


def _dep(parent: IntArray, ee_parent: IntArray) -> BoolArray:
    """``(n_ee, n)``: the joints on the path from each end effector's parent joint to the root."""
    dep = np.zeros((len(ee_parent), len(parent)), dtype=np.bool_)
    for e, j in enumerate(ee_parent.tolist()):
        while j >= 0:
            dep[e, j] = True
            j = int(parent[j])
    return dep


def _joint_table(tree: JointTree, lower: ArrayLike, upper: ArrayLike) -> Array:
    n = len(tree.parent)
    joint = np.zeros((4, n))
    for row, values, name in ((LOWER, lower, "lower"), (UPPER, upper, "upper")):
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (n,):
            raise ConfigurationError(f"{name} joint limits must have shape ({n},), got {v.shape}")
        joint[row] = v
    joint[REVOLUTE] = 1.0 - np.asarray(tree.prismatic, dtype=np.float64)
    return joint


def pack_tree(tree: JointTree, lower: ArrayLike, upper: ArrayLike) -> KernelTree:
    """One joint tree and its ``(n,)`` joint limits as the kernels take them.

    Args:
        tree: The model's (or a placed assembly's) :class:`~modman.model.JointTree`.
        lower: ``(n,)`` lower joint limits, rad or m.
        upper: ``(n,)`` upper joint limits.

    Raises:
        ConfigurationError: Limits whose shape is not ``(n,)``.
    """
    return KernelTree(
        idx=_ro(tree.idx, np.int64),
        Cs=_ro(tree.Cs),
        joint=_ro(_joint_table(tree, lower, upper)),
        dep=_ro(_dep(np.asarray(tree.parent), np.asarray(tree.ee_parent)), np.bool_),
        counts=_ro([[len(tree.parent), len(tree.ee_parent)]], np.int64),
        batch=False,
    )


def pack_trees(
    trees: Sequence[JointTree], lower: Sequence[ArrayLike], upper: Sequence[ArrayLike]
) -> KernelTree:
    """A padded batch of joint trees and their limits (``lower[b]``, ``upper[b]``: ``(n_b,)``).

    Padding entries are zero and never read: the kernel slices tree ``b``'s arrays by
    ``counts[b]``.

    Raises:
        ConfigurationError: Sequences of different lengths, or limits of the wrong shape.
    """
    if not (len(trees) == len(lower) == len(upper)):
        raise ConfigurationError(
            f"pack_trees: {len(trees)} trees but {len(lower)} lower and {len(upper)} upper limit arrays"
        )
    B = len(trees)
    counts = np.array([[len(t.parent), len(t.ee_parent)] for t in trees], dtype=np.int64).reshape(B, 2)
    N = int(counts[:, 0].max(initial=0))
    E = int(counts[:, 1].max(initial=0))
    idx = np.zeros((B, 2 * N + E), dtype=np.int64)
    Cs = np.zeros((B, N + E, 16))
    joint = np.zeros((B, 4 * N))
    dep = np.zeros((B, E, N), dtype=np.bool_)
    for b, t in enumerate(trees):
        n, e = (int(x) for x in counts[b])
        idx[b, : 2 * n + e] = t.idx
        Cs[b, : n + e] = t.Cs
        joint[b, : 4 * n] = _joint_table(t, lower[b], upper[b]).ravel()
        dep[b, :e, :n] = _dep(np.asarray(t.parent), np.asarray(t.ee_parent))
    return KernelTree(
        idx=_ro(idx, np.int64),
        Cs=_ro(Cs),
        joint=_ro(joint),
        dep=_ro(dep, np.bool_),
        counts=_ro(counts, np.int64),
        batch=True,
    )


_TARGET_TAILS = ((4, 4), (16,))


def _targets(T: Array, inputs: KernelInputs) -> Array:
    """``T`` as the targets of ``inputs``'s call, checked to fit it."""
    k = inputs.args[0].shape[1]
    if type(T) is not np.ndarray or T.dtype != np.float64 or T.ndim not in (3, 4) or T.shape[1] != k:
        raise ConfigurationError(f"targets must be a float64 array of shape (G, {k}, 4, 4), got {shown(T)}")
    if T.shape[2:] not in _TARGET_TAILS:
        raise ConfigurationError(f"targets must have shape (G, {k}, 4, 4), got {T.shape}")
    if not inputs.tree.batch and 1 != inputs.args[1].shape[0] != T.shape[0]:
        raise ConfigurationError(f"{inputs.args[1].shape[0]} first guesses for {T.shape[0]} targets")
    return _ro(T.reshape(T.shape[0], k, 16))


@dataclass(frozen=True, eq=False)
class KernelInputs:
    """Every argument of one kernel call (see :mod:`modman.ik.compiled`), packed by :func:`pack`.

    Attributes:
        tree: The tree or padded batch of trees.
        args: The positional arguments of ``solve_range`` after ``lo, hi`` (one tree: ``targets, q0, ee, kind,
            frame, dep, seed_q, seed_poses, seed_keys, seed_order, seed_cell, idx, Cs, joint, fp,
            ip, n_ee``) or ``solve_trees`` (a batch: ``targets, ee, kind, frame, counts, idx, Cs,
            joint, dep, fp, ip``), outputs excluded.
        batch: Targets ``G`` per tree.
    """

    tree: KernelTree
    args: tuple[Any, ...]
    batch: int


def pack(
    tree: KernelTree,
    targets: ArrayLike,
    *,
    options: SolverOptions,
    ee: ArrayLike = (0,),
    kinds: ArrayLike = (POSE,),
    frames: ArrayLike | None = None,
    q0: ArrayLike | None = None,
    rest: ArrayLike | None = None,
    seeds: SeedTable | None = None,
) -> KernelInputs:
    """Pack one IK kernel call.

    Shapes and indices are checked here (a wrong one would crash the compiled kernel), values
    are not: targets must be rigid transforms and ``q0``/``rest`` finite, as :func:`~modman.ik.solve`
    validates them.

    Args:
        tree: From :func:`pack_tree` or :func:`pack_trees` (then every tree gets the same
            targets, and only random starts: no ``q0``, ``rest`` or ``seeds``).
        targets: ``(G, k, 4, 4)`` (or ``(G, k, 16)`` row-major) world poses of the ``k``
            constrained end effectors, for ``G`` targets.
        options: The solver options (:class:`~modman.ik.options.SolverOptions`).
        ee: ``(k,)`` the end effector of each of the ``k`` poses.
        kinds: ``(k,)`` task kind of each: :data:`POSE`, :data:`POSITION` or :data:`AXIS`.
        frames: ``(k, 3, 3)`` per pose the tool axis and two unit vectors completing it
            (:meth:`~modman.ik.task.TaskMask.frame`); ``None``: the approach axis ``z``'s.
        q0: ``(n,)`` or ``(G, n)`` first guesses (one tree only).
        rest: ``(n,)`` rest posture for the null-space motion (one tree only).
        seeds: The seed table for the first attempt without ``q0`` (one tree only); ``None``:
            random first attempts.

    Returns:
        The packed call; run it with :func:`run`.

    Raises:
        ConfigurationError: Arrays of the wrong shape, an end-effector index or task kind out of
            range, or ``q0``, ``rest`` or ``seeds`` given with a batch of trees.
    """
    T = array(targets, "pack: targets", finite=False)
    if T.ndim not in (3, 4) or T.shape[2:] not in _TARGET_TAILS:
        raise ConfigurationError(f"pack: targets must have shape (G, k, 4, 4), got {T.shape}")
    G, k = T.shape[0], T.shape[1]
    T16 = _ro(T.reshape(G, k, 16))
    ee_a = _ro(ee, np.int64)
    kind = _ro(kinds, np.int64)
    if ee_a.shape != (k,) or not np.all((ee_a >= 0) & (ee_a < tree.n_ee)):
        raise ConfigurationError(
            f"pack: ee must be {k} end-effector indices in [0, {tree.n_ee}), got {shown(ee)}"
        )
    if kind.shape != (k,) or not np.all((kind >= POSE) & (kind <= AXIS)):
        raise ConfigurationError(
            f"pack: kinds must be {k} task kinds 0 (pose), 1 (position) or 2 (axis), got {shown(kinds)}"
        )
    if frames is None:
        frames = np.tile(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), (k, 1, 1))
    frame = _ro(array(frames, "pack: frames", (k, 3, 3)))
    fp, ip = options.packed(has_q0=q0 is not None, has_rest=rest is not None)
    if tree.batch:
        if q0 is not None or rest is not None or seeds is not None:
            raise ConfigurationError("a batch of trees takes random starts only: no q0, rest or seeds")
        dep = _ro(tree.dep[:, ee_a, :], np.bool_)  # (B, k, N)
        args: tuple[Any, ...] = (
            T16,
            ee_a,
            kind,
            frame,
            tree.counts,
            tree.idx,
            tree.Cs,
            tree.joint,
            dep,
            fp,
            ip,
        )
        return KernelInputs(tree=tree, args=args, batch=G)
    n = tree.dof
    joint = tree.joint
    if rest is not None:
        table = tree.joint.copy()
        table[REST] = array(rest, "pack: rest", (n,))
        joint = _ro(table)
    q_in = _ro(
        np.zeros((1, n)) if q0 is None else array(q0, "pack: q0", (None, n) if np.ndim(q0) == 2 else (n,))
    )
    if q_in.ndim == 1:
        q_in = _ro(q_in.reshape(1, n))
    if q_in.shape[0] not in (1, G):
        raise ConfigurationError(f"pack: {q_in.shape[0]} first guesses for {G} targets")
    if seeds is None:
        from modman.ik.seeds import empty_table

        seeds = empty_table(n, tree.n_ee)
    args = (
        T16,
        q_in,
        ee_a,
        kind,
        frame,
        _ro(tree.dep[ee_a], np.bool_),
        *seeds.packed(),
        tree.idx,
        tree.Cs,
        joint,
        fp,
        ip,
        tree.n_ee,
    )
    return KernelInputs(tree=tree, args=args, batch=G)


_kernels: Any = None


def _compiled() -> Any:
    """:mod:`modman.ik.compiled`, imported on first use (it imports numba and loads the kernels)."""
    global _kernels
    if _kernels is None:
        from modman.ik import compiled

        _kernels = compiled
    return _kernels


def run(
    inputs: KernelInputs, *, targets: Array | None = None, parallel: bool = True
) -> tuple[Array, Array, IntArray]:
    """Call the kernel on packed inputs.

    Args:
        inputs: From :func:`pack`.
        targets: Other targets for the same call: ``(G, k, 4, 4)`` or ``(G, k, 16)`` float64 poses
            of the same ``k`` end effectors (and, with first guesses, one shared ``(1, n)`` guess
            or ``G`` of them), so that repeated solves pack everything else once. Read-only
            C-contiguous arrays are passed as they are.
        parallel: Allow the threaded kernel (one tree, from :data:`PARALLEL_MIN` targets, when
            the core's guard allows threads: not after a fork, not concurrently).

    Returns:
        ``(q, f, i)``: one tree: ``q (G, n)`` joint values, ``f (G, 3)`` position error (m),
        orientation error (rad), squared task residual, ``i (G, 3)`` success (1 or 0), iterations,
        attempts. A batch of trees: ``(B, G, N)``, ``(B, G, 3)``, ``(B, G, 3)``, tree ``b``'s
        joint values in its first ``n_b`` columns (the rest zero).
    """
    compiled = _compiled()
    args = inputs.args
    G = inputs.batch
    if targets is not None:
        args = (_targets(targets, inputs), *args[1:])
        G = targets.shape[0]
    if inputs.tree.batch:
        B, N = inputs.tree.counts.shape[0], inputs.tree.dof
        out_q = np.zeros((B, G, N))
        out_f = np.empty((B, G, 3))
        out_i = np.empty((B, G, 3), dtype=np.int64)
        compiled.solve_trees(*args, out_q, out_f, out_i)
        return out_q, out_f, out_i
    out_q = np.empty((G, inputs.tree.dof))
    out_f = np.empty((G, 3))
    out_i = np.empty((G, 3), dtype=np.int64)
    # the core's guard: numba's threading layers abort on concurrent launches and after fork
    if parallel and G >= PARALLEL_MIN and kinematics.parallel_allowed():
        chunks = min(G, 4 * (os.cpu_count() or 1))
        with kinematics.PARALLEL_LOCK:
            compiled.solve_batch_parallel(*args, out_q, out_f, out_i, chunks)
        return out_q, out_f, out_i
    compiled.solve_range(0, G, *args, out_q, out_f, out_i)
    return out_q, out_f, out_i
