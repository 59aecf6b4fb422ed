"""The closed loop: a controller and a trajectory on any :class:`~modman.sim.hardware.Hardware`.

Every control period :func:`run` reads the encoders, steps the controller with the trajectory's
position at that time as the command, writes the PWM duty and waits for the next period. Before
the trajectory starts and after it ends the command is its end point. On simulated hardware it
also logs the true state and the applied torques, so :class:`RunLog` reports tracking error,
torques and saturation (``modman simulate``). On :class:`~modman.sim.simulated.SimulatedHardware`
with a plain :class:`~modman.control.JointController` each period is one compiled call and one
MuJoCo step (:mod:`modman.sim.fused`), with the same results as the generic loop.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import ConfigurationError
from modman.planning import MAX_SAMPLES
from modman.sim.hardware import Hardware, Instrumented
from modman.typing import Array
from modman.validate import is_finite_real, real_array, shown

__all__ = ["MAX_PERIODS", "Controller", "JointSummary", "RunLog", "Trajectory", "run"]


MAX_PERIODS = MAX_SAMPLES
"""The most control periods one :func:`run` covers (the planners' sample limit: 33 min at 1 kHz).
The log holds several ``(T, n)`` arrays; a longer run is a duration in the wrong unit."""


class Trajectory(Protocol):
    """A joint trajectory: ``sample`` takes a ``(T,)`` array of times (s from its start)."""

    @property
    def duration(self) -> float:
        """Duration (s)."""
        ...

    def sample(self, t: Any) -> tuple[Array, Array, Array]:
        """``(q, qd, qdd)``, each ``(T, n)`` for ``(T,)`` times."""
        ...


class Controller(Protocol):
    """A joint controller (:class:`modman.control.JointController`)."""

    def step(self, t: float, q_meas: ArrayLike, q_ref: ArrayLike | None = None) -> Array:
        """PWM duty ``(n,)`` for this period."""
        ...


@dataclass(frozen=True, slots=True)
class JointSummary:
    """Per-joint figures of a run.

    Attributes:
        name: Joint name.
        max_error: Largest ``|q_ref - q|`` (rad), true ``q`` when known, else measured.
        rms_error: RMS tracking error (rad).
        final_error: ``|q_ref - q|`` at the last period (rad).
        max_torque: Largest ``|tau|`` (Nm), ``None`` when the hardware does not report it.
        saturation_time: Time the PWM duty was saturated at +-1 (s).
    """

    name: str
    max_error: float
    rms_error: float
    final_error: float
    max_torque: float | None
    saturation_time: float


@dataclass(frozen=True, eq=False)
class RunLog:
    """What happened in a run, one row per control period (the state at the start of the period).

    Attributes:
        joint_names: Joint names.
        period: Control period (s).
        t: ``(T,)`` hardware time (s).
        q_ref: ``(T, n)`` commanded positions.
        qd_ref: ``(T, n)`` commanded velocities.
        q_meas: ``(T, n)`` encoder readings.
        pwm: ``(T, n)`` PWM duties written.
        q: ``(T, n)`` true positions, ``None`` when the hardware does not know them.
        qd: ``(T, n)`` true velocities, or ``None``.
        tau: ``(T, n)`` torques applied over each period, or ``None``.
        wall_time: Wall-clock seconds the loop took.
    """

    joint_names: tuple[str, ...]
    period: float
    t: Array
    q_ref: Array
    qd_ref: Array
    q_meas: Array
    pwm: Array
    q: Array | None
    qd: Array | None
    tau: Array | None
    wall_time: float

    @property
    def duration(self) -> float:
        """Simulated (hardware) time covered (s)."""
        return len(self.t) * self.period

    @property
    def real_time_factor(self) -> float:
        """Hardware seconds per wall-clock second."""
        return self.duration / self.wall_time if self.wall_time > 0 else math.inf

    @property
    def error(self) -> Array:
        """``(T, n)`` tracking error ``q_ref - q`` (true ``q`` when known, else measured)."""
        return self.q_ref - (self.q if self.q is not None else self.q_meas)

    def summary(self) -> tuple[JointSummary, ...]:
        """Per-joint tracking error, torque and saturation figures."""
        e = np.abs(self.error)
        saturated = np.abs(self.pwm) >= 1.0 - 1e-12
        tau = None if self.tau is None else np.abs(self.tau).max(axis=0)
        return tuple(
            JointSummary(
                name=name,
                max_error=float(e[:, k].max()),
                rms_error=float(np.sqrt(np.mean(e[:, k] ** 2))),
                final_error=float(e[-1, k]),
                max_torque=None if tau is None else float(tau[k]),
                saturation_time=float(saturated[:, k].sum() * self.period),
            )
            for k, name in enumerate(self.joint_names)
        )


def _sampled(trajectory: Trajectory, t_rel: NDArray[Any], n: int) -> tuple[Array, Array]:
    """``(q_ref, qd_ref)`` of the trajectory at ``t_rel``, checked to be ``(T, n)`` real arrays.

    Raises:
        ConfigurationError: ``sample`` returns anything else (not three arrays, a wrong shape).
    """
    out = trajectory.sample(t_rel)
    if not (isinstance(out, tuple | list) and len(out) == 3):
        raise ConfigurationError(f"trajectory sample(t) must return (q, qd, qdd), got {type(out).__name__}")
    shape = (len(t_rel), n)
    arrays = []
    for name, value in (("positions", out[0]), ("velocities", out[1])):
        arr = np.asarray(real_array(value, f"trajectory {name}"), dtype=np.float64)
        if arr.shape != shape:
            raise ConfigurationError(
                f"trajectory {name} must have shape {shape} ({n} joints of the robot), got {arr.shape}"
            )
        arrays.append(arr)
    if not np.isfinite(arrays[1]).all():
        raise ConfigurationError("trajectory velocities must be finite (no NaN or inf)")
    return arrays[0], arrays[1]


def run(
    hardware: Hardware,
    controller: Controller,
    trajectory: Trajectory | None = None,
    *,
    duration: float | None = None,
    settle: float = 0.5,
    realtime: bool = False,
) -> RunLog:
    """Close the loop for a while.

    Args:
        hardware: The robot (simulated or real).
        controller: Its joint controller, stepped once per period.
        trajectory: Joint trajectory started now; ``None`` holds the first measured position.
        duration: Seconds to run; default the trajectory's duration plus ``settle``.
        settle: Seconds to keep commanding the end point after the trajectory (default duration).
        realtime: Pace the loop to the wall clock (for a live viewer); else run as fast as possible.

    Returns:
        The :class:`RunLog`.

    Raises:
        ConfigurationError: ``hardware`` is not a :class:`~modman.sim.hardware.Hardware`,
            ``controller`` has no ``step``, ``trajectory`` no ``sample``; ``settle`` is not a
            non-negative number or ``duration`` not a positive one, or the run would take more
            than :data:`MAX_PERIODS` periods; the trajectory's samples are not ``(T, n)`` finite
            numbers. All of these are found before the first period: nothing moves. During the
            run, the controller's and the hardware's errors (a non-finite measurement).
    """
    if not isinstance(hardware, Hardware):
        raise ConfigurationError(
            f"hardware must implement the Hardware interface, got {type(hardware).__name__}"
        )
    if not callable(getattr(controller, "step", None)):
        raise ConfigurationError(
            f"controller must have a step(t, q_meas, q_ref) method, got {type(controller).__name__}"
        )
    if trajectory is not None and not callable(getattr(trajectory, "sample", None)):
        raise ConfigurationError(f"trajectory must have a sample(t) method, got {type(trajectory).__name__}")
    if not (is_finite_real(settle) and settle >= 0):
        raise ConfigurationError(f"settle must be a non-negative number of seconds, got {shown(settle)}")
    period = hardware.period
    if duration is None:
        if trajectory is None:
            raise ConfigurationError("give a trajectory or a duration")
        traj_duration = getattr(trajectory, "duration", None)
        if not is_finite_real(traj_duration):
            raise ConfigurationError(
                f"trajectory duration must be a number of seconds, got {shown(traj_duration)}"
            )
        duration = float(traj_duration) + settle
    if not (is_finite_real(duration) and duration > 0):
        raise ConfigurationError(f"duration must be a positive number of seconds, got {shown(duration)}")
    # bounded before anything is allocated: 1e9 s would ask for terabytes
    if not duration / period <= MAX_PERIODS:
        raise ConfigurationError(
            f"duration {float(duration):g} s is more than {MAX_PERIODS} control periods of {period:g} s"
        )
    steps = max(1, round(duration / period))
    n = hardware.model.dof
    t_rel = np.arange(steps) * period
    if trajectory is None:
        q0 = np.asarray(hardware.read_encoders(), dtype=np.float64)
        if q0.shape != (n,):
            raise ConfigurationError(f"the encoders read shape {q0.shape}, the robot has {n} joints")
        q_ref, qd_ref = np.tile(q0, (steps, 1)), np.zeros((steps, n))
    else:
        q_ref, qd_ref = _sampled(trajectory, t_rel, n)
    # the whole command checked once, before the loop, on both paths: the fused loop does not
    # check it per period, and the generic one would fail part-way, after the arm has moved
    bad = ~np.isfinite(q_ref).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise ConfigurationError(
            f"the commanded positions are not finite (NaN or inf) from t = {t_rel[k]:.6g} s on"
        )
    from modman.sim import fused

    if fused.supports(hardware, controller):
        t_log, log, wall = fused.run_fused(hardware, controller, q_ref, realtime=realtime)  # type: ignore[arg-type]
        q_meas, pwm, q_true, qd_true, tau = log[0], log[1], log[2], log[3], log[4]
    else:
        t_log, q_meas, pwm, q_true, qd_true, tau, wall = _run_stepped(hardware, controller, q_ref, realtime)
    return RunLog(
        joint_names=hardware.model.joint_names,
        period=period,
        t=t_log,
        q_ref=q_ref,
        qd_ref=qd_ref,
        q_meas=q_meas,
        pwm=pwm,
        q=q_true,
        qd=qd_true,
        tau=tau,
        wall_time=wall,
    )


def _run_stepped(
    hardware: Hardware, controller: Controller, q_ref: Array, realtime: bool
) -> tuple[Array, Array, Array, Array | None, Array | None, Array | None, float]:
    """Run ``len(q_ref)`` periods through the public interfaces (any hardware and controller).

    Returns:
        ``(t, q_meas, pwm, q, qd, tau, wall_time)``; the true state is ``None`` unless the hardware
        is :class:`Instrumented`.
    """
    sim = hardware if isinstance(hardware, Instrumented) else None
    steps, n = q_ref.shape
    t_log = np.empty(steps)
    q_meas, pwm = np.empty((steps, n)), np.empty((steps, n))
    q_true = np.empty((steps, n)) if sim is not None else None
    qd_true = np.empty((steps, n)) if sim is not None else None
    tau = np.empty((steps, n)) if sim is not None else None

    read, write, wait, clock, step = (
        hardware.read_encoders,
        hardware.write_pwm,
        hardware.wait,
        hardware.time,
        controller.step,
    )
    wall0 = time.perf_counter()
    t0 = clock()
    for k in range(steps):
        t = clock()
        y = read()
        u = step(t, y, q_ref[k])
        write(u)
        t_log[k] = t
        q_meas[k] = y
        pwm[k] = u
        if sim is not None:
            assert q_true is not None and qd_true is not None and tau is not None
            q_true[k] = sim.q_true
            qd_true[k] = sim.qd_true
        wait()
        if sim is not None:
            assert tau is not None
            tau[k] = sim.tau
        if realtime and k % 10 == 9:
            ahead = (clock() - t0) - (time.perf_counter() - wall0)
            if ahead > 1e-3:
                time.sleep(ahead)
    wall = time.perf_counter() - wall0
    return t_log, q_meas, pwm, q_true, qd_true, tau, wall
