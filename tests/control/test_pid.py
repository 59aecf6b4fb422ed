"""The discrete PID: closed forms of each term, and a saturating step on a rigid joint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman import PAPER_7DOF, build_model
from modman.catalog import load_catalog
from modman.control import ActuatorModel, Encoder, JointPID, PIDGains, design_gains
from modman.errors import CatalogError, ConfigurationError
from tests.conftest import DATA
from tests.control.plants import RigidJoint

DT = 1e-3


def gains(**kw: float) -> PIDGains:
    base = {"kp": 2.0, "ki": 0.0, "kd": 0.0, "i_limit": 0.3, "d_cutoff_hz": 50.0} | kw
    return PIDGains(**{k: np.array([v]) for k, v in base.items()})


def test_gains_per_module_size_from_the_catalog() -> None:
    model = build_model(PAPER_7DOF)
    g = PIDGains.for_model(model)
    # large (211, 111) / medium (222) / small (231) modules, in joint order
    np.testing.assert_array_equal(g.kp, [18.0, 18.0, 18.0, 17.0, 17.0, 9.7, 9.7])
    np.testing.assert_array_equal(g.i_limit, np.full(7, 0.3))


def test_gains_without_a_catalog_entry_are_designed() -> None:
    model = build_model("91010-91112", catalog=load_catalog(DATA / "test_catalog.yaml"))
    g = PIDGains.for_model(model)
    assert g.dof == 2 and np.all(g.kp > 0) and np.all(g.ki > 0)


def test_proportional_and_no_derivative_kick() -> None:
    pid = JointPID(gains(kp=2.0, ki=5.0, kd=0.7), dt=DT)
    pid.reset([0.0])
    u0 = pid.step([0.0], [0.0])
    u1 = pid.step([0.1], [0.0])  # a reference step: the derivative acts on the measurement only
    assert u0[0] == 0.0
    assert u1[0] == pytest.approx(2.0 * 0.1 + 5.0 * 0.1 * DT)
    # saturation
    assert pid.step([5.0], [0.0])[0] == 1.0 and pid.step([-5.0], [0.0])[0] == -1.0


def test_derivative_is_an_ewma_of_the_measured_speed() -> None:
    fc = 20.0
    pid = JointPID(gains(kp=0.0, kd=0.1, d_cutoff_hz=fc), dt=DT)
    pid.reset([0.0])
    beta = DT / (DT + 1.0 / (2 * math.pi * fc))
    slope = 0.5  # rad/s
    for k in range(1, 60):
        u = pid.step([0.0], [slope * k * DT])
        v_expected = slope * (1.0 - (1.0 - beta) ** k)
        assert pid.velocity[0] == pytest.approx(v_expected, rel=1e-9)
        assert u[0] == pytest.approx(-0.1 * v_expected, rel=1e-9)


def test_integral_is_clamped() -> None:
    pid = JointPID(gains(kp=0.1, ki=50.0, i_limit=0.25), dt=DT)
    pid.reset([0.0])
    trace = [pid.step([1.0], [0.0])[0] for _ in range(200)]
    # the integral grows by ki e dt per step until the clamp
    assert trace[0] == pytest.approx(0.1 + 50.0 * DT)
    assert pid.integral[0] == 0.25 and trace[-1] == pytest.approx(0.35)


def test_integral_freezes_while_saturated() -> None:
    pid = JointPID(gains(kp=5.0, ki=20.0, i_limit=1.0), dt=DT)
    pid.reset([0.0])
    for _ in range(500):
        pid.step([1.0], [0.0])  # kp e = 5: saturated the whole time
    assert pid.integral[0] == 0.0


class NaivePID:
    """A textbook PID with only a wide integral clamp, to show what windup does."""

    def __init__(self, g: PIDGains, dt: float) -> None:
        self.g, self.dt = g, dt
        self.I, self.v, self.prev = 0.0, 0.0, 0.0
        self.beta = dt / (dt + 1.0 / (2 * math.pi * float(g.d_cutoff_hz[0])))

    def step(self, r: float, y: float) -> float:
        self.v += self.beta * ((y - self.prev) / self.dt - self.v)
        self.prev = y
        e = r - y
        self.I = float(np.clip(self.I + self.g.ki[0] * e * self.dt, -1.0, 1.0))
        return float(np.clip(self.g.kp[0] * e + self.I - self.g.kd[0] * self.v, -1.0, 1.0))


def saturating_step(
    controller: JointPID | NaivePID, act: ActuatorModel, enc: Encoder, step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A large joint (inertia 1.2 + 3 kg m^2) against 40 Nm of gravity, stepped by ``step`` rad.

    Returns the joint angle, the duty, the integral term and the error at every period.
    """
    joint = RigidJoint(J=4.2, mgl=40.0)
    qs, us, integral, errors = [], [], [], []
    for _ in range(3000):
        y = float(enc.read([joint.q])[0])
        errors.append(step - y)
        if isinstance(controller, JointPID):
            u = float(controller.step([step], [y])[0])
            integral.append(float(controller.integral[0]))
        else:
            u = controller.step(step, y)
            integral.append(controller.I)
        joint.advance(lambda qd, u=u: float(act.torque([u], [qd])[0]), DT)
        qs.append(joint.q)
        us.append(u)
    return np.array(qs), np.array(us), np.array(integral), np.array(errors)


def settling_time(q: np.ndarray, target: float, tol: float) -> float:
    outside = np.flatnonzero(np.abs(q - target) > tol)
    return (outside[-1] + 1) * DT if len(outside) else 0.0


def test_saturating_step_settles_without_windup() -> None:
    one_dof = build_model("00010-11111-00101")  # one large joint
    act = ActuatorModel.for_model(one_dof)
    enc = Encoder.for_model(one_dof)
    g = PIDGains.for_model(one_dof)
    step = 1.0
    pid = JointPID(g, dt=DT)
    pid.reset([0.0])
    q, u, integral, e = saturating_step(pid, act, enc, step)
    saturated = np.abs(u) >= 1.0
    assert saturated.sum() > 200  # a step of 1 rad saturates the drive for a good part of a second
    # anti-windup: the integral never leaves its clamp, and never grows while the output is
    # saturated in the direction of the error
    assert np.abs(integral).max() <= 0.3
    pushing = saturated[1:] & (np.sign(u[1:]) == np.sign(e[1:]))
    assert pushing.sum() > 200
    np.testing.assert_array_equal(integral[1:][pushing], integral[:-1][pushing])
    tol = 5 * enc.resolution[0]
    t_settle = settling_time(q, step, tol)
    assert t_settle < 1.0  # within 5 encoder counts (0.01 deg) for good after 1 s
    # the integral ends up holding gravity: 40 Nm sin(1) through the inverse actuator model
    hold = act.pwm_for_torque([40.0 * math.sin(step)])[0]
    assert pid.integral[0] == pytest.approx(hold, abs=0.01)
    # The same gains without anti-windup: the integral saturates with the output, and the joint
    # overshoots further and settles later (the overshoot that remains above comes from the PD
    # term saturating on so large a step; JointController ramps such steps, see its tests).
    q_naive, _, integral_naive, _ = saturating_step(NaivePID(g, DT), act, enc, step)
    assert np.abs(integral_naive).max() == 1.0
    assert q_naive.max() - step > 1.3 * (q.max() - step)
    assert settling_time(q_naive, step, tol) > t_settle + 0.15


def test_errors() -> None:
    with pytest.raises(ConfigurationError, match="dt"):
        JointPID(gains(), dt=0.0)
    with pytest.raises(ConfigurationError, match="i_limit"):
        gains(i_limit=2.0)
    with pytest.raises(ConfigurationError, match="kp"):
        gains(kp=-1.0)
    pid = JointPID(gains(), dt=DT)
    with pytest.raises(ConfigurationError, match=r"q_ref must have shape \(1,\)"):
        pid.step([0.0, 1.0], [0.0])
    with pytest.raises(ConfigurationError, match="finite"):
        pid.step([math.nan], [0.0])


def test_bad_catalog_gains(tmp_path: object) -> None:
    from pathlib import Path

    text = (
        (DATA / "test_catalog.yaml")
        .read_text()
        .replace("    name: planar_2r\n", "    name: planar_2r\n    pid: {kp: 1.0, ki: 1.0}\n")
    )
    path = Path(str(tmp_path)) / "cat.yaml"
    path.write_text(text)
    # a bad entry fails when the catalog loads, not when a controller is made
    with pytest.raises(CatalogError, match=r"cat.yaml, module '911', pid: missing key 'kd'"):
        load_catalog(path)


@pytest.mark.parametrize("kp", ["a", [[1.0, 2.0], [1.0]], {"a": 1.0}, "1.5", None, 1j])
def test_gains_that_are_not_real_numbers_are_refused(kp: object) -> None:
    with pytest.raises(ConfigurationError, match="PID gain kp"):
        PIDGains(kp=kp, ki=1.0, kd=1.0, i_limit=0.1, d_cutoff_hz=50.0)  # type: ignore[arg-type]


def test_gains_do_not_freeze_the_callers_array() -> None:
    kp = np.array([2.0])
    PIDGains(kp=kp, ki=kp, kd=kp, i_limit=np.array([0.3]), d_cutoff_hz=kp)
    kp[0] = 3.0  # still writable


@pytest.mark.parametrize("dt", [True, "1", math.nan, -1e-3])
def test_pid_dt_must_be_a_positive_number_not_a_bool(dt: object) -> None:
    with pytest.raises(ConfigurationError, match="dt must be a positive number"):
        JointPID(gains(), dt=dt)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["abc", {"kp": 1.0}, None])
def test_pid_needs_pid_gains(bad: object) -> None:
    with pytest.raises(ConfigurationError, match="gains must be PIDGains"):
        JointPID(bad)  # type: ignore[arg-type]


def test_a_rejected_reset_leaves_the_state_as_it_was() -> None:
    pid = JointPID(gains(ki=5.0), dt=DT)
    pid.reset([0.0])
    for _ in range(10):
        pid.step([0.1], [0.0])
    before = pid.state
    for bad in ([1.0, 2.0], [math.nan], "x", [True]):
        with pytest.raises(ConfigurationError, match="integral"):
            pid.reset([1.0], integral=bad)
        after = pid.state
        assert after.started == before.started
        np.testing.assert_array_equal(after.x, before.x)


def test_design_gains_refuses_what_would_make_negative_or_nan_gains() -> None:
    act = ActuatorModel.for_model(build_model(PAPER_7DOF)).params[0]
    assert design_gains(act, inertia=1.0)["kp"] > 0
    for kw in (
        {"inertia": -1.0},
        {"inertia": 0.0},
        {"inertia": math.nan},
        {"bandwidth": math.nan},
        {"bandwidth": "x"},
    ):
        with pytest.raises(ConfigurationError, match=next(iter(kw))):
            design_gains(act, **kw)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="ActuatorParams"):
        design_gains("x")  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["0.1", ["0.1"], [True], np.array([True]), [1j], None])
def test_text_and_bools_are_no_joint_values(bad: object) -> None:
    pid = JointPID(gains(), dt=DT)
    with pytest.raises(ConfigurationError, match="q_meas"):
        pid.step([0.0], bad)  # type: ignore[arg-type]
    assert not pid.state.started  # nothing changed


def test_numpy_numbers_are_joint_values() -> None:
    a, b = JointPID(gains(ki=5.0), dt=np.float32(DT)), JointPID(gains(ki=5.0), dt=float(np.float32(DT)))
    for k in range(20):
        np.testing.assert_array_equal(a.step(np.array([3]), [np.int64(k % 2)]), b.step([3.0], [float(k % 2)]))


def test_the_state_is_one_value_a_twin_continues_from() -> None:
    """A PID restored from another's state gives the same duties from then on; the value is frozen."""
    pid = JointPID(gains(kp=1.5, ki=4.0, kd=0.05), dt=DT)
    rng = np.random.default_rng(1)
    for _ in range(30):
        pid.step(rng.uniform(-1, 1, 1), rng.uniform(-1, 1, 1))
    saved = pid.state
    assert saved.started and saved.x.shape == (4, 1) and not saved.x.flags.writeable
    twin = JointPID(pid.gains, dt=DT)
    twin.restore(saved)
    for _ in range(30):
        r, y = rng.uniform(-1, 1, 1), rng.uniform(-1, 1, 1)
        np.testing.assert_array_equal(pid.step(r, y), twin.step(r, y))
    assert not np.array_equal(saved.x, pid.state.x)
    with pytest.raises(ConfigurationError, match="PIDState"):
        twin.restore((saved.x, True))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=r"PID state x must have shape \(4, 1\)"):
        twin.restore(type(saved)(np.zeros((4, 2)), True))
