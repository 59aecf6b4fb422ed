"""Forward kinematics and Jacobians of a :class:`~modman.model.Model`, batch-first.

Every function takes joint values ``q`` of shape ``(..., n)`` (any leading batch shape) and returns
arrays with the same leading shape:

- :func:`forward_kinematics`: ``T_world_ee (..., n_ee, 4, 4)``
- :func:`jacobian`: ``J (..., n_ee, 6, n)``, rows ``(w, v)``; ``frame="space"`` is Modern Robotics'
  space Jacobian (pinocchio's WORLD with rows reordered), ``frame="body"`` is ``Ad(T^-1) J_space``
  (pinocchio's LOCAL). Columns of joints off an end effector's chain are zero.
- :func:`fk_and_jacobian`: both at once.
- :func:`link_poses`: ``T_world_link (..., n_links, 4, 4)``, every link element (eq. 6).

``backend="numba"`` runs the compiled kernels, ``"numpy"`` the readable reference, ``"auto"`` the
kernels when numba is installed. Joint limits are never enforced here.

One float64 configuration ``q (n,)`` (a control loop's call) goes straight to an eagerly compiled
kernel (:mod:`modman.kinematics.single`) that checks types, sizes and finiteness itself; anything
else is validated and converted here first. ``out=`` writes the results into preallocated arrays
instead of new ones (the counterpart of pinocchio's preallocated ``Data``).
"""

from __future__ import annotations

import importlib.util
import math
import os
import threading
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.model import Model
from modman.typing import Array

__all__ = [
    "PARALLEL_LOCK",
    "Backend",
    "Frame",
    "fk_and_jacobian",
    "forward_kinematics",
    "jacobian",
    "link_poses",
    "parallel_allowed",
]

Backend = Literal["auto", "numba", "numpy"]
Frame = Literal["space", "body"]
_MODES = {"space": 1, "body": 2}
_PARALLEL_MIN = 4096  # below this, starting the threads costs more than they save
_HAVE_NUMBA = importlib.util.find_spec("numba") is not None
_NO_J = np.empty((1, 1, 1, 1))
_F64 = np.dtype(np.float64)
_NDARRAY = np.ndarray  # a module global: the single-configuration test runs on every call
_NON_FINITE = 1  # modman.kinematics.single.NON_FINITE, here so the fast path needs no lookup
# numba's fallback "workqueue" threading layer aborts the process when two Python threads launch
# parallel kernels at once (a viewer thread and a simulation thread, say): serialise them (the IK
# and the workspace take this lock too).
PARALLEL_LOCK = threading.Lock()
"""Held while a parallel kernel runs (kinematics, IK and workspace take it: one launch at a time)."""
_parallel_allowed = True


def parallel_allowed() -> bool:
    """Whether this process may launch parallel kernels (not in a forked child: see below)."""
    return _parallel_allowed


def _no_parallel_after_fork() -> None:
    # GNU OpenMP (numba's "omp" layer) is not fork safe: a forked child that launches a parallel
    # kernel after its parent did can hang. Forked children are usually pool workers anyway, where
    # threads would only oversubscribe the cores, so they use the serial kernel.
    global _parallel_allowed
    _parallel_allowed = False


os.register_at_fork(after_in_child=_no_parallel_after_fork)
_kernels: Any = None  # modman.kinematics.compiled, imported on first use (numba is slow to import)
_one: Any = None  # modman.kinematics.single, likewise
# its dispatcher-less entry points, set with _one (calling None is the fast paths' TypeError)
_fk_direct: Any = None
_fk_jac_direct: Any = None
_empty = np.empty


def _compiled() -> Any:
    global _kernels
    if _kernels is None:
        from modman.kinematics import compiled

        _kernels = compiled
    return _kernels


def _single() -> Any:
    global _one, _fk_direct, _fk_jac_direct
    if _one is None:
        from modman.kinematics import single

        _one = single
        _fk_direct, _fk_jac_direct = single.fk_one_direct, single.fk_jac_one_direct
    return _one


def _use_numba(backend: str) -> bool:
    if backend == "auto":
        return _HAVE_NUMBA
    if backend in ("numba", "numpy"):
        return backend == "numba"
    raise UnknownNameError(f"unknown backend {backend!r}, {one_of(('auto', 'numba', 'numpy'))}")


def _flat(model: Model, q: ArrayLike) -> tuple[Array, tuple[int, ...]]:
    """``q (..., n)``, validated, as a C-contiguous ``(B, n)`` float array and the leading shape."""
    arr = model.check_q(q)
    lead = arr.shape[:-1]
    return np.ascontiguousarray(arr.reshape(math.prod(lead), model.dof)), lead


def _run(model: Model, q2: Array, mode: int, T16: Array, J: Array) -> None:
    """Batch kernels: ``q2 (B, n)`` into ``T16 (B, n_ee, 16)`` and, unless ``mode`` is 0, ``J``."""
    kernels = _kernels or _compiled()
    t = model.tree
    if q2.shape[0] >= _PARALLEL_MIN and _parallel_allowed:
        # check_q has already rejected non-finite values on this (general) path
        with PARALLEL_LOCK:
            kernels.fk_jac_parallel(q2, t.idx, t.Cs, mode, T16, J, 4 * (os.cpu_count() or 1))
    elif kernels.fk_jac(q2, t.idx, t.Cs, mode, T16, J):
        raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")


def _behaved(T: Any, J: Any) -> bool:
    """Whether ``T`` and ``J`` have the single kernels' output layout (their shapes aside)."""
    return (
        T.dtype is _F64
        and J.dtype is _F64
        and T.ndim == 3
        and J.ndim == 3
        and T.flags.carray
        and J.flags.carray
    )


def _output(out: object, shape: tuple[int, ...], name: str) -> Array:
    """``out`` if it can take a result of ``shape`` in place, else a new array."""
    if out is None:
        return np.empty(shape)
    if not (
        type(out) is np.ndarray
        and out.dtype == _F64
        and out.shape == shape
        and out.flags.c_contiguous
        and out.flags.writeable
    ):
        if isinstance(out, np.ndarray):
            got = f"a {out.dtype} array of shape {out.shape}"
            got += "" if out.flags.c_contiguous else ", not C-contiguous"
            got += "" if out.flags.writeable else ", read-only"
        else:
            got = type(out).__name__
        raise ConfigurationError(
            f"{name} must be a writeable C-contiguous float64 array of shape {shape}, got {got}"
        )
    return out


def _shape(a: Array, lead: tuple[int, ...]) -> Array:
    return a[0] if lead == () else a.reshape(*lead, *a.shape[1:])


def forward_kinematics(
    model: Model, q: ArrayLike, *, out: Array | None = None, backend: Backend = "auto"
) -> Array:
    """End-effector poses ``T_world_ee``: ``q (..., n) -> (..., n_ee, 4, 4)``.

    Args:
        model: The model.
        q: Joint values ``(..., n)``.
        out: A writeable C-contiguous float64 array of the result's shape to write into (and
            return) instead of a new one.
        backend: ``"auto"``, ``"numba"`` or ``"numpy"``.
    """
    try:
        # The control loop's call, as few tests as are safe (each costs a few percent of it): a
        # new float64 array for one float64 configuration, straight to the kernel's entry point,
        # which reads any other 8-byte dtype as float64 bits (hence the dtype test) and a 2-D
        # array as its first column (hence ndim). Anything else raises AttributeError (no dtype)
        # or TypeError (not an array numba unboxes; the kernels not imported yet), and a status
        # (non-finite, wrong size) is returned: all take the path below, which explains them.
        # An ``out`` goes the same way when it has the entry point's exact layout (float64,
        # three dimensions, C-contiguous, aligned and writeable: ``carray``); the kernel checks
        # its shape.
        if q.dtype is _F64 and q.ndim == 1 and backend == "auto":  # type: ignore[union-attr]
            t = model.tree
            if out is None:
                T0 = _empty(t.pose_shape)
            elif out.dtype is _F64 and out.ndim == 3 and out.flags.carray:
                T0 = out
            else:
                T0 = None
            if T0 is not None and not _fk_direct(q, t.idx, t.Cs, T0):
                return T0
    except (AttributeError, TypeError):
        pass
    if ((backend == "auto" and _HAVE_NUMBA) or backend == "numba") and type(q) is _NDARRAY and q.ndim == 1:
        # One configuration: the eagerly compiled kernel checks its types (TypeError for anything
        # but float64), sizes and finiteness itself; everything else takes the path below. (The
        # TypeError costs 0.1 ms, hence the test for one dimension first: batches skip it.)
        t = model.tree
        one = _one or _single()
        T1: Any
        if out is None and q.dtype is _F64:
            # every argument has the kernel's exact types: its entry point, without the dispatch
            T1 = np.empty(t.pose_shape)
            status = one.fk_one_direct(q, t.idx, t.Cs, T1)
        else:
            T1 = out
            try:
                status = one.fk_one(q, t.idx, t.Cs, T1)
            except TypeError:
                status = -1
        if not status:
            return T1
        if status == _NON_FINITE:
            raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")
        # anything else (other types, wrong sizes): the general path converts or explains
    numba = _use_numba(backend)
    q2, lead = _flat(model, q)
    m = model.tree.n_ee
    T = _output(out, (*lead, m, 4, 4), "out")
    if numba:
        _run(model, q2, 0, T.reshape(q2.shape[0], m, 16), _NO_J)
    else:
        from modman.kinematics import reference

        T[...] = reference.ee_poses(model, q2).reshape(T.shape)
    return T


def fk_and_jacobian(
    model: Model,
    q: ArrayLike,
    *,
    frame: Frame = "space",
    out: tuple[Array, Array] | None = None,
    backend: Backend = "auto",
) -> tuple[Array, Array]:
    """Poses and Jacobians: ``q (..., n) -> (T (..., n_ee, 4, 4), J (..., n_ee, 6, n))``.

    Args:
        model: The model.
        q: Joint values ``(..., n)``.
        frame: ``"space"`` or ``"body"``.
        out: ``(T, J)``, writeable C-contiguous float64 arrays of the results' shapes to write into
            (and return) instead of new ones.
        backend: ``"auto"``, ``"numba"`` or ``"numpy"``.
    """
    mode = _MODES.get(frame)
    try:  # the control loop's call, as in forward_kinematics (a mode of None is a TypeError)
        if q.dtype is _F64 and q.ndim == 1 and backend == "auto":  # type: ignore[union-attr]
            t = model.tree
            if out is None:
                T0, J0 = _empty(t.pose_shape), _empty(t.jacobian_shape)
            elif type(out) is tuple and len(out) == 2 and _behaved(*out):
                T0, J0 = out
            else:
                T0 = None
            if T0 is not None and not _fk_jac_direct(q, t.idx, t.Cs, mode, T0, J0):
                return T0, J0
    except (AttributeError, TypeError):
        pass
    if mode is None:
        raise UnknownNameError(f"unknown Jacobian frame {frame!r}, {one_of(_MODES)}")
    if ((backend == "auto" and _HAVE_NUMBA) or backend == "numba") and type(q) is _NDARRAY and q.ndim == 1:
        # The single configuration of control loops, as in forward_kinematics.
        t = model.tree
        one = _one or _single()
        T1: Any
        J1: Any
        if out is None and q.dtype is _F64:
            # the kernel's exact types, as in forward_kinematics: its entry point
            T1, J1 = np.empty(t.pose_shape), np.empty(t.jacobian_shape)
            status = one.fk_jac_one_direct(q, t.idx, t.Cs, mode, T1, J1)
        else:
            # anything but a pair of arrays fails the kernel's types, and is explained below
            T1, J1 = out if type(out) is tuple and len(out) == 2 else (None, None)
            try:
                status = one.fk_jac_one(q, t.idx, t.Cs, mode, T1, J1)
            except TypeError:
                status = -1
        if not status:
            return T1, J1
        if status == _NON_FINITE:
            raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")
    numba = _use_numba(backend)
    q2, lead = _flat(model, q)
    m, n = model.tree.n_ee, model.dof
    if out is not None and not (isinstance(out, tuple) and len(out) == 2):
        got = f"a tuple of {len(out)}" if isinstance(out, tuple) else type(out).__name__
        raise ConfigurationError(f"out must be a tuple (T, J) of two arrays, got {got}")
    T = _output(None if out is None else out[0], (*lead, m, 4, 4), "out[0] (poses)")
    J = _output(None if out is None else out[1], (*lead, m, 6, n), "out[1] (Jacobians)")
    if numba:
        _run(model, q2, mode, T.reshape(q2.shape[0], m, 16), J.reshape(q2.shape[0], m, 6, n))
    else:
        from modman.kinematics import reference

        Tr, Jr = reference.jacobians(model, q2, frame)
        T[...] = Tr.reshape(T.shape)
        J[...] = Jr.reshape(J.shape)
    return T, J


def jacobian(model: Model, q: ArrayLike, *, frame: Frame = "space", backend: Backend = "auto") -> Array:
    """Jacobians ``(..., n_ee, 6, n)`` in the ``space`` (world) or ``body`` (end-effector) frame."""
    return fk_and_jacobian(model, q, frame=frame, backend=backend)[1]


def link_poses(model: Model, q: ArrayLike, *, backend: Backend = "auto") -> Array:
    """World pose of every link element: ``q (..., n) -> (..., n_links, 4, 4)``."""
    q2, lead = _flat(model, q)
    if _use_numba(backend):
        if not np.isfinite(q2).all():
            raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")
        t = model.tree
        T = np.empty((q2.shape[0], len(model.links), 4, 4))
        T16 = T.reshape(q2.shape[0], len(model.links), 16)
        _compiled().links_kernel(q2, t.idx, t.Cs, t.link_parent, t.C_link.reshape(-1, 16), T16)
    else:
        from modman.kinematics import reference

        T = reference.link_poses(model, q2)
    return _shape(T, lead)
