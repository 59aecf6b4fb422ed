"""``solve``: validate, pack, run the compiled kernels (or the numpy reference), unpack."""

from __future__ import annotations

import functools
import importlib.util
import os
import weakref
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

import modman.kinematics as kinematics
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.ik.layout import LOWER, REST, REVOLUTE, UPPER
from modman.ik.options import Method, SolverOptions, Start
from modman.ik.result import IKResult
from modman.ik.seeds import empty_table, seed_table
from modman.ik.task import Task, TaskMask, build_task
from modman.model import Model, as_model

__all__ = ["joint_table", "solve"]

Array = NDArray[np.float64]
_HAVE_NUMBA = importlib.util.find_spec("numba") is not None
_PARALLEL_MIN = 8  # targets; one solve costs tens of microseconds, so threads pay off early
_BACKENDS = ("auto", "numba", "numpy")
_kernels: Any = None


def _compiled() -> Any:
    global _kernels
    if _kernels is None:
        from modman.ik import compiled

        _kernels = compiled
    return _kernels


def solve(
    model: Model | str,
    targets: ArrayLike | Mapping[Any, ArrayLike] | Sequence[ArrayLike],
    *,
    ee: str | int | Sequence[str | int] | None = None,
    q0: ArrayLike | None = None,
    method: Method = "dls",
    tol_position: float = 1e-6,
    tol_orientation: float = 1e-6,
    max_iterations: int = 30,
    restarts: int = 100,
    seed: int = 0,
    start: Start = "nearest",
    mask: str | TaskMask | Mapping[Any, str | TaskMask] | None = None,
    rest: ArrayLike | None = None,
    nullspace_gain: float = 0.5,
    damping: float = 1e-9,
    max_step: float = 1.0,
    backend: str = "auto",
) -> IKResult:
    """Inverse kinematics: joint values that put end effectors at target poses.

    A batch of targets is solved in one call of the compiled kernels (on all cores from 8 targets
    on); each target gets its own attempts, convergence flag and residual. A tree's end effectors
    given together are solved at once, the joints they share moving for all of them.

    Args:
        model: The robot: a :class:`~modman.model.Model`, or connection codes built with the
            built-in catalog (as the workspace and simulation functions accept; pass the model to
            repeated solves, so that its seed table is built once).
        targets: ``(4, 4)`` or ``(B, 4, 4)`` world poses of one end effector (``ee``, or the only
            one); for several, a mapping ``{ee_name: (B, 4, 4)}`` or a sequence matching ``ee``.
        ee: End effector name or index (or a sequence of them, matching sequence ``targets``).
        q0: ``(n,)`` or ``(B, n)`` first guess for the first attempt; random when ``None``.
        method: ``dls`` (damped least squares, the robust default) or ``nr`` (Newton-Raphson).
        tol_position: Success threshold, m.
        tol_orientation: Success threshold, rad.
        max_iterations: Steps per attempt.
        restarts: Attempts after the first, from random configurations within the limits.
        start: First attempt without ``q0``: ``nearest`` (default), from the configuration of a
            table sampled once per model whose poses are nearest the targets, or ``random``.
        seed: Seed of the random starts (the same for every target: a target's answer does not
            depend on the batch it is in).
        mask: ``pose`` (default), ``position``, ``axis`` (position + approach axis ``z``) or a
            :class:`TaskMask`, for all end effectors or as a mapping per end effector.
        rest: ``(n,)`` rest posture within the joint limits: redundant arms move toward it in the
            null space of the task.
        nullspace_gain: Gain of the posture motion ``gain * (rest - q)``.
        damping: ``dls``: the damping floor (see :class:`SolverOptions`).
        max_step: ``dls``: largest joint change per step, rad or m.
        backend: ``auto`` (compiled kernels when numba is installed), ``numba`` or ``numpy``.

    Returns:
        An :class:`IKResult` shaped like the targets' batch (``q (B, n)``, ``success (B,)``, ...;
        ``(n,)`` and scalars for one ``(4, 4)`` target).

    Raises:
        UnknownNameError: Unknown end effector, mask, method or backend.
        ConfigurationError: Malformed targets, ``q0`` or ``rest`` (or ``rest`` outside the joint
            limits), options out of range, or ``model`` neither a model nor connection codes.
        CodeError: Malformed connection codes.
    """
    if not isinstance(model, Model):
        model = as_model(model)
    args = (method, tol_position, tol_orientation, max_iterations, restarts, start, seed, damping, max_step)
    try:
        opts = _options(*args, nullspace_gain)
    except TypeError:  # unhashable arguments: validate without the cache (and say what is wrong)
        opts = _options.__wrapped__(*args, nullspace_gain)
    if backend not in _BACKENDS:
        raise UnknownNameError(f"unknown backend {backend!r}, {one_of(_BACKENDS)}")
    task = build_task(model, targets, ee=ee, mask=mask)
    q_first = _first_guess(model, q0, task)
    rest_q = None if rest is None else _posture(model, rest)
    joint = joint_table(model, rest_q)
    fp, ip = _packed(opts, q_first is not None, rest_q is not None)
    nearest = opts.start == "nearest" and q_first is None
    seeds = (seed_table(model) if nearest else empty_table(model)).packed()
    q_in = q_first if q_first is not None else np.zeros((1, model.dof))
    if task.batch == 0:
        return _empty(model, task, opts)
    if (backend == "auto" and _HAVE_NUMBA) or backend == "numba":
        out_q, out_f, out_i = _run_compiled(model, task, q_in, seeds, joint, fp, ip)
    else:
        from modman.ik import reference

        out_q, out_f, out_i = reference.solve(
            model, task.T_world_target, q_in, task.ee, task.kinds, task.frames, task.dep, seeds, joint, fp, ip
        )
    lead = task.lead
    for a in (out_q, out_f, out_i):
        a.setflags(write=False)
    return IKResult(
        q=out_q.reshape(*lead, model.dof),
        success=(out_i[:, 0] == 1).reshape(lead),
        position_error=out_f[:, 0].reshape(lead),
        orientation_error=out_f[:, 1].reshape(lead),
        iterations=out_i[:, 1].reshape(lead),
        attempts=out_i[:, 2].reshape(lead),
        ee=task.ee_names,
        method=opts.method,
    )


def joint_table(model: Model, rest: Array | None = None) -> Array:
    """``(4, n)`` packed joint data of the kernels: lower, upper, rest posture, revolute flag."""
    table = _JOINT_TABLES.get(model)
    if table is None:
        table = np.zeros((4, model.dof))
        table[LOWER] = model.lower
        table[UPPER] = model.upper
        table[REVOLUTE] = [j.type == "revolute" for j in model.joints]
        table.setflags(write=False)
        _JOINT_TABLES[model] = table
    if rest is None:
        return table
    with_rest = table.copy()
    with_rest[REST] = rest
    with_rest.setflags(write=False)  # one array type for the kernels: read-only
    return with_rest


# Single-target solves are dominated by Python overhead, so what depends only on the model or
# on the options is built once.
_JOINT_TABLES: weakref.WeakKeyDictionary[Model, Array] = weakref.WeakKeyDictionary()


# typed: 30 and 30.0, or 1 and True, hash and compare equal, so an untyped cache would hand a
# float or bool argument the options validated for an earlier int (and accept it or not
# depending on the call history)
@functools.lru_cache(maxsize=64, typed=True)
def _options(
    method: Method,
    tol_position: float,
    tol_orientation: float,
    max_iterations: int,
    restarts: int,
    start: Start,
    seed: int,
    damping: float,
    max_step: float,
    nullspace_gain: float,
) -> SolverOptions:
    return SolverOptions(
        method=method,
        tol_position=tol_position,
        tol_orientation=tol_orientation,
        max_iterations=max_iterations,
        restarts=restarts,
        start=start,
        seed=seed,
        damping=damping,
        max_step=max_step,
        nullspace_gain=nullspace_gain,
    )


@functools.lru_cache(maxsize=64)
def _packed(opts: SolverOptions, has_q0: bool, has_rest: bool) -> tuple[Array, NDArray[np.int64]]:
    fp, ip = opts.packed(has_q0=has_q0, has_rest=has_rest)
    fp.setflags(write=False)
    ip.setflags(write=False)
    return fp, ip


def _run_compiled(
    model: Model, task: Task, q_in: Array, seeds: Any, joint: Array, fp: Array, ip: NDArray[np.int64]
) -> tuple[Array, Array, NDArray[np.int64]]:
    kernels = _kernels or _compiled()
    B, n = task.batch, model.dof
    targets = _readonly(task.T_world_target.reshape(B, len(task.ee), 16))
    out_q = np.empty((B, n))
    out_f = np.empty((B, 3))
    out_i = np.empty((B, 3), dtype=np.int64)
    args = (
        targets,
        _readonly(q_in),
        task.ee,
        task.kinds,
        task.frames,
        task.dep,
        seeds,
        model.tree.idx,
        model.tree.Cs,
        joint,
        fp,
        ip,
    )
    n_ee = len(model.end_effectors)
    # the core's guard: numba's threading layers abort on concurrent launches and after fork
    if B >= _PARALLEL_MIN and kinematics._parallel_allowed:
        chunks = min(B, 4 * (os.cpu_count() or 1))
        with kinematics._PARALLEL_LOCK:
            kernels.solve_batch_parallel(*args, n_ee, out_q, out_f, out_i, chunks)
    else:
        kernels.solve_batch(*args, n_ee, out_q, out_f, out_i)
    return out_q, out_f, out_i


def _readonly(a: Array) -> Array:
    """A read-only C-contiguous view (a copy only when needed).

    numba compiles a kernel once per combination of array types, and read-only is a type: the
    model's arrays are read-only, so every input is passed read-only too, and a caller's array
    flags never trigger a fresh compilation.
    """
    view = np.ascontiguousarray(a).view()
    view.setflags(write=False)
    return view


def _first_guess(model: Model, q0: ArrayLike | None, task: Task) -> Array | None:
    if q0 is None:
        return None
    q = model.check_q(q0)
    if q.ndim == 1:
        return q.reshape(1, model.dof)
    if q.shape[:-1] != task.lead:
        raise ConfigurationError(
            f"q0 must have shape ({model.dof},) or {(*task.lead, model.dof)} to match the targets, "
            f"got {q.shape}"
        )
    return np.ascontiguousarray(q.reshape(task.batch, model.dof))


def _posture(model: Model, rest: ArrayLike) -> Array:
    q = model.check_q(rest)
    if q.shape != (model.dof,):
        raise ConfigurationError(f"rest must have shape ({model.dof},), got {q.shape}")
    # the null-space motion pulls toward rest while the limits push back: a rest outside them
    # makes every attempt stall, and the solve fails on targets that are trivially reachable
    table = joint_table(model)
    outside = np.flatnonzero((q < table[LOWER]) | (q > table[UPPER]))
    if len(outside):
        j = int(outside[0])
        raise ConfigurationError(
            f"rest of joint {model.joints[j].name} is {q[j]:.6g}, outside its limits "
            f"[{table[LOWER, j]:.6g}, {table[UPPER, j]:.6g}]"
        )
    return q


def _empty(model: Model, task: Task, opts: SolverOptions) -> IKResult:
    lead = task.lead
    return IKResult(
        q=np.zeros((*lead, model.dof)),
        success=np.zeros(lead, dtype=bool),
        position_error=np.zeros(lead),
        orientation_error=np.zeros(lead),
        iterations=np.zeros(lead, dtype=np.int64),
        attempts=np.zeros(lead, dtype=np.int64),
        ee=task.ee_names,
        method=opts.method,
    )
