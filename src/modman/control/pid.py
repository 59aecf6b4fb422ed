"""Discrete PID position control per joint (paper section IV-A), output PWM duty in [-1, 1].

Per joint, every sample period ``dt`` (1 ms)::

    e     = q_ref - q_meas                                   link-side angle error
    v     = v + beta ((q_meas - q_meas_prev) / dt - v)        EWMA low-pass of the measured speed
    I     = clip(I + ki e dt, -i_limit, i_limit)             clamped integral (anti-windup)
    u     = clip(kp e + I - kd v + u_ff, -1, 1)

The derivative acts on the measurement (no kick when the reference steps) through a first-order
low-pass, the exponentially weighted moving average of the paper, ``beta = dt / (dt + 1 / (2 pi
f_c))``. Anti-windup has two parts: the integral is clamped to ``i_limit`` (the paper's
saturation in the integral term), and it is frozen while the output is saturated in the direction
the error pushes (conditional integration), so a long saturating move leaves no wound-up integral.

Gains are in PWM duty per radian (and per rad/s, per rad s). They come per module size from the
catalog's ``pid`` entry of each joint module (:meth:`PIDGains.for_model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from modman import validate
from modman.control.actuator import ActuatorModel, ActuatorParams
from modman.errors import ConfigurationError
from modman.model import Model
from modman.typing import Array
from modman.validate import is_finite_real, real_array, shown

__all__ = ["JointPID", "PIDGains", "PIDState", "design_gains", "joint_vector"]

_KEYS = ("kp", "ki", "kd", "i_limit", "d_cutoff_hz")


@dataclass(frozen=True, eq=False)
class PIDGains:
    """Per-joint PID gains, each ``(n,)``.

    Attributes:
        kp: Proportional gain (duty / rad).
        ki: Integral gain (duty / (rad s)).
        kd: Derivative gain on the measured speed (duty s / rad).
        i_limit: Clamp of the integral term (duty), in ``[0, 1]``.
        d_cutoff_hz: Cut-off frequency of the low-pass on the measured speed (Hz).
    """

    kp: Array
    ki: Array
    kd: Array
    i_limit: Array
    d_cutoff_hz: Array

    def __post_init__(self) -> None:
        """Check and freeze the gains.

        Raises:
            ConfigurationError: A gain that is not real numbers (strings, ragged lists, mappings),
                negative or non-finite, gains of different lengths, ``i_limit`` outside
                ``[0, 1]`` or a cut-off that is not positive.
        """
        n = None
        for f in fields(self):
            # a copy: the caller's array must not be frozen
            arr = np.array(real_array(getattr(self, f.name), f"PID gain {f.name}"), dtype=np.float64)
            if arr.ndim == 0:
                arr = arr[None]
            if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ConfigurationError(f"PID gain {f.name} must be non-negative finite numbers, got {arr}")
            n = len(arr) if n is None else n
            if len(arr) != n:
                raise ConfigurationError(f"PID gain {f.name} has {len(arr)} values, expected {n}")
            arr.setflags(write=False)
            object.__setattr__(self, f.name, arr)
        if np.any(self.i_limit > 1.0):
            raise ConfigurationError("PID i_limit is a duty cycle: it must be within [0, 1]")
        if np.any(self.d_cutoff_hz <= 0):
            raise ConfigurationError("PID d_cutoff_hz must be positive")

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.kp)

    @classmethod
    def for_model(cls, model: Model) -> PIDGains:
        """Gains of a model's joints: each module's catalog ``pid`` entry (per module size).

        A joint module without one gets :func:`design_gains` for its actuator. The entries were
        checked when the catalog loaded (:class:`modman.catalog.PIDSpec`).
        """
        rows: list[dict[str, float]] = []
        actuators: tuple[ActuatorParams, ...] | None = None
        for k, j in enumerate(model.joints):
            pid = model.assembly.module(j.instance).pid
            if pid is None:
                if actuators is None:
                    actuators = ActuatorModel.for_model(model).params
                rows.append(design_gains(actuators[k]))
                continue
            rows.append({key: getattr(pid, key) for key in _KEYS})
        return cls(**{key: np.array([r[key] for r in rows]) for key in _KEYS})


def design_gains(
    act: ActuatorParams, *, inertia: float | None = None, bandwidth: float = 60.0
) -> dict[str, float]:
    """Default gains for an actuator without catalog gains, by pole placement.

    Under PWM (voltage) control the motor is close to a velocity source: ``qd = K_v u`` with
    ``K_v = V / (N k_t)``, lagged by ``tau = J R / (N k_t)^2``. A PD on it places both poles at
    ``-bandwidth`` rad/s; the integral is a fifth of the bandwidth, clamped at 0.3 duty.

    Args:
        act: The actuator.
        inertia: Link-side inertia seen by the joint (kg m^2); default twice the armature.
        bandwidth: Closed-loop bandwidth (rad/s).

    Raises:
        ConfigurationError: ``act`` is not an :class:`ActuatorParams`, or ``inertia`` or
            ``bandwidth`` is not a positive finite number (negative gains would follow).
    """
    if not isinstance(act, ActuatorParams):
        raise ConfigurationError(f"design_gains needs an ActuatorParams, got {type(act).__name__}")
    if inertia is not None and not (is_finite_real(inertia) and inertia > 0):
        raise ConfigurationError(f"inertia must be a positive number of kg m^2, got {shown(inertia)}")
    if not (is_finite_real(bandwidth) and bandwidth > 0):
        raise ConfigurationError(f"bandwidth must be a positive number of rad/s, got {shown(bandwidth)}")
    N, k_t = act.gear_ratio, act.torque_constant
    J = inertia if inertia is not None else 2.0 * N * N * act.rotor_inertia
    K_v = act.supply_voltage / (N * k_t)
    tau = J * act.resistance / (N * k_t) ** 2
    kp = bandwidth**2 * tau / K_v
    kd = max((2.0 * bandwidth * tau - 1.0) / K_v, 0.0)
    return {"kp": kp, "ki": kp * bandwidth / 5.0, "kd": kd, "i_limit": 0.3, "d_cutoff_hz": 50.0}


def joint_vector(x: ArrayLike, n: int, name: str) -> Array:
    """``x`` as a finite float ``(n,)`` array, or a :class:`ConfigurationError` naming it.

    The rules of :func:`modman.validate.array`: numpy's integer and float types are numbers,
    bools and text are not.
    """
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,) and np.isfinite(x).all():
        return x  # the control loop's common case: no conversion
    return validate.array(x, name, (n,))


class PIDState(NamedTuple):
    """The state of :class:`JointPID` as one value.

    Attributes:
        x: ``(4, n)``: previous measurement, filtered speed (rad/s), integral term (duty) and the
            last output duty, one row each.
        started: False until the first period (or :meth:`JointPID.reset`).
    """

    x: Array
    started: bool


class JointPID:
    """Discrete PID controllers for ``n`` joints, stepped at ``dt``.

    The controllers' memory is one :class:`PIDState` value (:attr:`state`), replaced whole by each
    period: a period that raises leaves it as it was.

    Args:
        gains: Per-joint :class:`PIDGains`.
        dt: Sample period (s), 1 ms by default (the paper's 1 kHz).

    Raises:
        ConfigurationError: ``gains`` is not a :class:`PIDGains`, or ``dt`` is not a positive
            finite number (``True`` is not one second).
    """

    def __init__(self, gains: PIDGains, dt: float = 1e-3) -> None:
        if not isinstance(gains, PIDGains):
            raise ConfigurationError(f"gains must be PIDGains, got {type(gains).__name__}")
        self.gains = gains
        self.dt = validate.positive_number(dt, "dt")
        tau = 1.0 / (2.0 * math.pi * gains.d_cutoff_hz)
        beta = self.dt / (self.dt + tau)
        beta.setflags(write=False)
        self.beta: Array = beta
        """``(n,)`` weight of the derivative's low-pass, ``dt / (dt + 1 / (2 pi f_c))``."""
        # the arrays held are never handed out (the kernels would see read-only arrays as a
        # type of their own): :attr:`state` gives a frozen copy
        self._state = PIDState(np.zeros((4, gains.dof)), False)
        self._no_ff = np.zeros(gains.dof)
        from modman.control import _kernels  # numba, imported when a controller is made

        self._kernels = _kernels

    @property
    def dof(self) -> int:
        """Number of joints."""
        return self.gains.dof

    @property
    def state(self) -> PIDState:
        """The controllers' whole state, one value (a read-only copy; see :meth:`restore`)."""
        x = self._state.x.copy()
        x.setflags(write=False)
        return PIDState(x, self._state.started)

    def restore(self, state: PIDState) -> None:
        """Continue from a state taken earlier (:attr:`state`).

        Raises:
            ConfigurationError: ``state`` is not a :class:`PIDState` of ``(4, n)`` finite values.
        """
        if not isinstance(state, PIDState):
            raise ConfigurationError(f"state must be a PIDState, got {type(state).__name__}")
        x = validate.array(state.x, "PID state x", (4, self.dof))
        self._state = PIDState(x.copy(), validate.boolean(state.started, "PID state started"))

    @property
    def integral(self) -> Array:
        """``(n,)`` current integral term (duty)."""
        return self._state.x[2].copy()

    @property
    def velocity(self) -> Array:
        """``(n,)`` low-pass filtered measured speed (rad/s), the derivative term's input."""
        return self._state.x[1].copy()

    @property
    def output(self) -> Array:
        """``(n,)`` last output duty."""
        return self._state.x[3].copy()

    def reset(self, q_meas: ArrayLike, *, integral: ArrayLike | None = None) -> None:
        """Start from rest at the measured position, with a zero speed estimate.

        Args:
            q_meas: ``(n,)`` measured angles.
            integral: ``(n,)`` initial integral terms (duty, clipped to ``i_limit``), e.g. the
                duty that holds gravity when a controller takes over a loaded arm; zero by default.

        Raises:
            ConfigurationError: ``q_meas`` or ``integral`` is not ``(n,)`` finite; the state is
                left as it was.
        """
        self._state = PIDState(self.rest(q_meas, integral=integral), True)

    def rest(self, q_meas: ArrayLike, *, integral: ArrayLike | None = None) -> Array:
        """The ``(4, n)`` state array of :meth:`reset` (at rest at ``q_meas``), without using it.

        Raises:
            ConfigurationError: As :meth:`reset`.
        """
        y = joint_vector(q_meas, self.dof, "q_meas")
        x = np.zeros((4, self.dof))
        x[0] = y
        if integral is not None:
            limit = self.gains.i_limit
            x[2] = np.clip(joint_vector(integral, self.dof, "integral"), -limit, limit)
        return x

    def step(self, q_ref: ArrayLike, q_meas: ArrayLike, *, u_ff: ArrayLike | None = None) -> Array:
        """One control period: the PWM duty ``(n,)`` in ``[-1, 1]``.

        Args:
            q_ref: ``(n,)`` reference link angles.
            q_meas: ``(n,)`` measured (encoder) link angles.
            u_ff: Optional ``(n,)`` feed-forward duty added before saturation (gravity
                compensation, back-EMF compensation of the reference speed).

        Raises:
            ConfigurationError: An input that is not ``(n,)`` finite numbers; the state is left
                as it was.
        """
        n = self.dof
        r = joint_vector(q_ref, n, "q_ref")
        y = joint_vector(q_meas, n, "q_meas")
        ff = self._no_ff if u_ff is None else joint_vector(u_ff, n, "u_ff")
        state = self._state
        x = state.x if state.started else self.rest(y)
        g = self.gains
        out = np.empty((4, n))
        self._kernels.pid_period(r, y, ff, x, g.kp, g.ki, g.kd, g.i_limit, self.beta, self.dt, out)
        self._state = PIDState(out, True)
        return out[3].copy()
