"""SimulatedHardware behind the Hardware boundary: encoders, PWM, actuator torque, reproducibility."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.control import ActuatorModel
from modman.errors import ConfigurationError
from modman.sim import Hardware, Instrumented, SimConfig, SimulatedHardware
from modman.sim.simulated import LIMIT_SLACK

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


@pytest.mark.parametrize(
    ("duty", "message"),
    [
        ("abc", "PWM duty must be 6 finite values, got 'abc'"),
        ([[0.1, 0.2], [0.3]], "PWM duty must be 6 finite values"),
        (None, "PWM duty must be 6 finite values"),
        (np.full(6, np.inf, dtype=np.float32), "6 finite values"),
    ],
)
def test_pwm_that_is_no_numbers_is_a_configuration_error(duty: object, message: str) -> None:
    hw = SimulatedHardware(build_model(PAPER_6DOF))
    hw.write_pwm(np.full(6, 0.25, dtype=np.float32))  # other dtypes are converted
    np.testing.assert_array_equal(hw.pwm, np.full(6, 0.25))
    with pytest.raises(ConfigurationError, match=message):
        hw.write_pwm(duty)  # type: ignore[arg-type]
    np.testing.assert_array_equal(hw.pwm, np.full(6, 0.25))  # the held duty is kept


def test_brakes_take_bools_only() -> None:
    hw = SimulatedHardware(build_model(PAPER_6DOF))
    mask = [True, False, True, False, False, True]
    hw.set_brakes(mask)
    np.testing.assert_array_equal(hw.physics.brakes, mask)
    hw.set_brakes(np.bool_(False))
    assert not hw.physics.brakes.any()
    hw.set_brakes(np.ones(6, dtype=bool))
    assert hw.physics.brakes.all()
    hw.set_brakes(np.array(False))  # a 0-d bool array is a scalar
    assert not hw.physics.brakes.any()
    for bad, message in [
        ([True] * 3, r"brakes must be a bool or 6 bools, got shape \(3,\) of bool"),
        ("no", "brakes must be a bool or 6 bools, got 'no'"),
        (1, "got 1"),
        ([1, 0, 1, 0, 0, 1], r"got shape \(6,\) of int64"),
        (np.ones((2, 6), dtype=bool), r"got shape \(2, 6\)"),
        ([[True], [False, True]], "brakes must be a bool or 6 bools"),
    ]:
        with pytest.raises(ConfigurationError, match=message):
            hw.set_brakes(bad)  # type: ignore[arg-type]
        assert not hw.physics.brakes.any(), bad  # a rejected command changes nothing


def test_reset_rejects_positions_outside_the_limits() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model)
    with pytest.raises(
        ConfigurationError, match=r"joint m1_j1 position 10 is outside its limits \[-3.0543, 3.0543\]"
    ):
        hw.reset(np.full(6, 10.0))
    q = model.zero()
    q[4] = model.lower[4] - 0.2
    with pytest.raises(ConfigurationError, match=f"joint {model.joint_names[4]} position"):
        hw.reset(q)
    with pytest.raises(ConfigurationError, match="outside its limits"):
        SimulatedHardware(model, q0=np.full(6, -10.0))
    with pytest.raises(ConfigurationError, match=r"q must have shape \(6,\)"):
        hw.reset(np.zeros((2, 6)))
    with pytest.raises(ConfigurationError, match="state must be a JointState"):
        hw.reset(model.zero(), state=model.zero())  # type: ignore[arg-type]
    # at the limits, and the soft limits' overshoot that the simulation itself produces, reset
    hw.reset(model.upper)
    hw.reset(model.lower - 0.9 * LIMIT_SLACK)
    np.testing.assert_allclose(hw.q_true, model.lower - 0.9 * LIMIT_SLACK)
    # a saved state is restored as it was, even beyond the limits
    beyond = hw.state()
    beyond.q[0] = model.upper[0] + 0.5
    hw.reset(model.zero(), state=beyond)
    assert hw.q_true[0] == model.upper[0] + 0.5


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"seed": "x"}, "seed must be a non-negative integer, got 'x'"),
        ({"seed": -1}, "seed must be a non-negative integer"),
        ({"seed": 1.5}, "seed must be a non-negative integer"),
        ({"seed": True}, "seed must be a non-negative integer"),
        ({"config": {"period": 1e-3}}, "config must be a SimConfig, got dict"),
        ({"actuator": "x"}, "actuator must be of type ActuatorModel, got str"),
        ({"encoder": 3}, "encoder must be of type Encoder, got int"),
        ({"drivetrain": []}, "drivetrain must be of type Drivetrain, got list"),
    ],
)
def test_bad_constructor_arguments(kwargs: dict, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(ConfigurationError, match=message):
        SimulatedHardware(build_model(PAPER_6DOF), **kwargs)


def test_models_of_another_size_are_rejected() -> None:
    seven = build_model(PAPER_7DOF)
    with pytest.raises(ConfigurationError, match="actuator model has 7 joints, the model 6"):
        SimulatedHardware(build_model(PAPER_6DOF), actuator=ActuatorModel.for_model(seven))


def test_codes_and_assemblies_are_built_and_other_robots_rejected() -> None:
    from modman.assembly import assemble

    model = build_model(PAPER_6DOF)
    for robot in (PAPER_6DOF, assemble(PAPER_6DOF)):
        hw = SimulatedHardware(robot, seed=np.int64(4))
        assert hw.model.codes == model.codes and hw.model.dof == 6
    a = SimulatedHardware(PAPER_6DOF, seed=4, config=SimConfig(encoder_noise=3 * STEP))
    b = SimulatedHardware(model, seed=4, config=SimConfig(encoder_noise=3 * STEP))
    np.testing.assert_array_equal(a.read_encoders(), b.read_encoders())
    with pytest.raises(
        ConfigurationError, match="expected a Model, an Assembly or connection codes, got int"
    ):
        SimulatedHardware(6)  # type: ignore[arg-type]


def test_config_takes_numpy_numbers_but_not_bools() -> None:
    cfg = SimConfig(period=np.float64(2e-3), substeps=np.int64(4))
    assert cfg.timestep == pytest.approx(5e-4)
    with pytest.raises(ConfigurationError, match="period must be a positive number"):
        SimConfig(period=True)
    with pytest.raises(ConfigurationError, match="substeps must be an integer >= 1"):
        SimConfig(substeps=2.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("compliance", [True, False])
def test_a_joint_driven_into_its_limit_at_full_duty_stops_there(compliance: bool) -> None:
    # the wrist has the least link inertia behind the most reflected rotor inertia: MuJoCo's
    # default limit softness let it pass the limit by 0.76 rad
    model = build_model(PAPER_6DOF)
    config = SimConfig(compliance=compliance, backlash=compliance)
    for j in (0, 5):
        q0 = model.zero()
        q0[j] = model.upper[j] - 0.05
        hw = SimulatedHardware(model, config=config, q0=q0, seed=0)
        duty = np.zeros(model.dof)
        duty[j] = 1.0
        past = []
        for _ in range(1000):
            hw.write_pwm(duty)
            hw.wait()
            past.append(hw.q_true[j] - model.upper[j])
        assert np.all(np.isfinite(past))
        assert max(past) < 0.01 and past[-1] > -0.01, (j, max(past), past[-1])  # at the stop, not past it
