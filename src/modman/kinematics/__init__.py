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
"""

from __future__ import annotations

import importlib.util
import math
import os
import threading
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.model import Model

__all__ = ["Backend", "Frame", "fk_and_jacobian", "forward_kinematics", "jacobian", "link_poses"]

Array = NDArray[np.float64]
Backend = Literal["auto", "numba", "numpy"]
Frame = Literal["space", "body"]
_MODES = {"space": 1, "body": 2}
_PARALLEL_MIN = 4096  # below this, starting the threads costs more than they save
_HAVE_NUMBA = importlib.util.find_spec("numba") is not None
_NO_J = np.empty((1, 1, 1, 1))
_F64 = np.dtype(np.float64)
# numba's fallback "workqueue" threading layer aborts the process when two Python threads launch
# parallel kernels at once (a viewer thread and a simulation thread, say): serialise them.
_PARALLEL_LOCK = threading.Lock()
_parallel_allowed = True


def _no_parallel_after_fork() -> None:
    # GNU OpenMP (numba's "omp" layer) is not fork safe: a forked child that launches a parallel
    # kernel after its parent did can hang. Forked children are usually pool workers anyway, where
    # threads would only oversubscribe the cores, so they use the serial kernel.
    global _parallel_allowed
    _parallel_allowed = False


os.register_at_fork(after_in_child=_no_parallel_after_fork)
_kernels: Any = None  # modman.kinematics.compiled, imported on first use (numba is slow to import)


def _compiled() -> Any:
    global _kernels
    if _kernels is None:
        from modman.kinematics import compiled

        _kernels = compiled
    return _kernels


def _use_numba(backend: str) -> bool:
    if backend == "auto":
        return _HAVE_NUMBA
    if backend in ("numba", "numpy"):
        return backend == "numba"
    raise UnknownNameError(f"unknown backend {backend!r}, {one_of(('auto', 'numba', 'numpy'))}")


def _flat(model: Model, q: ArrayLike, kernel_checks: bool = False) -> tuple[Array, tuple[int, ...]]:
    """``q (..., n)`` as a C-contiguous ``(B, n)`` float array and the leading shape.

    With ``kernel_checks`` a single float64 configuration skips the finiteness check, which the
    serial kernels do themselves.
    """
    if (
        kernel_checks
        and type(q) is np.ndarray
        and q.dtype is _F64
        and q.ndim == 1
        and q.shape[0] == model.dof
    ):
        return q[None], ()
    arr = model.check_q(q)
    lead = arr.shape[:-1]
    return np.ascontiguousarray(arr.reshape(math.prod(lead), model.dof)), lead


def _run(model: Model, q2: Array, mode: int) -> tuple[Array, Array]:
    kernels = _kernels or _compiled()
    B, n = q2.shape
    m = len(model.end_effectors)
    T = np.empty((B, m, 4, 4))
    J = np.empty((B, m, 6, n)) if mode else _NO_J
    t = model.tree
    T16 = T.reshape(B, m, 16)
    if B >= _PARALLEL_MIN and _parallel_allowed:
        # check_q has already rejected non-finite values on this (general) path
        with _PARALLEL_LOCK:
            kernels.fk_jac_parallel(q2, t.idx, t.Cs, mode, T16, J, 4 * (os.cpu_count() or 1))
    elif kernels.fk_jac(q2, t.idx, t.Cs, mode, T16, J):
        raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")
    return T, J


def _shape(a: Array, lead: tuple[int, ...]) -> Array:
    return a[0] if lead == () else a.reshape(*lead, *a.shape[1:])


def forward_kinematics(model: Model, q: ArrayLike, *, backend: Backend = "auto") -> Array:
    """End-effector poses ``T_world_ee``: ``q (..., n) -> (..., n_ee, 4, 4)``."""
    numba = _use_numba(backend)
    q2, lead = _flat(model, q, numba)
    if numba:
        T, _ = _run(model, q2, 0)
    else:
        from modman.kinematics import reference

        T = reference.ee_poses(model, q2)
    return _shape(T, lead)


def fk_and_jacobian(
    model: Model, q: ArrayLike, *, frame: Frame = "space", backend: Backend = "auto"
) -> tuple[Array, Array]:
    """Poses and Jacobians: ``q (..., n) -> (T (..., n_ee, 4, 4), J (..., n_ee, 6, n))``."""
    mode = _MODES.get(frame)
    if mode is None:
        raise UnknownNameError(f"unknown Jacobian frame {frame!r}, {one_of(_MODES)}")
    if (
        backend == "auto"
        and _HAVE_NUMBA
        and type(q) is np.ndarray
        and q.dtype is _F64
        and q.ndim == 1
        and q.shape[0] == model.dof
    ):
        # The single-configuration call of control loops: one kernel call, no reshapes.
        t = model.tree
        T1 = np.empty((t.n_ee, 4, 4))
        J1 = np.empty((t.n_ee, 6, q.shape[0]))
        if (_kernels or _compiled()).fk_jac_one(q, t.idx, t.Cs, mode, T1, J1):
            raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")
        return T1, J1
    numba = _use_numba(backend)
    q2, lead = _flat(model, q, numba)
    if numba:
        T, J = _run(model, q2, mode)
    else:
        from modman.kinematics import reference

        T, J = reference.jacobians(model, q2, frame)
    return _shape(T, lead), _shape(J, lead)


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
