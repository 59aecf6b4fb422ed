"""SimulatedHardware behind the Hardware boundary: encoders, PWM, actuator torque, reproducibility."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model
from modman.control import ActuatorModel
from modman.errors import ConfigurationError
from modman.sim import Hardware, Instrumented, SimConfig, SimulatedHardware

pytest.importorskip("mujoco")
STEP = math.radians(0.002)  # Table 2's stated resolution


def test_implements_the_boundary() -> None:
    hw = SimulatedHardware(build_model(PAPER_6DOF))
    assert isinstance(hw, Hardware) and isinstance(hw, Instrumented)
    assert hw.period == 1e-3 and hw.time() == 0.0
    hw.wait()
    hw.wait()
    assert hw.time() == pytest.approx(2e-3)


def test_encoders_are_quantised_at_the_stated_resolution() -> None:
    model = build_model(PAPER_6DOF)
    q0 = np.array([0.1234567, -0.7654321, 0.5, 1.0, -0.3, 0.25])
    hw = SimulatedHardware(model, q0=q0, config=SimConfig(encoder_noise=0.0))
    y = hw.read_encoders()
    counts = y / STEP
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    np.testing.assert_allclose(y, np.round(hw.q_true / STEP) * STEP, atol=1e-12)
    assert np.abs(y - hw.q_true).max() <= STEP / 2 + 1e-12


def test_noise_is_seeded() -> None:
    model = build_model(PAPER_6DOF)
    q0 = np.full(6, 0.3)

    def readings(seed: int) -> np.ndarray:
        hw = SimulatedHardware(model, q0=q0, seed=seed, config=SimConfig(encoder_noise=3 * STEP))
        return np.array([hw.read_encoders() for _ in range(50)])

    a, b, c = readings(1), readings(1), readings(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert 1.5 * STEP < np.std(a - a.mean(axis=0)) < 4.5 * STEP  # 3 steps of noise, quantised


def test_pwm_is_clipped_and_checked() -> None:
    hw = SimulatedHardware(build_model(PAPER_6DOF))
    hw.write_pwm([2.0, -3.0, 0.5, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(hw.pwm, [1.0, -1.0, 0.5, 0.0, 0.0, 0.0])
    with pytest.raises(ConfigurationError, match="6 finite values"):
        hw.write_pwm([0.1, 0.2])
    with pytest.raises(ConfigurationError, match="finite"):
        hw.write_pwm([np.nan] * 6)


def test_the_actuator_model_drives_the_physics() -> None:
    """At rest, full PWM gives the actuator's stall torque; the joint then accelerates by tau / J."""
    model = build_model("00010-11111-00101")  # a vertical axis: no gravity torque
    hw = SimulatedHardware(model, config=SimConfig(compliance=False, friction=False, encoder_noise=0.0))
    act = ActuatorModel.for_model(model)
    hw.write_pwm([1.0])
    hw.wait()
    assert hw.tau[0] == pytest.approx(act.peak_torque[0], rel=1e-9)  # the driver's current limit
    # one period of stall torque: qd = tau dt / (armature + link inertia about the axis)
    import mujoco

    m, d = hw.physics.mj_model, hw.physics.mj_data
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    assert M[0, 0] > act.armature[0]
    assert hw.qd_true[0] == pytest.approx(act.peak_torque[0] * 1e-3 / M[0, 0], rel=2e-2)


def test_brakes_and_reset() -> None:
    model = build_model(PAPER_6DOF)
    q0 = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 0.0])
    hw = SimulatedHardware(model, q0=q0)
    for _ in range(300):
        hw.wait()  # no torque: the arm falls
    assert np.abs(hw.q_true - q0).max() > 0.05
    hw.reset(q0)
    hw.set_brakes(True)
    for _ in range(300):
        hw.wait()
    assert np.abs(hw.q_true - q0).max() < 2e-3
