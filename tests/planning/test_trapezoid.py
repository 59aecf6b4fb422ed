"""Trapezoidal joint moves: limits never exceeded, exact end points, durations against ruckig."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.errors import ConfigurationError, UnknownNameError
from modman.planning import DEFAULT_RAMP_TIME, MAX_DURATION, MAX_SAMPLES, PlanningError, plan_joint_move

REL = 1e-9  # relative slack on the limits: floating-point rounding only


def ruckig_duration(q0: np.ndarray, q1: np.ndarray, v: np.ndarray, a: np.ndarray, jerk: float) -> Trajectory:
    """The time-synchronised ruckig trajectory (infinite jerk: the time-optimal trapezoid)."""
    n = len(q0)
    inp = InputParameter(n)
    inp.current_position, inp.target_position = q0.tolist(), q1.tolist()
    inp.current_velocity = inp.current_acceleration = [0.0] * n
    inp.target_velocity = inp.target_acceleration = [0.0] * n
    inp.max_velocity, inp.max_acceleration = v.tolist(), a.tolist()
    inp.max_jerk = [jerk] * n
    inp.synchronization = Synchronization.Time
    traj = Trajectory(n)
    assert Ruckig(n).calculate(inp, traj) in (Result.Working, Result.Finished)
    return traj


@st.composite
def moves(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = draw(st.integers(1, 8))
    floats = st.floats(-3.0, 3.0, allow_nan=False)
    q0 = np.array(draw(st.lists(floats, min_size=n, max_size=n)))
    q1 = np.array(draw(st.lists(floats, min_size=n, max_size=n)))
    # some joints do not move, some move a hair: the degenerate profiles
    for i in range(n):
        kind = draw(st.sampled_from(["move", "move", "still", "tiny"]))
        if kind == "still":
            q1[i] = q0[i]
        elif kind == "tiny":
            q1[i] = q0[i] + draw(st.floats(-1e-6, 1e-6))
    v = np.array(draw(st.lists(st.floats(0.05, 20.0), min_size=n, max_size=n)))
    a = np.array(draw(st.lists(st.floats(0.05, 200.0), min_size=n, max_size=n)))
    return q0, q1, v, a


@given(moves(), st.sampled_from(["time", "phase"]))
def test_limits_never_exceeded_and_end_points_exact(
    move: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], sync: str
) -> None:
    q0, q1, v, a = move
    try:
        traj = plan_joint_move(q0, q1, v_max=v, a_max=a, sync=sync)  # type: ignore[arg-type]
    except PlanningError as exc:
        # refused only where a moving joint's D / a underflows to 0 (e.g. D = 5e-324): its
        # acceleration time, and with it the move's, would round to 0 s
        d = np.abs(q1 - q0)
        assert "rounds to 0 s" in str(exc) and np.any((d > 0.0) & (d / a == 0.0))
        return
    # (a move with such a joint that is not the limiting one plans normally: checked like any)
    # Dense samples plus the phase boundaries, where the extremes are.
    t = np.concatenate(
        [np.linspace(0.0, traj.duration, 2001), traj.t_acc, traj.duration - traj.t_acc, [traj.duration]]
    )
    q, qd, qdd = traj.sample(t)
    assert np.all(np.abs(qd) <= v * (1 + REL))
    assert np.all(np.abs(qdd) <= a * (1 + REL))
    # never outside the box spanned by the end points (no overshoot)
    lo, hi = np.minimum(q0, q1), np.maximum(q0, q1)
    assert np.all(q >= lo - 1e-12) and np.all(q <= hi + 1e-12)
    start, end = traj.sample(0.0)[0], traj.sample(traj.duration)[0]
    assert np.array_equal(start, q0) and np.array_equal(end, q1)
    _, q_s, qd_s, _ = traj.sampled(1000.0)
    assert np.array_equal(q_s[0], q0) and np.array_equal(q_s[-1], q1) and not qd_s[-1].any()


@given(moves())
def test_duration_is_the_time_optimal_one_of_ruckig(move: tuple[np.ndarray, ...]) -> None:
    q0, q1, v, a = move
    d = np.abs(q1 - q0)
    try:
        traj = plan_joint_move(q0, q1, v_max=v, a_max=a)
    except PlanningError as exc:
        # refused only where a phase would round to 0 s (see test_limits_never_exceeded_...): a
        # joint whose distance over its acceleration underflows; a move with such a joint that is
        # not the limiting one plans normally (its phases are the limiting joint's)
        assert "rounds to 0 s" in str(exc) and np.any((d > 0.0) & (d / a == 0.0))
        return
    reference = ruckig_duration(q0, q1, v, a, float("inf")).duration
    assert traj.duration == pytest.approx(reference, rel=1e-6, abs=1e-6)
    # the forced straight line is never faster than the time-optimal move
    assert plan_joint_move(q0, q1, v_max=v, a_max=a, sync="phase").duration >= traj.duration * (1 - 1e-12)


def test_limiting_joint_matches_ruckig_and_a_jerk_limit_only_adds_time() -> None:
    q0 = np.array([0.0, 0.3, -1.0])
    q1 = np.array([2.0, -0.2, 1.5])
    v = np.array([1.0, 2.0, 1.5])
    a = np.array([3.0, 5.0, 2.0])
    traj = plan_joint_move(q0, q1, v_max=v, a_max=a)
    ref = ruckig_duration(q0, q1, v, a, float("inf"))
    k = 2  # 2.5 rad at 1.5 rad/s and 2 rad/s^2: the slowest joint, whose profile is unique
    for t in np.linspace(0.0, traj.duration, 57):
        p, pd, _ = ref.at_time(t)
        q, qd, _ = traj.sample(t)
        assert q[k] == pytest.approx(p[k], abs=1e-9) and qd[k] == pytest.approx(pd[k], abs=1e-9)
    jerk_limited = ruckig_duration(q0, q1, v, a, 50.0).duration
    assert traj.duration < jerk_limited < traj.duration * 1.1


def test_derivatives_are_consistent() -> None:
    traj = plan_joint_move([0.0, 1.0, 0.5], [1.2, -0.4, 0.5], v_max=[1.0, 0.8, 1.0], a_max=[2.0, 4.0, 1.0])
    t = np.linspace(0.0, traj.duration, 200_001)
    q, qd, qdd = traj.sample(t)
    dt = t[1] - t[0]
    # integrate qd and qdd with the trapezoid rule and compare with q and qd
    q_int = q[0] + np.concatenate([[0.0 * q[0]], np.cumsum((qd[1:] + qd[:-1]) / 2 * dt, axis=0)])
    qd_int = np.concatenate([[0.0 * q[0]], np.cumsum((qdd[1:] + qdd[:-1]) / 2 * dt, axis=0)])
    np.testing.assert_allclose(q_int, q, atol=1e-6)
    np.testing.assert_allclose(qd_int, qd, atol=1e-4)


def test_short_move_is_triangular_and_long_move_cruises_at_the_limit() -> None:
    short = plan_joint_move([0.0], [0.1], v_max=1.0, a_max=2.0)
    # peak speed sqrt(D a) = 0.447 < 1: triangle, duration 2 sqrt(D / a)
    assert short.duration == pytest.approx(2 * np.sqrt(0.1 / 2.0))
    assert short.t_acc[0] == pytest.approx(short.duration / 2)
    assert short.v_peak[0] == pytest.approx(np.sqrt(0.1 * 2.0))
    long = plan_joint_move([0.0], [-3.0], v_max=1.0, a_max=2.0)
    assert long.duration == pytest.approx(3.0 / 1.0 + 1.0 / 2.0)
    assert long.v_peak[0] == pytest.approx(-1.0) and long.a[0] == pytest.approx(-2.0)


def test_straight_line_in_joint_space_when_the_limits_allow() -> None:
    q0, q1 = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.5, -0.25])
    traj = plan_joint_move(q0, q1, v_max=1.0, a_max=2.0)
    assert traj.is_straight
    q, _, _ = traj.sample(np.linspace(0, traj.duration, 101))
    s = q[:, 0]  # joint 0 is the slowest: every joint is q0 + s (q1 - q0)
    np.testing.assert_allclose(q, q0 + s[:, None] * (q1 - q0), atol=1e-12)
    # joint 0 speed-limited, joint 1 acceleration-limited: time sync is faster and bends the line
    v, a = np.array([1.0, 100.0]), np.array([100.0, 4.0])
    bent = plan_joint_move([0.0, 0.0], [1.0, 1.0], v_max=v, a_max=a)
    line = plan_joint_move([0.0, 0.0], [1.0, 1.0], v_max=v, a_max=a, sync="phase")
    assert not bent.is_straight and line.is_straight
    assert line.duration > 1.2 * bent.duration


def test_sampling_grid_and_shapes() -> None:
    traj = plan_joint_move([0.0, 0.0], [1.0, 2.0], v_max=2.0, a_max=4.0)
    t, q, qd, qdd = traj.sampled(250.0)
    assert np.allclose(np.diff(t), 1 / 250.0) and t[0] == 0.0
    assert t[-1] >= traj.duration > t[-2]
    assert q.shape == qd.shape == qdd.shape == (len(t), 2)
    q1, qd1, qdd1 = traj.sample(0.3)
    assert q1.shape == (2,) and qd1.shape == (2,) and qdd1.shape == (2,)
    # outside [0, T]: at rest at the end points
    qb, qdb, _ = traj.sample(np.array([-1.0, traj.duration + 5.0]))
    assert np.array_equal(qb, [[0.0, 0.0], [1.0, 2.0]]) and not qdb.any()


def test_no_motion() -> None:
    traj = plan_joint_move([0.5, 0.5], [0.5, 0.5], v_max=1.0, a_max=1.0)
    assert traj.duration == 0.0
    t, q, _, _ = traj.sampled()
    assert t.tolist() == [0.0] and q.tolist() == [[0.5, 0.5]]


def test_model_defaults_are_rated_speed_and_ramp_time() -> None:
    model = build_model(PAPER_7DOF)
    q1 = np.full(7, 0.5)
    traj = plan_joint_move(model.zero(), q1, model=model)
    rated = np.array([j.limits.velocity for j in model.joints])
    np.testing.assert_array_equal(traj.v_max, rated)
    np.testing.assert_allclose(traj.a_max, rated / DEFAULT_RAMP_TIME)
    assert traj.joint_names == model.joint_names
    # 42.26 rpm (Table 2, large joints) in rad/s
    assert traj.v_max[0] == pytest.approx(42.26 * 2 * np.pi / 60, rel=1e-4)


def test_errors() -> None:
    model = build_model(PAPER_7DOF)
    with pytest.raises(PlanningError, match=r"goal configuration: joint m1_j2 = 3 is outside its limits"):
        plan_joint_move(model.zero(), [0, 3.0, 0, 0, 0, 0, 0], model=model)
    with pytest.raises(ConfigurationError, match="q_to"):
        plan_joint_move(model.zero(), [0.0, 1.0], model=model)
    with pytest.raises(ConfigurationError, match="give v_max and a_max"):
        plan_joint_move([0.0], [1.0])
    with pytest.raises(ConfigurationError, match="v_max must be positive"):
        plan_joint_move([0.0], [1.0], v_max=0.0, a_max=1.0)
    with pytest.raises(ConfigurationError, match="a_max"):
        plan_joint_move([0.0, 0.0], [1.0, 1.0], v_max=1.0, a_max=[1.0, 2.0, 3.0])
    with pytest.raises(ConfigurationError, match="differ in shape"):
        plan_joint_move([0.0], [1.0, 2.0], v_max=1.0, a_max=1.0)
    with pytest.raises(UnknownNameError, match="one of: time, phase"):
        plan_joint_move([0.0], [1.0], v_max=1.0, a_max=1.0, sync="fast")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="finite"):
        plan_joint_move([np.nan], [1.0], v_max=1.0, a_max=1.0)
    traj = plan_joint_move([0.0], [1.0], v_max=1.0, a_max=1.0)
    with pytest.raises(ConfigurationError, match="rate_hz"):
        traj.sampled(0.0)


def test_float64_arrays_take_the_same_checks() -> None:
    """float64 arrays go straight to the compiled planner; its refusals get the same messages."""
    one, nan = np.array([1.0]), np.array([np.nan])
    with pytest.raises(ConfigurationError, match="q_from must be a 1-D array of finite joint values"):
        plan_joint_move(nan, one, v_max=one, a_max=one)
    with pytest.raises(ConfigurationError, match="v_max must be positive and finite"):
        plan_joint_move(np.zeros(1), one, v_max=np.array([-1.0]), a_max=one)
    with pytest.raises(ConfigurationError, match="a_max must be positive and finite"):
        plan_joint_move(np.zeros(1), one, v_max=one, a_max=np.array([np.inf]))
    with pytest.raises(ConfigurationError, match="differ in shape"):
        plan_joint_move(np.zeros(2), one, v_max=one, a_max=one)
    with pytest.raises(PlanningError, match=r"would take at least 1e\+300 s"):
        plan_joint_move(np.zeros(1), one, v_max=np.array([1e-300]), a_max=one)
    with pytest.raises(UnknownNameError, match="one of: time, phase"):
        plan_joint_move(np.zeros(1), one, v_max=one, a_max=one, sync=np.str_("x"))  # type: ignore[arg-type]
    # the same move from lists and from arrays; the result does not alias the caller's arrays
    q0, q1 = np.array([0.0, 0.5, -1.0]), np.array([1.0, -0.5, 2.0])
    v, a = np.array([1.0, 2.0, 1.5]), np.array([2.0, 3.0, 1.0])
    fast = plan_joint_move(q0, q1, v_max=v, a_max=a)
    slow = plan_joint_move(q0.tolist(), q1.tolist(), v_max=v.tolist(), a_max=a.tolist())
    np.testing.assert_array_equal(fast.profile, slow.profile)
    assert fast.duration == slow.duration
    q0[0] = v[0] = 9.0
    assert fast.q_from[0] == 0.0 and fast.v_max[0] == 1.0
    assert not fast.profile.flags.writeable and not fast.q_to.flags.writeable
    # strided (non-contiguous) float64 views are arrays too
    wide = np.zeros((3, 2))
    wide[:, 1] = [1.0, -0.5, 2.0]
    assert plan_joint_move(wide[:, 0], wide[:, 1], v_max=v, a_max=a).duration == pytest.approx(
        plan_joint_move(np.zeros(3), q1, v_max=v, a_max=a).duration
    )


def test_a_batch_of_configurations_is_rejected_with_or_without_a_model() -> None:
    # with a model, the batch used to reach the joint-limit check: "truth value ... is ambiguous"
    model = build_model(PAPER_6DOF)
    for m in (model, None):
        with pytest.raises(ConfigurationError, match=r"q_from must be a 1-D array .* got shape \(2, 6\)"):
            plan_joint_move(np.zeros((2, 6)), np.zeros((2, 6)), model=m, v_max=1.0, a_max=1.0)
    with pytest.raises(ConfigurationError, match="q_to must be real numbers"):
        plan_joint_move(np.zeros(6), "abc", model=model)
    with pytest.raises(ConfigurationError, match="q_from must be real numbers"):
        plan_joint_move([[0.0], [0.0, 1.0]], [0.0, 1.0], v_max=1.0, a_max=1.0)


def test_a_move_too_small_to_time_is_refused() -> None:
    # 5e-324 rad at 2 rad/s^2: D / a underflows to 0, so would the duration; sample(0) == q_from
    # and sample(T) == q_to cannot both hold for a zero-length move between different points
    for sync in ("time", "phase"):
        with pytest.raises(PlanningError, match="rounds to 0 s"):
            plan_joint_move([0.0, 0.0], [0.0, 5e-324], v_max=1.0, a_max=2.0, sync=sync)  # type: ignore[arg-type]
    assert plan_joint_move([0.0, 0.0], [0.0, 1e-300], v_max=1.0, a_max=2.0).duration > 0.0


def test_limits_too_small_for_the_move_are_a_planning_error() -> None:
    model = build_model(PAPER_6DOF)
    # 1e-300 rad/s used to divide by zero in the kernel: T**2 overflowed
    with pytest.raises(PlanningError, match=r"would take at least 3e\+299 s, more than 1e\+06 s"):
        plan_joint_move(np.zeros(6), np.full(6, 0.3), model=model, v_max=1e-300)
    with pytest.raises(PlanningError, match="more than 1e"):
        plan_joint_move([0.0], [1.0], v_max=1.0, a_max=1e-300)
    # just within MAX_DURATION: plans, and the duration is the analytic D / v + v / a
    slow = plan_joint_move([0.0], [1.0], v_max=1.0 / (MAX_DURATION - 1.0), a_max=1.0)
    assert slow.duration == pytest.approx(MAX_DURATION - 1.0 + 1.0 / (MAX_DURATION - 1.0), rel=1e-12)
    # a finite duration but a ratio that underflows (1e-200 m at 1e200 m/s^2): acceleration time 0
    for sync in ("time", "phase"):
        with pytest.raises(PlanningError, match="acceleration phase rounds to 0 s"):
            plan_joint_move([0.0], [1e-200], v_max=1e-200, a_max=1e200, sync=sync)  # type: ignore[arg-type]


def test_sampling_rate_is_bounded_and_times_must_be_real() -> None:
    traj = plan_joint_move([0.0], [1.0], v_max=2.0, a_max=4.0)  # 0.5 s up to 2 rad/s, 0.5 s down
    assert traj.duration == 1.0
    # the largest grid: MAX_SAMPLES - 2 intervals, plus the end sample
    assert len(traj.times(MAX_SAMPLES - 2)) <= MAX_SAMPLES
    with pytest.raises(ConfigurationError, match=f"more than the limit {MAX_SAMPLES}: lower rate_hz"):
        traj.times(float(MAX_SAMPLES))
    with pytest.raises(ConfigurationError, match="more than the limit"):
        traj.sampled(1e12)  # used to be a MemoryError (3.8 TiB)
    long = plan_joint_move([0.0], [1.0], v_max=1e-5, a_max=1.0)  # 1e5 s: inf samples at 1e305 Hz
    with pytest.raises(ConfigurationError, match="more than the limit"):
        long.sampled(1e305)
    # numpy scalars are rates, booleans are not
    t, _, _, _ = traj.sampled(np.float32(4.0))
    assert t.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    with pytest.raises(ConfigurationError, match="rate_hz must be a positive number, got True"):
        traj.sampled(True)
    for bad in ("x", [0.1, "x"], 1 + 2j, None, [[0.1], [0.1, 0.2]], True):
        with pytest.raises(ConfigurationError, match="sample times must be real numbers"):
            traj.sample(bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="sample times must be finite"):
        traj.sample([0.0, np.inf])
    with pytest.raises(ConfigurationError, match=r"scalar or a 1-D array, got shape \(1, 2\)"):
        traj.sample([[0.0, 0.5]])
    # integer and Fraction times are real numbers
    np.testing.assert_array_equal(traj.sample([0, 1])[0], [[0.0], [1.0]])
    assert traj.sample(np.array([Fraction(1, 2)], dtype=object))[0][0, 0] == pytest.approx(0.5)


def test_read_only_and_strided_inputs_plan_as_copies_do() -> None:
    # an IK answer's q is read-only; a column of a batch is strided: both once failed in the kernel
    model = build_model(PAPER_6DOF)
    q0 = np.zeros(6)
    q1 = np.linspace(-0.3, 0.3, 12)[::2]
    v, a = np.full(6, 0.8), np.full(6, 2.0)
    expected = plan_joint_move(q0.copy(), q1.copy(), v_max=v.copy(), a_max=a.copy())
    frozen = [x.copy() for x in (q0, q1, v, a)]
    for x in frozen:
        x.setflags(write=False)
    for args in (frozen, [q0, q1, v, a]):
        got = plan_joint_move(args[0], args[1], v_max=args[2], a_max=args[3])
        assert got.duration == expected.duration
        np.testing.assert_array_equal(
            got.sample(np.linspace(0, got.duration, 9))[0],
            expected.sample(np.linspace(0, got.duration, 9))[0],
        )
    with_model = plan_joint_move(frozen[0], frozen[1], model=model)
    assert with_model.duration == plan_joint_move(q0.copy(), q1.copy(), model=model).duration
