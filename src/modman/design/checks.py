"""The model-based checks of an evaluation: IK of every goal, static loads, manipulability.

They call the IK (:mod:`modman.ik`) and statics (:mod:`modman.statics`) modules; this module only
adapts their batched interfaces to a task.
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

__all__ = ["connector_margin", "manipulability", "model_of", "solve_goals", "torque_margin"]

Array = NDArray[np.float64]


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


def solve_goals(model: Model, task: Task) -> tuple[Array, NDArray[np.bool_], str]:
    """Batched IK of every goal.

    Returns:
        ``q (n_goals, n)``, ``ok (n_goals,)`` (each goal within its own tolerances), and a line
        naming the first goal missed.
    """
    ik = _ik()
    targets = task.targets()
    G = len(task.goals)
    q = np.zeros((G, model.dof))
    pos_err = np.full(G, math.inf)
    ori_err = np.full(G, math.inf)
    groups: dict[bool, list[int]] = {}
    for i, g in enumerate(task.goals):
        groups.setdefault(g.position_only, []).append(i)
    for position_only, idx in groups.items():
        goals = [task.goals[i] for i in idx]
        res = ik.solve(
            model,
            targets[idx],
            tol_position=min(g.tol_position for g in goals),
            tol_orientation=min(g.tol_orientation for g in goals),
            max_iterations=task.ik.max_iterations,
            restarts=task.ik.restarts,
            seed=task.search.seed,
            mask=_position_mask() if position_only else None,
        )
        q[idx] = res.q
        pos_err[idx] = res.position_error
        ori_err[idx] = 0.0 if position_only else res.orientation_error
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
    return q, ok, why


def _position_mask() -> Array:
    """Task mask of a position-only goal: the three translational components."""
    return np.array([False, False, False, True, True, True])


def manipulability(model: Model, q: Array, task: Task) -> float:
    """Worst Yoshikawa manipulability over the goals, of the rows each goal constrains."""
    _, J = fk_and_jacobian(model, q, frame="body")  # (G, 1, 6, n)
    worst = math.inf
    for i, g in enumerate(task.goals):
        rows = J[i, 0, 3:] if g.position_only else J[i, 0]
        JJ = rows @ rows.T
        worst = min(worst, math.sqrt(max(float(np.linalg.det(JJ)), 0.0)))
    return worst


def torque_margin(model: Model, q: Array, task: Task) -> tuple[float, str]:
    """Worst ``(rated - |tau|) / rated`` over goals and joints, and where it is."""
    if model.dof == 0:
        return math.inf, ""
    tau = np.asarray(_statics().gravity_torques(model, q, payload_kg=task.payload_kg))  # (G, n)
    rated = np.array([j.limits.effort if j.limits.effort is not None else math.inf for j in model.joints])
    margin = (rated - np.abs(tau)) / rated
    g, j = np.unravel_index(int(np.argmin(margin)), margin.shape)
    worst = float(margin[g, j])
    why = (
        f"joint {model.joints[j].name} needs {abs(tau[g, j]):.1f} Nm at goal {task.goals[g].name!r}, "
        f"rated {rated[j]:g} Nm"
    )
    return worst, why


def connector_margin(model: Model, q: Array, task: Task) -> tuple[float, str]:
    """Worst connector load margin over goals and connections, and where it is."""
    statics = _statics()
    loads = statics.connector_loads(model, q, payload_kg=task.payload_kg)
    margin = np.asarray(loads.margin)
    idx = np.unravel_index(int(np.argmin(margin)), margin.shape)
    return float(margin[idx]), f"connector {idx[-1]} at goal {task.goals[int(idx[0])].name!r} is overloaded"
