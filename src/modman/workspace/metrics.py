"""Dexterity of configurations: Yoshikawa manipulability and the Jacobian condition number.

Both come from the singular values ``s`` of the end effector's body Jacobian rows (all six, the
translational ``v`` rows or the rotational ``w`` rows): ``manipulability = prod(s) =
sqrt(det(J J^T))`` (Yoshikawa) and ``condition = max(s) / min(s)``, over the ``min(rows, n)``
singular values (those below ``1e-6 max(s)`` count as zero), so that an arm with fewer joints
than rows still gets a non-zero measure of how well it moves in the directions it can. Rows of
the body Jacobian are those of the end-effector frame; both measures are the same in any frame at
the end effector (they are invariant under rotations of the rows).

:func:`sample_metrics` evaluates a batch of configurations in one pass (compiled kernels of
:mod:`modman.workspace.compiled`, or this module's numpy reference).
"""

from __future__ import annotations

import importlib.util
import os
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import UnknownNameError, one_of
from modman.kinematics import fk_and_jacobian
from modman.model import Model

__all__ = ["AXES", "Axes", "condition_number", "manipulability", "sample_metrics", "singular_values"]

Array = NDArray[np.float64]
Axes = Literal["all", "translation", "rotation"]
AXES: dict[str, tuple[int, int]] = {"all": (0, 6), "translation": (3, 6), "rotation": (0, 3)}
"""Body-Jacobian rows ``r0 .. r1-1`` of each choice of axes (rows are ``(w, v)``)."""
RANK_TOL = 1e-12
"""Squared singular values below this share of the largest count as zero (``s_min / s_max <
1e-6``): the Gram matrix's rounding noise is ~1e-16 of it, so a lost direction reads exactly 0."""
_HAVE_NUMBA = importlib.util.find_spec("numba") is not None
_PARALLEL_MIN = 4096
_kernels: Any = None


def _rows(axes: str) -> tuple[int, int]:
    if axes not in AXES:
        raise UnknownNameError(f"unknown Jacobian axes {axes!r}, {one_of(AXES)}")
    return AXES[axes]


def singular_values(J: ArrayLike, axes: Axes = "all") -> Array:
    """The ``min(rows, n)`` singular values of Jacobians ``(..., 6, n)``, descending, ``(..., d)``."""
    r0, r1 = _rows(axes)
    Jr = np.asarray(J, dtype=np.float64)[..., r0:r1, :]
    rows, n = Jr.shape[-2], Jr.shape[-1]
    Jt = np.swapaxes(Jr, -1, -2)
    G = Jr @ Jt if rows <= n else Jt @ Jr
    ev = np.linalg.eigvalsh(G)[..., ::-1]  # the smaller Gram matrix: eigenvalues s^2
    if ev.shape[-1]:
        # below RANK_TOL of the largest an eigenvalue is rounding noise: that direction is lost
        ev = np.where(ev > RANK_TOL * ev[..., :1], ev, 0.0)
    return np.sqrt(ev)


def manipulability(J: ArrayLike, axes: Axes = "all") -> Array:
    """Yoshikawa's manipulability ``prod(s)`` of Jacobians ``(..., 6, n) -> (...)``; 0 without joints."""
    s = singular_values(J, axes)
    if s.shape[-1] == 0:
        return np.zeros(s.shape[:-1])
    return np.prod(s, axis=-1)  # type: ignore[no-any-return]


def condition_number(J: ArrayLike, axes: Axes = "all") -> Array:
    """``max(s) / min(s)`` of Jacobians ``(..., 6, n) -> (...)``; ``inf`` at a singularity."""
    s = singular_values(J, axes)
    if s.shape[-1] == 0:
        return np.full(s.shape[:-1], np.inf)
    hi, lo = s[..., 0], s[..., -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lo > 0.0, hi / np.where(lo > 0.0, lo, 1.0), np.inf)  # type: ignore[no-any-return]


def sample_metrics(
    model: Model, q: Array, *, ee: int = 0, axes: Axes = "all", backend: str = "auto"
) -> Array:
    """Position, approach axis (tool z), manipulability and condition number per configuration.

    Args:
        model: The robot.
        q: ``(N, n)`` configurations.
        ee: End-effector index.
        axes: Jacobian rows the dexterity measures use.
        backend: ``auto``, ``numba`` or ``numpy``.

    Returns:
        ``(N, 8)``: columns ``px, py, pz`` (world, m), ``ax, ay, az`` (unit), manipulability,
        condition number.
    """
    r0, r1 = _rows(axes)
    if backend not in ("auto", "numba", "numpy"):
        raise UnknownNameError(f"unknown backend {backend!r}, {one_of(('auto', 'numba', 'numpy'))}")
    if (backend == "auto" and _HAVE_NUMBA) or backend == "numba":
        return _compiled_metrics(model, q, ee, r0, r1)
    T, J = fk_and_jacobian(model, q, frame="body", backend="numpy")
    out = np.empty((len(q), 8))
    out[:, 0:3] = T[:, ee, :3, 3]
    out[:, 3:6] = T[:, ee, :3, 2]
    out[:, 6] = manipulability(J[:, ee], axes)
    out[:, 7] = condition_number(J[:, ee], axes)
    return out


def _compiled_metrics(model: Model, q: Array, ee: int, r0: int, r1: int) -> Array:
    global _kernels
    if _kernels is None:
        from modman.workspace import compiled

        _kernels = compiled
    import modman.kinematics as kinematics

    q = np.ascontiguousarray(q, dtype=np.float64)
    out = np.empty((len(q), 8))
    t = model.tree
    n_ee = len(model.end_effectors)
    # the core's guard: numba's threading layers abort on concurrent launches and after fork
    if len(q) >= _PARALLEL_MIN and kinematics._parallel_allowed:
        with kinematics._PARALLEL_LOCK:
            _kernels.sample_metrics_parallel(q, t.idx, t.Cs, ee, r0, r1, n_ee, out, 4 * (os.cpu_count() or 1))
    else:
        _kernels.sample_metrics(q, t.idx, t.Cs, ee, r0, r1, n_ee, out)
    return out
