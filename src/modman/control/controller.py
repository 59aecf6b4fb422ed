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
  motor power and closing the brakes is the drive hardware's part, not modelled here).

Faults latch like the e-stop until :meth:`release`. Optional feed-forward: gravity compensation
from the static torques at the reference (:func:`modman.statics.gravity_torques`) and back-EMF
compensation of the reference speed, both through the inverse actuator model.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.validate import is_finite_real, real_array, shown
from modman.control.actuator import ActuatorModel
from modman.control.pid import JointPID, PIDGains, joint_vector
from modman.errors import ConfigurationError
from modman.model import Model

__all__ = ["ControllerState", "Feedforward", "JointController"]

Array = NDArray[np.float64]
ControllerState = Literal["idle", "tracking", "hold", "estop", "fault"]
Feedforward = Callable[[Array, Array], Array]
"""``(q_ref (n,), qd_ref (n,)) -> duty (n,)`` added to the PID output before saturation."""
_Saved = tuple[float, bool, float, ControllerState, Array, Array, Array, bool, Array, Array, Array, Array]
"""The state :meth:`JointController.step` may change before it calls the feed-forward."""


class JointController:
    """PID position control of all joints with limits, watchdog and e-stop.

    Args:
        pid: The PID controllers (their ``dt`` is the control period).
        lower: ``(n,)`` lower joint limits.
        upper: ``(n,)`` upper joint limits.
        v_max: ``(n,)`` reference speed limits.
        a_max: ``(n,)`` reference acceleration limits.
        watchdog_timeout: Seconds without a command before the joints brake and hold.
        overspeed: Measured speed / ``v_max`` above which the controller faults.
        limit_margin: How far (rad or m) a measured angle may pass a limit before a fault.
        feedforward: Optional duty feed-forward ``f(q_ref, qd_ref)``.
        joint_names: Names used in fault messages (default ``joint 0``, ``joint 1``, ...).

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
                    f"joint_names must be a sequence of strings, got {shown(joint_names)}"
                )
            self.joint_names = tuple(joint_names)
            if not all(isinstance(name, str) for name in self.joint_names):
                raise ConfigurationError(f"joint_names must be strings, got {shown(self.joint_names)}")
        if len(self.joint_names) != n:
            raise ConfigurationError(f"joint_names has {len(self.joint_names)} names for {n} joints")
        if feedforward is not None and not callable(feedforward):
            raise ConfigurationError(
                f"feedforward must be a callable f(q_ref, qd_ref), got {shown(feedforward)}"
            )
        self.pid = pid
        self.dt = pid.dt

        def vec(x: ArrayLike, name: str, positive: bool = False) -> Array:
            arr = real_array(x, name)
            if arr.shape not in ((), (1,), (n,)):
                raise ConfigurationError(f"{name} must be a number or {n} numbers, got shape {arr.shape}")
            arr = np.broadcast_to(arr.reshape(-1) if arr.ndim else arr, (n,)).copy()
            if not np.all(np.isfinite(arr)) or (positive and np.any(arr <= 0)):
                raise ConfigurationError(f"{name} must be {'positive ' if positive else ''}finite numbers")
            return arr

        self.lower, self.upper = vec(lower, "lower"), vec(upper, "upper")
        if np.any(self.lower > self.upper):
            raise ConfigurationError("lower joint limits must not exceed the upper ones")
        self.v_max = vec(v_max, "v_max", positive=True)
        self.a_max = vec(a_max, "a_max", positive=True)
        for name, value in (
            ("watchdog_timeout", watchdog_timeout),
            ("overspeed", overspeed),
            ("limit_margin", limit_margin),
        ):
            if not (is_finite_real(value) and value > 0):
                raise ConfigurationError(f"{name} must be a positive number, got {shown(value)}")
        self.watchdog_timeout = float(watchdog_timeout)
        self.overspeed = float(overspeed)
        self.limit_margin = float(limit_margin)
        self.feedforward = feedforward
        self._lower_margin = self.lower - self.limit_margin
        self._upper_margin = self.upper + self.limit_margin
        self._overspeed_limit = self.overspeed * self.v_max
        self._state: ControllerState = "idle"
        self._fault: str | None = None
        self._estop_requested = False
        self._started = False
        self._target = np.zeros(n)
        self._prev_target = np.zeros(n)
        self._ref = np.zeros(n)
        self._ref_v = np.zeros(n)
        self._last_command = -math.inf
        self._t_last = -math.inf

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

        Raises:
            ConfigurationError: ``model`` is not a :class:`~modman.model.Model`; ``gains`` is not
                a :class:`PIDGains` for the model's joints; ``payload_kg`` is not a non-negative
                finite number or ``accel_factor`` not a positive one (checked even when unused,
                so a bad value is not silently ignored); and the constructor's errors.
        """
        from modman.planning.trapezoid import joint_limits

        if not isinstance(model, Model):
            raise ConfigurationError(f"model must be a Model, got {type(model).__name__}")
        if not (is_finite_real(accel_factor) and accel_factor > 0):
            raise ConfigurationError(f"accel_factor must be a positive number, got {shown(accel_factor)}")
        if not (is_finite_real(payload_kg) and payload_kg >= 0):
            raise ConfigurationError(
                f"payload_kg must be a non-negative number of kg, got {shown(payload_kg)}"
            )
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
            payload = float(payload_kg)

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
        )

    # --- state -----------------------------------------------------------------------------

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.pid.dof

    @property
    def state(self) -> ControllerState:
        """``idle`` (holding, no command yet), ``tracking``, ``hold`` (watchdog), ``estop``, ``fault``."""
        return self._state

    @property
    def fault(self) -> str | None:
        """Why the controller faulted (joint and limit), or ``None``."""
        return self._fault

    @property
    def reference(self) -> Array:
        """``(n,)`` the limited reference the PID tracks."""
        return self._ref.copy()

    @property
    def reference_velocity(self) -> Array:
        """``(n,)`` speed of the limited reference."""
        return self._ref_v.copy()

    def estop(self) -> None:
        """Emergency stop: brake the reference to a stop and hold; commands are ignored."""
        self._estop_requested = True
        if self._state != "fault":
            self._state = "estop"

    def release(self) -> None:
        """Clear an e-stop or a fault: hold where the reference is and accept commands again."""
        self._estop_requested = False
        self._fault = None
        if self._state in ("estop", "fault"):
            self._state = "idle"
        self._target = self._ref.copy()

    def reset(self, q_meas: ArrayLike, *, integral: ArrayLike | None = None) -> None:
        """Start holding at ``q_meas`` from rest, optionally with given PID integrals.

        A controller taking over an arm that is already holding a pose (a rebuilt model after a
        hot plug, say) passes the integral terms that carried the load, so the arm does not sag
        while they wind up again. Clears the e-stop and faults; the watchdog starts now.

        Args:
            q_meas: ``(n,)`` measured angles.
            integral: ``(n,)`` integral terms (duty), zero by default.
        """
        y = joint_vector(q_meas, self.dof, "q_meas")
        self.pid.reset(y, integral=integral)
        self._ref = np.clip(y, self.lower, self.upper)
        self._ref_v = np.zeros(self.dof)
        self._target = self._ref.copy()
        self._prev_target = self._ref.copy()
        self._started = True
        self._last_command = -math.inf
        self._t_last = -math.inf
        self._estop_requested = False
        self._fault = None
        self._state = "idle"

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
                numbers (the controller's state is then left as it was before the call).
        """
        # a NaN time would switch the watchdog off for good (every comparison with it is false)
        if type(t) is not float and (isinstance(t, bool) or not isinstance(t, numbers.Real)):
            raise ConfigurationError(f"t must be a number of seconds, got {t!r}")
        if not math.isfinite(t):
            raise ConfigurationError(f"t must be finite, got {t!r}")
        if t < self._t_last:
            raise ConfigurationError(
                f"t ran backwards: {t!r} s after {self._t_last!r} s (reset() restarts the clock)"
            )
        y = joint_vector(q_meas, self.dof, "q_meas")
        # checked before anything changes, so a rejected command leaves the state as it was
        cmd = None if q_ref is None else joint_vector(q_ref, self.dof, "q_ref")
        # only with a feed-forward can the call fail after the state has changed (below): keep it
        saved = self._save() if self.feedforward is not None else None
        self._t_last = t
        if not self._started:
            self.pid.reset(y)
            self._ref = np.clip(y, self.lower, self.upper)
            self._target = self._ref.copy()
            self._prev_target = self._ref.copy()
            self._started = True
            self._last_command = t
        if cmd is not None and self._state in ("idle", "tracking", "hold"):
            self._target = np.clip(cmd, self.lower, self.upper)
            self._state = "tracking"
            self._last_command = t
        if self._state == "tracking" and t - self._last_command > self.watchdog_timeout:
            self._state = "hold"
        pid = self.pid
        if not pid._started:
            pid.reset(y)
        if self.feedforward is None:
            ff = pid._no_ff
        else:
            try:
                if self._state == "tracking":
                    # at this period's command, which a feasible stream's reference lands on exactly
                    v_cmd = np.clip((self._target - self._prev_target) / self.dt, -self.v_max, self.v_max)
                    raw = self.feedforward(self._target.copy(), v_cmd)
                else:
                    raw = self.feedforward(self._ref.copy(), np.zeros(self.dof))
                # the compiled period reads n values from it unchecked: a short array would be read
                # out of bounds, a NaN would become the PWM duty
                ff = joint_vector(raw, self.dof, "feedforward duty")
            except BaseException:
                assert saved is not None
                self._restore(saved)
                raise
        g = pid.gains
        fault, j = pid._kernels.controller_period(
            self._state == "tracking",
            self._state != "fault",
            y,
            self._target,
            self._prev_target,
            self._ref,
            self._ref_v,
            self.lower,
            self.upper,
            self._lower_margin,
            self._upper_margin,
            self._overspeed_limit,
            self.v_max,
            self.a_max,
            self.dt,
            ff,
            pid._q_prev,
            pid._v,
            pid._I,
            pid._u,
            g.kp,
            g.ki,
            g.kd,
            g.i_limit,
            pid._beta,
        )
        if fault:
            self._set_fault(fault, j, y)
        return pid._u.copy()

    def _save(self) -> _Saved:
        """What :meth:`step` may change before the feed-forward is called (see :meth:`_restore`)."""
        pid = self.pid
        return (
            self._t_last,
            self._started,
            self._last_command,
            self._state,
            self._target,  # replaced, never written in place, before the feed-forward call
            self._prev_target,
            self._ref,
            pid._started,
            pid._q_prev,
            pid._v.copy(),  # pid.reset writes these three in place
            pid._I.copy(),
            pid._u.copy(),
        )

    def _restore(self, saved: _Saved) -> None:
        pid = self.pid
        (
            self._t_last,
            self._started,
            self._last_command,
            self._state,
            self._target,
            self._prev_target,
            self._ref,
            pid._started,
            pid._q_prev,
            v,
            integral,
            u,
        ) = saved
        pid._v[:], pid._I[:], pid._u[:] = v, integral, u

    def _set_fault(self, fault: int, k: int, y: Array) -> None:
        if fault == 1:
            reason = (
                f"{self.joint_names[k]} at {y[k]:.6g} is beyond its limits "
                f"[{self.lower[k]:.6g}, {self.upper[k]:.6g}]"
            )
        else:
            reason = (
                f"{self.joint_names[k]} moves at {self.pid._v[k]:.4g}, over {self.overspeed:g} x "
                f"its speed limit {self.v_max[k]:.4g}"
            )
        self._fault = reason
        self._state = "fault"
