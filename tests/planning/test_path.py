"""Planning around obstacles: OMPL and the built-in planner, shortcuts, pose goals, toppra timing,
and the issue's independent check: MuJoCo on the exported MJCF with the scene, over the samples."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model, forward_kinematics
from modman.errors import ConfigurationError, UnknownNameError
from modman.planning import joint_limits, plan_joint_move
from modman.planning.errors import CollisionError, PlanningError
from modman.planning.path import (
    BUILTIN,
    PLANNERS,
    NoPathError,
    PathOptions,
    PoseGoal,
    path_length,
    plan_motion,
    plan_path,
)
from modman.planning.scene_collision import SceneCollision
from modman.planning.shortcut import shortcut
from modman.planning.timing import MAX_SAMPLE_STEP, time_path
from modman.scene import Box, Capsule, Scene

from .mujoco_reference import MujocoScene

CELL = Scene(
    (
        Box("table", np.array([0.30, -0.60, -0.05]), np.array([0.90, 0.60, 0.10])),
        Box("shelf", np.array([-0.30, 0.40, 0.45]), np.array([0.30, 0.70, 0.47])),
        Capsule("post", np.array([-0.35, -0.35, 0.0]), np.array([-0.35, -0.35, 0.9]), 0.04),
    )
)


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return build_model(PAPER_6DOF)


@pytest.fixture(scope="module")
def checker(model):  # type: ignore[no-untyped-def]
    return SceneCollision.for_model(model, CELL)


@pytest.fixture(scope="module")
def pairs(model, checker):  # type: ignore[no-untyped-def]
    """Free start/goal pairs whose straight line is blocked (so the planners have work)."""
    rng = np.random.default_rng(7)
    q = rng.uniform(model.lower, model.upper, (600, model.dof))
    q = q[~checker.in_collision(q)]
    a, b = q[0::2], q[1::2][: len(q[0::2])]
    a = a[: len(b)]
    blocked = ~checker.motion_free(a, b)
    return list(zip(a[blocked][:3], b[blocked][:3], strict=True))


def _segments_free_by_dense_check(checker: SceneCollision, waypoints: np.ndarray, pad: float) -> bool:
    t = np.linspace(0.0, 1.0, 60)[:, None]
    dense = np.concatenate([a + t * (b - a) for a, b in itertools.pairwise(waypoints)])
    return bool(checker.min_distance(dense)[0].min() >= pad - 1e-6)


@pytest.mark.parametrize("backend", ["ompl", "builtin"])
def test_paths_around_obstacles(model, checker, pairs, backend: str) -> None:  # type: ignore[no-untyped-def]
    assert pairs
    mj = MujocoScene(model, CELL)
    for k, (a, b) in enumerate(pairs):
        plan = plan_path(checker, a, b, options=PathOptions(seed=k, backend=backend))  # type: ignore[arg-type]
        assert plan.planner == ("RRTConnect" if backend == "ompl" else BUILTIN)
        W = plan.waypoints
        assert np.array_equal(W[0], a) and np.array_equal(W[-1], b)
        assert plan.length <= plan.raw_length + 1e-9
        assert np.all(model.lower <= W) and np.all(model.upper >= W)
        assert _segments_free_by_dense_check(checker, W, checker.keep)
        t = np.linspace(0.0, 1.0, 40)[:, None]
        dense = np.concatenate([p + t * (q - p) for p, q in itertools.pairwise(W)])
        assert mj.clearance(dense).min() > 0.0  # MuJoCo: no robot geom touches an obstacle


def test_same_seed_same_path(checker, pairs) -> None:  # type: ignore[no-untyped-def]
    a, b = pairs[0]
    for backend in ("ompl", "builtin"):
        opts = PathOptions(seed=3, backend=backend)  # type: ignore[arg-type]
        p1, p2 = plan_path(checker, a, b, options=opts), plan_path(checker, a, b, options=opts)
        assert np.array_equal(p1.waypoints, p2.waypoints)


def test_other_planners_by_name(checker, pairs) -> None:  # type: ignore[no-untyped-def]
    a, b = pairs[0]
    for name in ("RRT", "PRM", "KPIECE1"):
        plan = plan_path(checker, a, b, options=PathOptions(planner=name, time_limit=5.0))
        assert plan.planner == name
        assert _segments_free_by_dense_check(checker, plan.waypoints, checker.keep)


def test_unknown_planner_lists_all_fourteen() -> None:
    assert len(PLANNERS) == 14
    with pytest.raises(UnknownNameError) as info:
        PathOptions(planner="RRTSharp")
    assert all(name in str(info.value) for name in PLANNERS)
    with pytest.raises(ConfigurationError):
        PathOptions(time_limit=0.0)


def test_start_or_goal_in_collision_names_the_obstacle(model, checker) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(0)
    q = rng.uniform(model.lower, model.upper, (500, model.dof))
    hits = checker.first_collision(q)
    on_table = q[np.flatnonzero(hits >= checker.n_self)[0]]
    free = q[np.flatnonzero(hits < 0)[0]]
    name = checker.pair_names[int(checker.first_collision(on_table))][1]
    with pytest.raises(CollisionError, match=f"the start is in collision: .* obstacle '{name}'"):
        plan_path(checker, on_table, free)
    with pytest.raises(CollisionError, match="the goal is in collision"):
        plan_path(checker, free, on_table)


def test_no_path_behind_a_wall(model) -> None:  # type: ignore[no-untyped-def]
    """A wall in the plane x = 0 with a slot only around the base's axis: the arm bent toward -x
    cannot reach the same pose toward +x (joint 1 stops short of a full turn, so it cannot go
    round the back either)."""
    wall = Scene(
        (
            Box("wall", np.array([-0.01, -3.0, 0.36]), np.array([0.01, 3.0, 3.0])),
            Box("left", np.array([-0.01, 0.15, -1.0]), np.array([0.01, 3.0, 0.4])),
            Box("right", np.array([-0.01, -3.0, -1.0]), np.array([0.01, -0.15, 0.4])),
        )
    )
    checker = SceneCollision.for_model(model, wall, padding=0.001)
    qa, qb = np.array([-1.2, 0.9, 0, 0, 0, 0.0]), np.array([1.2, 0.9, 0, 0, 0, 0.0])
    assert not checker.in_collision(np.stack([qa, qb])).any()
    with pytest.raises(NoPathError, match=r"no collision-free path within 0\.3 s"):
        plan_path(checker, qa, qb, options=PathOptions(time_limit=0.3))
    with pytest.raises(NoPathError, match="built-in RRT-Connect found no collision-free path"):
        plan_path(checker, qa, qb, options=PathOptions(time_limit=0.3, backend="builtin"))


def test_pose_goal(model, checker) -> None:  # type: ignore[no-untyped-def]
    target = forward_kinematics(model, np.array([0.4, 0.6, 0.3, 0.2, 0.5, 0.1]))[0]
    plan = plan_path(checker, model.zero(), PoseGoal(target), options=PathOptions(seed=1))
    reached = forward_kinematics(model, plan.waypoints[-1])[0]
    assert np.abs(reached - target).max() < 1e-5
    far = target.copy()
    far[:3, 3] = [3.0, 0.0, 0.0]
    with pytest.raises(PlanningError, match="out of reach"):
        plan_path(checker, model.zero(), PoseGoal(far))


def test_shortcut_never_lengthens(checker, pairs) -> None:  # type: ignore[no-untyped-def]
    a, b = pairs[1 % len(pairs)]
    plan = plan_path(checker, a, b, options=PathOptions(shortcut_rounds=0))
    raw = plan.raw_waypoints
    out = shortcut(checker, raw, rounds=15, rng=np.random.default_rng(0))
    assert np.array_equal(out[0], raw[0]) and np.array_equal(out[-1], raw[-1])
    assert path_length(out) <= path_length(raw) + 1e-12
    assert _segments_free_by_dense_check(checker, out, checker.keep)


def test_timing_of_one_segment_equals_the_trapezoid(model) -> None:  # type: ignore[no-untyped-def]
    """A straight rest-to-rest line: toppra's time-optimal duration is the synchronised trapezoid's
    (the existing planner, which equals ruckig's time-optimal solution)."""
    v, a = joint_limits(model)
    v = np.minimum(v, 0.95 * MAX_SAMPLE_STEP * 1000.0)  # the 2-degree cap at 1 kHz does not bind
    qa, qb = np.zeros(model.dof), np.array([1.0, -0.5, 0.8, 0.3, -1.0, 0.6])
    timed = time_path(np.stack([qa, qb]), v, a, rate_hz=1000.0)
    ref = plan_joint_move(qa, qb, v_max=v, a_max=a, sync="phase")
    assert timed.duration == pytest.approx(ref.duration, rel=2e-3)


def test_motion_samples_and_limits(model, checker, pairs) -> None:  # type: ignore[no-untyped-def]
    a, b = pairs[0]
    motion = plan_motion(checker, a, b, rate_hz=100.0)
    q, t = motion.q, motion.t
    assert np.array_equal(q[0], a) and np.array_equal(q[-1], b)
    assert np.allclose(np.diff(t), 0.01)
    assert np.abs(np.diff(q, axis=0)).max() <= MAX_SAMPLE_STEP
    v, acc = joint_limits(model)
    fd = np.diff(q, axis=0) / 0.01  # finite differences: within the speed limits (and 2 deg / 10 ms)
    assert np.all(np.abs(fd) <= np.minimum(v, MAX_SAMPLE_STEP * 100.0) * 1.0 + 1e-9)
    # accelerations from toppra's own derivatives stay within the limits (checked at 1 kHz inside)
    _, _, qdd = motion.timed.sample(np.linspace(0, motion.timed.duration, 2000))
    assert np.all(np.abs(qdd) <= acc * 1.02)
    doc = motion.doc()
    assert set(doc) == {
        "waypoints",
        "trajectory",
        "duration_s",
        "min_clearance_m",
        "planner",
        "planning_time_s",
    }
    assert doc["trajectory"]["dt"] == 0.01 and len(doc["trajectory"]["q"]) == len(q)
    # the independent check: MuJoCo on the exported MJCF with the scene, every sample
    mj = MujocoScene(model, CELL)
    clearance = mj.clearance(q)
    assert clearance.min() > 0.0
    assert motion.min_clearance_m == pytest.approx(clearance.min(), abs=1e-4)
