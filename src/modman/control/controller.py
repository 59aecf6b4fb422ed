"""The joint controller: PID plus the safety layer of a real module's firmware.

:class:`JointController` runs every control period (1 ms) on the measured joint angles and the
latest position command, and returns PWM duties. Around :class:`~modman.control.pid.JointPID` it
enforces:

- **position limits**: commands are clipped to the joint range; a measured angle beyond the range
  by more than ``limit_margin`` is a fault;
- **velocity limits**: the reference moves at most at the rated speed and at most
  ``accel_factor`` times the planner's default acceleration (a planned move passes through
  unchanged; a jump in the commands is turned into a braking-aware ramp, never a step); a measured
  speed above ``overspeed`` times the rated speed is a fault;
- **watchdog**: when no command arrives for ``watchdog_timeout`` seconds, the reference brakes to a
  stop at the acceleration limit and the joints hold there (state ``"hold"``); the next command
  resumes tracking from where the reference is, through the same ramp;
- **e-stop**: :meth:`JointController.estop` brakes the reference to a stop and holds, ignoring
  commands until :meth:`JointController.release` (a category-2 stop under servo control; cutting
  motor power and closing the brakes is the drive hardware's part, not modelled here);
- **slew-rate limit while stopping**: in every mode but ``tracking`` (hold, e-stop, fault, idle)
  the duty moves at most ``brake_slew * dt`` per period from the last one (default 40 per second:
  0.04 per 1 ms period), so no stop steps the PWM, whatever the error does.

Faults latch like the e-stop until :meth:`release`. Optional feed-forward: gravity compensation
from the static torques at the reference (:func:`modman.statics.gravity_torques`) and back-EMF
compensation of the reference speed, both through the inverse actuator model.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple, TypeGuard

import numpy as np
from numpy.typing import ArrayLike

from modman import validate
from modman._attributes import Attribute
from modman.control import _layout as lay
from modman.control.actuator import ActuatorModel
from modman.control.pid import JointPID, PIDGains, PIDState, joint_vector
from modman.errors import ConfigurationError
from modman.model import Model
from modman.typing import Array

__all__ = ["ControllerParams", "ControllerState", "Feedforward", "JointController", "LoopState"]

ControllerState = Literal["idle", "tracking", "hold", "estop", "fault"]
"""The controller's mode (:attr:`JointController.state`); its whole memory is a :class:`LoopState`."""
Feedforward = Callable[[Array, Array], Array]
"""``(q_ref (n,), qd_ref (n,)) -> duty (n,)`` added to the PID output before saturation."""


class LoopState(NamedTuple):
    """Everything a :class:`JointController` remembers between periods, as one value.

    Each period computes a new one from the old (:func:`modman.control._kernels.controller_period`,
    ``state' = step(params, state, inputs)``) and the controller replaces its value whole, so a
    period that raises leaves the controller as it was. A NamedTuple: one is built every period,
    and a tuple is the cheapest immutable record (a frozen dataclass costs four times as much).

    Attributes:
        x: ``(8, n)`` rows: target, previous target, reference, reference velocity, previous
            measurement, filtered speed, integral term, output duty (read-only once handed out).
        mode: The mode, an index into :data:`modman.control._kernels.MODES` (``idle``,
            ``tracking``, ``hold``, ``estop``, ``fault``).
        t_last: Time of the last period (s), ``-inf`` before the first.
        last_command: Time of the last command (s): the watchdog's clock.
        started: False until the first period or :meth:`JointController.reset`.
        fault: Why the controller faulted, or ``None``.
    """

    x: Array
    mode: int
    t_last: float
    last_command: float
    started: bool
    fault: str | None


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion for a new controller to continue (:meth:`JointController.reset`), each ``(n,)``.

    Attributes:
        reference: The reference to continue from (clipped to the limits).
        reference_velocity: Its speed.
        velocity: The filtered measured speed.
        previous: The measurement of the period before.
        duty: The last duty (the slew limit's starting point).
    """

    reference: ArrayLike
    reference_velocity: ArrayLike
    velocity: ArrayLike
    previous: ArrayLike
    duty: ArrayLike


@dataclass(frozen=True, eq=False)
class ControllerParams:
    """The constants of a controller's period, packed for its kernel.

    Attributes:
        rows: ``(13, n)`` read-only: lower and upper limits, the limits widened by the fault
            margin, the overspeed limit, ``v_max``, ``a_max``, ``kp``, ``ki``, ``kd``,
            ``i_limit``, the derivative filter's ``beta`` and the duty's slew limit per period
            when not tracking (rows ``LOWER`` ... ``SLEW`` of :mod:`modman.control._kernels`).
        dt: Control period (s).
        watchdog_timeout: Seconds without a command before the reference brakes and holds.
    """

    rows: Array
    dt: float
    watchdog_timeout: float


class JointController:
    """PID position control of all joints with limits, watchdog and e-stop.

    Its memory is one :class:`LoopState` value (:attr:`loop_state`), its constants one
    :class:`ControllerParams` (:attr:`params`); a period is one compiled call of the pure
    kernel on them.

    Args:
        pid: The PID controllers (their gains; their ``dt`` is the control period).
        lower: ``(n,)`` lower joint limits.
        upper: ``(n,)`` upper joint limits.
        v_max: ``(n,)`` reference speed limits.
        a_max: ``(n,)`` reference acceleration limits.
        watchdog_timeout: Seconds without a command before the joints brake and hold.
        overspeed: Measured speed / ``v_max`` above which the controller faults.
        limit_margin: How far (rad or m) a measured angle may pass a limit before a fault.
        feedforward: Optional duty feed-forward ``f(q_ref, qd_ref)``.
        joint_names: Names used in fault messages (default ``joint 0``, ``joint 1``, ...).
        brake_slew: Largest duty change per second in every mode but ``tracking`` (the stops'
            slew-rate limit; 40/s is 0.04 per 1 ms period, under the 0.05 the bus promises).

    Raises:
        ConfigurationError: ``pid`` is not a :class:`JointPID`; a limit that is not real numbers,
            a scalar or ``(n,)``, finite (and positive for ``v_max``, ``a_max``); a timeout,
            ``overspeed`` or margin that is not a positive number (``True`` is not one second);
            ``joint_names`` that are not ``n`` strings; a ``feedforward`` that is not callable.
    """

    def __init__(
        self,
        pid: JointPID,
        *,
        lower: ArrayLike,
        upper: ArrayLike,
        v_max: ArrayLike,
        a_max: ArrayLike,
        watchdog_timeout: float = 0.05,
        overspeed: float = 1.5,
        limit_margin: float = 0.02,
        feedforward: Feedforward | None = None,
        joint_names: Sequence[str] | None = None,
        brake_slew: float = 40.0,
    ) -> None:
        if not isinstance(pid, JointPID):
            raise ConfigurationError(f"pid must be a JointPID, got {type(pid).__name__}")
        n = pid.dof
        if joint_names is None:
            self.joint_names = tuple(f"joint {k}" for k in range(n))
        else:
            # a str is iterable too, but "abcdef" is not six joint names
            if isinstance(joint_names, str) or not isinstance(joint_names, Iterable):
                raise ConfigurationError(
                    f"joint_names must be a sequence of strings, got {validate.shown(joint_names)}"
                )
            self.joint_names = tuple(joint_names)
            if not all(isinstance(name, str) for name in self.joint_names):
                raise ConfigurationError(
                    f"joint_names must be strings, got {validate.shown(self.joint_names)}"
                )
        if len(self.joint_names) != n:
            raise ConfigurationError(f"joint_names has {len(self.joint_names)} names for {n} joints")
        if feedforward is not None and not callable(feedforward):
            raise ConfigurationError(
                f"feedforward must be a callable f(q_ref, qd_ref), got {validate.shown(feedforward)}"
            )
        self._pid = pid
        self.dt = pid.dt

        def vec(x: ArrayLike, name: str) -> Array:
            arr = validate.array(x, name)
            if arr.shape not in ((), (1,), (n,)):
                raise ConfigurationError(f"{name} must be a number or {n} numbers, got shape {arr.shape}")
            out = np.broadcast_to(arr.reshape(-1) if arr.ndim else arr, (n,)).copy()
            out.setflags(write=False)
            return out

        def positive(x: ArrayLike, name: str) -> Array:
            arr = vec(x, name)
            if np.any(arr <= 0):
                raise ConfigurationError(f"{name} must be positive numbers, got {validate.shown(arr)}")
            return arr

        self.lower, self.upper = vec(lower, "lower"), vec(upper, "upper")
        if np.any(self.lower > self.upper):
            raise ConfigurationError("lower joint limits must not exceed the upper ones")
        self.v_max = positive(v_max, "v_max")
        self.a_max = positive(a_max, "a_max")
        self.watchdog_timeout = validate.positive_number(watchdog_timeout, "watchdog_timeout")
        self.overspeed = validate.positive_number(overspeed, "overspeed")
        self.limit_margin = validate.positive_number(limit_margin, "limit_margin")
        self.brake_slew = validate.positive_number(brake_slew, "brake_slew")
        self.feedforward = feedforward
        g = pid.gains
        rows = np.zeros((lay.PARAM_ROWS, n))
        rows[lay.LOWER], rows[lay.UPPER] = self.lower, self.upper
        rows[lay.LOWER_MARGIN] = self.lower - self.limit_margin
        rows[lay.UPPER_MARGIN] = self.upper + self.limit_margin
        rows[lay.OVERSPEED] = self.overspeed * self.v_max
        rows[lay.V_MAX], rows[lay.A_MAX] = self.v_max, self.a_max
        rows[lay.KP], rows[lay.KI], rows[lay.KD], rows[lay.I_LIMIT] = g.kp, g.ki, g.kd, g.i_limit
        rows[lay.BETA] = pid.beta
        rows[lay.SLEW] = self.brake_slew * self.dt
        rows.setflags(write=False)
        self.params = ControllerParams(rows=rows, dt=self.dt, watchdog_timeout=self.watchdog_timeout)
        """The constants of the period, packed for the kernel."""
        # a writable copy for the kernel: read-only arrays are a numba type of their own
        self._par = rows.copy()
        from modman.control import _kernels  # numba, imported when a controller is made

        self._k = _kernels
        self._no_ff = np.zeros(n)
        self._s = LoopState(np.zeros((lay.STATE_ROWS, n)), lay.IDLE, -math.inf, -math.inf, False, None)

    @classmethod
    def for_model(
        cls,
        model: Model,
        *,
        dt: float = 1e-3,
        gains: PIDGains | None = None,
        gravity_compensation: bool = False,
        velocity_feedforward: bool = False,
        payload_kg: float = 0.0,
        watchdog_timeout: float = 0.05,
        accel_factor: float = 2.0,
        brake_slew: float = 40.0,
    ) -> JointController:
        """The controller of a model's joints with the catalog's gains and the rated speeds.

        Args:
            model: The robot.
            dt: Control period (s).
            gains: PID gains, default :meth:`PIDGains.for_model`.
            gravity_compensation: Feed forward the static joint torques of the reference pose
                (with ``payload_kg`` at every end effector).
            velocity_feedforward: Feed forward the back-EMF of the reference speed.
            payload_kg: Payload assumed by the gravity compensation.
            watchdog_timeout: Seconds without a command before holding.
            accel_factor: Reference acceleration limit as a multiple of the planner's default
                acceleration (rated speed / :data:`~modman.planning.trapezoid.DEFAULT_RAMP_TIME`).
            brake_slew: Largest duty change per second out of ``tracking`` (see the constructor).

        Raises:
            ConfigurationError: ``model`` is not a :class:`~modman.model.Model`; ``gains`` is not
                a :class:`PIDGains` for the model's joints; ``payload_kg`` is not a non-negative
                finite number or ``accel_factor`` not a positive one (checked even when unused,
                so a bad value is not silently ignored); and the constructor's errors.
        """
        from modman.planning.trapezoid import joint_limits

        if not isinstance(model, Model):
            raise ConfigurationError(f"model must be a Model, got {type(model).__name__}")
        accel_factor = validate.positive_number(accel_factor, "accel_factor")
        payload = validate.number(payload_kg, "payload_kg", low=0.0)
        v_max, a_default = joint_limits(model)
        pid = JointPID(gains if gains is not None else PIDGains.for_model(model), dt=dt)
        if pid.dof != model.dof:
            raise ConfigurationError(f"gains are for {pid.dof} joints, the model has {model.dof}")
        feedforward: Feedforward | None = None
        if gravity_compensation or velocity_feedforward:
            from modman.statics import gravity_torques

            act = ActuatorModel.for_model(model)
            # the inverse actuator model is linear: duty = c_tau tau + c_v qd (pwm_for_torque)
            c_tau = act.pwm_for_torque(np.ones(model.dof))
            c_v = (
                act.pwm_for_torque(np.zeros(model.dof), np.ones(model.dof)) if velocity_feedforward else None
            )

            def feedforward(q_ref: Array, qd_ref: Array) -> Array:
                duty = (
                    c_tau * gravity_torques(model, q_ref, payload_kg=payload) if gravity_compensation else 0.0
                )
                return duty + c_v * qd_ref if c_v is not None else duty + np.zeros(model.dof)

        return cls(
            pid,
            lower=model.lower,
            upper=model.upper,
            v_max=v_max,
            a_max=float(accel_factor) * a_default,
            watchdog_timeout=watchdog_timeout,
            feedforward=feedforward,
            joint_names=model.joint_names,
            brake_slew=brake_slew,
        )

    # --- state -----------------------------------------------------------------------------

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self._pid.dof

    @property
    def pid(self) -> JointPID:
        """The PID part: the gains and period, and (a copy of) the controller's PID state.

        A new :class:`JointPID` on every access: stepping or resetting it does not change the
        controller (use :meth:`reset`).
        """
        pid = JointPID(self._pid.gains, self._pid.dt)
        pid.restore(PIDState(self._s.x[lay.Q_PREV :], self._s.started))  # restore copies
        return pid

    @property
    def loop_state(self) -> LoopState:
        """The controller's whole memory, one value (a read-only copy; see :meth:`restore`)."""
        x = self._s.x.copy()
        x.setflags(write=False)
        return self._s._replace(x=x)

    def restore(self, state: LoopState) -> None:
        """Continue from a state taken earlier (:attr:`loop_state`), e.g. after a fused loop ran it.

        Raises:
            ConfigurationError: ``state`` is not a :class:`LoopState` of this controller's size:
                ``(8, n)`` finite values, a mode in range, times that are numbers.
        """
        if not isinstance(state, LoopState):
            raise ConfigurationError(f"state must be a LoopState, got {type(state).__name__}")
        x = validate.array(state.x, "controller state x", (lay.STATE_ROWS, self.dof)).copy()
        mode = validate.integer(state.mode, "controller state mode", low=0, high=len(lay.MODES) - 1)
        t_last = _time(state.t_last, "controller state t_last")
        last = _time(state.last_command, "controller state last_command")
        fault = state.fault
        if fault is not None and not isinstance(fault, str):
            raise ConfigurationError(f"controller state fault must be a string or None, got {fault!r}")
        started = validate.boolean(state.started, "controller state started")
        self._s = LoopState(x, mode, t_last, last, started, fault)

    @property
    def state(self) -> ControllerState:
        """``idle`` (holding, no command yet), ``tracking``, ``hold`` (watchdog), ``estop``, ``fault``."""
        mode: ControllerState = lay.MODES[self._s.mode]  # type: ignore[assignment]
        return mode

    @property
    def fault(self) -> str | None:
        """Why the controller faulted (joint and limit), or ``None``."""
        return self._s.fault

    reference = Attribute[Array](
        lambda self: self._s.x[lay.REF].copy(), "``(n,)`` the limited reference the PID tracks."
    )
    reference_velocity = Attribute[Array](
        lambda self: self._s.x[lay.REF_V].copy(), "``(n,)`` speed of the limited reference."
    )
    duty = Attribute[Array](lambda self: self._s.x[lay.DUTY].copy(), "``(n,)`` the last output duty.")
    previous_measurement = Attribute[Array](
        lambda self: self._s.x[lay.Q_PREV].copy(), "``(n,)`` the last period's measured angles."
    )
    integral = Attribute[Array](
        lambda self: self._s.x[lay.INTEGRAL].copy(), "``(n,)`` the PID's integral terms (duty)."
    )
    velocity = Attribute[Array](
        lambda self: self._s.x[lay.VEL].copy(), "``(n,)`` the PID's low-pass filtered measured speed (rad/s)."
    )

    def estop(self) -> None:
        """Emergency stop: brake the reference to a stop and hold; commands are ignored."""
        if self._s.mode != lay.FAULT:
            self._s = self._s._replace(mode=lay.ESTOP)

    def release(self) -> None:
        """Clear an e-stop or a fault: hold where the reference is and accept commands again."""
        s = self._s
        x = s.x.copy()
        x[lay.TARGET] = x[lay.REF]
        mode = lay.IDLE if s.mode in (lay.ESTOP, lay.FAULT) else s.mode
        self._s = s._replace(x=x, mode=mode, fault=None)

    def reset(
        self, q_meas: ArrayLike, *, integral: ArrayLike | None = None, motion: Motion | None = None
    ) -> None:
        """Start holding at ``q_meas`` (from rest by default), optionally continuing a motion.

        A controller taking over an arm that is already holding a pose (a rebuilt model after a
        hot plug, say) passes the integral terms that carried the load, so the arm does not sag
        while they wind up again; one taking over an arm in motion passes the old controller's
        reference, its speed, the speed estimate, the previous measurement and the last duty as
        well, so that braking continues from where it was (no step in the reference, the
        derivative term or the PWM). Clears the e-stop and faults; the watchdog starts now.

        Args:
            q_meas: ``(n,)`` measured angles.
            integral: ``(n,)`` integral terms (duty), zero by default.
            motion: The motion to continue (:class:`Motion`); from rest at ``q_meas`` by default.

        Raises:
            ConfigurationError: An argument that is not ``(n,)`` finite (nothing changes).
        """
        n = self.dof
        pid_x = self._pid.rest(q_meas, integral=integral)
        x = np.zeros((lay.STATE_ROWS, n))
        x[lay.Q_PREV :] = pid_x
        start = pid_x[0]
        if motion is not None:
            if not isinstance(motion, Motion):
                raise ConfigurationError(f"motion must be a Motion, got {type(motion).__name__}")
            for name in ("reference", "reference_velocity", "velocity", "previous", "duty"):
                validate.array(getattr(motion, name), f"motion.{name}", (n,))
            start = motion.reference
            x[lay.REF_V], x[lay.VEL], x[lay.Q_PREV] = (
                motion.reference_velocity,
                motion.velocity,
                motion.previous,
            )
            x[lay.DUTY] = np.clip(motion.duty, -1.0, 1.0)
        x[lay.TARGET] = x[lay.PREV_TARGET] = x[lay.REF] = np.clip(start, self.lower, self.upper)
        self._s = LoopState(x, lay.IDLE, -math.inf, -math.inf, True, None)

    # --- the control period ----------------------------------------------------------------

    def step(self, t: float, q_meas: ArrayLike, q_ref: ArrayLike | None = None) -> Array:
        """One control period at time ``t``: PWM duties ``(n,)`` in ``[-1, 1]``.

        Args:
            t: Current time (s), used by the watchdog.
            q_meas: ``(n,)`` measured joint angles.
            q_ref: ``(n,)`` position command of this period, or ``None`` when none arrived.

        Raises:
            ConfigurationError: ``t`` is not a finite number, or earlier than the last step's
                (the watchdog needs a clock that does not run backwards); ``q_meas`` or ``q_ref``
                is not ``(n,)`` finite; the feed-forward returns anything but ``(n,)`` finite
                numbers. The controller's state is then left as it was before the call.
        """
        s = self._s
        # a NaN time would switch the watchdog off for good (every comparison with it is false)
        if type(t) is not float or not math.isfinite(t):
            t = validate.number(t, "t")
        if t < s.t_last:
            raise ConfigurationError(
                f"t ran backwards: {t!r} s after {s.t_last!r} s (reset() restarts the clock)"
            )
        n = self._no_ff.shape[0]
        # the shapes here, the finiteness in the kernel (it then computes nothing)
        y = q_meas if _plain(q_meas, n) else validate.array(q_meas, "q_meas", (n,))
        has_cmd = q_ref is not None
        cmd = y if q_ref is None else q_ref if _plain(q_ref, n) else validate.array(q_ref, "q_ref", (n,))
        out = np.empty((lay.STATE_ROWS, n))
        par = self._par
        if self.feedforward is None:
            status, mode, last = self._k.controller_period(
                par, self.dt, self.watchdog_timeout, s.x, s.mode, s.last_command, s.started,
                t, y, cmd, has_cmd, self._no_ff, out,
            )  # fmt: skip
        else:
            status, mode, last = self._k.admit(
                par, self.watchdog_timeout, s.x, s.mode, s.last_command, s.started, t, y, cmd, has_cmd, out
            )
            if status == 0:
                ff = self._feedforward(out, mode)
                fault, j = self._k.track(par, self.dt, mode, out, y, ff, out)
                if fault:
                    status, mode = fault * 1024 + j, lay.FAULT
        if status < 0:
            name = "q_meas" if status == lay.BAD_MEASUREMENT else "q_ref"
            raise ConfigurationError(f"{name} must be finite (no NaN or inf)")
        fault_text = s.fault if status == 0 else self.fault_message(status, y, out[lay.VEL])
        self._s = LoopState(out, mode, t, last, True, fault_text)
        return out[lay.DUTY].copy()

    def _feedforward(self, x: Array, mode: int) -> Array:
        """The feed-forward duty at this period's command (tracking) or the held reference."""
        assert self.feedforward is not None
        if mode == lay.TRACKING:
            # at this period's command, which a feasible stream's reference lands on exactly
            v_cmd = np.clip((x[lay.TARGET] - x[lay.PREV_TARGET]) / self.dt, -self.v_max, self.v_max)
            raw = self.feedforward(x[lay.TARGET].copy(), v_cmd)
        else:
            raw = self.feedforward(x[lay.REF].copy(), np.zeros(self.dof))
        # the compiled period reads n values from it unchecked: a short array would be read out
        # of bounds, a NaN would become the PWM duty
        return joint_vector(raw, self.dof, "feedforward duty")

    def fault_message(self, status: int, y: Array, velocity: Array) -> str:
        """The fault text of a kernel status ``fault * 1024 + joint`` (1: position, 2: speed).

        Args:
            status: The kernel's status of the faulting period.
            y: ``(n,)`` the measurement of that period.
            velocity: ``(n,)`` the filtered speed after it.
        """
        fault, k = divmod(status, 1024)
        if fault == 1:
            return (
                f"{self.joint_names[k]} at {y[k]:.6g} is beyond its limits "
                f"[{self.lower[k]:.6g}, {self.upper[k]:.6g}]"
            )
        return (
            f"{self.joint_names[k]} moves at {velocity[k]:.4g}, over {self.overspeed:g} x "
            f"its speed limit {self.v_max[k]:.4g}"
        )


def _time(value: object, name: str) -> float:
    """A time of the state: a finite number, or ``-inf`` for never."""
    if isinstance(value, float) and value == -math.inf:
        return value
    return validate.number(value, name)


def _plain(x: object, n: int) -> TypeGuard[Array]:
    """An ``(n,)`` float64 array: the per-period case, passed on without conversion."""
    return type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,)
