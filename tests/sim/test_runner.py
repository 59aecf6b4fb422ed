"""The closed loop: PID tracking of a trapezoidal move in the simulator, and the run log."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model, forward_kinematics
from modman.control import JointController
from modman.errors import ConfigurationError
from modman.planning import plan_joint_move
from modman.sim import RunLog, SimulatedHardware, run
from modman.sim.runner import MAX_PERIODS

pytest.importorskip("mujoco")
LEFT_ARM = "00010-21214-00212-22114-00512-23212-00101"
Q_A = np.array([0.0, 0.3, 0.0, 0.6, 0.0, 0.3])
Q_B = np.array([0.4, 0.7, -0.3, 1.1, 0.2, 0.6])


@pytest.mark.parametrize("codes", [PAPER_6DOF, LEFT_ARM])
def test_pid_tracks_a_trapezoidal_move(codes: str) -> None:
    """The stated error: within 0.05 rad while moving, 1e-3 rad after 0.5 s, the TCP within 0.5 mm.

    The planner's default move (0.6 s, joints up to 1.7 rad/s and 5.5 rad/s^2); the PID
    has no feed-forward, so the error while moving is its lag. At the end the arm settles onto the
    goal within the noise and a few encoder steps.
    """
    model = build_model(codes)
    traj = plan_joint_move(Q_A, Q_B, model=model)
    assert np.abs(traj.v_peak).max() > 1.5 and traj.duration < 0.7  # a fast move
    hw = SimulatedHardware(model, q0=Q_A, seed=0)
    log = run(hw, JointController.for_model(model), traj, settle=0.5)
    summary = log.summary()
    assert len(log.t) == round((traj.duration + 0.5) / 1e-3)
    assert max(s.max_error for s in summary) < 0.05
    assert max(s.final_error for s in summary) < 1e-3
    assert max(s.saturation_time for s in summary) < 0.1
    tcp = forward_kinematics(model, log.q[-1])[0, :3, 3]
    goal = forward_kinematics(model, Q_B)[0, :3, 3]
    assert np.linalg.norm(tcp - goal) < 0.5e-3  # within half a millimetre
    # the torques stay within the peak torques of Table 2
    peak = np.array([157.0, 157.0, 82.0, 82.0, 54.0, 54.0])
    assert all(
        s.max_torque is not None and s.max_torque <= p + 1e-9 for s, p in zip(summary, peak, strict=True)
    )


def test_hold_without_trajectory() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, q0=Q_B, seed=1)
    log = run(hw, JointController.for_model(model), duration=0.3)
    np.testing.assert_array_equal(log.q_ref, np.tile(log.q_ref[0], (300, 1)))
    assert np.abs(log.q_ref[0] - Q_B).max() < 1e-4  # the first measured position
    assert np.abs(log.error).max() < 1e-2  # it sags a little under gravity (the integral builds up)
    assert np.abs(log.error[-1]).max() < 1e-3  # then holds


def test_summary_figures() -> None:
    t = np.arange(4) * 0.5
    log = RunLog(
        joint_names=("a", "b"),
        period=0.5,
        t=t,
        q_ref=np.zeros((4, 2)),
        qd_ref=np.zeros((4, 2)),
        q_meas=np.zeros((4, 2)),
        pwm=np.array([[1.0, 0.2], [-1.0, 0.3], [0.5, 1.0], [0.0, 0.0]]),
        q=np.array([[0.0, 0.1], [0.3, -0.1], [-0.4, 0.1], [0.1, -0.1]]),
        qd=None,
        tau=np.array([[5.0, -2.0], [-7.0, 1.0], [0.0, 0.0], [1.0, 1.0]]),
        wall_time=0.5,
    )
    a, b = log.summary()
    assert (a.max_error, a.final_error, a.max_torque, a.saturation_time) == (0.4, 0.1, 7.0, 1.0)
    assert a.rms_error == pytest.approx(np.sqrt((0.09 + 0.16 + 0.01) / 4))
    assert (b.max_error, b.max_torque, b.saturation_time) == (0.1, 2.0, 0.5)
    assert log.duration == 2.0 and log.real_time_factor == 4.0


def test_realtime_pacing_and_bad_input() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model)
    t0 = time.perf_counter()
    run(hw, JointController.for_model(model), duration=0.2, realtime=True)
    assert time.perf_counter() - t0 >= 0.19
    with pytest.raises(ConfigurationError, match="trajectory or a duration"):
        run(hw, JointController.for_model(model))
    with pytest.raises(ConfigurationError, match="joints"):
        run(hw, JointController.for_model(model), plan_joint_move([0.0, 0.0], [0.1, 0.1], v_max=1, a_max=1))


class Samples:
    """A trajectory that returns whatever it is given, in place of a planned one."""

    def __init__(self, duration: object, make: Any) -> None:
        self.duration = duration
        self._make = make

    def sample(self, t: np.ndarray) -> Any:
        return self._make(t)


def turning_bad(value: float) -> Samples:
    def make(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = np.tile(Q_A, (len(t), 1))
        q[100:, 1] = value
        return q, np.zeros_like(q), np.zeros_like(q)

    return Samples(0.3, make)


@pytest.mark.parametrize("value", [np.nan, np.inf])
@pytest.mark.parametrize("feedforward", [False, True])  # the fused loop, the generic one
def test_a_trajectory_that_turns_non_finite_is_refused_before_anything_moves(
    value: float, feedforward: bool
) -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, q0=Q_A, seed=0)
    ctrl = JointController.for_model(model, gravity_compensation=feedforward)
    q0 = hw.q_true.copy()
    with pytest.raises(ConfigurationError, match=r"not finite .* from t = 0\.1 s"):
        run(hw, ctrl, turning_bad(value))  # type: ignore[arg-type]
    assert hw.time() == 0.0 and ctrl.state == "idle"
    np.testing.assert_array_equal(hw.q_true, q0)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda t: (0.0, 0.0, 0.0), r"positions must have shape \(300, 6\)"),
        (lambda t: 0.0, "must return"),
        (lambda t: (np.zeros((len(t), 6)),), "must return"),
        (lambda t: (np.zeros((len(t), 6)), None, None), "velocities"),
        (lambda t: (np.zeros((len(t), 6)), np.full((len(t), 6), np.nan), None), "velocities must be finite"),
        (lambda t: (np.full((len(t), 6), "a"), 0.0, 0.0), "positions must be real numbers"),
        (lambda t: (np.zeros((len(t), 5)),) * 3, r"\(300, 6\)"),
    ],
)
def test_a_trajectory_with_bad_samples_is_refused(make: Any, match: str) -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, seed=0)
    with pytest.raises(ConfigurationError, match=match):
        run(hw, JointController.for_model(model), Samples(0.3, make), settle=0.0)  # type: ignore[arg-type]
    assert hw.time() == 0.0


def test_bad_run_arguments() -> None:
    model = build_model(PAPER_6DOF)
    hw = SimulatedHardware(model, seed=0)
    ctrl = JointController.for_model(model)
    traj = plan_joint_move(Q_A, Q_B, model=model)
    for settle in ("x", -0.2, np.nan, True):
        with pytest.raises(ConfigurationError, match="settle"):
            run(hw, ctrl, traj, settle=settle)  # type: ignore[arg-type]
    for duration in ("1", 0.0, np.inf):
        with pytest.raises(ConfigurationError, match="duration must be a positive number"):
            run(hw, ctrl, duration=duration)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="control periods"):
        run(hw, ctrl, duration=1e9)  # before: a MemoryError for terabytes
    with pytest.raises(ConfigurationError, match="control periods"):
        run(hw, ctrl, duration=(MAX_PERIODS + 1) * hw.period)
    with pytest.raises(ConfigurationError, match="trajectory duration"):
        run(hw, ctrl, Samples("1", lambda t: None))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="Hardware"):
        run(None, ctrl, duration=0.01)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="controller"):
        run(hw, None, duration=0.01)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="trajectory"):
        run(hw, ctrl, "abc")  # type: ignore[arg-type]
    assert hw.time() == 0.0 and ctrl.state == "idle"
