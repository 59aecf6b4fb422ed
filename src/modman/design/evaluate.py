"""Evaluating one candidate assembly against a task: the filters, cheapest first, and the metrics.

:func:`evaluate` is the readable reference, one candidate at a time: the skeleton's bounds of
:mod:`modman.design.bounds`, the assembly's :class:`~modman.model.Model`, :func:`modman.ik.solve`,
:func:`modman.statics.check_loads` and the numpy keep-out of :mod:`modman.design.keepout`. The
search runs the same filters compiled and batched (:mod:`modman.design.pipeline`); the tests
check that both agree.

Filters, in order (the first that fails ends the evaluation and names itself):

1. ``reach``: the reach bound (:mod:`modman.design.bounds`), no model needed.
2. ``wrist_torque``: the exact last-joint torque at every full-pose goal, no IK needed.
3. ``ik``: batched IK of every goal (:func:`modman.ik.solve`), each within its tolerances.
4. ``joint_limits``: every goal solution within the joint limits (the IK searches within them and
   says when its best is outside).
5. ``torque``: static joint torques under the payload (:func:`modman.statics.check_loads`) at
   every goal solution, against the rated torques (Table 2).
6. ``connector``: connector force, bending and torsion at every goal solution against the loads
   the paper's FEM analysis validated (1000 N, 160 Nm, 160 Nm).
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
from modman.design.skeleton import Gene, Skeleton, build_steps, skeleton_of
from modman.design.task import Task
from modman.inertia import DEFAULT_MODULE_MASS

__all__ = ["FILTERS", "Evaluation", "evaluate"]

FILTERS: tuple[str, ...] = ("reach", "wrist_torque", "ik", "joint_limits", "torque", "connector", "keep_out")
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
    reported feasible with NaN metrics).
    """
    timer = _Timer()
    cat = task.catalog
    base: dict[str, Any] = {
        "genes": candidate.genes,
        "multiplicity": candidate.multiplicity,
        "mass": sum(
            DEFAULT_MODULE_MASS if cat[m].mass is None else cat[m].mass for m, _, _ in candidate.genes
        ),
        "dof": sum(len(cat[m].branch(s).joints) for m, s, _ in candidate.genes),
        "modules": len(candidate.genes),
    }

    def skeleton() -> Skeleton:
        sk = skeleton_of(build_steps(candidate.genes, cat, task.T_world_base, digest=False), cat)
        timer.lap("skeleton")
        return sk

    def reject(name: str, reason: str, **metrics: Any) -> Evaluation:
        timer.lap(name)
        return Evaluation(
            feasible=False, failed=name, reason=reason, seconds=timer.seconds, **base, **metrics
        )

    sk = skeleton()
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
    q, reached, within, why = checks.solve_goals(model, task)
    timer.lap("ik")
    if not reached.all():
        return reject("ik", why)
    if not within.all():
        g = int(np.flatnonzero(~within)[0])
        return reject("joint_limits", f"goal {task.goals[g].name!r}: the solution leaves the joint limits")
    manip = checks.manipulability(model, q, task)
    timer.lap("manipulability")
    tau_margin, tau_why, conn_margin, conn_why = checks.load_margins(model, q, task)
    metrics = {"min_manipulability": manip, "torque_margin": tau_margin, "connector_margin": conn_margin}
    timer.lap("loads")
    if tau_margin < 0.0:
        return reject("torque", tau_why, **metrics)
    if conn_margin < 0.0:
        return reject("connector", conn_why, **metrics)
    clearance, where = keep_out_clearance(sk, q, task.keep_out) if task.keep_out else (math.inf, "")
    if clearance < 0.0:
        return reject("keep_out", f"{where} is {-clearance * 1000:.1f} mm inside", **metrics)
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
