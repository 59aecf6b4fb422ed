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
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.kinematics import fk_and_jacobian
from modman.model import Model
from modman.typing import Array
from modman.validate import shown

__all__ = ["AXES", "Axes", "condition_number", "manipulability", "sample_metrics", "singular_values"]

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
    if not isinstance(axes, str) or axes not in AXES:  # an unhashable value cannot be looked up
        raise UnknownNameError(f"unknown Jacobian axes {axes!r}, {one_of(AXES)}")
    return AXES[axes]


def _jacobians(J: ArrayLike) -> Array:
    """``J`` as float64 Jacobians ``(..., 6, n)``, checked where users hand them in."""
    try:
        arr = np.asarray(J, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigurationError(f"Jacobians must be numeric, got {shown(J, 80)}") from None
    if arr.ndim < 2 or arr.shape[-2] != 6:
        raise ConfigurationError(f"Jacobians must have shape (..., 6, n), got shape {arr.shape}")
    # the eigensolver fails to converge on NaN and returns noise for inf
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError("Jacobians must be finite numbers (no NaN or inf)")
    return arr


def singular_values(J: ArrayLike, axes: Axes = "all") -> Array:
    """The ``min(rows, n)`` singular values of Jacobians ``(..., 6, n)``, descending, ``(..., d)``.

    Raises:
        ConfigurationError: ``J`` is not numeric, not finite or not shaped ``(..., 6, n)``.
        UnknownNameError: Unknown ``axes``.
    """
    r0, r1 = _rows(axes)
    Jr = _jacobians(J)[..., r0:r1, :]
    rows, n = Jr.shape[-2], Jr.shape[-1]
    Jt = np.swapaxes(Jr, -1, -2)
    G = Jr @ Jt if rows <= n else Jt @ Jr
    ev = np.linalg.eigvalsh(G)[..., ::-1]  # the smaller Gram matrix: eigenvalues s^2
    if ev.shape[-1]:
        # below RANK_TOL of the largest an eigenvalue is rounding noise: that direction is lost
        ev = np.where(ev > RANK_TOL * ev[..., :1], ev, 0.0)
    return np.sqrt(ev)


def manipulability(J: ArrayLike, axes: Axes = "all") -> Array:
    """Yoshikawa's manipulability ``prod(s)`` of Jacobians ``(..., 6, n) -> (...)``; 0 without joints.

    Raises:
        ConfigurationError: ``J`` is not numeric, not finite or not shaped ``(..., 6, n)``.
        UnknownNameError: Unknown ``axes``.
    """
    s = singular_values(J, axes)
    if s.shape[-1] == 0:
        return np.zeros(s.shape[:-1])
    return np.prod(s, axis=-1)  # type: ignore[no-any-return]


def condition_number(J: ArrayLike, axes: Axes = "all") -> Array:
    """``max(s) / min(s)`` of Jacobians ``(..., 6, n) -> (...)``; ``inf`` at a singularity.

    Raises:
        ConfigurationError: ``J`` is not numeric, not finite or not shaped ``(..., 6, n)``.
        UnknownNameError: Unknown ``axes``.
    """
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

    Raises:
        ConfigurationError: ``q`` not finite ``(N, n)`` joint values, or an end-effector index
            out of range.
        UnknownNameError: Unknown ``axes`` or ``backend``.
    """
    r0, r1 = _rows(axes)
    if not isinstance(backend, str) or backend not in ("auto", "numba", "numpy"):
        raise UnknownNameError(f"unknown backend {backend!r}, {one_of(('auto', 'numba', 'numpy'))}")
    # the compiled kernels index without bounds checks: a bad q or ee would read out of bounds
    q = model.check_q(q)
    if q.ndim != 2:
        raise ConfigurationError(f"configurations must have shape (N, {model.dof}), got shape {q.shape}")
    n_ee = len(model.end_effectors)
    if isinstance(ee, bool) or not isinstance(ee, int | np.integer) or not 0 <= ee < n_ee:
        raise ConfigurationError(f"end-effector index must be an integer in [0, {n_ee}), got {ee!r}")
    ee = int(ee)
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
    if len(q) >= _PARALLEL_MIN and kinematics.parallel_allowed():
        with kinematics.PARALLEL_LOCK:
            _kernels.sample_metrics_parallel(q, t.idx, t.Cs, ee, r0, r1, n_ee, out, 4 * (os.cpu_count() or 1))
    else:
        _kernels.sample_metrics(q, t.idx, t.Cs, ee, r0, r1, n_ee, out)
    return out
