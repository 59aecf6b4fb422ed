"""The simulated gripper: its sensors (spring deflection, drive encoder) and its controller.

MuJoCo models the mechanism (:func:`modman.export.mjcf.to_mjcf`): the jaw slides ``P_jaw_*``
coupled by ``<equality joint>`` ``P_jaw_*_mimic``, the drive slide ``P_gripper_drive`` moved by
its position servo ``P_gripper``, and the series spring as one fixed tendon per jaw
(``P_jaw_*_spring``, length ``q_jaw - p``). :class:`SimulatedGripper` is the gripper module's
firmware on top of it: once per control period it reads the drive encoder and the deflection
sensor (:class:`DeflectionSensor`: Gaussian noise, then quantisation, like the joint encoders),
runs the :class:`~modman.control.gripper.GripperController` and writes the drive setpoint.

Soft objects for grasping tests and tasks: :func:`add_soft_box`, a compliant body (two halves on a
spring slide) whose compression is known exactly, with a stated crush limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from modman import validate
from modman.catalog import GripperSpec
from modman.control.gripper import GripperController, GripperOptions, GripperReading, GripperState
from modman.errors import ConfigurationError
from modman.model import GripperInfo

if TYPE_CHECKING:
    from modman.sim.physics import Physics

__all__ = ["DeflectionSensor", "SimulatedGripper", "SoftBox", "add_soft_box"]


@dataclass(frozen=True, kw_only=True)
class DeflectionSensor:
    """The gripper's sensors: the spring's deflection and the drive's position, quantised.

    ``read(x) = step * round((x + noise) / step)`` with Gaussian noise (standard deviation
    ``noise``) on the deflection; the drive encoder is quantised without noise (its last count
    is well inside its 1 um step). The catalog gives the numbers (OUR ESTIMATES).

    Attributes:
        resolution: Deflection step (m).
        noise: Deflection noise standard deviation (m).
        drive_resolution: Drive encoder step (m).
    """

    resolution: float
    noise: float
    drive_resolution: float

    @classmethod
    def of(cls, spec: GripperSpec) -> DeflectionSensor:
        """The sensors the catalog states for a gripper."""
        return cls(
            resolution=spec.sensor_resolution, noise=spec.sensor_noise, drive_resolution=spec.drive_resolution
        )

    def read(self, drive: float, deflection: float, rng: np.random.Generator) -> GripperReading:
        """The readings of a true drive position and deflection (m)."""
        noisy = deflection + (self.noise * float(rng.standard_normal()) if self.noise > 0.0 else 0.0)
        return GripperReading(
            drive_m=self.drive_resolution * round(drive / self.drive_resolution),
            deflection_m=self.resolution * round(noisy / self.resolution),
        )


class SimulatedGripper:
    """A gripper of a :class:`~modman.sim.physics.Physics`, with its sensors and controller.

    The controller runs in :meth:`step`, which :class:`~modman.sim.simulated.SimulatedHardware`
    calls once per control period before it steps the physics; commands (:meth:`close`,
    :meth:`open`) take effect from the next period.

    Args:
        physics: The physics holding the gripper (its MJCF names are ``info``'s).
        info: The gripper (:attr:`modman.model.Model.grippers`).
        rng: Random generator of the sensor noise.
        options: Controller options.
        width_m: Initial opening (m); default: fully open.
    """

    def __init__(
        self,
        physics: Physics,
        info: GripperInfo,
        *,
        rng: np.random.Generator,
        options: GripperOptions | None = None,
        width_m: float | None = None,
    ) -> None:
        import mujoco

        self.physics = physics
        self.info = info
        self.spec = info.spec
        self.sensor = DeflectionSensor.of(info.spec)
        self.controller = GripperController(info.spec, options=options)
        self._rng = rng
        m = physics.mj_model

        def joint(name: str) -> tuple[int, int]:
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ConfigurationError(f"the physics has no gripper joint {name!r}")
            return int(m.jnt_qposadr[jid]), int(m.jnt_dofadr[jid])

        self._jaws = [joint(info.joint_name(i)) for i in range(len(info.spec.jaws))]
        self._lead = self._jaws[info.spec.jaws.index(info.spec.driven)]
        self._drive = joint(info.drive_name)
        self._act = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, info.actuator_name))
        self._mujoco = mujoco
        self.reset(width_m=width_m)

    # --- commands (the gripper slave's interface) -----------------------------------------------

    def close(self, *, force_n: float) -> None:
        """Close until each jaw presses with ``force_n`` (N), then hold that force."""
        self.controller.close(force_n=force_n)

    def open(self, *, width_m: float | None = None) -> None:
        """Open to ``width_m`` (m; default fully)."""
        self.controller.open(width_m=width_m)

    def state(self) -> GripperState:
        """The state from the sensors, as of the last period."""
        return self.controller.state()

    def read(self) -> GripperReading:
        """Read the sensors now (noise drawn)."""
        d = self.physics.mj_data
        p = float(d.qpos[self._drive[0]])
        q = float(d.qpos[self._lead[0]])
        return self.sensor.read(p, q - p, self._rng)

    def step(self, dt: float) -> None:
        """One control period of the gripper's firmware: read, control, write the drive setpoint."""
        setpoint = self.controller.update(self.read(), dt)
        self.physics.mj_data.ctrl[self._act] = setpoint

    def reset(self, *, width_m: float | None = None) -> None:
        """Put the jaws at rest at an opening (m; default fully open), the spring unloaded."""
        spec = self.spec
        closed, full = spec.width_range
        w = full if width_m is None else validate.number(width_m, "gripper width (m)", low=closed, high=full)
        q = spec.travel_for(w)
        d = self.physics.mj_data
        for (qa, va), qj in zip(self._jaws, spec.jaw_positions(q), strict=True):
            d.qpos[qa] = qj
            d.qvel[va] = 0.0
        d.qpos[self._drive[0]] = q
        d.qvel[self._drive[1]] = 0.0
        d.ctrl[self._act] = q
        self.controller.reset()
        self._mujoco.mj_forward(self.physics.mj_model, d)

    # --- ground truth (simulation only: for scoring, never for control) -----------------------

    @property
    def jaw_positions(self) -> tuple[float, ...]:
        """True travel of every jaw (m)."""
        d = self.physics.mj_data
        return tuple(float(d.qpos[qa]) for qa, _ in self._jaws)

    @property
    def true_width_m(self) -> float:
        """True opening between the first two jaws (m)."""
        p = self.jaw_positions
        return p[0] + p[1]

    @property
    def true_deflection_m(self) -> float:
        """True deflection of the driven jaw's spring (m)."""
        d = self.physics.mj_data
        return float(d.qpos[self._lead[0]] - d.qpos[self._drive[0]])

    @property
    def true_force_n(self) -> float:
        """True spring force on the driven jaw (N): ``k d``."""
        return self.spec.stiffness * self.true_deflection_m


# --- soft objects ---------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SoftBox:
    """What :func:`add_soft_box` added.

    Attributes:
        body: Name of the outer body (free joint ``{body}``); the inner half is ``{body}_half``.
        joint: Name of the compression joint (slide along the box's ``y``; ``q <= 0`` compresses).
        stiffness: Spring stiffness of the compression (N/m).
        crush_force_n: The force the object is rated to take (N); beyond it, it counts as crushed.
        crush_compression_m: The compression at that force (m): ``crush_force_n / stiffness``.
    """

    body: str
    joint: str
    stiffness: float
    crush_force_n: float
    crush_compression_m: float


def add_soft_box(
    spec: Any,
    name: str,
    *,
    size: tuple[float, float, float],
    pos: tuple[float, float, float],
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    mass: float = 0.1,
    stiffness: float = 800.0,
    crush_force_n: float = 8.0,
    rgba: tuple[float, float, float, float] = (0.9, 0.5, 0.6, 1.0),
) -> SoftBox:
    """Add a compliant box to a ``mujoco.MjSpec``: a free body squeezable along its ``y``.

    Two halves of the box (each ``size[1] / 2`` wide along ``y``) on a slide joint with a spring:
    squeezing with ``F`` across ``y`` compresses it by ``F / stiffness``, exactly, so a test can
    state and check a crush limit. Compliant along ``y`` only: grasp it across its ``y`` (the
    jaws' opening axis along the box's ``y``). The defaults (800 N/m, crushed beyond 8 N, i.e.
    10 mm) are OUR ESTIMATE of a sponge-like object; the joint's damping is critical for the half's
    mass.

    Args:
        spec: The ``mujoco.MjSpec`` to add to (e.g. in :class:`~modman.sim.physics.Physics`'s
            ``edit_spec``).
        name: Body name.
        size: Full size ``(x, y, z)`` (m) at rest.
        pos: Position of its centre in the world (m).
        quat: Orientation ``(w, x, y, z)``.
        mass: Total mass (kg).
        stiffness: Spring stiffness of the compression (N/m).
        crush_force_n: Force it is rated to take (N).
        rgba: Colour.

    Raises:
        ConfigurationError: Non-positive sizes, mass, stiffness or crush force.
    """
    import mujoco

    sx, sy, sz = (validate.number(v, "soft box size", low=0.0, low_open=True) for v in size)
    m = validate.number(mass, "soft box mass", low=0.0, low_open=True)
    k = validate.number(stiffness, "soft box stiffness", low=0.0, low_open=True)
    crush = validate.number(crush_force_n, "soft box crush force", low=0.0, low_open=True)
    half = 0.5 * m
    box = mujoco.mjtGeom.mjGEOM_BOX
    outer = spec.worldbody.add_body(name=name, pos=list(pos), quat=list(quat))
    outer.add_freejoint(name=name)
    outer.add_geom(
        name=f"{name}_a",
        type=box,
        size=[0.5 * sx, 0.25 * sy, 0.5 * sz],
        pos=[0, -0.25 * sy, 0],
        mass=half,
        rgba=list(rgba),
    )
    inner = outer.add_body(name=f"{name}_half")
    # allowed compression: half the box's width (beyond, it would pass through itself)
    inner.add_joint(
        name=f"{name}_squeeze",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[0, 1, 0],
        stiffness=k,
        damping=2.0 * float(np.sqrt(k * half)),
        range=[-0.5 * sy, 0.0],
    )
    inner.add_geom(
        name=f"{name}_b",
        type=box,
        size=[0.5 * sx, 0.25 * sy, 0.5 * sz],
        pos=[0, 0.25 * sy, 0],
        mass=half,
        rgba=list(rgba),
    )
    return SoftBox(
        body=name, joint=f"{name}_squeeze", stiffness=k, crush_force_n=crush, crush_compression_m=crush / k
    )
