"""Joint actuator model: PWM duty -> link-side torque, from the Table 2 data of each module size.

Each joint unit is a brushless motor driven by a PWM H-bridge on the 48 V bus, through a 1:100
gear. Treated as a DC motor with its winding inductance neglected (the electrical time constant
is below the 1 ms control period)::

    V = pwm * V_supply                                   pwm in [-1, 1]
    i = clip((V - k_t N qd) / R, -i_peak, i_peak)         back-EMF, driver current limit
    tau = N k_t i - tau_c tanh(qd / v_s) - b qd           link side (friction optional)

Table 2 gives rated and peak torque and the rated speed at the link side, the gear ratio and the
supply; the motor constants are derived from them by rules that make a plausible motor (the
paper gives no motor data; the catalog's ``actuator`` entry may override any of them):

- torque constant ``k_t`` (= back-EMF constant in SI): the back-EMF at rated speed is 80 % of the
  supply, ``k_t = 0.8 V / (N w_rated)``; the no-load speed at 48 V is then 1.25 x the rated speed;
- resistance ``R``: the 48 V torque-speed line passes through (rated speed, rated torque),
  ``R = 0.2 V / i_rated`` with ``i_rated = tau_rated / (N k_t)``;
- driver current limit ``i_peak = tau_peak / (N k_t)``: the peak torque at stall;
- friction (harmonic drive): Coulomb 3 % of the rated torque, viscous 2 % of the rated torque at
  rated speed;
- rotor (plus wave generator) inertia per size, reflected to the link as ``N^2 J_rotor``
  (``armature``): 1.2e-4 / 0.5e-4 / 0.15e-4 kg m^2 for large / medium / small, our estimate.

The rated torque is a thermal (continuous) limit; :meth:`ActuatorModel.torque` lets the peak
current flow indefinitely (no thermal model); the statics checks compare against both.
For the large joint: k_t = 0.0868 Nm/A, R = 0.89 ohm, i_peak = 18.1 A; the back-EMF alone damps
the link with N^2 k_t^2 / R = 85 Nm s/rad under voltage (PWM) control.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from modman._attributes import Attribute
from modman.catalog import ActuatorSpec, joint_rating
from modman.errors import CatalogError, ConfigurationError
from modman.model import Model
from modman.typing import Array
from modman.validate import is_finite_real, shown

__all__ = ["ROTOR_INERTIA", "ActuatorModel", "ActuatorParams"]


ROTOR_INERTIA = {"large": 1.2e-4, "medium": 0.5e-4, "small": 0.15e-4}
"""kg m^2, motor side: rotor and wave generator, estimated per size (the paper gives none)."""

_DEFAULT_SIZE_INERTIA = 0.5e-4
_BACK_EMF_FRACTION = 0.8  # of the supply, at rated speed
_COULOMB_FRACTION = 0.03  # of the rated torque
_VISCOUS_FRACTION = 0.02  # of the rated torque, at rated speed
FRICTION_SMOOTHING = 1e-2
"""rad/s: width ``v_s`` of the tanh that smooths Coulomb friction through zero speed."""
_MAY_BE_ZERO = frozenset({"rotor_inertia", "coulomb_friction", "viscous_friction"})
"""Parameters that may be 0 (an ideal frictionless or massless drive); the rest divide or scale."""


@dataclass(frozen=True, slots=True)
class ActuatorParams:
    """One joint actuator, SI units; torques and speeds at the link side unless named motor.

    Attributes:
        size: ``large``, ``medium``, ``small`` or ``generic``.
        gear_ratio: ``N``.
        supply_voltage: Bus voltage (V).
        rated_torque: Continuous torque (Nm).
        peak_torque: Peak torque (Nm), reached at stall with the driver's current limit.
        rated_speed: Rated speed (rad/s).
        torque_constant: Motor ``k_t`` (Nm/A), also the back-EMF constant (V s/rad).
        resistance: Winding resistance (ohm).
        rotor_inertia: Motor-side rotor inertia (kg m^2).
        coulomb_friction: Link-side Coulomb friction (Nm).
        viscous_friction: Link-side viscous friction (Nm s/rad).

    Raises:
        ConfigurationError: ``size`` is not a string, or a parameter is not a finite real number,
            positive (zero torque constant or resistance would divide by zero later) or, for the
            rotor inertia and the frictions, non-negative.
    """

    size: str
    gear_ratio: float
    supply_voltage: float
    rated_torque: float
    peak_torque: float
    rated_speed: float
    torque_constant: float
    resistance: float
    rotor_inertia: float
    coulomb_friction: float
    viscous_friction: float

    def __post_init__(self) -> None:
        if not isinstance(self.size, str):
            raise ConfigurationError(f"actuator size must be a string, got {shown(self.size)}")
        for f in fields(self):
            if f.name == "size":
                continue
            value = getattr(self, f.name)
            zero_ok = f.name in _MAY_BE_ZERO
            if not (is_finite_real(value) and (value >= 0 if zero_ok else value > 0)):
                kind = "non-negative" if zero_ok else "positive"
                raise ConfigurationError(f"actuator {f.name} must be a {kind} number, got {shown(value)}")
            object.__setattr__(self, f.name, float(value))

    @property
    def peak_current(self) -> float:
        """Driver current limit (A)."""
        return self.peak_torque / (self.gear_ratio * self.torque_constant)

    @property
    def rated_current(self) -> float:
        """Current at rated torque (A)."""
        return self.rated_torque / (self.gear_ratio * self.torque_constant)

    @classmethod
    def from_table(
        cls,
        *,
        rated_torque: float,
        peak_torque: float,
        rated_speed: float,
        gear_ratio: float = 100.0,
        supply_voltage: float = 48.0,
        size: str = "generic",
        **overrides: float,
    ) -> ActuatorParams:
        """Derive the motor constants from datasheet figures (see the module docstring).

        Raises:
            ConfigurationError: A figure that is not a positive finite number, an unknown
                override, or an override the constructor rejects (see :class:`ActuatorParams`).
        """
        for name, value in (
            ("rated_torque", rated_torque),
            ("peak_torque", peak_torque),
            ("rated_speed", rated_speed),
            ("gear_ratio", gear_ratio),
            ("supply_voltage", supply_voltage),
        ):
            if not (is_finite_real(value) and value > 0):
                raise ConfigurationError(f"actuator {name} must be a positive number, got {shown(value)}")
        N = gear_ratio
        k_t = _BACK_EMF_FRACTION * supply_voltage / (N * rated_speed)
        i_rated = rated_torque / (N * k_t)
        values: dict[str, Any] = {
            "size": size,
            "gear_ratio": N,
            "supply_voltage": supply_voltage,
            "rated_torque": rated_torque,
            "peak_torque": max(peak_torque, rated_torque),
            "rated_speed": rated_speed,
            "torque_constant": k_t,
            "resistance": (1.0 - _BACK_EMF_FRACTION) * supply_voltage / i_rated,
            "rotor_inertia": ROTOR_INERTIA.get(size, _DEFAULT_SIZE_INERTIA),
            "coulomb_friction": _COULOMB_FRACTION * rated_torque,
            "viscous_friction": _VISCOUS_FRACTION * rated_torque / rated_speed,
        }
        known = {f.name for f in fields(cls)}
        for key, value in overrides.items():
            if key not in known:
                raise ConfigurationError(f"unknown actuator parameter {key!r}")
            values[key] = value  # checked by __post_init__
        return cls(**values)


def _from_catalog(act: ActuatorSpec, where: str) -> ActuatorParams:
    """ActuatorParams of a module's typed actuator data (Table 2, optional motor constants)."""
    try:
        return ActuatorParams.from_table(
            rated_torque=act.rated_torque,
            peak_torque=act.peak_torque,
            rated_speed=act.rated_speed,
            gear_ratio=act.gear_ratio,
            supply_voltage=act.supply_voltage,
            size=act.size,
            **act.motor_constants,
        )
    except ConfigurationError as exc:  # an override the motor model refuses
        raise CatalogError(f"{where}: {exc}") from None


@functools.cache
def compiled() -> ModuleType:
    """:mod:`modman.control._kernels`, imported on first use (numba costs the import time)."""
    from modman.control import _kernels

    return _kernels


def joint_actuators(model: Model) -> tuple[ActuatorParams, ...]:
    """The actuator of every model joint, from its module's actuator data.

    A module without one (e.g. the test catalog's) gets a generic actuator rated by
    :func:`modman.catalog.joint_rating`: the joint's ``effort`` as rated torque,
    :data:`~modman.catalog.FALLBACK_PEAK_RATIO` times it as peak and its ``velocity`` as rated speed.

    Raises:
        CatalogError: A joint has neither actuator data nor effort and velocity limits.
    """
    out = []
    for j in model.joints:
        spec = model.assembly.module(j.instance)
        rating = joint_rating(spec, j.module_joint)
        where = f"module {spec.id!r} ({spec.name})"
        if rating.actuator is not None:
            out.append(_from_catalog(rating.actuator, where))
        elif math.isfinite(rating.rated_torque) and rating.rated_speed is not None:
            out.append(
                ActuatorParams.from_table(
                    rated_torque=rating.rated_torque,
                    peak_torque=rating.peak_torque,
                    rated_speed=rating.rated_speed,
                )
            )
        else:
            raise CatalogError(
                f"{where}, joint {j.name}: no 'actuator' entry and no effort/velocity limits to derive one"
            )
    return tuple(out)


@dataclass(frozen=True, eq=False)
class ActuatorModel:
    """The actuators of all joints, as ``(n,)`` arrays. Build it with :meth:`for_model`.

    Attributes:
        params: One :class:`ActuatorParams` per joint.
    """

    params: tuple[ActuatorParams, ...]

    def __post_init__(self) -> None:
        """Build the per-joint arrays.

        Raises:
            ConfigurationError: ``params`` is not a sequence of :class:`ActuatorParams`.
        """
        params = self.params
        if isinstance(params, str | bytes) or not isinstance(params, Sequence):
            raise ConfigurationError(
                f"actuator params must be a sequence of ActuatorParams, got {shown(params)}"
            )
        if not all(isinstance(p, ActuatorParams) for p in params):
            raise ConfigurationError("actuator params must all be ActuatorParams")
        object.__setattr__(self, "params", tuple(params))
        for name in (f.name for f in fields(ActuatorParams) if f.name != "size"):
            arr = np.array([getattr(p, name) for p in self.params], dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, "_" + name, arr)
        N, k_t = self._a("gear_ratio"), self._a("torque_constant")
        # constants of the single-configuration kernel (the 1 kHz loop's call)
        fast = (
            N * k_t,
            k_t * N,
            self._a("supply_voltage"),
            self._a("resistance"),
            self._a("peak_torque") / (N * k_t),
        )
        # the kernel's argument, writable (read-only arrays are a numba type of their own)
        rows = (*fast, self._a("coulomb_friction"), self._a("viscous_friction"))
        object.__setattr__(self, "_kernel_rows", np.array(rows, dtype=np.float64))

    @classmethod
    def for_model(cls, model: Model) -> ActuatorModel:
        """The actuators of a model's joints (see :func:`joint_actuators`)."""
        return cls(joint_actuators(model))

    @property
    def kernel_constants(self) -> Array:
        """``(7, n)`` read-only: ``N k_t``, ``k_t N``, ``V_supply``, ``R``, ``i_peak``, Coulomb
        and viscous friction, the constants of the compiled single-configuration torque
        (:func:`modman.control._kernels.actuator_torque`), for loops that call it themselves
        (:mod:`modman.sim.fused`)."""
        out: Array = self._kernel_rows.copy()  # type: ignore[attr-defined]
        out.setflags(write=False)
        return out

    def _a(self, name: str) -> Array:
        out: Array = getattr(self, "_" + name)
        return out

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.params)

    gear_ratio = Attribute[Array](lambda self: self._a("gear_ratio"), "``(n,)``.")
    rated_torque = Attribute[Array](
        lambda self: self._a("rated_torque"), "``(n,)`` continuous link torque (Nm)."
    )
    peak_torque = Attribute[Array](lambda self: self._a("peak_torque"), "``(n,)`` peak link torque (Nm).")
    rated_speed = Attribute[Array](lambda self: self._a("rated_speed"), "``(n,)`` rated link speed (rad/s).")
    coulomb_friction = Attribute[Array](
        lambda self: self._a("coulomb_friction"),
        "``(n,)`` link-side Coulomb friction (Nm), e.g. MuJoCo's ``frictionloss``.",
    )
    viscous_friction = Attribute[Array](
        lambda self: self._a("viscous_friction"),
        "``(n,)`` link-side viscous friction (Nm s/rad), e.g. MuJoCo's joint ``damping``.",
    )

    @property
    def armature(self) -> Array:
        """``(n,)`` reflected rotor inertia ``N^2 J_rotor`` (kg m^2), e.g. MuJoCo's ``armature``."""
        return self._a("rotor_inertia") * self.gear_ratio**2

    @property
    def back_emf_damping(self) -> Array:
        """``(n,)`` link-side damping of the back-EMF under voltage control, ``N^2 k_t^2 / R``."""
        return (self.gear_ratio * self._a("torque_constant")) ** 2 / self._a("resistance")

    def _check(self, x: ArrayLike, name: str) -> Array:
        try:
            arr = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigurationError(f"{name} must be numeric") from None
        if arr.ndim == 0 or arr.shape[-1] != self.dof:
            raise ConfigurationError(f"{name} must have shape (..., {self.dof}), got {arr.shape}")
        return arr

    def _pair(self, x: ArrayLike, name: str, qd: ArrayLike) -> tuple[Array, Array]:
        """``x`` and ``qd`` checked by :meth:`_check`, and checked to broadcast together."""
        a, w = self._check(x, name), self._check(qd, "qd")
        try:
            np.broadcast_shapes(a.shape, w.shape)
        except ValueError:
            raise ConfigurationError(
                f"{name} of shape {a.shape} and qd of shape {w.shape} do not broadcast together"
            ) from None
        return a, w

    def current(self, pwm: ArrayLike, qd: ArrayLike) -> Array:
        """Motor current ``(..., n)`` (A) for duty ``pwm`` (clipped to [-1, 1]) at link speed ``qd``.

        Raises:
            ConfigurationError: ``pwm`` or ``qd`` is not numeric ``(..., n)``, or the two shapes
                do not broadcast together.
        """
        u, w = self._pair(pwm, "pwm", qd)
        u = np.clip(u, -1.0, 1.0)
        N, k_t, R = self.gear_ratio, self._a("torque_constant"), self._a("resistance")
        i_max = self._a("peak_torque") / (N * k_t)
        i = (u * self._a("supply_voltage") - k_t * N * w) / R
        return np.clip(i, -i_max, i_max)

    def friction(self, qd: ArrayLike) -> Array:
        """Link-side friction torque ``(..., n)`` opposing ``qd``: smoothed Coulomb plus viscous."""
        w = self._check(qd, "qd")
        return self.coulomb_friction * np.tanh(w / FRICTION_SMOOTHING) + self.viscous_friction * w

    def torque(self, pwm: ArrayLike, qd: ArrayLike, *, friction: bool = True) -> Array:
        """Link-side joint torque ``(..., n)`` for PWM duty ``pwm`` at link speed ``qd``.

        Args:
            pwm: Duty cycles, clipped to ``[-1, 1]``.
            qd: Link-side joint speeds (rad/s).
            friction: Subtract the joint friction; pass False when the simulator models it
                (MuJoCo ``frictionloss`` and ``damping`` from :attr:`coulomb_friction` and
                :attr:`viscous_friction`).

        Raises:
            ConfigurationError: ``pwm`` or ``qd`` is not numeric ``(..., n)``, or the two shapes
                do not broadcast together.
        """
        n = self.dof
        if (
            type(pwm) is np.ndarray
            and type(qd) is np.ndarray
            and pwm.shape == (n,)
            and qd.shape == (n,)
            and pwm.dtype == np.float64
            and qd.dtype == np.float64
        ):
            out = np.empty(n)
            rows = self._kernel_rows  # type: ignore[attr-defined]
            compiled().actuator_torque(pwm, qd, rows, FRICTION_SMOOTHING, friction, out)
            return out
        tau = self.gear_ratio * self._a("torque_constant") * self.current(pwm, qd)
        return tau - self.friction(qd) if friction else tau

    def pwm_for_torque(self, tau: ArrayLike, qd: ArrayLike | None = None) -> Array:
        """Duty ``(..., n)`` that makes the motor torque ``tau`` at speed ``qd`` (the inverse model).

        Friction is not compensated. The result may lie outside ``[-1, 1]`` (not reachable).

        Raises:
            ConfigurationError: ``tau`` or ``qd`` is not numeric ``(..., n)``, or the two shapes
                do not broadcast together.
        """
        if qd is None:
            t = self._check(tau, "tau")
            w = np.zeros_like(t)
        else:
            t, w = self._pair(tau, "tau", qd)
        N, k_t, R = self.gear_ratio, self._a("torque_constant"), self._a("resistance")
        return (R * t / (N * k_t) + k_t * N * w) / self._a("supply_voltage")  # type: ignore[no-any-return]
