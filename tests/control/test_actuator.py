"""The actuator model reproduces Table 2 of the paper and saturates like a current-limited drive."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman import PAPER_7DOF, build_model
from modman.catalog import load_catalog
from modman.control import ActuatorModel, ActuatorParams
from modman.errors import ConfigurationError
from tests.conftest import DATA

# Table 2: rated torque, peak torque (Nm) and speed (rpm) at the link side
TABLE2 = {"large": (93.9, 157.0, 42.26), "medium": (41.5, 82.0, 54.2), "small": (22.3, 54.0, 103.47)}


@pytest.fixture(scope="module")
def act() -> ActuatorModel:
    return ActuatorModel.for_model(build_model(PAPER_7DOF))


def test_sizes_of_the_7dof_arm(act: ActuatorModel) -> None:
    assert [p.size for p in act.params] == ["large"] * 3 + ["medium"] * 2 + ["small"] * 2
    for p in act.params:
        rated, peak, rpm = TABLE2[p.size]
        assert (p.rated_torque, p.peak_torque, p.gear_ratio, p.supply_voltage) == (rated, peak, 100.0, 48.0)
        assert p.rated_speed == pytest.approx(rpm * 2 * math.pi / 60)


def test_torque_speed_curve_passes_through_table2(act: ActuatorModel) -> None:
    n = act.dof
    rated = np.array([TABLE2[p.size][0] for p in act.params])
    peak = np.array([TABLE2[p.size][1] for p in act.params])
    w_rated = np.array([TABLE2[p.size][2] for p in act.params]) * 2 * math.pi / 60
    ones = np.ones(n)
    # full duty at stall: the driver's current limit gives the peak torque
    np.testing.assert_allclose(act.torque(ones, np.zeros(n), friction=False), peak, rtol=1e-12)
    # full duty at rated speed: the 48 V line gives the rated torque
    np.testing.assert_allclose(act.torque(ones, w_rated, friction=False), rated, rtol=1e-12)
    # no-load speed 25 % above the rated speed, and braking torque beyond it
    np.testing.assert_allclose(act.torque(ones, 1.25 * w_rated, friction=False), 0.0, atol=1e-9)
    assert np.all(act.torque(ones, 1.4 * w_rated, friction=False) < 0)
    # reversed duty mirrors it; duty beyond 1 saturates
    np.testing.assert_allclose(act.torque(-ones, -w_rated, friction=False), -rated, rtol=1e-12)
    np.testing.assert_array_equal(act.torque(3 * ones, w_rated), act.torque(ones, w_rated))


def test_plausible_motor(act: ActuatorModel) -> None:
    for p in act.params:
        # efficiency at the rated point (mechanical / electrical, friction included)
        i = p.rated_current
        mech = (p.rated_torque - p.coulomb_friction - p.viscous_friction * p.rated_speed) * p.rated_speed
        assert 0.7 < mech / (p.supply_voltage * i) < 0.9
        assert 5.0 < p.peak_current < 30.0 and 0.3 < p.resistance < 3.0  # A and ohm of a 48 V servo
    # reflected rotor inertia dominates the wrist links (0.002-0.005 kg m^2 in the 7-DOF arm)
    np.testing.assert_allclose(act.armature, [1.2, 1.2, 1.2, 0.5, 0.5, 0.15, 0.15])


def test_friction_opposes_motion_and_inverse_model(act: ActuatorModel) -> None:
    qd = np.array([1.0, -1.0, 0.5, -0.5, 2.0, -2.0, 0.0])
    f = act.friction(qd)
    assert np.all(np.sign(f) == np.sign(qd))
    assert f[-1] == 0.0
    pwm = np.array([0.1, -0.05, 0.2, 0.0, 0.3, -0.3, 0.05])
    np.testing.assert_allclose(
        act.torque(pwm, qd), act.torque(pwm, qd, friction=False) - f, rtol=1e-12, atol=1e-12
    )
    tau = np.array([20.0, -30.0, 10.0, 5.0, -5.0, 2.0, -1.0])
    u = act.pwm_for_torque(tau, qd)
    assert np.all(np.abs(u) < 1)
    np.testing.assert_allclose(act.torque(u, qd, friction=False), tau, rtol=1e-12)


def test_batch_shapes_and_errors(act: ActuatorModel) -> None:
    pwm = np.random.default_rng(0).uniform(-1, 1, (5, 3, 7))
    assert act.torque(pwm, np.zeros((5, 3, 7))).shape == (5, 3, 7)
    with pytest.raises(ConfigurationError, match=r"shape \(\.\.\., 7\)"):
        act.torque(np.zeros(6), np.zeros(6))
    with pytest.raises(ConfigurationError, match="rated_speed"):
        ActuatorParams.from_table(rated_torque=1.0, peak_torque=2.0, rated_speed=0.0)


def test_generic_actuator_from_joint_limits() -> None:
    catalog = load_catalog(DATA / "test_catalog.yaml")
    model = build_model("91010-91112", catalog=catalog)
    act = ActuatorModel.for_model(model)
    assert [p.size for p in act.params] == ["generic", "generic"]
    np.testing.assert_allclose(act.rated_torque, [10.0, 10.0])
    np.testing.assert_allclose(act.peak_torque, [20.0, 20.0])
    np.testing.assert_allclose(act.rated_speed, [2.0, 2.0])


def test_compiled_single_configuration_matches_the_batched_model(act: ActuatorModel) -> None:
    rng = np.random.default_rng(3)
    pwm = rng.uniform(-1.5, 1.5, (50, 7))
    qd = rng.uniform(-6.0, 6.0, (50, 7))
    batched = act.torque(pwm, qd)  # the numpy path
    for k in range(50):
        np.testing.assert_allclose(act.torque(pwm[k], qd[k]), batched[k], rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(
            act.torque(pwm[k], qd[k], friction=False),
            act.torque(pwm[k : k + 1], qd[k : k + 1], friction=False)[0],
        )


@pytest.mark.parametrize("value", ["1", None, math.nan, True, -1.0])
def test_table_figures_must_be_positive_numbers(value: object) -> None:
    with pytest.raises(ConfigurationError, match="rated_torque"):
        ActuatorParams.from_table(rated_torque=value, peak_torque=2.0, rated_speed=1.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("torque_constant", 0.0),  # ZeroDivisionError in peak_current, before
        ("resistance", 0.0),  # ZeroDivisionError in torque, before
        ("resistance", -1.0),
        ("resistance", math.nan),
        ("torque_constant", "x"),
        ("coulomb_friction", -0.1),
        ("rotor_inertia", math.inf),
    ],
)
def test_overrides_must_be_physical(key: str, value: object) -> None:
    with pytest.raises(ConfigurationError, match=key):
        ActuatorParams.from_table(rated_torque=1.0, peak_torque=2.0, rated_speed=1.0, **{key: value})  # type: ignore[arg-type]


def test_frictionless_overrides_are_allowed() -> None:
    p = ActuatorParams.from_table(
        rated_torque=1.0, peak_torque=2.0, rated_speed=1.0, coulomb_friction=0, viscous_friction=0.0
    )
    assert p.coulomb_friction == 0.0 and isinstance(p.coulomb_friction, float)
    with pytest.raises(ConfigurationError, match="size"):
        ActuatorParams.from_table(rated_torque=1.0, peak_torque=2.0, rated_speed=1.0, size=3)  # type: ignore[arg-type]


@pytest.mark.parametrize("params", ["abc", (1, 2), 5])
def test_actuator_model_needs_actuator_params(params: object) -> None:
    with pytest.raises(ConfigurationError, match="ActuatorParams"):
        ActuatorModel(params)  # type: ignore[arg-type]


def test_shapes_that_do_not_broadcast_are_refused(act: ActuatorModel) -> None:
    for call in (act.torque, act.current, act.pwm_for_torque):
        with pytest.raises(ConfigurationError, match="do not broadcast"):
            call(np.zeros((2, 7)), np.zeros((3, 7)))
    # documented broadcasting still works
    assert act.torque(np.zeros((1, 7)), np.zeros((3, 7))).shape == (3, 7)
    assert act.pwm_for_torque(np.zeros((3, 7)), np.zeros(7)).shape == (3, 7)
    assert ActuatorModel(list(act.params)).params == act.params  # type: ignore[arg-type]
