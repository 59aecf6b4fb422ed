"""The fused 1 kHz loop and the compiled boundary calls give the generic loop's results, bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.control import JointController, JointPID, PIDGains
from modman.errors import ConfigurationError
from modman.planning import plan_joint_move
from modman.sim import RunLog, SimConfig, SimulatedHardware, run
from modman.sim import fused as fused_module

pytest.importorskip("mujoco")
Q_GOAL = np.array([0.5, 0.6, -0.4, 0.8, 0.3, -0.5, 0.4])


class Opaque:
    """The same simulator behind a type the fused loop does not know: the generic loop runs."""

    def __init__(self, hw: SimulatedHardware) -> None:
        self._hw = hw

    def __getattr__(self, name: str) -> Any:
        return getattr(self._hw, name)

    model = property(lambda self: self._hw.model)
    period = property(lambda self: self._hw.period)
    q_true = property(lambda self: self._hw.q_true)
    qd_true = property(lambda self: self._hw.qd_true)
    tau = property(lambda self: self._hw.tau)

    def time(self) -> float:
        return self._hw.time()

    def read_encoders(self) -> np.ndarray:
        return self._hw.read_encoders()

    def write_pwm(self, duty: Any) -> None:
        self._hw.write_pwm(duty)

    def wait(self) -> None:
        self._hw.wait()


def same_log(a: RunLog, b: RunLog) -> None:
    for name in ("t", "q_ref", "qd_ref", "q_meas", "pwm", "q", "qd", "tau"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def pair(codes: str = PAPER_7DOF, config: SimConfig | None = None, seed: int = 3, **ctrl: Any) -> list[Any]:
    model = build_model(codes)
    out = []
    for _ in range(2):
        hw = SimulatedHardware(model, config=config, seed=seed)
        out.append((hw, JointController.for_model(model, **ctrl)))
    return out


def test_fused_equals_generic_across_runs_holds_and_noise_blocks(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fused_module, "NOISE_BLOCK", 97)  # many block boundaries in a short run
    (hw_f, c_f), (hw_g, c_g) = pair(config=SimConfig(encoder_noise=3e-5))
    assert fused_module.supports(hw_f, c_f) and not fused_module.supports(Opaque(hw_g), c_g)
    model = hw_f.model
    go = plan_joint_move(model.zero(), Q_GOAL, model=model)
    back = plan_joint_move(Q_GOAL, 0.5 * Q_GOAL, model=model)
    # the controller and the hardware carry their state from run to run
    for traj, duration in ((None, 0.05), (go, None), (back, 0.4), (None, 0.3)):
        a = run(hw_f, c_f, traj, duration=duration, settle=0.2)
        b = run(Opaque(hw_g), c_g, traj, duration=duration, settle=0.2)  # type: ignore[arg-type]
        same_log(a, b)
        assert a.wall_time > 0.0
    assert hw_f.time() == hw_g.time()
    for name in ("q_true", "qd_true", "tau", "pwm"):
        np.testing.assert_array_equal(getattr(hw_f, name), getattr(hw_g, name), err_msg=name)
    assert c_f.state == c_g.state == "tracking"
    for name in ("reference", "reference_velocity"):
        np.testing.assert_array_equal(getattr(c_f, name), getattr(c_g, name))
    np.testing.assert_array_equal(c_f.pid.integral, c_g.pid.integral)
    np.testing.assert_array_equal(c_f.velocity, c_g.velocity)
    a_s, b_s = c_f.loop_state, c_g.loop_state
    np.testing.assert_array_equal(a_s.x, b_s.x)
    assert a_s[1:] == b_s[1:]
    # the encoder generators are in the same place: the next readings agree too
    np.testing.assert_array_equal(hw_f.read_encoders(), hw_g.read_encoders())


@pytest.mark.parametrize("config", [SimConfig(compliance=False, substeps=1), SimConfig(encoder_noise=0.0)])
def test_fused_equals_generic_rigid_and_noiseless(config: SimConfig) -> None:
    (hw_f, c_f), (hw_g, c_g) = pair(PAPER_6DOF, config=config)
    traj = plan_joint_move(np.zeros(6), Q_GOAL[:6], model=hw_f.model)
    same_log(run(hw_f, c_f, traj, settle=0.1), run(Opaque(hw_g), c_g, traj, settle=0.1))  # type: ignore[arg-type]


def test_a_fault_in_the_fused_loop_is_the_generic_fault() -> None:
    model = build_model(PAPER_6DOF)
    logs, ctrls = [], []
    for wrap in (False, True):
        hw = SimulatedHardware(model, seed=1)
        pid = JointPID(PIDGains.for_model(model))
        base = JointController.for_model(model)
        # overspeed at 5 % of the speed limit: the move faults soon after it starts
        ctrl = JointController(
            pid, lower=model.lower, upper=model.upper, v_max=base.v_max, a_max=base.a_max, overspeed=0.05
        )
        traj = plan_joint_move(np.zeros(6), Q_GOAL[:6], model=model)
        logs.append(run(Opaque(hw) if wrap else hw, ctrl, traj, settle=0.1))  # type: ignore[arg-type]
        ctrls.append(ctrl)
    same_log(*logs)
    assert ctrls[0].state == ctrls[1].state == "fault"
    assert ctrls[0].fault == ctrls[1].fault and "moves at" in (ctrls[0].fault or "")


def test_an_estopped_controller_ignores_the_trajectory_in_both_loops() -> None:
    (hw_f, c_f), (hw_g, c_g) = pair(PAPER_6DOF)
    traj = plan_joint_move(np.zeros(6), Q_GOAL[:6], model=hw_f.model)
    for c in (c_f, c_g):
        c.estop()
    a = run(hw_f, c_f, traj, settle=0.0)
    same_log(a, run(Opaque(hw_g), c_g, traj, settle=0.0))  # type: ignore[arg-type]
    assert c_f.state == "estop" and np.abs(a.q[-1]).max() < 1e-2  # type: ignore[index]


def test_feedforward_controllers_take_the_generic_loop() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, seed=0)
    ctrl = JointController.for_model(model, gravity_compensation=True)
    assert not fused_module.supports(hw, ctrl)
    log = run(hw, ctrl, duration=0.05)
    assert len(log.t) == 50 and np.abs(log.error).max() < 1e-3


def test_a_diverged_simulation_is_an_error_in_the_fused_loop() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, seed=0)
    hw.physics.mj_data.qpos[:] = np.nan
    with pytest.raises(ConfigurationError, match="finite"):
        run(hw, JointController.for_model(model), duration=0.01)


def test_the_compiled_single_calls_equal_the_models_numpy_path() -> None:
    """One reading / one torque of all joints (the kernels) equals the batched numpy expressions:
    the readings bit for bit (the same draws), the torques to rounding."""
    model = build_model(PAPER_7DOF)
    hw = SimulatedHardware(model, seed=9, config=SimConfig(encoder_noise=5e-5))
    enc, act = hw.encoder, hw.actuator
    twin = type(enc)(resolution=enc.resolution, noise_std=enc.noise_std, rng=np.random.default_rng(4))
    enc = type(enc)(resolution=enc.resolution, noise_std=enc.noise_std, rng=np.random.default_rng(4))
    rng = np.random.default_rng(0)
    for _ in range(300):
        q = rng.uniform(-3.0, 3.0, model.dof)
        np.testing.assert_array_equal(enc.read(q), twin.read(q[None])[0])  # (n,): the kernel
        u, qd = rng.uniform(-1.3, 1.3, model.dof), rng.uniform(-2.0, 2.0, model.dof)
        for friction in (False, True):
            # the numpy expression groups the constants differently: equal to rounding
            np.testing.assert_allclose(
                act.torque(u, qd, friction=friction),
                act.torque(u[None], qd[None], friction=friction)[0],
                rtol=1e-14,
                atol=1e-12,
            )
    pwm = hw.pwm
    for bad in (np.full(model.dof, np.nan), np.zeros(model.dof + 1), [True] * model.dof, "abc"):
        with pytest.raises(ConfigurationError, match="PWM duty"):
            hw.write_pwm(bad)
    np.testing.assert_array_equal(hw.pwm, pwm)  # a rejected write changes nothing


def test_the_fused_loop_refuses_a_bad_command_before_the_first_period() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, seed=0)
    ctrl = JointController.for_model(model)
    q = np.zeros((50, 6))
    q[20, 3] = np.nan
    for bad, match in ((q, "finite"), (np.zeros((50, 5)), r"\(N, 6\)"), (np.zeros(6), r"\(N, 6\)")):
        with pytest.raises(ConfigurationError, match=match):
            fused_module.run_fused(hw, ctrl, bad)
    assert hw.time() == 0.0 and ctrl.state == "idle"


def test_record_periods_refuses_what_a_loop_cannot_have_done() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, seed=0)
    ok = np.zeros(6)
    for kw, match in (
        ({"periods": -1}, "periods"),
        ({"periods": 2.0}, "periods"),
        ({"periods": True}, "periods"),
        ({"periods": 1, "pwm": np.zeros(5)}, r"pwm must have shape \(6,\)"),
        ({"periods": 1, "tau": np.full(6, np.nan)}, "tau must be finite"),
    ):
        args = {"pwm": ok, "tau": ok} | kw
        with pytest.raises(ConfigurationError, match=match):
            hw.record_periods(**args)  # type: ignore[arg-type]
    assert hw.ticks == 0
    hw.record_periods(np.int64(3), pwm=np.full(6, 2.0), tau=np.arange(6.0))
    assert hw.ticks == 3 and hw.time() == pytest.approx(3e-3)
    np.testing.assert_array_equal(hw.pwm, np.ones(6))  # the driver clips
    np.testing.assert_array_equal(hw.tau, np.arange(6.0))
