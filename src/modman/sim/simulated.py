"""Simulated ModMan hardware: MuJoCo physics behind the :class:`~modman.sim.hardware.Hardware` boundary.

Each control period (1 ms) :meth:`SimulatedHardware.wait` holds the last PWM duty, turns it into
motor torque with the actuator model (48 V, back-EMF at the rotor speed, driver current limit),
and steps the physics ``substeps`` times (0.5 ms steps by default: the transmission springs need
them). :meth:`SimulatedHardware.read_encoders` returns the true link angles plus Gaussian noise,
rounded to the encoder resolution.

Modelled: rigid-body dynamics of the estimated link inertias under gravity, rotor inertia, gear
Coulomb and viscous friction, transmission stiffness with lost motion (backlash) and structural
damping, back-EMF and current limit, PWM zero-order hold, encoder quantisation and noise, joint
position limits (MuJoCo limit constraints), brakes. Not modelled: motor inductance and thermal
limits, cogging, torque ripple, friction that varies with load or temperature, kinematic errors of
the real modules (the model is exact by construction), bus latency and jitter, contacts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.validate import is_finite_real, shown
from modman.assembly import Assembly
from modman.control.actuator import ActuatorModel
from modman.control.encoder import Encoder
from modman.errors import ConfigurationError
from modman.export.mjcf import GRAVITY
from modman.model import Model, as_model
from modman.sim.drivetrain import Drivetrain
from modman.sim.physics import JointState, Physics

__all__ = ["DEFAULT_ENCODER_NOISE", "LIMIT_SLACK", "SimConfig", "SimulatedHardware"]

Array = NDArray[np.float64]

DEFAULT_ENCODER_NOISE = 1.0e-5
"""rad: standard deviation of the encoder noise, about 0.3 of the 0.002 deg step (our estimate:
the last count flickers, as on a real absolute encoder)."""
LIMIT_SLACK = 0.05
"""rad (or m): how far beyond a joint limit :meth:`SimulatedHardware.reset` still accepts a position.
MuJoCo's limits are soft, so the simulation's own links overshoot them (a few hundredths of a
radian under a controller; measured up to 0.76 rad at full PWM into a limit): positions read back
from a run must be restorable, while a unit or order mistake (degrees, say) is far beyond."""


@dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Options of :class:`SimulatedHardware`.

    Attributes:
        period: Control period (s).
        substeps: Physics steps per control period.
        compliance: Model the transmission springs (a rotor per joint); else rigid joints.
        backlash: Model the transmission lost motion (with ``compliance``).
        friction: Model the gear friction.
        encoder_noise: Encoder noise standard deviation (rad), scalar or per joint.
        encoder_resolution: ``"stated"`` (0.002 deg, Table 2) or ``"bits"`` (19-bit counts).
        gravity: ``(3,)`` gravity in the world frame (m/s^2).
    """

    period: float = 1e-3
    substeps: int = 2
    compliance: bool = True
    backlash: bool = True
    friction: bool = True
    encoder_noise: float | Sequence[float] = DEFAULT_ENCODER_NOISE
    encoder_resolution: Literal["stated", "bits"] = "stated"
    gravity: Sequence[float] = GRAVITY

    def __post_init__(self) -> None:
        if not (is_finite_real(self.period) and self.period > 0):  # numpy's numbers too
            raise ConfigurationError(f"period must be a positive number of seconds, got {self.period!r}")
        substeps_ok = isinstance(self.substeps, int | np.integer) and not isinstance(self.substeps, bool)
        if not substeps_ok or self.substeps < 1:
            raise ConfigurationError(f"substeps must be a positive integer, got {self.substeps!r}")

    @property
    def timestep(self) -> float:
        """Physics step (s)."""
        return self.period / self.substeps


class SimulatedHardware:
    """A simulated robot behind the :class:`~modman.sim.hardware.Hardware` boundary.

    Args:
        model: The robot: a :class:`Model`, or an :class:`Assembly` or connection codes to build
            one from (built-in catalog, base at the world origin).
        config: Simulation options.
        q0: ``(n,)`` initial joint positions within the limits (at rest, the transmissions
            preloaded against gravity); zeros by default.
        seed: Seed of the encoder noise (reproducible runs): an integer >= 0, or None for a fresh
            one.
        actuator: Actuator model (default :meth:`ActuatorModel.for_model`).
        drivetrain: Drivetrain (default :meth:`Drivetrain.for_model` with the config's options).
        encoder: Encoders (default :meth:`Encoder.for_model` with the config's noise).

    Raises:
        ConfigurationError: An argument of the wrong type, a seed that is not an integer >= 0,
            models of another number of joints, or ``q0`` not valid for :meth:`reset`.
        CodeError: Malformed connection codes.
    """

    def __init__(
        self,
        model: Model | Assembly | str,
        *,
        config: SimConfig | None = None,
        q0: ArrayLike | None = None,
        seed: int | None = None,
        actuator: ActuatorModel | None = None,
        drivetrain: Drivetrain | None = None,
        encoder: Encoder | None = None,
    ) -> None:
        model = as_model(model)
        if config is not None and not isinstance(config, SimConfig):
            raise ConfigurationError(f"config must be a SimConfig, got {type(config).__name__}")
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0
        ):
            raise ConfigurationError(f"seed must be an integer >= 0 or None, got {seed!r}")
        for name, value, kind in (
            ("actuator", actuator, ActuatorModel),
            ("drivetrain", drivetrain, Drivetrain),
            ("encoder", encoder, Encoder),
        ):
            if value is not None and not isinstance(value, kind):
                raise ConfigurationError(
                    f"{name} must be of type {kind.__name__}, got {type(value).__name__}"
                )
        if actuator is not None and actuator.dof != model.dof:
            raise ConfigurationError(f"actuator model has {actuator.dof} joints, the model {model.dof}")
        if encoder is not None and encoder.resolution.shape != (model.dof,):
            raise ConfigurationError(f"encoder has {len(encoder.resolution)} joints, the model {model.dof}")
        cfg = config if config is not None else SimConfig()
        self.config = cfg
        self.actuator = actuator if actuator is not None else ActuatorModel.for_model(model)
        self.drivetrain = (
            drivetrain
            if drivetrain is not None
            else Drivetrain.for_model(
                model,
                actuator=self.actuator,
                compliance=cfg.compliance,
                backlash=cfg.backlash,
                friction=cfg.friction,
            )
        )
        self.encoder = (
            encoder
            if encoder is not None
            else Encoder.for_model(
                model,
                rng=np.random.default_rng(seed),
                noise_std=cfg.encoder_noise,
                resolution=cfg.encoder_resolution,
            )
        )
        self.physics = Physics(model, self.drivetrain, timestep=cfg.timestep, gravity=cfg.gravity)
        self._period = float(cfg.period)
        self._substeps = cfg.substeps
        self._ticks = 0
        self._pwm = np.zeros(model.dof)
        self._tau = np.zeros(model.dof)
        self._io = _FastIO(self) if _FastIO.applies(self) else None
        self.reset(model.zero() if q0 is None else q0)

    # --- the Hardware boundary -----------------------------------------------------------------

    @property
    def model(self) -> Model:
        """The simulated robot."""
        return self.physics.model

    @property
    def period(self) -> float:
        """Control period (s)."""
        return self._period

    def time(self) -> float:
        """Simulated time (s): control periods elapsed times the period."""
        return self._ticks * self._period

    def read_encoders(self) -> Array:
        """``(n,)`` encoder readings of the true link angles (noise, then quantisation)."""
        fast = self._io
        if fast is None:
            return self.encoder.read(self.physics.q)
        return fast.read()

    def write_pwm(self, duty: ArrayLike) -> None:
        """Set the PWM duty ``(n,)`` (clipped to ``[-1, 1]`` like the driver) until the next write.

        Raises:
            ConfigurationError: Not ``n`` finite numbers.
        """
        if type(duty) is np.ndarray and duty.dtype == np.float64:
            u = duty  # the per-period path: no conversion, the shape and finiteness checks below
        else:
            try:
                u = np.asarray(duty, dtype=np.float64)
            except (TypeError, ValueError):
                raise ConfigurationError(
                    f"PWM duty must be {self.model.dof} finite values, got {shown(duty)}"
                ) from None
        fast = self._io
        ok = u.shape == self._pwm.shape and (fast.clip(u) if fast is not None else bool(np.isfinite(u).all()))
        if not ok:
            raise ConfigurationError(f"PWM duty must be {self.model.dof} finite values, got shape {u.shape}")
        if fast is None:
            np.clip(u, -1.0, 1.0, out=self._pwm)

    def wait(self) -> None:
        """Advance the physics by one control period with the held PWM duty."""
        fast = self._io
        if fast is None:
            self._tau = self.actuator.torque(self._pwm, self.physics.rotor_qd, friction=False)
            self.physics.step(self._tau, self._substeps)
        else:
            fast.step()
        self._ticks += 1

    # --- beyond the boundary (simulation only) -------------------------------------------------

    @property
    def q_true(self) -> Array:
        """``(n,)`` true link positions."""
        return self.physics.q

    @property
    def qd_true(self) -> Array:
        """``(n,)`` true link velocities."""
        return self.physics.qd

    @property
    def tau(self) -> Array:
        """``(n,)`` motor torque applied over the last period (link side, Nm)."""
        return self._tau.copy()

    @property
    def pwm(self) -> Array:
        """``(n,)`` the held PWM duty."""
        return self._pwm.copy()

    def state(self) -> JointState:
        """The full joint state (links and rotors)."""
        return self.physics.state()

    def reset(self, q: ArrayLike, *, state: JointState | None = None) -> None:
        """Put the robot at rest at ``q (n,)`` with preloaded transmissions (or restore ``state``).

        Args:
            q: ``(n,)`` joint positions within the joint limits (up to :data:`LIMIT_SLACK`
                beyond them); ignored when ``state`` is given.
            state: A full joint state to restore as is (e.g. from :meth:`state`).

        Raises:
            ConfigurationError: ``q`` is not ``n`` finite values or lies outside the limits, or
                ``state`` is not a :class:`JointState`.
        """
        if state is not None:
            if not isinstance(state, JointState):
                raise ConfigurationError(f"state must be a JointState, got {type(state).__name__}")
            # a saved state is restored as the physics had it, overshoot of soft limits and all
            self.physics.set_state(state.q, state.qd, rotor_q=state.rotor_q, rotor_qd=state.rotor_qd)
        else:
            model = self.model
            q_arr = model.check_q(q)
            if q_arr.ndim != 1:
                raise ConfigurationError(f"q must have shape ({model.dof},), got shape {q_arr.shape}")
            outside = (q_arr < model.lower - LIMIT_SLACK) | (q_arr > model.upper + LIMIT_SLACK)
            if outside.any():
                j = int(np.flatnonzero(outside)[0])
                raise ConfigurationError(
                    f"joint {model.joint_names[j]} position {q_arr[j]:.6g} is outside its limits"
                    f" [{model.lower[j]:.6g}, {model.upper[j]:.6g}]"
                )
            self.physics.set_state(q_arr)
            self.physics.settle_springs()
        self._pwm[:] = 0.0
        self._tau[:] = 0.0

    def set_brakes(self, engaged: ArrayLike) -> None:
        """Engage or release the joint brakes, ``(n,)`` bool or a scalar bool.

        Raises:
            ConfigurationError: Not a bool or ``n`` bools.
        """
        self.physics.set_brakes(engaged)

    def ee_poses(self) -> Array:
        """``(n_ee, 4, 4)`` true end-effector poses (MuJoCo sites)."""
        return self.physics.ee_poses()


class _FastIO:
    """The boundary's per-period calls compiled: no validation beyond the driver's, no allocation.

    Used when the encoder and actuator models are :mod:`modman.control`'s own (not subclasses);
    the arithmetic is theirs, operation for operation (:mod:`modman.sim._kernels`), and the noise
    comes from the encoder's generator in the same sequence.
    """

    def __init__(self, hw: SimulatedHardware) -> None:
        from modman.sim import _kernels

        p = hw.physics
        act, enc = hw.actuator, hw.encoder
        d = p.mj_data
        self._k = _kernels
        self._mj_step = p._mujoco.mj_step
        self._m, self._d = p.mj_model, d
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._qadr, self._rvadr = p._qadr.copy(), p._rvadr.copy()
        self._act = p._act.copy()
        self._nsub = hw._substeps
        self._rng = enc.rng
        self._noisy = bool(np.any(enc.noise_std > 0))
        self._noise = np.zeros(hw.model.dof)
        self._resolution, self._noise_std = enc.resolution, enc.noise_std
        gain, k_e, supply, resistance, i_max = act._fast  # type: ignore[attr-defined]
        self._act_par = (gain, k_e, supply, resistance, i_max, act.coulomb_friction, act.viscous_friction)
        self._hw = hw

    @staticmethod
    def applies(hw: SimulatedHardware) -> bool:
        n = hw.physics.model.dof
        return (
            type(hw.encoder) is Encoder
            and type(hw.actuator) is ActuatorModel
            and hw.encoder.resolution.shape == (n,)
            and hw.actuator.dof == n
        )

    def read(self) -> Array:
        if self._noisy:
            self._rng.standard_normal(out=self._noise)
        out = np.empty(len(self._noise))
        self._k.quantise(
            self._qpos, self._qadr, self._noise, self._noisy, self._resolution, self._noise_std, out
        )
        return out

    def clip(self, u: Array) -> bool:
        ok: bool = self._k.clip_into(u, self._hw._pwm)
        return ok

    def step(self) -> None:
        hw = self._hw
        self._k.torque_into(hw._pwm, self._qvel, self._rvadr, self._act, *self._act_par, hw._tau, self._ctrl)
        self._mj_step(self._m, self._d, self._nsub)
