"""An independent evaluation of one candidate, to check the search's compiled batch path against.

It builds the assembly's :class:`~modman.model.Model` and calls :func:`modman.ik.solve`,
:func:`modman.statics.check_loads` and :func:`modman.kinematics.fk_and_jacobian`; the cheap bounds
and the keep-out boxes are numpy on the assembly's skeleton. Nothing here calls the design's kernels.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman import ik, se3, statics
from modman.design.enumerate import Candidate
from modman.design.evaluate import RANK_TOL, ROWS, Evaluation
from modman.design.skeleton import Gene, Skeleton, build_steps, skeleton_of
from modman.design.task import KeepOutBox, Task
from modman.inertia import DEFAULT_MODULE_MASS
from modman.kinematics import fk_and_jacobian
from modman.model import Model, build_model

Array = NDArray[np.float64]
GRAVITY = np.array([0.0, 0.0, -9.81])
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


class _Timer:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + now - self._t
        self._t = now


def reference_evaluate(candidate: Candidate, task: Task, *, cheap_only: bool = False) -> Evaluation:
    """Run the filters on one candidate and compute its metrics, on its model.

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

    model = model_of(candidate.genes, task)
    timer.lap("model")
    q, reached, within, why = solve_goals(model, task)
    timer.lap("ik")
    if not reached.all():
        return reject("ik", why)
    if not within.all():
        g = int(np.flatnonzero(~within)[0])
        return reject("joint_limits", f"goal {task.goals[g].name!r}: the solution leaves the joint limits")
    manip = manipulability(model, q, task)
    timer.lap("manipulability")
    tau_margin, tau_why, conn_margin, conn_why = load_margins(model, q, task)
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


def reach_bound(sk: Skeleton) -> tuple[Array, float]:
    """Centre ``(3,)`` (a world-fixed point on the first joint axis) and radius of a ball that
    contains the tool point in every configuration."""
    if sk.dof == 0:
        return sk.M[:3, 3].copy(), 0.0
    # plain floats: a handful of 3-vectors, where numpy's per-call cost would dominate
    px, py, pz = (float(v) for v in (sk.conn_T[0][:3, 3] if len(sk.conn_T) else sk.M[:3, 3]))
    radius, first = 0.0, None
    prev = None
    for k, (wx, wy, wz, vx, vy, vz) in enumerate(sk.screws.tolist()):
        ww = wx * wx + wy * wy + wz * wz
        if ww > 1e-24:
            # the axis point closest to the origin, then the one closest to the previous point
            ax, ay, az = (wy * vz - wz * vy) / ww, (wz * vx - wx * vz) / ww, (wx * vy - wy * vx) / ww
            s = ((px - ax) * wx + (py - ay) * wy + (pz - az) * wz) / ww
            nx, ny, nz = ax + s * wx, ay + s * wy, az + s * wz
        else:
            radius += max(abs(float(sk.lower[k])), abs(float(sk.upper[k])))
            nx, ny, nz = px, py, pz
        if prev is not None:
            radius += math.dist(prev, (nx, ny, nz))
        else:
            first = (nx, ny, nz)
        prev = (nx, ny, nz)
        px, py, pz = nx, ny, nz
    assert prev is not None and first is not None
    radius += math.dist(prev, tuple(float(v) for v in sk.M[:3, 3]))
    return np.array(first), radius


def reach_ok(sk: Skeleton, task: Task) -> tuple[bool, str]:
    """False (and the goal farthest beyond it) when a goal lies beyond the reach bound."""
    centre, radius = reach_bound(sk)
    c = tuple(centre.tolist())
    excess = [math.dist(c, g.position.tolist()) - radius - g.tol_position for g in task.goals]
    i = max(range(len(excess)), key=excess.__getitem__)
    if excess[i] > 0.0:
        g = task.goals[i]
        dist = excess[i] + radius + g.tol_position
        return False, f"goal {g.name!r} is {dist:.3f} m from the first axis, reach is at most {radius:.3f} m"
    return True, ""


def wrist_torques(sk: Skeleton, task: Task) -> Array:
    """``(n_goals,)`` static torque (Nm; force, N, if prismatic) of the last joint at each full-pose
    goal, payload included; NaN for position and axis goals (the tool frame is not known there)."""
    out = np.full(len(task.goals), np.nan)
    if sk.dof == 0:
        return out
    n = sk.dof - 1
    M_inv = se3.inverse(sk.M)
    S_tool = se3.adjoint(M_inv) @ sk.screws[n]  # the last axis in tool coordinates
    carried = sk.node_seg == sk.dof
    com_tool = sk.node_com[carried] @ M_inv[:3, :3].T + M_inv[:3, 3]
    masses = np.append(sk.node_mass[carried], task.payload_kg)
    com_tool = np.concatenate([com_tool, np.zeros((1, 3))])
    for i, g in enumerate(task.goals):
        if g.kind != "pose":
            continue
        T = g.T
        S = se3.adjoint(T) @ S_tool
        w, v = S[:3], S[3:]
        c = com_tool @ T[:3, :3].T + T[:3, 3]
        forces = masses[:, None] * GRAVITY
        if w @ w > 1e-24:
            p = np.cross(w, v)  # a point on the axis (|w| = 1)
            out[i] = float(w @ np.cross(c - p, forces).sum(axis=0))
        else:
            out[i] = float(v @ forces.sum(axis=0))
    return out


def wrist_torque_ok(sk: Skeleton, task: Task) -> tuple[bool, str]:
    """False (and the goal where it is largest) when the last joint cannot hold the payload at a
    full-pose goal."""
    if sk.dof == 0:
        return True, ""
    tau = np.abs(wrist_torques(sk, task))
    rated = sk.rated[-1]
    if np.isfinite(tau).any():
        i = int(np.nanargmax(tau))
        if tau[i] > rated:
            g = task.goals[i]
            return False, f"last joint needs {tau[i]:.1f} Nm at goal {g.name!r}, rated {rated:g} Nm"
    return True, ""


def model_of(genes: tuple[Gene, ...], task: Task) -> Model:
    """The kinematic model of a serial assembly on the task's base pose."""
    codes = "-".join(f"{m}{s}{d}" for m, s, d in genes)
    return build_model(codes, catalog=task.catalog, T_world_base=task.T_world_base)


def solve_goals(model: Model, task: Task) -> tuple[Array, NDArray[np.bool_], NDArray[np.bool_], str]:
    """Batched IK of every goal, one solve per kind of goal (pose, position, axis).

    Returns:
        ``q (n_goals, n)``, ``reached (n_goals,)`` (each goal within its own tolerances),
        ``within (n_goals,)`` (the solution within the joint limits), and a line naming the
        first goal missed.
    """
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
        options = ik.SolverOptions(
            tol_position=min(g.tol_position for g in goals),
            tol_orientation=min(g.tol_orientation for g in goals),
            max_iterations=task.ik.max_iterations,
            restarts=task.ik.restarts,
            seed=task.search.seed,
            start="random",  # as the search: no seed table
        )
        res = ik.solve(model, targets[idx], mask=kind, options=options)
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


def body_poses(sk: Skeleton, q: Array) -> Array:
    """``(B, n + 1, 4, 4)``: the motion of body ``k`` (moved by joints ``1..k``) relative to
    ``q = 0``, i.e. ``exp([S_1] q_1) ... exp([S_k] q_k)``, for ``q (B, n)``."""
    q = np.atleast_2d(q)
    B, n = q.shape
    out = np.empty((B, n + 1, 4, 4))
    out[:, 0] = np.eye(4)
    for k in range(n):
        out[:, k + 1] = out[:, k] @ se3.exp(sk.screws[k], q[:, k])
    return out


def _point_box_distance(p: Array, lo: Array, hi: Array) -> Array:
    d = np.maximum(np.maximum(lo - p, 0.0), p - hi)
    out: Array = np.sqrt(np.einsum("...i,...i->...", d, d))
    return out


def segment_box_distance(a: Array, b: Array, lo: Array, hi: Array, *, iterations: int = 40) -> Array:
    """Distance ``(...)`` between segments ``a, b (..., 3)`` and boxes ``lo, hi (..., 3)``
    (broadcast), zero when they intersect. Golden-section search: exact to ``|b - a| * 0.618^iterations``."""
    shape = np.broadcast_shapes(a.shape[:-1], lo.shape[:-1])
    x0, x1 = np.zeros(shape), np.ones(shape)
    d = b - a

    def f(t: Array) -> Array:
        return _point_box_distance(a + t[..., None] * d, lo, hi)

    for _ in range(iterations):
        c = x1 - _INV_PHI * (x1 - x0)
        e = x0 + _INV_PHI * (x1 - x0)
        # convex: a minimiser stays in [x0, e] when f(c) < f(e), else in [c, x1]
        left = f(c) < f(e)
        x1 = np.where(left, e, x1)
        x0 = np.where(left, x0, c)
    best: Array = np.minimum(f((x0 + x1) / 2.0), np.minimum(f(np.zeros(shape)), f(np.ones(shape))))
    return best


def keep_out_clearance(sk: Skeleton, q: Array, boxes: tuple[KeepOutBox, ...]) -> tuple[float, str]:
    """Smallest clearance (m; negative inside) between any capsule but the base's and any box
    over the configurations ``q (B, n)``, and a description of the worst contact."""
    if not boxes or len(sk.cap_r) <= sk.base_caps:
        return math.inf, ""
    poses = body_poses(sk, q)  # (B, n+1, 4, 4)
    seg = sk.cap_seg[sk.base_caps :]
    T = poses[:, seg]  # (B, c, 4, 4)
    R, t = T[..., :3, :3], T[..., :3, 3]
    a = np.einsum("bcij,cj->bci", R, sk.cap_a[sk.base_caps :]) + t
    b = np.einsum("bcij,cj->bci", R, sk.cap_b[sk.base_caps :]) + t
    lo = np.stack([box.lower for box in boxes])[:, None, None, :]  # (m, 1, 1, 3)
    hi = np.stack([box.upper for box in boxes])[:, None, None, :]
    dist = segment_box_distance(a[None], b[None], lo, hi) - sk.cap_r[sk.base_caps :]  # (m, B, c)
    worst = np.unravel_index(int(np.argmin(dist)), dist.shape)
    value = float(dist[worst])
    return (
        value,
        f"box {boxes[worst[0]].name!r} at goal {int(worst[1])}, capsule {int(worst[2]) + sk.base_caps}",
    )


def pareto_fronts_by_peeling(points: np.ndarray) -> np.ndarray:
    """Front of each row (all minimised) by peeling the non-dominated set with pairwise tables:
    the readable reference of :func:`modman.design.ranking.pareto_fronts`."""
    N = len(points)
    front = np.full(N, -1, dtype=np.int64)
    left = np.arange(N)
    level = 0
    while len(left):
        P = points[left]
        le = np.all(P[:, None, :] <= P[None, :, :], axis=2)
        lt = np.any(P[:, None, :] < P[None, :, :], axis=2)
        dominated = np.any(le & lt, axis=0)  # column j is dominated by some row
        front[left[~dominated]] = level
        left = left[dominated]
        level += 1
    return front
