"""The whole calibration loop in simulation, with ISO 9283 pose accuracy (AP) beside repeatability (RP).

1. **A real robot**: :func:`modman.calibration.synthetic.synthetic_robot` (a perturbed catalog,
   joint zero offsets, a laser tracker in an unknown frame). The simulator moves the *real*
   geometry (:class:`~modman.sim.simulated.SimulatedHardware` of the real model) and its encoders
   read ``q_physical - zero_offset`` (:class:`OffsetEncoder`, then the usual noise and 0.002 deg
   steps); the controller and the planner know only the catalog's model.
2. **Measure**: the arm moves (trapezoidal planner, joint PID) to each calibration pose, dwells,
   and the mean encoder readings of the last ``read_window`` are recorded with the tracker's
   measurement of the tool point at the physical joint angles.
3. **Calibrate** (:func:`modman.calibration.identify`).
4. **ISO 9283 accuracy**: commanded poses ``P_k`` (device frame) are solved by IK on the model
   in use, uncalibrated (the catalog's geometry registered to the tracker: base and tool fitted)
   and then calibrated; each is approached ``cycles`` times from a home posture and the tracker
   measures the attained positions ``a_kc``. With the barycentre ``a_k``:
   ``AP_k = |a_k - P_k|`` and ``RP_k = mean(l) + 3 S_l``, ``l_c = |a_kc - a_k|`` (ISO 9283 7.2.1, 7.2.2).

Every number here is OUR CHOICE (the paper calibrates nothing): the poses (collision-free,
random within the limits), 5 test poses and 10 cycles (ISO 9283 asks for 30 cycles at 5 poses on a
cube's diagonal plane), 2 s of dwell at a test pose and 0.5 s at a calibration pose, the 50 ms
reading window.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from modman import validate
from modman.calibration import CalibrationResult, Measurements, identify
from modman.calibration.poses import random_configurations
from modman.calibration.synthetic import SyntheticRobot, synthetic_robot
from modman.control.encoder import Encoder
from modman.kinematics import forward_kinematics
from modman.model import Model, build_model
from modman.sim.simulated import SimConfig, SimulatedHardware
from modman.typing import Array

__all__ = ["AccuracyOptions", "AccuracyResult", "OffsetEncoder", "PoseAccuracy", "iso9283", "run_accuracy"]


@dataclass(frozen=True, eq=False)
class OffsetEncoder(Encoder):
    """Encoders mounted with a zero offset: they read ``q_true - offset`` (then noise and steps).

    Attributes:
        offset: ``(n,)`` real joint angle minus reading (rad, m).
    """

    offset: Array = field(default_factory=lambda: np.zeros(0))

    def read(self, q_true: ArrayLike) -> Array:
        return super().read(np.asarray(q_true, dtype=np.float64) - self.offset)


def iso9283(attained: ArrayLike, commanded: ArrayLike) -> tuple[float, float]:
    """``(AP, RP)`` (m) of attained positions ``(c, 3)`` of one commanded position ``(3,)``."""
    a = validate.array(attained, "attained positions", (..., 3))
    c = validate.array(commanded, "commanded position", (3,))
    bary = a.mean(axis=0)
    lengths = np.linalg.norm(a - bary, axis=1)
    s_l = float(np.std(lengths, ddof=1)) if len(a) > 1 else 0.0
    return float(np.linalg.norm(bary - c)), float(lengths.mean() + 3.0 * s_l)


@dataclass(frozen=True, kw_only=True)
class AccuracyOptions:
    """The experiment's sizes (all OUR CHOICE, see the module docstring).

    Attributes:
        poses: Calibration poses measured.
        test_poses: Commanded poses of the accuracy test (ISO 9283: 5).
        cycles: Approaches of each test pose (ISO 9283: 30).
        noise: Tracker noise (m, RMS length of the 3-D error).
        dwell: Seconds at a test pose before reading: the joint PID's integral needs about 2 s to
            take out the last 1e-4 rad (0.2 mm at the tool) after a move.
        calibration_dwell: Seconds at a calibration pose (and at home) before reading: the readings
            are recorded as they are, settled or not.
        read_window: Seconds averaged for a reading.
        config: Simulation options (default: compliance, backlash, friction, encoder noise).
    """

    poses: int = validate.integer_field(60, low=2, high=10_000)
    test_poses: int = validate.integer_field(5, low=1, high=100)
    cycles: int = validate.integer_field(10, low=2, high=1_000)
    noise: float = validate.number_field(1e-5, low=0.0)
    dwell: float = validate.number_field(2.0, low=0.0, low_open=True)
    calibration_dwell: float = validate.number_field(0.5, low=0.0, low_open=True)
    read_window: float = 0.05
    config: SimConfig | None = None

    def __post_init__(self) -> None:
        validate.check_fields(self)
        limit = min(self.dwell, self.calibration_dwell)
        validate.number(self.read_window, "read_window", low=0.0, low_open=True, high=limit)


@dataclass(frozen=True)
class PoseAccuracy:
    """AP and RP per commanded pose (mm).

    Attributes:
        ap: ``(k,)`` pose accuracy (position) per pose.
        rp: ``(k,)`` pose repeatability per pose.
        joint_error: RMS over the moves of the readings' distance from the commanded joint values
            when read (rad): the servo's share of AP, which calibration does not remove.
    """

    ap: Array
    rp: Array
    joint_error: float = 0.0

    def as_dict(self) -> dict[str, object]:
        return {
            "ap_mm": self.ap.tolist(),
            "rp_mm": self.rp.tolist(),
            "ap_max_mm": float(self.ap.max()),
            "rp_max_mm": float(self.rp.max()),
            "joint_error_rms_rad": self.joint_error,
        }


@dataclass(frozen=True, eq=False)
class AccuracyResult:
    """The loop's outcome.

    Attributes:
        codes: The arm.
        real: The hidden real robot and its tracker.
        measurements: The calibration measurements taken in the simulator.
        result: The identification.
        commanded: ``(k, 3)`` commanded positions (device frame).
        before: AP and RP with the uncalibrated (registered) model.
        after: AP and RP with the calibrated model.
        sim_time: Simulated seconds.
        wall_time: Wall-clock seconds.
    """

    codes: str
    real: SyntheticRobot
    measurements: Measurements
    result: CalibrationResult
    commanded: Array
    before: PoseAccuracy
    after: PoseAccuracy
    sim_time: float
    wall_time: float

    def document(self) -> dict[str, object]:
        r = self.result
        return {
            "codes": self.codes,
            "calibration_poses": len(self.measurements),
            "identified": len(r.parameters),
            "train_rms_mm": {"before": r.before_train.rms * 1e3, "after": r.after_train.rms * 1e3},
            "before": self.before.as_dict(),
            "after": self.after.as_dict(),
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
        }


class _Loop:
    """The simulated arm under joint PID with the catalog's planner."""

    def __init__(
        self, nominal: Model, real: SyntheticRobot, cfg: SimConfig, seed: int, opts: AccuracyOptions
    ):
        from modman.control import JointController

        self.nominal, self.real, self.opts = nominal, real, opts
        base = Encoder.for_model(
            real.model,
            rng=np.random.default_rng(seed),
            noise_std=cfg.encoder_noise,
            resolution=cfg.encoder_resolution,
        )
        enc = OffsetEncoder(
            resolution=base.resolution, noise_std=base.noise_std, rng=base.rng, offset=real.zero_offset
        )
        self.home = np.clip(np.zeros(nominal.dof), nominal.lower, nominal.upper)
        self.hw = SimulatedHardware(real.model, config=cfg, q0=self.home + real.zero_offset, encoder=enc)
        self.controller = JointController.for_model(nominal, dt=cfg.period)
        self.window = max(1, round(opts.read_window / cfg.period))
        self.reading = self.home.copy()
        self.sim_time = 0.0
        from modman.sim.runner import run

        self._run = run
        self.sim_time += self._run(self.hw, self.controller, duration=0.2).duration

    def move(self, q: Array, dwell: float) -> tuple[Array, Array]:
        """Move to readings ``q`` and wait ``dwell`` s; ``(mean readings, mean physical angles)`` of
        the reading window."""
        from modman.planning.trapezoid import plan_joint_move

        q = np.array(q, dtype=np.float64)  # a writable copy: the planner's kernel refuses read-only input
        traj = plan_joint_move(self.reading, q, model=self.nominal, check_collisions=False)
        log = self._run(self.hw, self.controller, traj, settle=dwell)
        self.sim_time += log.duration
        assert log.q is not None
        self.reading = q
        return log.q_meas[-self.window :].mean(axis=0), log.q[-self.window :].mean(axis=0)


def run_accuracy(codes: str, *, options: AccuracyOptions | None = None, seed: int = 0) -> AccuracyResult:
    """Calibrate a hidden real robot in the simulator and measure ISO 9283 AP and RP before and after.

    Args:
        codes: The arm (one chain, built-in catalog).
        options: Sizes of the experiment.
        seed: Seeds the hidden errors, the tracker, the poses and the encoder noise.
    """
    from modman.ik import solve

    opts = options or AccuracyOptions()
    seed = validate.integer(seed, "seed", low=0)
    wall = time.perf_counter()
    nominal = build_model(codes)
    real = synthetic_robot(codes, noise=opts.noise, seed=seed)
    loop = _Loop(nominal, real, opts.config or SimConfig(), seed, opts)

    q_cal = random_configurations(nominal, opts.poses, seed=seed + 1)
    readings, physical = np.empty_like(q_cal), np.empty_like(q_cal)
    for i, q in enumerate(q_cal):
        readings[i], physical[i] = loop.move(q, opts.calibration_dwell)
    m = real.measure(readings, q_physical=physical)
    result = identify(nominal, m)

    q_test = random_configurations(nominal, opts.test_poses, seed=seed + 2)
    targets = forward_kinematics(result.before, q_test)[:, 0]  # commanded poses, device frame
    accuracy = []
    for model in (result.before, result.model):
        ik = solve(model, targets, q0=q_test)
        q_cmd = np.atleast_2d(ik.q)
        attained = np.empty((opts.test_poses, opts.cycles, 3))
        servo = np.empty((opts.test_poses, opts.cycles, nominal.dof))
        for c in range(opts.cycles):
            for k in range(opts.test_poses):
                loop.move(loop.home, opts.calibration_dwell)
                reading, phys = loop.move(q_cmd[k], opts.dwell)
                servo[k, c] = reading - q_cmd[k]
                attained[k, c] = real.measure(reading[None], q_physical=phys[None]).p[0]
        stats = np.array([iso9283(attained[k], targets[k, :3, 3]) for k in range(opts.test_poses)]) * 1e3
        accuracy.append(
            PoseAccuracy(ap=stats[:, 0], rp=stats[:, 1], joint_error=float(np.sqrt(np.mean(servo**2))))
        )
    return AccuracyResult(
        codes=nominal.codes,
        real=real,
        measurements=m,
        result=result,
        commanded=targets[:, :3, 3],
        before=accuracy[0],
        after=accuracy[1],
        sim_time=loop.sim_time,
        wall_time=time.perf_counter() - wall,
    )
