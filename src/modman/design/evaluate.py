"""Evaluating candidate assemblies against a task: the filters, cheapest first, and the metrics.

Filters, in order (the first that fails ends the evaluation and names itself):

1. ``reach``: the reach bound (:mod:`modman.design.bounds`), no model needed.
2. ``wrist_torque``: the exact last-joint torque at every full-pose goal, no IK needed.
3. ``ik``: batched IK of every goal (the damped least squares kernel of :mod:`modman.ik`, random
   starts from the task's seed), each within its tolerances.
4. ``joint_limits``: every goal solution within the joint limits (the IK searches within them and
   says when its best is outside).
5. ``torque``: static joint torques under the payload at every goal solution, against the rated
   torques (Table 2).
6. ``connector``: connector force, bending and torsion at every goal solution against the loads
   the paper's FEM analysis validated (1000 N, 160 Nm, 160 Nm).
7. ``keep_out``: no capsule (base module excepted) inside a keep-out box at any goal solution.

Metrics of a feasible assembly: mass, DOF, module count, the worst (smallest) manipulability over
the goals (Yoshikawa's ``sqrt(det(J J^T))`` of the rows the goals constrain: all six for poses,
the three translational rows of the tool point for positions), and the worst torque margin
``min (rated - |tau|) / rated`` over goals and joints.

How (:func:`evaluate_many`, what every backend runs): the cheap filters of the whole batch in one
kernel call (:func:`modman.design.bounds.cheap_bounds`); the survivors placed into a padded batch
of joint trees in one call (:func:`modman.design.skeleton.place`); the IK of every goal of every
survivor in one call per kind of goal; then manipulability, loads and keep-out boxes at the goal
configurations in one kernel call each, every body posed by the compiled moved frames
(:func:`modman.kinematics.compiled.moved_frames`) and the skeleton's points at ``q = 0``, so no
model is built:

- **Manipulability**: Yoshikawa's ``prod(s)`` of the singular values of the body Jacobian rows a
  goal constrains (one-sided Jacobi rotations of their columns); values whose square is below
  ``RANK_TOL`` of the largest count as zero, and an arm with fewer joints than constrained rows
  reads exactly 0.
- **Loads**: ``tau_j = -sum_k m_k g . (w_j x p_k + v_j)`` over the link elements and the payload
  joint ``j`` carries (the torque the actuator must apply), and at each connector the force and
  moment (about its origin) that hold everything beyond it, in its frame: ratios to the paper's FEM
  loads (total force / 1000 N, bending / 160 Nm, torsion / 160 Nm).
- **Keep-out**: capsule-box distance minus radius by golden-section search of the convex
  segment-box distance (40 steps).

The tests check every filter and metric against an independent evaluation on the assembly's
:class:`~modman.model.Model` (:func:`modman.ik.solve`, :mod:`modman.statics`, numpy keep-out).
Workers receive a :class:`TaskRef` (catalogs and tasks hold read-only mappings that do not
pickle) and rebuild the task once per process.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit

from modman.design.bounds import CheapBounds, cheap_bounds
from modman.design.enumerate import Candidate, codes_of
from modman.design.errors import DesignError
from modman.design.skeleton import Chain, Gene, Placed, Skeleton, place
from modman.design.task import Task, task_from_dict
from modman.ik import layout as ik_layout
from modman.ik.layout import AXIS, POSE, POSITION
from modman.ik.options import SolverOptions
from modman.ik.task import TaskMask
from modman.kinematics.compiled import attach, moved_frames, one_config
from modman.placement import pieces_of
from modman.statics import CONNECTOR_BENDING_NM, CONNECTOR_TENSILE_N, CONNECTOR_TORSION_NM, GRAVITY_ARRAY
from modman.statics._kernel import joint_torque, transform_point
from modman.typing import Array, BoolArray, IntArray
from modman.validate import frozen

__all__ = [
    "FILTERS",
    "RANK_TOL",
    "ROWS",
    "Evaluation",
    "TaskRef",
    "evaluate",
    "evaluate_batch",
    "evaluate_many",
    "ref_of",
    "solve_batch_goals",
]

FILTERS: tuple[str, ...] = ("reach", "wrist_torque", "ik", "joint_limits", "torque", "connector", "keep_out")


RANK_TOL = 1e-12
"""Squared singular values below this share of the largest count as zero (``s_min / s_max <
1e-6``, as :data:`modman.workspace.metrics.RANK_TOL`)."""
ROWS: dict[str, tuple[int, ...]] = {
    "pose": (0, 1, 2, 3, 4, 5),
    "position": (3, 4, 5),
    "axis": (0, 1, 3, 4, 5),
}
"""Body-Jacobian rows (``w`` then ``v``, tool frame) each kind of goal constrains."""
LIMIT_TOL = 1e-9
"""rad or m: a goal solution may lie this far outside a joint limit (as ``Model.within_limits``)."""
_LOAD_NAMES = ("force", "bending", "torsion")
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
_RATINGS = np.array([CONNECTOR_TENSILE_N, CONNECTOR_BENDING_NM, CONNECTOR_TORSION_NM])
_RATINGS.setflags(write=False)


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


def evaluate(candidate: Candidate, task: Task, *, cheap_only: bool = False) -> Evaluation:
    """Run the filters on one candidate and compute its metrics (:func:`evaluate_many` of one).

    With ``cheap_only`` only the model-free filters run (a candidate that passes them is
    reported feasible with NaN metrics).
    """
    return evaluate_many([candidate], task, cheap_only=cheap_only)[0]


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
    rows, count = rows_of(tuple(g.kind for g in task.goals))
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
    ik: tuple[Array, BoolArray, BoolArray, Array],
    *,
    seconds: dict[str, float],
) -> Evaluation:
    """Every filter after the cheap ones, for assembly ``b`` of a placed batch, which passed those
    (``common``: its genes, multiplicity, mass, DOF and module count; ``ik``: its goal solutions
    ``q (n_goals, n)``, reached, within the limits and errors from
    :func:`solve_batch_goals`)."""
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
    manip = float(manipulability(chain, q, rows, count).min())
    timer.lap("manipulability")
    tau, ratios = loads(sk, chain, q, task.payload_kg)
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
        clearance, box, goal, cap = keep_out(sk, chain, q, lo, hi)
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


@lru_cache(maxsize=64)
def _options(
    tol_position: float, tol_orientation: float, max_iterations: int, restarts: int, seed: int
) -> SolverOptions:
    # random starts: the seed table of start="nearest" samples 4,096 configurations per model,
    # which costs several times the IK of a task's few goals
    return SolverOptions(
        tol_position=tol_position,
        tol_orientation=tol_orientation,
        max_iterations=max_iterations,
        restarts=restarts,
        start="random",
        seed=seed,
    )


@dataclass(frozen=True, eq=False)
class _Goals:
    """The task's goals grouped by kind (one kernel call each), built once per task."""

    groups: tuple[tuple[IntArray, Array, int, Array, SolverOptions], ...]  # members, T, kind, frame
    tol_position: Array
    tol_orientation: Array  # inf where the goal is position-only


def _goals(task: Task) -> _Goals:
    groups = []
    kinds: dict[str, list[int]] = {}
    for i, g in enumerate(task.goals):
        kinds.setdefault(g.kind, []).append(i)
    targets = task.targets()
    for kind, members in kinds.items():
        goals = [task.goals[i] for i in members]
        opts = _options(
            min(g.tol_position for g in goals),
            min(g.tol_orientation for g in goals),
            task.ik.max_iterations,
            task.ik.restarts,
            task.search.seed,
        )
        code = {"pose": POSE, "position": POSITION, "axis": AXIS}[kind]
        frame = frozen(TaskMask(kind).frame().reshape(1, 3, 3))  # type: ignore[arg-type]
        T = frozen(targets[members].reshape(len(members), 1, 16))
        groups.append((frozen(members, np.int64), T, code, frame, opts))
    return _Goals(
        groups=tuple(groups),
        tol_position=frozen([g.tol_position for g in task.goals]),
        tol_orientation=frozen([math.inf if g.position_only else g.tol_orientation for g in task.goals]),
    )


def solve_batch_goals(placed: Placed, task: Task) -> tuple[Array, BoolArray, BoolArray, Array]:
    """IK of every goal for every assembly of a batch: the IK package's padded-batch kernel
    (:func:`modman.ik.layout.pack` and :func:`~modman.ik.layout.run` on the batch's joint trees),
    one call per kind of goal.

    Returns:
        ``q (B, n_goals, N)`` (assembly ``b`` uses its first ``n[b]`` columns), ``reached
        (B, n_goals)`` (each goal within its own tolerances), ``within (B, n_goals)`` (the
        solution within the joint limits) and the errors ``(B, n_goals, 2)`` (position, m;
        orientation, rad).
    """
    packed = task.derived("design.goals", lambda: _goals(task))
    B, N, G = len(placed.genes), placed.screws.shape[1], len(task.goals)
    q = np.zeros((B, G, N))
    err = np.zeros((B, G, 3))
    tree = placed.kernel_tree()
    for members, T, code, frame, opts in packed.groups:
        oq, of, _ = ik_layout.run(ik_layout.pack(tree, T, options=opts, kinds=(code,), frames=frame))
        q[:, members], err[:, members] = oq, of
    # padding columns are 0 in q and in both limits: inside
    lower, upper = placed.limits[:, 0, None, :], placed.limits[:, 1, None, :]
    within = np.all((q >= lower - LIMIT_TOL) & (q <= upper + LIMIT_TOL), axis=2)
    pos, ori = err[:, :, 0], err[:, :, 1]
    tol_o = packed.tol_orientation
    reached = (pos <= packed.tol_position) & ((ori <= tol_o) | np.isinf(tol_o))
    return q, reached, within, err[:, :, :2]


def why_missed(task: Task, reached: BoolArray, err: Array) -> str:
    """The line naming one assembly's first missed goal (``reached (n_goals,)``, ``err (n_goals, 2)``)."""
    i = reached.tolist().index(False)  # plain Python: this runs for most candidates
    g = task.goals[i]
    pos, ori = err[i].tolist()
    why = f"IK misses goal {g.name!r}: position error {pos:.2e} m"
    if not g.position_only:
        why += f", orientation error {ori:.2e} rad"
    return why


def rows_of(kinds: tuple[str, ...]) -> tuple[IntArray, IntArray]:
    """Packed rows per goal: ``(rows (G, 6), count (G,))``."""
    rows = np.zeros((len(kinds), 6), dtype=np.int64)
    count = np.zeros(len(kinds), dtype=np.int64)
    for i, k in enumerate(kinds):
        r = ROWS[k]
        rows[i, : len(r)] = r
        count[i] = len(r)
    return rows, count


def manipulability(chain: Chain, q: Array, rows: IntArray, count: IntArray) -> Array:
    """``(G,)`` manipulability of the constrained rows at each goal configuration ``q (G, n)``."""
    out = np.empty(len(q))
    _manipulability(np.ascontiguousarray(q), chain.idx, chain.Cs, rows, count, RANK_TOL, out)
    return out


def connector_frames(sk: Skeleton, chain: Chain) -> Array:
    """``(C, 16)`` each connector frame in its segment's ``seg_C`` coordinates (see :class:`Chain`)."""
    if not len(sk.conn_seg):
        return np.zeros((0, 16))
    seg = chain.seg_C.reshape(-1, 4, 4)[sk.conn_seg]
    return np.ascontiguousarray((seg @ sk.conn_T).reshape(-1, 16))


def loads(sk: Skeleton, chain: Chain, q: Array, payload_kg: float) -> tuple[Array, Array]:
    """Holding torques ``(G, n)`` and connector load ratios ``(G, C, 3)`` (force, bending,
    torsion over the validated loads) at the goal configurations ``q (G, n)``."""
    G, n, C = len(q), sk.dof, len(sk.conn_seg)
    tau, ratios = np.empty((G, n)), np.empty((G, C, 3))
    _loads(
        np.ascontiguousarray(q),
        chain.idx,
        chain.Cs,
        chain.seg_C,
        sk.node_seg,
        sk.node_com,
        sk.node_mass,
        sk.conn_seg,
        connector_frames(sk, chain),
        sk.conn_node,
        float(payload_kg),
        GRAVITY_ARRAY,
        _RATINGS,
        tau,
        ratios,
    )
    return tau, ratios


def keep_out(sk: Skeleton, chain: Chain, q: Array, lower: Array, upper: Array) -> tuple[float, int, int, int]:
    """Smallest clearance (m, negative inside) of any capsule but the base's to any box
    ``lower, upper (m, 3)`` at the goal configurations, and where: ``(box, goal, capsule)``."""
    where = np.zeros(3, dtype=np.int64)
    value = _keep_out(
        np.ascontiguousarray(q),
        chain.idx,
        chain.Cs,
        chain.seg_C,
        sk.cap_seg,
        sk.cap_a,
        sk.cap_b,
        sk.cap_r,
        sk.base_caps,
        lower,
        upper,
        where,
    )
    return float(value), int(where[0]), int(where[1]), int(where[2])


@njit(cache=True, boundscheck=False)
def singular_values(B: Array, r: int, out: Array) -> None:  # pragma: no cover - compiled
    """Singular values ``out[:r]`` of ``B[:, :r]`` (``n x r``, ``r <= n``; overwritten) by one-sided
    Jacobi rotations of its columns, which keeps small singular values to high relative accuracy
    (the Gram matrix's eigenvalues would lose them: its rounding is ~1e-16 of the largest)."""
    n = B.shape[0]
    for _ in range(60):
        rotated = False
        for i in range(r - 1):
            for k in range(i + 1, r):
                a = b = g = 0.0
                for c in range(n):
                    a += B[c, i] * B[c, i]
                    b += B[c, k] * B[c, k]
                    g += B[c, i] * B[c, k]
                if abs(g) <= 1e-15 * math.sqrt(a * b) or g == 0.0:
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = cs * t
                for c in range(n):
                    x, y = B[c, i], B[c, k]
                    B[c, i] = cs * x - sn * y
                    B[c, k] = sn * x + cs * y
        if not rotated:
            break
    for i in range(r):
        s = 0.0
        for c in range(n):
            s += B[c, i] * B[c, i]
        out[i] = math.sqrt(s)


@njit(cache=True, boundscheck=False)
def _manipulability(
    q: Array, idx: IntArray, Cs: Array, rows: IntArray, count: IntArray, rank_tol: float, out: Array
) -> None:  # pragma: no cover - compiled
    B, n = q.shape
    M = np.empty((max(n, 1), 12))
    T = np.empty((1, 16))
    J = np.empty((1, 6, n))
    At = np.empty((n, 6))
    s = np.empty(6)
    for b in range(B):
        d = count[b]
        if d > n or d == 0:  # fewer joints than constrained rows: a lost direction
            out[b] = 0.0
            continue
        one_config(q[b], idx, Cs, 2, M, T, J)
        for i in range(d):
            for c in range(n):
                At[c, i] = J[0, rows[b, i], c]
        singular_values(At, d, s)
        top = 0.0
        for i in range(d):
            top = max(top, s[i])
        m = 1.0
        for i in range(d):
            m *= s[i] if s[i] * s[i] > rank_tol * top * top else 0.0
        out[b] = m


@njit(cache=True, boundscheck=False)
def _loads(
    q: Array,
    idx: IntArray,
    Cs: Array,
    seg_C: Array,
    node_seg: IntArray,
    node_com: Array,
    node_mass: Array,
    conn_seg: IntArray,
    conn_C: Array,
    conn_node: IntArray,
    payload: float,
    g: Array,
    ratings: Array,
    tau: Array,
    ratios: Array,
) -> None:  # pragma: no cover - compiled
    B, n = q.shape
    L = node_mass.shape[0]
    C = conn_seg.shape[0]
    M = np.empty((max(n, 1), 12))
    T = np.empty(16)
    P = np.empty((L, 3))
    gx, gy, gz = g[0], g[1], g[2]
    for b in range(B):
        moved_frames(q[b], idx, Cs, M)
        for k in range(L):
            s = node_seg[k]
            attach(M, s - 1, seg_C[s], T)
            P[k, 0], P[k, 1], P[k, 2] = transform_point(T, node_com[k, 0], node_com[k, 1], node_com[k, 2])
        attach(M, idx[2 * n], Cs[n], T)  # the tool frame: the payload sits at its origin
        tx, ty, tz = T[3], T[7], T[11]
        for j in range(n):
            m_sum = payload
            sx, sy, sz = payload * tx, payload * ty, payload * tz
            for k in range(L):
                if node_seg[k] > j:
                    m_sum += node_mass[k]
                    sx += node_mass[k] * P[k, 0]
                    sy += node_mass[k] * P[k, 1]
                    sz += node_mass[k] * P[k, 2]
            tau[b, j] = joint_torque(M[j], idx[n + j], m_sum, sx, sy, sz, gx, gy, gz)
        for c in range(C):
            m_sum = payload
            sx, sy, sz = payload * tx, payload * ty, payload * tz
            for k in range(conn_node[c], L):
                m_sum += node_mass[k]
                sx += node_mass[k] * P[k, 0]
                sy += node_mass[k] * P[k, 1]
                sz += node_mass[k] * P[k, 2]
            s = conn_seg[c]
            attach(M, s - 1, conn_C[c], T)
            ox, oy, oz = T[3], T[7], T[11]
            # the support holds the weight beyond the connector: F = -m g, moment about its origin
            fx, fy, fz = -m_sum * gx, -m_sum * gy, -m_sum * gz
            rx, ry, rz = sx - m_sum * ox, sy - m_sum * oy, sz - m_sum * oz
            wx, wy, wz = -(ry * gz - rz * gy), -(rz * gx - rx * gz), -(rx * gy - ry * gx)
            # in the connector frame (columns of R): the axial part is along z
            mx = T[0] * wx + T[4] * wy + T[8] * wz
            my = T[1] * wx + T[5] * wy + T[9] * wz
            mz = T[2] * wx + T[6] * wy + T[10] * wz
            ratios[b, c, 0] = math.sqrt(fx * fx + fy * fy + fz * fz) / ratings[0]
            ratios[b, c, 1] = math.hypot(mx, my) / ratings[1]
            ratios[b, c, 2] = abs(mz) / ratings[2]


@njit(cache=True, boundscheck=False, inline="always")
def _point_box(px: float, py: float, pz: float, lo: Array, hi: Array) -> float:  # pragma: no cover
    dx = max(max(lo[0] - px, 0.0), px - hi[0])
    dy = max(max(lo[1] - py, 0.0), py - hi[1])
    dz = max(max(lo[2] - pz, 0.0), pz - hi[2])
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, boundscheck=False)
def _segment_box(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, lo: Array, hi: Array, iterations: int
) -> float:  # pragma: no cover - compiled
    """Distance between a segment and a box: the golden-section search of the reference."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    x0, x1 = 0.0, 1.0
    for _ in range(iterations):
        c = x1 - _INV_PHI * (x1 - x0)
        e = x0 + _INV_PHI * (x1 - x0)
        fc = _point_box(ax + c * dx, ay + c * dy, az + c * dz, lo, hi)
        fe = _point_box(ax + e * dx, ay + e * dy, az + e * dz, lo, hi)
        if fc < fe:
            x1 = e
        else:
            x0 = c
    t = (x0 + x1) / 2.0
    best = _point_box(ax + t * dx, ay + t * dy, az + t * dz, lo, hi)
    return min(best, min(_point_box(ax, ay, az, lo, hi), _point_box(bx, by, bz, lo, hi)))


@njit(cache=True, boundscheck=False)
def _keep_out(
    q: Array,
    idx: IntArray,
    Cs: Array,
    seg_C: Array,
    cap_seg: IntArray,
    cap_a: Array,
    cap_b: Array,
    cap_r: Array,
    first: int,
    lower: Array,
    upper: Array,
    where: IntArray,
) -> float:  # pragma: no cover - compiled
    B, n = q.shape
    K = cap_r.shape[0]
    M = np.empty((max(n, 1), 12))
    T = np.empty(16)
    A = np.empty((B, K, 3))
    Z = np.empty((B, K, 3))
    for b in range(B):
        moved_frames(q[b], idx, Cs, M)
        for k in range(first, K):
            s = cap_seg[k]
            attach(M, s - 1, seg_C[s], T)
            for r in range(3):
                A[b, k, r] = (
                    T[4 * r] * cap_a[k, 0]
                    + T[4 * r + 1] * cap_a[k, 1]
                    + T[4 * r + 2] * cap_a[k, 2]
                    + T[4 * r + 3]
                )
                Z[b, k, r] = (
                    T[4 * r] * cap_b[k, 0]
                    + T[4 * r + 1] * cap_b[k, 1]
                    + T[4 * r + 2] * cap_b[k, 2]
                    + T[4 * r + 3]
                )
    worst = np.inf
    # box, goal, capsule: the reference's order, so that ties name the same contact
    for m in range(lower.shape[0]):
        for b in range(B):
            for k in range(first, K):
                d = _segment_box(
                    A[b, k, 0],
                    A[b, k, 1],
                    A[b, k, 2],
                    Z[b, k, 0],
                    Z[b, k, 1],
                    Z[b, k, 2],
                    lower[m],
                    upper[m],
                    40,
                )
                d -= cap_r[k]
                if d < worst:
                    worst = d
                    where[0], where[1], where[2] = m, b, k
    return worst


@dataclass(frozen=True, slots=True)
class TaskRef:
    """A picklable, hashable reference to a task."""

    data_json: str
    source: str
    catalog_path: str | None


def ref_of(task: Task) -> TaskRef:
    """The reference a worker rebuilds ``task`` from."""
    if task.catalog_path is None and task.catalog.source != "modman.yaml":
        raise DesignError(
            f"task {task.name!r} uses catalog {task.catalog.source} held only in memory: "
            "workers need it as a file (load the task with catalog_path=...)"
        )
    return TaskRef(json.dumps(_plain(task.data), sort_keys=True), task.source, task.catalog_path)


def _plain(x: Any) -> Any:
    if isinstance(x, dict) or hasattr(x, "items"):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    return x


@lru_cache(maxsize=8)
def task_of(ref: TaskRef) -> Task:
    """The task a reference stands for, built once per process."""
    return task_from_dict(json.loads(ref.data_json), catalog_path=ref.catalog_path, source=ref.source)


def evaluate_batch(ref: TaskRef, cheap_only: bool, batch: list[Candidate]) -> list[Evaluation]:
    """Evaluate a batch of candidates, in order (:func:`evaluate_many`): what a worker runs."""
    return evaluate_many(batch, task_of(ref), cheap_only=cheap_only)
