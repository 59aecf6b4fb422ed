"""The model-based checks of an evaluation: IK of every goal, static loads, manipulability.

They call the IK (:mod:`modman.ik`) and statics (:mod:`modman.statics`) modules; this module only
adapts their batched interfaces to a task. This is the readable reference of the reference
evaluation (:func:`modman.design.evaluate.evaluate`); the search itself runs the compiled
equivalents of :mod:`modman.design.chain` and :mod:`modman.design.posed`, which need no model.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.design.errors import DesignError
from modman.design.skeleton import Gene
from modman.design.task import Task
from modman.kinematics import fk_and_jacobian
from modman.model import Model, build_model

__all__ = ["RANK_TOL", "ROWS", "load_margins", "manipulability", "model_of", "solve_goals", "yoshikawa"]

Array = NDArray[np.float64]
RANK_TOL = 1e-12
"""Squared singular values below this share of the largest count as zero (``s_min / s_max <
1e-6``, as :data:`modman.workspace.metrics.RANK_TOL`)."""
ROWS: dict[str, tuple[int, ...]] = {
    "pose": (0, 1, 2, 3, 4, 5),
    "position": (3, 4, 5),
    "axis": (0, 1, 3, 4, 5),
}
"""Body-Jacobian rows (``w`` then ``v``, tool frame) each kind of goal constrains."""


def model_of(genes: tuple[Gene, ...], task: Task) -> Model:
    """The kinematic model of a serial assembly on the task's base pose."""
    codes = "-".join(f"{m}{s}{d}" for m, s, d in genes)
    return build_model(codes, catalog=task.catalog, T_world_base=task.T_world_base)


def _ik() -> Any:
    try:
        from modman import ik
    except ImportError as exc:  # pragma: no cover - until the IK module is installed
        raise DesignError(f"the assembly search needs modman.ik, which cannot be imported: {exc}") from None
    return ik


def _statics() -> Any:
    try:
        from modman import statics
    except ImportError as exc:  # pragma: no cover - until the statics module is installed
        raise DesignError(
            f"the assembly search needs modman.statics, which cannot be imported: {exc}"
        ) from None
    return statics


def solve_goals(model: Model, task: Task) -> tuple[Array, NDArray[np.bool_], NDArray[np.bool_], str]:
    """Batched IK of every goal, one solve per kind of goal (pose, position, axis).

    Returns:
        ``q (n_goals, n)``, ``reached (n_goals,)`` (each goal within its own tolerances),
        ``within (n_goals,)`` (the solution within the joint limits), and a line naming the
        first goal missed.
    """
    ik = _ik()
    targets = task.targets()
    G = len(task.goals)
    q = np.zeros((G, model.dof))
    pos_err = np.full(G, math.inf)
    ori_err = np.full(G, math.inf)
    within = np.zeros(G, dtype=bool)
    groups: dict[str, list[int]] = {}
    for i, g in enumerate(task.goals):
        groups.setdefault(g.kind, []).append(i)
    for kind, idx in groups.items():
        goals = [task.goals[i] for i in idx]
        res = ik.solve(
            model,
            targets[idx],
            tol_position=min(g.tol_position for g in goals),
            tol_orientation=min(g.tol_orientation for g in goals),
            max_iterations=task.ik.max_iterations,
            restarts=task.ik.restarts,
            seed=task.search.seed,
            start="random",  # as the search's kernels (modman.design.chain): no seed table
            mask=kind,
        )
        q[idx] = res.q
        pos_err[idx] = res.position_error
        ori_err[idx] = res.orientation_error
        within[idx] = model.within_limits(res.q, tol=1e-9)
    ok = np.array(
        [
            pos_err[i] <= g.tol_position and (g.position_only or ori_err[i] <= g.tol_orientation)
            for i, g in enumerate(task.goals)
        ]
    )
    why = ""
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        g = task.goals[i]
        why = f"IK misses goal {g.name!r}: position error {pos_err[i]:.2e} m"
        if not g.position_only:
            why += f", orientation error {ori_err[i]:.2e} rad"
    return q, ok, within, why


def yoshikawa(A: Array) -> float:
    """``prod(s)`` over the singular values of ``A (r, n)`` (``sqrt(det(A A^T))``): 0 when
    ``r > n`` (fewer joints than constrained rows), and singular values whose square is below
    :data:`RANK_TOL` of the largest count as zero (a singular configuration reads exactly 0)."""
    r, n = A.shape
    if r == 0 or r > n:
        return 0.0
    s = np.linalg.svd(A, compute_uv=False)
    top = float(s.max())
    return float(np.prod(np.where(s * s > RANK_TOL * top * top, s, 0.0)))


def manipulability(model: Model, q: Array, task: Task) -> float:
    """Worst Yoshikawa manipulability over the goals, of the rows each goal constrains.

    Rows of the body Jacobian (tool frame): all six for a pose, the three translational rows for
    a position, and all but the roll about the tool z axis for an axis goal (see :func:`yoshikawa`).
    """
    _, J = fk_and_jacobian(model, q, frame="body")  # (G, 1, 6, n)
    worst = math.inf
    for i, g in enumerate(task.goals):
        worst = min(worst, yoshikawa(J[i, 0, list(ROWS[g.kind])]))
    return worst


def load_margins(model: Model, q: Array, task: Task) -> tuple[float, str, float, str]:
    """Static loads at the goal configurations against the ratings.

    Returns:
        The worst joint torque margin ``min (rated - |tau|) / rated`` (Table 2 rated torques) and
        where it is, then the worst connector margin ``1 - load / validated load`` over force,
        bending and torsion (the paper's FEM loads: 1000 N, 160 Nm, 160 Nm) and where.
    """
    statics = _statics()
    check = statics.check_loads(model, q, payload_kg=task.payload_kg)
    if model.dof:
        ratio = np.asarray(check.torque_ratio)
        g, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        tau_margin = 1.0 - float(ratio[g, j])
        tau_why = (
            f"joint {model.joints[j].name} needs {abs(check.tau[g, j]):.1f} Nm at goal "
            f"{task.goals[g].name!r}, rated {check.rated_torque[j]:g} Nm"
        )
    else:
        tau_margin, tau_why = math.inf, ""
    ratios = check.connector_ratios()
    names = list(ratios)
    stacked = np.stack([np.asarray(ratios[k]) for k in names])  # (3, G, C)
    if stacked.size == 0:
        return tau_margin, tau_why, math.inf, ""
    k, g, c = np.unravel_index(int(np.argmax(stacked)), stacked.shape)
    conn_margin = 1.0 - float(stacked[k, g, c])
    parent, child = check.loads.connections[c]
    conn_why = (
        f"connection {parent}->{child} carries {100 * stacked[k, g, c]:.0f}% of the validated "
        f"{names[k]} at goal {task.goals[g].name!r}"
    )
    return tau_margin, tau_why, conn_margin, conn_why
