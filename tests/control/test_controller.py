"""The joint controller's safety layer, and closed-loop runs against pinocchio's arm dynamics."""

from __future__ import annotations

import math

import hypothesis.extra.numpy as hnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_7DOF, build_model
from modman.control import ActuatorModel, Encoder, JointController, JointPID, Motion
from modman.errors import ConfigurationError
from modman.planning import DEFAULT_RAMP_TIME, joint_limits, plan_joint_move
from modman.statics import gravity_torques
from tests.control.plants import PinocchioArm

DT = 1e-3
MODEL = build_model(PAPER_7DOF)
# a pose and a move that stay within the drives' peak torques (the shoulder carries up to 125 Nm of
# gravity on its own in this arm)
Q_HOME = np.array([0.0, 0.4, 0.0, 0.9, 0.0, 0.5, 0.0])
Q_GOAL = np.array([0.8, 0.1, -0.4, 1.4, 0.5, -0.3, 0.6])


def test_a_planned_move_passes_through_unchanged() -> None:
    ctrl = JointController.for_model(MODEL)
    traj = plan_joint_move(Q_HOME, Q_GOAL, model=MODEL)
    t, q, _, _ = traj.sampled(1000.0)
    for k in range(len(t)):
        ctrl.step(t[k], q[k], q[k])
        assert np.array_equal(ctrl.reference, q[k])
    assert ctrl.state == "tracking"


def test_a_jump_in_the_commands_becomes_a_ramp_within_the_limits() -> None:
    ctrl = JointController.for_model(MODEL)
    v_max, a_default = joint_limits(MODEL)
    a_max = 2.0 * a_default
    ctrl.step(0.0, Q_HOME)
    refs, vels = [Q_HOME.copy()], [np.zeros(7)]
    for k in range(1, 3000):
        ctrl.step(k * DT, refs[-1], Q_GOAL)  # the joints follow the reference exactly
        refs.append(ctrl.reference)
        vels.append(ctrl.reference_velocity)
    r = np.array(refs)
    v = np.diff(r, axis=0) / DT
    assert np.all(np.abs(v) <= v_max * (1 + 1e-9))
    assert np.all(np.abs(np.diff(v, axis=0)) <= a_max * DT * (1 + 1e-6))
    np.testing.assert_array_equal(r[-1], Q_GOAL)
    # no overshoot past the target on any joint, beyond a fraction of an encoder count (the
    # discrete braking lands within a_max dt^2 of it)
    lo, hi = np.minimum(Q_HOME, Q_GOAL), np.maximum(Q_HOME, Q_GOAL)
    slack = a_max * DT**2
    assert np.all(r >= lo - slack) and np.all(r <= hi + slack)


def test_commands_beyond_the_limits_are_clipped() -> None:
    ctrl = JointController.for_model(MODEL)
    ctrl.step(0.0, MODEL.zero())
    cmd = MODEL.zero()
    cmd[1] = 3.0  # m1_j2's range is +-2.0944
    for k in range(1, 2000):
        ctrl.step(k * DT, ctrl.reference, cmd)
        assert ctrl.reference[1] <= MODEL.upper[1]
    assert ctrl.reference[1] == MODEL.upper[1]


def test_watchdog_brakes_and_holds_when_commands_stop() -> None:
    ctrl = JointController.for_model(MODEL, watchdog_timeout=0.05)
    traj = plan_joint_move(Q_HOME, Q_GOAL, model=MODEL)
    a_max = 2.0 * joint_limits(MODEL)[1]
    ctrl.step(0.0, Q_HOME)
    stop = 0.3  # commands stop arriving mid-move
    states, refs = [], []
    for k in range(1, 1500):
        t = k * DT
        cmd = traj.sample(t)[0] if t < stop else None
        ctrl.step(t, ctrl.reference, cmd)
        states.append(ctrl.state)
        refs.append(ctrl.reference)
    assert states[int((stop + 0.04) / DT)] == "tracking" and states[int((stop + 0.06) / DT)] == "hold"
    r = np.array(refs)
    acc = np.diff(r, 2, axis=0) / DT**2
    assert np.all(np.abs(acc) <= a_max * (1 + 1e-6))
    assert np.array_equal(r[-1], r[-200])  # at rest, holding
    assert not np.allclose(r[-1], Q_GOAL, atol=0.05)  # stopped short of the goal, not jumped there


def test_a_bad_clock_is_refused_and_the_watchdog_still_holds() -> None:
    ctrl = JointController.for_model(MODEL, watchdog_timeout=0.05)
    q = MODEL.zero()
    ctrl.step(0.0, q, q)
    for bad, match in ((math.nan, "finite"), (math.inf, "finite"), ("0.1", "number"), (True, "number")):
        with pytest.raises(ConfigurationError, match=match):
            ctrl.step(bad, q, q + 1e-3)  # type: ignore[arg-type]
    ctrl.step(0.01, q, q)
    with pytest.raises(ConfigurationError, match="ran backwards"):
        ctrl.step(0.005, q)
    for t in (0.02, 0.1, 1.0):  # the refused steps left the watchdog working
        ctrl.step(t, q)
    assert ctrl.state == "hold"
    ctrl.step(np.float64(1.5), q)  # numpy scalars are numbers too
    ctrl.reset(q)
    ctrl.step(0.0, q)  # reset() restarts the clock


def test_estop_ignores_commands_until_release() -> None:
    ctrl = JointController.for_model(MODEL)
    ctrl.step(0.0, Q_HOME)
    ctrl.estop()
    for k in range(1, 100):
        ctrl.step(k * DT, Q_HOME, Q_GOAL)
    assert ctrl.state == "estop"
    np.testing.assert_array_equal(ctrl.reference, Q_HOME)
    ctrl.release()
    assert ctrl.state == "idle"
    for k in range(100, 3000):
        ctrl.step(k * DT, ctrl.reference, Q_GOAL)
    assert ctrl.state == "tracking"
    np.testing.assert_array_equal(ctrl.reference, Q_GOAL)


def test_faults_on_a_measured_limit_or_overspeed() -> None:
    ctrl = JointController.for_model(MODEL)
    ctrl.step(0.0, MODEL.zero())
    beyond = MODEL.zero()
    beyond[3] = MODEL.upper[3] + 0.05
    ctrl.step(DT, beyond, MODEL.zero())
    assert ctrl.state == "fault" and ctrl.fault is not None
    assert ctrl.fault.startswith("m4_j1 at 2.1444 is beyond its limits")
    ctrl.step(2 * DT, MODEL.zero(), Q_GOAL)  # latched: commands are ignored
    assert ctrl.state == "fault"
    ctrl.release()
    assert ctrl.state == "idle" and ctrl.fault is None

    fast = JointController.for_model(MODEL)
    fast.step(0.0, MODEL.zero())
    for k in range(1, 50):  # the measurement runs away at 20 rad/s (limit 10.8)
        q = MODEL.zero()
        q[6] = 20.0 * k * DT
        fast.step(k * DT, q, MODEL.zero())
    assert fast.state == "fault" and fast.fault is not None and "m6_j2 moves at" in fast.fault


def run_arm(ctrl: JointController, traj: object, duration: float) -> dict[str, np.ndarray]:
    """Closed loop at 1 kHz: encoder -> controller -> actuator -> pinocchio dynamics."""
    act = ActuatorModel.for_model(MODEL)
    arm = PinocchioArm(MODEL, act)
    enc = Encoder.for_model(MODEL)
    arm.q = traj.q_from.copy()  # type: ignore[attr-defined]
    out: dict[str, list[np.ndarray]] = {"q": [], "ref": [], "pwm": [], "integral": []}
    for k in range(int(duration / DT)):
        t = k * DT
        pwm = ctrl.step(t, enc.read(arm.q), traj.sample(t)[0])  # type: ignore[attr-defined]
        arm.advance(pwm, DT)
        out["q"].append(arm.q.copy())
        out["ref"].append(traj.sample(t + DT)[0])  # type: ignore[attr-defined]
        out["pwm"].append(pwm)
        out["integral"].append(ctrl.pid.integral)
    return {k: np.array(v) for k, v in out.items()}


def test_tracks_a_trapezoidal_move_on_the_rigid_arm() -> None:
    traj = plan_joint_move(Q_HOME, Q_GOAL, model=MODEL)  # 1.1 rad on the first joint at rated speed
    errors = {}
    for feedforward in (False, True):
        ctrl = JointController.for_model(
            MODEL, gravity_compensation=feedforward, velocity_feedforward=feedforward
        )
        run = run_arm(ctrl, traj, traj.duration + 0.6)
        errors[feedforward] = np.abs(run["ref"] - run["q"]).max()
        # 0.6 s after the end, within 0.01 deg of the goal
        assert np.abs(run["q"][-1] - Q_GOAL).max() < math.radians(0.01)
        assert np.abs(run["pwm"]).max() < 1.0  # this move stays within the drives
    # Stated tracking errors: the paper's PID alone lags by up to 0.05 rad (the base joint, 11 kg m^2
    # with the arm stretched, at its rated speed); gravity and back-EMF feed-forward cut that to
    # below 0.03 rad (what remains is the uncompensated inertia).
    assert errors[False] < 0.05
    assert errors[True] < 0.03 and errors[True] < 0.7 * errors[False]


def test_gravity_compensation_takes_the_load_off_the_integral() -> None:
    traj = plan_joint_move(Q_HOME, Q_HOME, model=MODEL)
    hold = JointController.for_model(MODEL)
    plain = run_arm(hold, traj, 1.0)
    comp = run_arm(JointController.for_model(MODEL, gravity_compensation=True), traj, 1.0)
    act = ActuatorModel.for_model(MODEL)
    # pinocchio's gravity, through the inverse actuator model, is what the integral must supply
    tau_g = PinocchioArm(MODEL, act).gravity(Q_HOME)
    np.testing.assert_allclose(gravity_torques(MODEL, Q_HOME), tau_g, atol=1e-9)
    duty_g = act.pwm_for_torque(tau_g)
    assert np.abs(duty_g).max() > 0.05
    np.testing.assert_allclose(plain["integral"][-1], duty_g, atol=0.01)
    assert np.abs(comp["integral"][-1]).max() < 0.01
    # and the arm sags much less when the controller starts
    sag_plain = np.abs(plain["q"] - Q_HOME).max()
    sag_comp = np.abs(comp["q"] - Q_HOME).max()
    assert sag_comp < 0.2 * sag_plain


def test_reset_with_the_integrals_that_hold_the_arm() -> None:
    # a second controller takes over the loaded arm from the first, with its integrals: no sag
    traj = plan_joint_move(Q_HOME, Q_HOME, model=MODEL)
    first = JointController.for_model(MODEL)
    run_arm(first, traj, 1.0)
    held = first.pid.integral
    assert np.abs(held).max() > 0.05
    act = ActuatorModel.for_model(MODEL)
    for integral, max_sag in ((held, 2e-4), (None, None)):
        ctrl = JointController.for_model(MODEL)
        ctrl.reset(Q_HOME, integral=integral)
        assert ctrl.state == "idle" and np.array_equal(
            ctrl.pid.integral, held if integral is not None else 0 * held
        )
        arm = PinocchioArm(MODEL, act)
        arm.q = Q_HOME.copy()
        sag = 0.0
        for k in range(300):
            arm.advance(ctrl.step(k * DT, arm.q), DT)
            sag = max(sag, float(np.abs(arm.q - Q_HOME).max()))
        if max_sag is not None:
            assert sag < max_sag
        else:
            assert sag > 5 * 2e-4  # without them the arm sags before the integrators catch up


def test_errors() -> None:
    ctrl = JointController.for_model(MODEL)
    with pytest.raises(ConfigurationError, match=r"q_meas must have shape \(7,\)"):
        ctrl.step(0.0, np.zeros(6))
    with pytest.raises(ConfigurationError, match="finite"):
        ctrl.step(0.0, MODEL.zero(), np.full(7, np.nan))
    with pytest.raises(ConfigurationError, match="watchdog_timeout"):
        JointController.for_model(MODEL, watchdog_timeout=0.0)
    assert DEFAULT_RAMP_TIME > 0


def controller(**kw: object) -> JointController:
    args: dict[str, object] = {"lower": MODEL.lower, "upper": MODEL.upper, "v_max": 1.0, "a_max": 1.0} | kw
    gains = JointController.for_model(MODEL).pid.gains
    return JointController(JointPID(gains, dt=DT), **args)  # type: ignore[arg-type]


def state_of(ctrl: JointController) -> tuple[object, ...]:
    s = ctrl.loop_state
    return (ctrl.state, s.mode, s.t_last, s.last_command, s.started, s.fault, s.x.copy())


def same_state(a: tuple[object, ...], b: tuple[object, ...]) -> None:
    assert a[:6] == b[:6]
    np.testing.assert_array_equal(a[6], b[6])  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "duty", [np.zeros(3), np.full(7, np.nan), np.full(7, np.inf), "abc", None, np.zeros((2, 7))]
)
def test_a_bad_feedforward_duty_is_refused_and_changes_nothing(duty: object) -> None:
    """A (3,) duty would be read out of bounds by the compiled period, a NaN one would be the PWM."""
    ff = {"duty": np.zeros(7)}
    ctrl = controller(feedforward=lambda q, v: ff["duty"])
    ctrl.step(0.0, Q_HOME, Q_HOME)
    ctrl.step(0.001, Q_HOME, Q_GOAL)
    before = state_of(ctrl)
    ff["duty"] = duty  # type: ignore[assignment]
    with pytest.raises(ConfigurationError, match="feedforward duty"):
        ctrl.step(0.002, Q_HOME + 0.01, Q_HOME)
    same_state(before, state_of(ctrl))
    fresh = controller(feedforward=lambda q, v: duty)
    before = state_of(fresh)
    with pytest.raises(ConfigurationError, match="feedforward duty"):
        fresh.step(0.0, Q_HOME, Q_GOAL)  # the first period initialises the state: undone too
    same_state(before, state_of(fresh))


def test_a_feedforward_list_is_a_duty() -> None:
    ctrl = controller(feedforward=lambda q, v: [0.1] * 7)
    a = ctrl.step(0.0, Q_HOME, Q_HOME)
    b = controller().step(0.0, Q_HOME, Q_HOME)
    np.testing.assert_allclose(a - b, 0.1)


def test_a_rejected_first_command_leaves_the_controller_fresh() -> None:
    ctrl = controller()
    before = state_of(ctrl)
    with pytest.raises(ConfigurationError, match="q_ref"):
        ctrl.step(0.0, Q_HOME, [1.0, 2.0])
    same_state(before, state_of(ctrl))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"watchdog_timeout": True}, "watchdog_timeout"),
        ({"overspeed": "2"}, "overspeed"),
        ({"limit_margin": np.nan}, "limit_margin"),
        ({"lower": [0.0, 0.0, 0.0]}, "lower"),
        ({"lower": "abc"}, "lower"),
        ({"v_max": np.ones((2, 7))}, "v_max"),
        ({"v_max": (2, 6)}, "v_max"),
        ({"a_max": {"a": 1}}, "a_max"),
        ({"joint_names": 5}, "joint_names"),
        ({"joint_names": "abcdefg"}, "joint_names"),
        ({"joint_names": [1, 2, 3, 4, 5, 6, 7]}, "joint_names"),
        ({"feedforward": 3}, "feedforward"),
        ({"brake_slew": 0.0}, "brake_slew"),
        ({"brake_slew": True}, "brake_slew"),
    ],
)
def test_bad_constructor_arguments(kw: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        controller(**kw)


def test_limits_may_be_a_scalar_or_one_per_joint() -> None:
    np.testing.assert_array_equal(controller(v_max=[2.0]).v_max, np.full(7, 2.0))
    np.testing.assert_array_equal(controller(v_max=np.arange(1, 8)).v_max, np.arange(1.0, 8.0))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"accel_factor": "x"}, "accel_factor"),
        ({"accel_factor": True}, "accel_factor"),
        ({"payload_kg": "x", "gravity_compensation": True}, "payload_kg"),
        ({"payload_kg": np.nan}, "payload_kg"),  # refused even without gravity compensation
        ({"payload_kg": -1.0}, "payload_kg"),
        ({"gains": {"kp": 1.0}}, "gains must be PIDGains"),
        ({"dt": True}, "dt"),
    ],
)
def test_bad_for_model_arguments(kw: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        JointController.for_model(MODEL, **kw)  # type: ignore[arg-type]


def test_the_pid_and_the_model_must_be_what_they_say() -> None:
    with pytest.raises(ConfigurationError, match="JointPID"):
        JointController("x", lower=0, upper=1, v_max=1, a_max=1)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="Model"):
        JointController.for_model("abc")  # type: ignore[arg-type]


def test_the_state_is_one_value_a_twin_continues_from() -> None:
    """Through commands, a watchdog hold, an e-stop and a release: a controller restored from
    another's :attr:`loop_state` gives the same duties and modes from then on."""
    ctrl = JointController.for_model(MODEL, watchdog_timeout=0.02)
    traj = plan_joint_move(Q_HOME, Q_GOAL, model=MODEL)
    rng = np.random.default_rng(5)

    def inputs(k: int) -> tuple[float, np.ndarray, np.ndarray | None]:
        t = k * DT
        y = traj.sample(t)[0] + rng.normal(0.0, 1e-4, 7)
        return t, y, (None if 150 <= k < 250 else traj.sample(t)[0])

    for k in range(120):
        ctrl.step(*inputs(k))
    saved = ctrl.loop_state
    assert not saved.x.flags.writeable and saved.started and ctrl.state == "tracking"
    twin = JointController.for_model(MODEL, watchdog_timeout=0.02)
    twin.restore(saved)
    modes = set()
    for k in range(120, 400):
        if k == 300:
            ctrl.estop(), twin.estop()
        if k == 350:
            ctrl.release(), twin.release()
        args = inputs(k)
        np.testing.assert_array_equal(ctrl.step(*args), twin.step(*args))
        assert ctrl.state == twin.state
        modes.add(ctrl.state)
    assert modes == {"tracking", "hold", "estop"}
    np.testing.assert_array_equal(ctrl.loop_state.x, twin.loop_state.x)
    assert not np.array_equal(saved.x, ctrl.loop_state.x)  # the value taken is not aliased


def test_restore_refuses_what_is_not_a_state_of_this_controller() -> None:
    ctrl = JointController.for_model(MODEL)
    good = ctrl.loop_state
    for bad, match in (
        ((good.x, 0, 0.0, 0.0, True, None), "LoopState"),
        (good._replace(x=np.zeros((8, 6))), r"x must have shape \(8, 7\)"),
        (good._replace(x=np.full((8, 7), np.nan)), "finite"),
        (good._replace(mode=5), "mode must be an integer in"),
        (good._replace(mode=True), "mode must be an integer"),
        (good._replace(t_last="0"), "t_last"),
        (good._replace(started=1), "started must be true or false"),
        (good._replace(fault=3), "fault must be a string"),
    ):
        with pytest.raises(ConfigurationError, match=match):
            ctrl.restore(bad)  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(
    x=hnp.arrays(np.float64, (8, 7), elements=st.floats(-3.0, 3.0)),
    y=hnp.arrays(np.float64, (7,), elements=st.floats(-3.0, 3.0)),
    cmd=hnp.arrays(np.float64, (7,), elements=st.floats(-3.0, 3.0)),
    mode=st.integers(0, 4),
    started=st.booleans(),
    has_cmd=st.booleans(),
    dt_since=st.floats(0.0, 0.2),
)
def test_the_period_kernel_is_pure_and_may_run_in_place(
    x: np.ndarray, y: np.ndarray, cmd: np.ndarray, mode: int, started: bool, has_cmd: bool, dt_since: float
) -> None:
    """``state' = step(params, state, inputs)``: the input state is not touched when the output is
    another array, and writing the output over the input (the fused loop) gives the same state."""
    from modman.control import _kernels

    ctrl = JointController.for_model(MODEL)
    p = ctrl.params
    par = p.rows.copy()
    x_in = x.copy()
    out = np.full((8, 7), np.nan)
    t = 1.0
    args = (par, p.dt, p.watchdog_timeout)
    a = _kernels.controller_period(
        *args, x_in, mode, t - dt_since, started, t, y, cmd, has_cmd, np.zeros(7), out
    )
    np.testing.assert_array_equal(x_in, x)  # pure
    b = _kernels.controller_period(
        *args, x_in, mode, t - dt_since, started, t, y, cmd, has_cmd, np.zeros(7), x_in
    )
    assert a == b
    np.testing.assert_array_equal(out, x_in)
    assert np.all(np.abs(out[7]) <= 1.0)  # the duty row is saturated


def test_a_stop_slews_the_duty_and_tracking_does_not() -> None:
    """Out of ``tracking`` the duty moves by exactly ``brake_slew * dt`` per period towards what
    the PID asks (here far beyond saturation), so every stop ramps the PWM; tracking steps."""
    slew = 40.0 * DT  # the default, 0.04 per 1 ms period
    for stop in ("estop", "idle"):
        ctrl = JointController.for_model(MODEL)
        ctrl.step(0.0, Q_HOME)
        if stop == "estop":
            ctrl.estop()
        # measured far below the reference: the PID asks for far more than full duty at once
        duties = [ctrl.step(k * DT, Q_HOME - 0.5) for k in range(1, 40)]
        steps = np.diff(np.vstack([np.zeros(7), *duties]), axis=0)
        np.testing.assert_allclose(steps[:20], slew, rtol=1e-12)  # 20 x 0.04 = 0.8, then 1.0
        np.testing.assert_allclose(duties[-1], 1.0)
    ctrl = JointController.for_model(MODEL)
    ctrl.step(0.0, Q_HOME, Q_HOME)
    assert np.all(np.abs(ctrl.step(DT, Q_HOME - 0.5, Q_HOME)) == 1.0)  # tracking: a full step


def test_reset_continues_a_motion_where_it_was() -> None:
    """Given the old reference, its speed, the filtered speed, the last reading and the duty, a
    controller braking from them continues the ramp: one e-stop period by hand."""
    ctrl = JointController.for_model(MODEL)
    rng = np.random.default_rng(3)
    ref, rv, v = Q_HOME + rng.uniform(-0.1, 0.1, 7), rng.uniform(-0.5, 0.5, 7), rng.uniform(-0.5, 0.5, 7)
    u0 = rng.uniform(-0.5, 0.5, 7)
    q_prev = Q_HOME - v * DT
    ctrl.reset(
        Q_HOME, motion=Motion(reference=ref, reference_velocity=rv, velocity=v, previous=q_prev, duty=u0)
    )
    ctrl.estop()
    u = ctrl.step(1.0, Q_HOME)
    a = ctrl.a_max * DT
    rv_next = np.clip(0.0, rv - a, rv + a)  # braking towards rest at the acceleration limit
    np.testing.assert_allclose(ctrl.reference_velocity, rv_next, rtol=1e-12)
    np.testing.assert_allclose(ctrl.reference, ref + rv_next * DT, rtol=1e-12)
    assert np.all(np.abs(u - u0) <= 40.0 * DT + 1e-12)
    # the speed estimate went on from v (the reading moved by v dt): EWMA of v and v is v
    np.testing.assert_allclose(ctrl.velocity, v, rtol=1e-9, atol=1e-12)
    good = {"reference": ref, "reference_velocity": rv, "velocity": v, "previous": q_prev, "duty": u0}
    for bad in good:
        with pytest.raises(ConfigurationError, match=f"motion.{bad} must have shape"):
            ctrl.reset(Q_HOME, motion=Motion(**{**good, bad: np.zeros(len(Q_HOME) + 1)}))
    with pytest.raises(ConfigurationError, match="motion must be a Motion"):
        ctrl.reset(Q_HOME, motion=good)  # type: ignore[arg-type]
