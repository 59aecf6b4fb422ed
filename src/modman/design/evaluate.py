"""Evaluating one candidate assembly against a task: the filters, cheapest first, and the metrics.

Filters, in order (the first that fails ends the evaluation and names itself):

1. ``reach``: the reach bound (:mod:`modman.design.bounds`), no model needed.
2. ``wrist_torque``: the exact last-joint torque at every full-pose goal, no IK needed.
3. ``ik``: batched IK of every goal (:func:`modman.ik.solve`), each within its tolerances.
4. ``torque``: static joint torques under the payload (:func:`modman.statics.gravity_torques`)
   at every goal solution, against the rated torques (Table 2).
5. ``connector``: connector force and moment (:func:`modman.statics.connector_loads`) against the
   connector ratings.
6. ``joint_limits``: every goal solution within the joint limits.
7. ``keep_out``: no capsule (base module excepted) inside a keep-out box at any goal solution.

Metrics of a feasible assembly: mass, DOF, module count, the worst (smallest) manipulability over
the goals (Yoshikawa's ``sqrt(det(J J^T))`` of the rows the goals constrain: all six for poses,
the three translational rows of the tool point for positions), and the worst torque margin
``min (rated - |tau|) / rated`` over goals and joints.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.design.bounds import reach_ok, wrist_torque_ok
from modman.design.enumerate import Candidate, codes_of
from modman.design.keepout import keep_out_clearance
from modman.design.skeleton import Gene, build_steps, skeleton_of
from modman.design.task import Task

__all__ = ["FILTERS", "Evaluation", "evaluate"]

FILTERS: tuple[str, ...] = ("reach", "wrist_torque", "ik", "torque", "connector", "joint_limits", "keep_out")
CHEAP_FILTERS: tuple[str, ...] = ("reach", "wrist_torque")

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Evaluation:
    """The outcome of one candidate.

    Attributes:
        genes: The assembly, ``(ID, branch, offset)`` per module.
        multiplicity: Raw assemblies it stands for.
        feasible: True when every filter passed.
        failed: The filter that rejected it (``None`` if feasible).
        reason: One line on why it was rejected.
        mass: kg. dof: joints. modules: module count.
        min_manipulability: Worst manipulability over the goals (NaN unless it passed IK).
        torque_margin: Worst ``(rated - |tau|) / rated`` (NaN unless it passed IK).
        connector_margin: Worst connector load margin (NaN unless computed).
        q: ``(n_goals, n)`` goal configurations (empty unless feasible).
        seconds: Time spent per filter.
    """

    genes: tuple[Gene, ...]
    multiplicity: int
    feasible: bool
    failed: str | None
    reason: str
    mass: float
    dof: int
    modules: int
    min_manipulability: float = math.nan
    torque_margin: float = math.nan
    connector_margin: float = math.nan
    q: tuple[tuple[float, ...], ...] = ()
    seconds: dict[str, float] = field(default_factory=dict, compare=False)

    @property
    def codes(self) -> str:
        """Connection codes."""
        return codes_of(self.genes)

    def summary(self) -> dict[str, Any]:
        """The JSON row ``{code, mass, dof, modules, min_manipulability, torque_margin, ...}``."""
        return {
            "code": self.codes,
            "mass": round(self.mass, 6),
            "dof": self.dof,
            "modules": self.modules,
            "min_manipulability": _finite(self.min_manipulability),
            "torque_margin": _finite(self.torque_margin),
            "connector_margin": _finite(self.connector_margin),
            "multiplicity": self.multiplicity,
        }


def _finite(x: float) -> float | None:
    return None if not math.isfinite(x) else round(float(x), 9)


class _Timer:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + now - self._t
        self._t = now


def evaluate(candidate: Candidate, task: Task, *, cheap_only: bool = False) -> Evaluation:
    """Run the filters on one candidate and compute its metrics (see the module docstring).

    With ``cheap_only`` only the model-free filters run (a candidate that passes them is
    reported feasible with NaN metrics): the benchmark of the cheap filters uses it.
    """
    timer = _Timer()
    sk = skeleton_of(build_steps(candidate.genes, task.catalog, task.T_world_base), task.catalog)
    base: dict[str, Any] = {
        "genes": candidate.genes,
        "multiplicity": candidate.multiplicity,
        "mass": sk.mass,
        "dof": sk.dof,
        "modules": len(candidate.genes),
    }
    timer.lap("skeleton")

    def reject(name: str, reason: str, **metrics: Any) -> Evaluation:
        timer.lap(name)
        return Evaluation(
            feasible=False, failed=name, reason=reason, seconds=timer.seconds, **base, **metrics
        )

    ok, why = reach_ok(sk, task)
    if not ok:
        return reject("reach", why)
    timer.lap("reach")
    ok, why = wrist_torque_ok(sk, task)
    if not ok:
        return reject("wrist_torque", why)
    timer.lap("wrist_torque")
    if cheap_only:
        return Evaluation(feasible=True, failed=None, reason="", seconds=timer.seconds, **base)

    from modman.design import checks

    model = checks.model_of(candidate.genes, task)
    timer.lap("model")
    q, ok_goal, why = checks.solve_goals(model, task)
    if not ok_goal.all():
        return reject("ik", why)
    timer.lap("ik")
    manip = checks.manipulability(model, q, task)
    tau_margin, why = checks.torque_margin(model, q, task)
    if tau_margin < 0.0:
        return reject("torque", why, min_manipulability=manip, torque_margin=tau_margin)
    timer.lap("torque")
    conn_margin, why = checks.connector_margin(model, q, task)
    if conn_margin < 0.0:
        return reject(
            "connector", why, min_manipulability=manip, torque_margin=tau_margin, connector_margin=conn_margin
        )
    timer.lap("connector")
    inside = model.within_limits(q, tol=1e-9)
    if not inside.all():
        g = int(np.flatnonzero(~inside)[0])
        return reject("joint_limits", f"goal {task.goals[g].name!r}: solution outside the joint limits")
    timer.lap("joint_limits")
    clearance, where = keep_out_clearance(sk, q, task.keep_out)
    if clearance < 0.0:
        return reject("keep_out", f"{where} is {-clearance * 1000:.1f} mm inside")
    timer.lap("keep_out")
    return Evaluation(
        feasible=True,
        failed=None,
        reason="",
        min_manipulability=manip,
        torque_margin=tau_margin,
        connector_margin=conn_margin,
        q=tuple(tuple(float(x) for x in row) for row in q),
        seconds=timer.seconds,
        **base,
    )
