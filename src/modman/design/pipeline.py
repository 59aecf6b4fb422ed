"""The compiled evaluation of a batch of candidates: what the search runs on every backend.

The filters and metrics of :mod:`modman.design.evaluate`, in the same order and with the same
tolerances and rejection reasons, computed without building a model:

1. the cheap filters of the whole batch in one kernel call (:mod:`modman.design.fastbounds`);
2. per candidate that passes them: its :class:`~modman.design.skeleton.Skeleton` (the cached
   per-module pieces placed by the connection transforms), the packed joint tree of it
   (:mod:`modman.design.chain`), the IK of every goal of every surviving candidate in one call per
   kind of goal (:mod:`modman.design.batchik`), then manipulability, loads and keep-out boxes at
   the goal configurations in one kernel call each (:mod:`modman.design.posed`).

The readable reference (:func:`modman.design.evaluate.evaluate`: the model, :func:`modman.ik.solve`,
:mod:`modman.statics`, numpy keep-out) gives the same feasible set and ranking (tests).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.design import posed
from modman.design.batchik import solve_batch_goals, why_missed
from modman.design.enumerate import Candidate
from modman.design.evaluate import Evaluation
from modman.design.fastbounds import CheapBounds, cheap_bounds
from modman.design.fastskeleton import Placed, place
from modman.design.skeleton import Gene, pieces_of
from modman.design.task import Task

__all__ = ["evaluate_many", "full_evaluation"]

Array = NDArray[np.float64]
_LOAD_NAMES = ("force", "bending", "torsion")


class _Timer:
    def __init__(self, seconds: dict[str, float]) -> None:
        self.seconds = seconds
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + now - self._t
        self._t = now


def evaluate_many(
    candidates: Sequence[Candidate], task: Task, *, cheap_only: bool = False
) -> list[Evaluation]:
    """Evaluate candidates in order: the cheap filters for all of them in one kernel call, then
    the full evaluation of those that pass (none with ``cheap_only``: they are reported feasible
    with NaN metrics)."""
    start = time.perf_counter()
    bounds = cheap_bounds([c.genes for c in candidates], task)
    each = (time.perf_counter() - start) / max(1, len(candidates))
    rejections = [_bounds_rejection(task, bounds, i) for i in range(len(candidates))]
    survivors = [i for i, r in enumerate(rejections) if r is None]
    placed, ik, place_each, ik_each = None, None, 0.0, 0.0
    if survivors and not cheap_only:
        start = time.perf_counter()
        placed = place([candidates[i].genes for i in survivors], task)
        mid = time.perf_counter()
        ik = solve_batch_goals(placed, task)
        place_each = (mid - start) / len(survivors)
        ik_each = (time.perf_counter() - mid) / len(survivors)
    slot = {i: k for k, i in enumerate(survivors)}
    out = []
    for i, c in enumerate(candidates):
        common: dict[str, Any] = {
            "genes": c.genes,
            "multiplicity": c.multiplicity,
            "mass": float(bounds.mass[i]),
            "dof": int(bounds.dof[i]),
            "modules": len(c.genes),
        }
        rejected = rejections[i]
        if rejected is not None:
            failed, reason = rejected
            out.append(
                Evaluation(feasible=False, failed=failed, reason=reason, seconds={"bounds": each}, **common)
            )
        elif cheap_only:
            out.append(Evaluation(feasible=True, failed=None, reason="", seconds={"bounds": each}, **common))
        else:
            assert placed is not None and ik is not None
            k = slot[i]
            n = int(placed.counts[k, 0])
            q, reached, within, err = ik[0][k, :, :n], ik[1][k], ik[2][k], ik[3][k]
            seconds = {"bounds": each, "skeleton": place_each, "ik": ik_each}
            out.append(full_evaluation(placed, k, task, common, (q, reached, within, err), seconds=seconds))
    return out


def _bounds_rejection(task: Task, bounds: CheapBounds, i: int) -> tuple[str, str] | None:
    """``(filter, reason)`` when the cheap filters reject candidate ``i`` of the batch."""
    if bounds.reach_excess[i] > 0.0:
        g = task.goals[int(bounds.reach_goal[i])]
        dist = bounds.reach_excess[i] + bounds.radius[i] + g.tol_position
        return "reach", (
            f"goal {g.name!r} is {dist:.3f} m from the first axis, reach is at most {bounds.radius[i]:.3f} m"
        )
    if bounds.wrist_goal[i] >= 0 and bounds.wrist_torque[i] > bounds.wrist_rated[i]:
        g = task.goals[int(bounds.wrist_goal[i])]
        return "wrist_torque", (
            f"last joint needs {bounds.wrist_torque[i]:.1f} Nm at goal {g.name!r}, "
            f"rated {bounds.wrist_rated[i]:g} Nm"
        )
    return None


def _goal_data(task: Task) -> tuple[Any, ...]:
    rows, count = posed.rows_of(tuple(g.kind for g in task.goals))
    lo = np.array([b.lower for b in task.keep_out]).reshape(-1, 3)
    hi = np.array([b.upper for b in task.keep_out]).reshape(-1, 3)
    return rows, count, lo, hi


def _joint_name(genes: tuple[Gene, ...], task: Task, j: int) -> str:
    """The model's name of joint ``j`` (``m{instance}_{module joint}``)."""
    pieces = pieces_of(task.catalog)
    for i, (m, s, _) in enumerate(genes):
        names = pieces[(m, s)].joint_names
        if j < len(names):
            return f"m{i}_{names[j]}"
        j -= len(names)
    raise IndexError(j)


def full_evaluation(
    placed: Placed,
    b: int,
    task: Task,
    common: dict[str, Any],
    ik: tuple[Array, NDArray[np.bool_], NDArray[np.bool_], Array],
    *,
    seconds: dict[str, float],
) -> Evaluation:
    """Every filter after the cheap ones, for assembly ``b`` of a placed batch, which passed those
    (``common``: its genes, multiplicity, mass, DOF and module count; ``ik``: its goal solutions
    ``q (n_goals, n)``, reached, within the limits and errors from
    :func:`~modman.design.batchik.solve_batch_goals`)."""
    timer = _Timer(seconds)

    def reject(name: str, reason: str, **metrics: Any) -> Evaluation:
        timer.lap(name)
        return Evaluation(
            feasible=False, failed=name, reason=reason, seconds=timer.seconds, **common, **metrics
        )

    q, reached, within, err = ik
    if not reached.all():
        return reject("ik", why_missed(task, reached, err))
    if not within.all():
        g = int(np.flatnonzero(~within)[0])
        return reject("joint_limits", f"goal {task.goals[g].name!r}: the solution leaves the joint limits")
    q = np.ascontiguousarray(q)
    sk, chain = placed.skeleton(b), placed.chain(b)  # only now: most candidates miss a goal
    timer.lap("skeleton")
    rows, count, lo, hi = _goal_data(task)
    manip = float(posed.manipulability(chain, q, rows, count).min())
    timer.lap("manipulability")
    tau, ratios = posed.loads(sk, chain, q, task.payload_kg)
    tau_margin, worst_joint = math.inf, (0, 0)
    if sk.dof:
        ratio = np.abs(tau) / sk.rated
        gj = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        worst_joint = (int(gj[0]), int(gj[1]))
        tau_margin = 1.0 - float(ratio[worst_joint])
    conn_margin = 1.0 - float(ratios.max()) if ratios.size else math.inf
    metrics: dict[str, Any] = {
        "min_manipulability": manip,
        "torque_margin": tau_margin,
        "connector_margin": conn_margin,
    }
    timer.lap("loads")
    if tau_margin < 0.0:
        g, j = worst_joint
        return reject(
            "torque",
            f"joint {_joint_name(sk.genes, task, j)} needs {abs(tau[g, j]):.1f} Nm at goal "
            f"{task.goals[g].name!r}, rated {sk.rated[j]:g} Nm",
            **metrics,
        )
    if conn_margin < 0.0:
        # the reference's order: load kind, then goal, then connection
        kgc = np.unravel_index(int(np.argmax(np.moveaxis(ratios, 2, 0))), (3, *ratios.shape[:2]))
        k, g, c = (int(x) for x in kgc)
        return reject(
            "connector",
            f"connection {c}->{c + 1} carries {100 * ratios[g, c, k]:.0f}% of the validated "
            f"{_LOAD_NAMES[k]} at goal {task.goals[g].name!r}",
            **metrics,
        )
    if task.keep_out:
        clearance, box, goal, cap = posed.keep_out(sk, chain, q, lo, hi)
        if clearance < 0.0:
            where = f"box {task.keep_out[box].name!r} at goal {goal}, capsule {cap}"
            return reject("keep_out", f"{where} is {-clearance * 1000:.1f} mm inside", **metrics)
    timer.lap("keep_out")
    return Evaluation(
        feasible=True,
        failed=None,
        reason="",
        q=tuple(tuple(float(x) for x in row) for row in q),
        seconds=timer.seconds,
        **common,
        **metrics,
    )
