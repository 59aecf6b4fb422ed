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
the real modules (the model is exact by construction), bus latency and jitter, contacts (unless
:attr:`SimConfig.contacts`: then the robot's geoms, a gripper's pads among them, touch what
``edit_spec`` adds). A gripper (:attr:`SimulatedHardware.grippers`, :mod:`modman.sim.gripper`)
runs its own force controller once per period, in :meth:`SimulatedHardware.wait`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from modman import validate
from modman._attributes import Attribute
from modman.assembly import Assembly
from modman.control.actuator import ActuatorModel
from modman.control.encoder import Encoder
from modman.errors import ConfigurationError
from modman.export.mjcf import GRAVITY
from modman.model import Model, as_model
from modman.sim.drivetrain import Drivetrain
from modman.sim.physics import JointState, Physics
from modman.typing import Array
from modman.validate import shown

__all__ = ["DEFAULT_ENCODER_NOISE", "LIMIT_SLACK", "SimConfig", "SimulatedHardware"]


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
        contacts: Let the robot's geoms (a gripper's pads) touch what ``edit_spec`` adds; off
            by default (:class:`~modman.sim.physics.Physics`).
    """

    period: float = 1e-3
    substeps: int = 2
    compliance: bool = True
    backlash: bool = True
    friction: bool = True
    encoder_noise: float | Sequence[float] = DEFAULT_ENCODER_NOISE
    encoder_resolution: Literal["stated", "bits"] = "stated"
    gravity: Sequence[float] = GRAVITY
    contacts: bool = False

    def __post_init__(self) -> None:
        validate.number(self.period, "period", low=0.0, low_open=True)
        validate.integer(self.substeps, "substeps", low=1)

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
        edit_spec: Called with the ``mujoco.MjSpec`` before it compiles (a table, objects:
            :class:`~modman.sim.physics.Physics`).

    Attributes:
        grippers: One :class:`~modman.sim.gripper.SimulatedGripper` per gripper of the model
            (:attr:`Model.grippers <modman.model.Model.grippers>`), started fully open; their
            controllers run once per period in :meth:`wait`.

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
        edit_spec: Callable[[Any], None] | None = None,
    ) -> None:
        model = as_model(model)
        if config is not None and not isinstance(config, SimConfig):
            raise ConfigurationError(f"config must be a SimConfig, got {type(config).__name__}")
        if seed is not None:
            seed = validate.integer(seed, "seed", low=0)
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
        self.physics = Physics(
            model,
            self.drivetrain,
            timestep=cfg.timestep,
            gravity=cfg.gravity,
            contacts=cfg.contacts,
            edit_spec=edit_spec,
        )
        from modman.sim.gripper import SimulatedGripper

        # the grippers' sensor noise has its own stream: the joint encoders' readings stay as they were
        self.grippers = tuple(
            SimulatedGripper(
                self.physics, g, rng=np.random.default_rng(None if seed is None else [seed, g.instance])
            )
            for g in model.grippers
        )
        self._period = float(cfg.period)
        self._substeps = cfg.substeps
        self._ticks = 0
        self._pwm = np.zeros(model.dof)
        self._tau = np.zeros(model.dof)
        from modman.sim import _kernels  # numba, compiled (or loaded) when a simulator is made

        self._clip_into = _kernels.clip_into
        self.reset(model.zero() if q0 is None else q0)

    # --- the Hardware boundary -----------------------------------------------------------------

    model = Attribute[Model](lambda self: self.physics.model, "The simulated robot.")
    period = Attribute[float](lambda self: self._period, "Control period (s).")
    ticks = Attribute[int](lambda self: self._ticks, "Control periods elapsed.")
    substeps = Attribute[int](lambda self: self._substeps, "Physics steps per control period.")

    def time(self) -> float:
        """Simulated time (s): control periods elapsed times the period."""
        return self._ticks * self._period

    def read_encoders(self) -> Array:
        """``(n,)`` encoder readings of the true link angles (noise, then quantisation)."""
        return self.encoder.read(self.physics.q)

    def write_pwm(self, duty: ArrayLike) -> None:
        """Set the PWM duty ``(n,)`` (clipped to ``[-1, 1]`` like the driver) until the next write.

        Raises:
            ConfigurationError: Not ``n`` finite numbers.
        """
        if type(duty) is np.ndarray and duty.dtype == np.float64:
            u = duty  # the per-period path: no conversion, the shape and finiteness checks below
        else:
            try:
                u = validate.real_array(duty, "PWM duty")  # no text, no bools
            except ConfigurationError:
                raise ConfigurationError(
                    f"PWM duty must be {self.model.dof} finite values, got {shown(duty)}"
                ) from None
        if u.shape != self._pwm.shape or not self._clip_into(u, self._pwm):
            raise ConfigurationError(f"PWM duty must be {self.model.dof} finite values, got shape {u.shape}")

    def wait(self) -> None:
        """Advance the physics by one control period with the held PWM duty."""
        self._tau = self.actuator.torque(self._pwm, self.physics.rotor_qd, friction=False)
        for gripper in self.grippers:
            gripper.step(self._period)
        self.physics.step(self._tau, self._substeps)
        self._ticks += 1

    def record_periods(self, periods: int, *, pwm: ArrayLike, tau: ArrayLike) -> None:
        """Account for ``periods`` control periods a loop ran on :attr:`physics` itself.

        A fused loop (:mod:`modman.sim.fused`) computes the torques and steps ``mj_data`` without
        :meth:`write_pwm` and :meth:`wait`; this advances the clock and holds its last duty and
        torque, so the hardware is left as the boundary calls would have left it.

        Raises:
            ConfigurationError: ``periods`` is not a non-negative integer, ``pwm`` or ``tau`` not
                ``n`` finite numbers.
        """
        n = self.model.dof
        count = validate.integer(periods, "periods", low=0)
        u = validate.array(pwm, "pwm", (n,))
        torque = validate.array(tau, "tau", (n,))
        self._ticks += count
        np.clip(u, -1.0, 1.0, out=self._pwm)
        self._tau = torque.copy()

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
