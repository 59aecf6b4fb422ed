"""Collision-free joint-space paths around a scene's obstacles: OMPL behind a small adapter.

:func:`plan_path` finds a path from a start configuration to a goal configuration, or to a pose
of an end effector (:class:`PoseGoal`: several IK solutions from :func:`modman.ik.solve`, each
collision-free, become the goal states), then shortcuts it (:mod:`modman.planning.shortcut`).
Every state is checked and every edge certified by a :class:`~modman.planning.scene_collision.
SceneCollision` (its motion check is continuous: nothing passes through a thin obstacle).

Planners: OMPL's geometric planners by name (:data:`PLANNERS`, the 14 of ompl 2.0; RRTConnect by
default), with a state validity checker and a motion validator that call the compiled checks.
When ``import ompl`` fails (or with ``backend="builtin"``) a built-in RRT-Connect (Kuffner and
LaValle 2000) in numpy runs instead, with the same checks; its name in the result is
:data:`BUILTIN`. Both are seeded: the same seed gives the same path.

The joint-space metric is Euclidean over the joint values (rad, m), as OMPL's
``RealVectorStateSpace``; the bounds are the joint limits.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman._attributes import Attribute
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.planning.errors import CollisionError, PlanningError
from modman.planning.scene_collision import SceneCollision
from modman.typing import Array
from modman.validate import array, check_fields, choice, frozen, integer_field, number, number_field, shown

__all__ = [
    "BACKENDS",
    "BUILTIN",
    "PLANNERS",
    "Motion",
    "NoPathError",
    "PathOptions",
    "PathPlan",
    "PoseGoal",
    "goal_configurations",
    "plan_motion",
    "plan_path",
]


PLANNERS = (
    "AORRTC",
    "BFMT",
    "BITstar",
    "BKPIECE1",
    "FMT",
    "InformedRRTstar",
    "KPIECE1",
    "LBKPIECE1",
    "PRM",
    "PRMstar",
    "RRT",
    "RRTConnect",
    "RRTstar",
    "SORRTstar",
)
"""OMPL's geometric planners (ompl 2.0 exposes these 14; AIT*/ABIT* are missing, ompl/ompl#1419)."""
BUILTIN = "builtin-RRTConnect"
"""The planner name of a path found by the built-in fallback."""
BACKENDS = ("auto", "ompl", "builtin")
"""``auto``: OMPL when it imports, else the built-in planner; ``ompl``: OMPL or an error."""
MAX_TIME_LIMIT = 600.0
"""Longest planning time a call may ask for (s, our bound)."""


class NoPathError(PlanningError):
    """No collision-free path was found within the time limit (the CLI exits with status 1)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PathOptions:
    """How a path is searched for and simplified.

    Attributes:
        planner: An OMPL planner of :data:`PLANNERS` (the built-in fallback is RRT-Connect
            whatever is asked, and says so in :attr:`PathPlan.planner`).
        backend: One of :data:`BACKENDS`.
        time_limit: Longest search (s, OUR CHOICE 5 s); shortcutting comes on top.
        seed: Seed of every random choice (planner samples, IK starts, shortcuts).
        step: The planners' range, the longest edge they add (rad in joint space, OUR CHOICE 1.0:
            long edges, as the motion check certifies a long edge in the open at about the cost
            of its end points).
        shortcut_rounds: Rounds of random shortcutting (OUR CHOICE 20: on the benchmark the path
            is then within 1.1x of the shortest of several seeds; 0: only the vertex passes).
        goal_solutions: For a pose goal, how many distinct collision-free IK solutions become
            goal states (OUR CHOICE 8), from ``4 * goal_solutions`` IK starts.

    Raises:
        ConfigurationError: A value of the wrong type or out of its range.
        UnknownNameError: An unknown planner or backend.
    """

    planner: str = "RRTConnect"
    backend: Literal["auto", "ompl", "builtin"] = "auto"
    time_limit: float = number_field(5.0, low=0.0, low_open=True, high=MAX_TIME_LIMIT)
    seed: int = integer_field(0, low=0, high=2**32 - 1)
    step: float = number_field(1.0, low=0.0, low_open=True, high=100.0)
    shortcut_rounds: int = integer_field(20, low=0, high=100_000)
    goal_solutions: int = integer_field(8, low=1, high=1000)

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:  # all 14 listed (one_of's default shows 12)
            raise UnknownNameError(
                f"unknown planner {shown(self.planner)}, {one_of(PLANNERS, limit=len(PLANNERS))}"
            )
        choice(self.backend, "backend", BACKENDS)
        check_fields(self)


@dataclass(frozen=True, eq=False)
class PoseGoal:
    """A goal pose of an end effector (world frame).

    Attributes:
        T: ``(4, 4)`` the pose.
        ee: End effector name or index (``None``: the model's only or first one).
    """

    T: Array
    ee: str | int | None = None


@dataclass(frozen=True, eq=False)
class PathPlan:
    """A collision-free path: straight joint-space segments between waypoints, each certified.

    Attributes:
        waypoints: ``(k, n)`` simplified waypoints, the start first, a goal last (read-only).
        raw_waypoints: ``(m, n)`` the planner's path before shortcutting.
        planner: The planner that found it (an OMPL name, or :data:`BUILTIN`).
        planning_time_s: Wall time of the search and the shortcutting (s).
        search_time_s: Wall time of the search alone (s).
    """

    waypoints: Array
    raw_waypoints: Array
    planner: str
    planning_time_s: float
    search_time_s: float

    length = Attribute[float](
        lambda self: path_length(self.waypoints),
        "Joint-space length of the simplified path (Euclidean, rad).",
    )
    raw_length = Attribute[float](
        lambda self: path_length(self.raw_waypoints), "Joint-space length of the planner's path."
    )


def path_length(waypoints: Array) -> float:
    """``sum_i |q_{i+1} - q_i|`` (Euclidean)."""
    return float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())


def goal_configurations(
    checker: SceneCollision, goal: PoseGoal, *, count: int, seed: int, q_start: Array | None = None
) -> Array:
    """Up to ``count`` distinct collision-free IK solutions of ``goal`` (``(G, n)``, nearest to
    ``q_start`` first).

    Starts: ``q_start`` (when given) and random configurations within the joint limits (seeded);
    solutions closer than 1e-3 rad to one already kept are dropped.

    Raises:
        PlanningError: No IK start reached the pose.
        CollisionError: Every solution collides (the message names the obstacle of the first).
    """
    from modman.ik import SolverOptions, solve

    model = checker.model
    rng = np.random.default_rng(seed)
    starts = rng.uniform(model.lower, model.upper, size=(4 * count, model.dof))
    if q_start is not None:
        starts[0] = q_start
    targets = np.broadcast_to(goal.T, (len(starts), 4, 4))
    res = solve(model, targets, ee=goal.ee, q0=starts, options=SolverOptions(seed=seed, restarts=2))
    good = res.q[res.success]
    if len(good) == 0:
        worst = float(np.min(res.position_error))
        raise PlanningError(
            f"the goal pose is out of reach: no IK solution from {len(starts)} starts (best position "
            f"error {worst * 1e3:.1f} mm)"
        )
    hits = checker.first_collision(good)
    free = good[hits < 0]
    if len(free) == 0:
        raise CollisionError(
            f"the goal pose is in collision in all {len(good)} IK solutions found: "
            f"{checker.describe(int(hits[0]), good[0])}"
        )
    if q_start is not None:
        free = free[np.argsort(np.linalg.norm(free - q_start, axis=1), kind="stable")]
    kept: list[Array] = []
    for q in free:
        if all(np.max(np.abs(q - k)) > 1e-3 for k in kept):
            kept.append(q)
        if len(kept) == count:
            break
    return np.array(kept)


def plan_path(
    checker: SceneCollision,
    q_start: ArrayLike,
    goal: ArrayLike | PoseGoal,
    *,
    options: PathOptions | None = None,
) -> PathPlan:
    """A collision-free path from ``q_start`` to ``goal``, shortcut.

    Args:
        checker: The robot in its scene (:meth:`SceneCollision.for_model`).
        q_start: ``(n,)`` start configuration within the joint limits.
        goal: ``(n,)`` goal configuration, or a :class:`PoseGoal`.
        options: Planner, backend, time limit, seed, ... (:class:`PathOptions`).

    Returns:
        The :class:`PathPlan`; its first waypoint is ``q_start`` and its last the goal (for a
        pose goal: the IK solution reached), exactly.

    Raises:
        ConfigurationError: A bad configuration (shape, limits) or options.
        CollisionError: The start or the goal is in collision (the message names the link and
            the obstacle).
        PlanningError: A pose goal out of reach; OMPL asked for but not installed.
        NoPathError: No path within ``options.time_limit``.
    """
    opts = PathOptions() if options is None else options
    if not isinstance(opts, PathOptions):
        raise ConfigurationError(f"options must be PathOptions, got {type(opts).__name__}")
    if not isinstance(checker, SceneCollision):
        raise ConfigurationError(f"checker must be a SceneCollision, got {type(checker).__name__}")
    model = checker.model
    start = _configuration(model, q_start, "the start")
    checker.check_configuration(start, "the start")
    t0 = time.perf_counter()
    if isinstance(goal, PoseGoal):
        goals = goal_configurations(checker, goal, count=opts.goal_solutions, seed=opts.seed, q_start=start)
    else:
        g = _configuration(model, goal, "the goal")
        checker.check_configuration(g, "the goal")
        goals = g[None]
    backend = _backend(opts.backend)
    valid, motion = checker.predicates()
    problem = _Problem(model.lower, model.upper, valid, motion, start, goals, opts)
    raw, name = (_plan_ompl if backend == "ompl" else _plan_builtin)(problem)
    t_search = time.perf_counter() - t0
    from modman.planning.shortcut import shortcut

    rng = np.random.default_rng(opts.seed)
    simple = shortcut(checker, raw, rounds=opts.shortcut_rounds, rng=rng)
    return PathPlan(
        waypoints=frozen(simple),
        raw_waypoints=frozen(raw),
        planner=name,
        planning_time_s=time.perf_counter() - t0,
        search_time_s=t_search,
    )


def _configuration(model: Any, q: ArrayLike, what: str) -> Array:
    arr = array(q, what, (model.dof,))
    try:
        return np.array(model.check_q(arr), dtype=np.float64)
    except ConfigurationError as exc:
        raise ConfigurationError(f"{what}: {exc}") from None


def _backend(asked: str) -> str:
    if asked == "builtin":
        return "builtin"
    try:
        import ompl  # noqa: F401
    except ImportError:
        if asked == "ompl":
            raise PlanningError("backend 'ompl' asked for, but the ompl package does not import") from None
        return "builtin"
    return "ompl"


Valid = Callable[[Array], bool]
MotionCheck = Callable[[Array, Array], bool]


class _Problem(NamedTuple):
    """What a planner is given: the joint box, the two collision predicates, start, goals, options."""

    lower: Array
    upper: Array
    valid: Valid
    motion: MotionCheck
    start: Array
    goals: Array
    opts: PathOptions


def _plan_ompl(problem: _Problem) -> tuple[Array, str]:
    """Run OMPL's planner ``opts.planner`` (every object local: nanobind frees them on return)."""
    lower, upper, valid, motion, start, goals, opts = problem
    n = len(start)
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(int(opts.seed) + 1)  # OMPL refuses seed 0 ("no seed"): shift by one
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for j in range(n):
        bounds.setLow(j, float(lower[j]))
        bounds.setHigh(j, float(upper[j]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    si = ss.getSpaceInformation()

    def to_q(state: Any) -> Array:
        return np.array([state[j] for j in range(n)])

    ss.setStateValidityChecker(lambda state: valid(to_q(state)))

    class _Motion(ob.MotionValidator):  # type: ignore[misc]
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:
            return motion(to_q(s1), to_q(s2))

    validator = _Motion(si)
    si.setMotionValidator(validator)
    s = space.allocState()
    for j in range(n):
        s[j] = float(start[j])
    ss.setStartState(s)
    goal_states = ob.GoalStates(si)
    for g in goals:
        gs = space.allocState()
        for j in range(n):
            gs[j] = float(g[j])
        goal_states.addState(gs)
    ss.setGoal(goal_states)
    planner = getattr(og, opts.planner)(si)
    if hasattr(planner, "setRange"):
        planner.setRange(float(opts.step))
    ss.setPlanner(planner)
    status = ss.solve(float(opts.time_limit))
    if not ss.haveExactSolutionPath():
        raise NoPathError(
            f"{opts.planner} found no collision-free path within {opts.time_limit:g} s ({status})"
        )
    path = ss.getSolutionPath()
    raw = np.array([to_q(path.getState(k)) for k in range(path.getStateCount())])
    raw[0] = start
    # snap the end to the goal state it reached (OMPL's copy of it, to the last bit)
    raw[-1] = goals[int(np.argmin(np.linalg.norm(goals - raw[-1], axis=1)))]
    return raw, opts.planner


def _plan_builtin(problem: _Problem) -> tuple[Array, str]:
    """RRT-Connect (Kuffner and LaValle, ICRA 2000): a tree from the start and a forest rooted at
    the goals, each extended toward random samples and then connected greedily to the other."""
    lower, upper, valid, motion, start, goals, opts = problem
    rng = np.random.default_rng(opts.seed)
    deadline = time.perf_counter() + opts.time_limit
    n = len(start)
    cap = 1 << 16  # nodes per tree (our bound: far beyond what a 5 s search grows)
    trees = [np.empty((cap, n)), np.empty((cap, n))]
    parents = [np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)]
    counts = [1, len(goals)]
    trees[0][0] = start
    parents[0][0] = -1
    trees[1][: len(goals)] = goals
    parents[1][: len(goals)] = -1
    step = opts.step

    def extend(t: int, target: Array) -> tuple[int, bool]:
        """Grow tree ``t`` by one edge toward ``target``: (new node or -1, reached)."""
        nodes = trees[t][: counts[t]]
        near = int(np.argmin(np.einsum("ij,ij->i", nodes - target, nodes - target)))
        q_near = nodes[near]
        gap = float(np.linalg.norm(target - q_near))
        reached = gap <= step
        q_new = target if reached else q_near + (target - q_near) * (step / gap)
        if counts[t] >= cap or not motion(q_near, q_new):
            return -1, False
        k = counts[t]
        trees[t][k] = q_new
        parents[t][k] = near
        counts[t] += 1
        return k, reached

    a = 0
    while time.perf_counter() < deadline:
        q_rand = rng.uniform(lower, upper)
        if not valid(q_rand):
            continue
        k, _ = extend(a, q_rand)
        if k >= 0:
            q_new = trees[a][k]
            b = 1 - a
            while True:  # connect: extend the other tree toward q_new until blocked or there
                kb, reached = extend(b, q_new)
                if kb < 0:
                    break
                if reached:
                    return _join(trees, parents, a, k, b, kb), BUILTIN
        a = 1 - a
    raise NoPathError(f"the built-in RRT-Connect found no collision-free path within {opts.time_limit:g} s")


def _join(trees: list[Array], parents: list[NDArray[np.int64]], a: int, ka: int, b: int, kb: int) -> Array:
    """The path through the meeting nodes ``ka`` of tree ``a`` and ``kb`` of tree ``b``, start first."""

    def branch(t: int, k: int) -> list[Array]:
        out = []
        while k >= 0:
            out.append(trees[t][k])
            k = int(parents[t][k])
        return out

    from_a = branch(a, ka)[::-1]  # root of a .. ka
    from_b = branch(b, kb)[1:]  # kb's parent .. root of b (kb equals ka's configuration)
    path = np.array(from_a + from_b)
    return path if a == 0 else path[::-1].copy()


@dataclass(frozen=True, eq=False)
class Motion:
    """A planned, timed, sampled collision-free motion: what ``modman plan path`` reports.

    Attributes:
        plan: The path (:class:`PathPlan`).
        timed: The time-optimal trajectory along it (:class:`~modman.planning.timing.TimedPath`).
        rate_hz: The sampling rate.
        t: ``(T,)`` sample times ``k / rate_hz``; the last is the first at or after the end.
        q: ``(T, n)`` samples: ``q[0]`` the start and ``q[-1]`` the goal, exactly.
        qd: ``(T, n)`` velocities at the samples.
        min_clearance_m: The smallest distance from the robot to an obstacle over the samples
            (m, exact at the samples; ``inf`` without obstacles). Between samples every motion
            is certified to keep the padding.
    """

    plan: PathPlan
    timed: Any
    rate_hz: float
    t: Array
    q: Array
    qd: Array
    min_clearance_m: float

    def doc(self) -> dict[str, Any]:
        """The JSON document of ``modman plan path --json``."""
        return {
            "waypoints": self.plan.waypoints.tolist(),
            "trajectory": {"dt": 1.0 / self.rate_hz, "q": self.q.tolist()},
            "duration_s": self.timed.duration,
            "min_clearance_m": self.min_clearance_m if np.isfinite(self.min_clearance_m) else None,
            "planner": self.plan.planner,
            "planning_time_s": self.plan.planning_time_s,
        }


def plan_motion(
    checker: SceneCollision,
    q_start: ArrayLike,
    goal: ArrayLike | PoseGoal,
    *,
    rate_hz: float = 100.0,
    v_max: ArrayLike | None = None,
    a_max: ArrayLike | None = None,
    options: PathOptions | None = None,
) -> Motion:
    """:func:`plan_path`, timed by :func:`~modman.planning.timing.time_path` within the joint
    limits (default: :func:`~modman.planning.trapezoid.joint_limits`) and sampled at ``rate_hz``.

    Raises:
        As :func:`plan_path` and :func:`~modman.planning.timing.time_path`.
    """
    from modman.planning.timing import time_path
    from modman.planning.trapezoid import joint_limits

    rate = number(rate_hz, "rate_hz", low=0.0, high=1e6, low_open=True)
    plan = plan_path(checker, q_start, goal, options=options)
    v0, a0 = joint_limits(checker.model)
    v = v0 if v_max is None else array(v_max, "v_max", (checker.model.dof,))
    a = a0 if a_max is None else array(a_max, "a_max", (checker.model.dof,))
    timed = time_path(plan.waypoints, v, a, rate_hz=rate, checker=checker)
    t, q, qd, _ = timed.sampled(rate)
    q[0], q[-1] = plan.waypoints[0], plan.waypoints[-1]
    clearance = float(np.min(checker.clearance(q))) if len(checker.pairs) > checker.n_self else float("inf")
    for arr in (t, q, qd):
        arr.setflags(write=False)
    return Motion(plan, timed, rate, t, q, qd, clearance)
