"""MuJoCo physics of a model and its drivetrains.

The body tree is :func:`modman.export.mjcf.to_mjcf`'s. With a compliant :class:`Drivetrain` each
model joint ``m{i}_{j}`` also gets a rotor: a body ``m{i}_{j}_rotor`` hanging from the joint's parent
body on the same axis, whose joint carries the reflected rotor inertia (armature) and the gear
friction (MuJoCo ``frictionloss`` and ``damping``), and a fixed tendon ``m{i}_{j}_gear`` (rotor
angle minus link angle) with the transmission's stiffness, damping and dead band (backlash). The
motor actuator ``m{i}_{j}`` drives the rotor. With a rigid drivetrain the armature and friction
sit on the joint itself and the motor drives it directly.

The brake of a joint locks its rotor (the joint itself when rigid) where it was engaged: a MuJoCo
joint equality, switched on and off at run time. It holds any torque (the holding torque of a
real brake is not modelled: dry friction in MuJoCo creeps under a steady load).

Everything is in model joint order and link-side units; MuJoCo's own order is mapped once.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import ConfigurationError
from modman.export.mjcf import GRAVITY, to_mjcf
from modman.model import Model
from modman.sim.drivetrain import Drivetrain
from modman.typing import Array, IntArray
from modman.validate import shown

__all__ = ["JointState", "Physics"]


_ROTOR_MASS = 1e-6  # kg: the rotor's inertia is its armature; the body only needs to exist
LIMIT_TIMECONST_FACTOR = 2.0
"""Joint limits as stiff as the physics step allows: time constant 2 steps (MuJoCo's stability floor);
its default 0.02 s let a wrist driven at full duty into a limit pass it by 0.76 rad."""


@dataclass(frozen=True, slots=True)
class JointState:
    """Joint state in model order: link positions and velocities, and the rotors' (link-side units).

    For a rigid drivetrain the rotor state equals the link state.
    """

    q: Array
    qd: Array
    rotor_q: Array
    rotor_qd: Array


class Physics:
    """MuJoCo model and data of a :class:`~modman.model.Model` with its drivetrains.

    Args:
        model: The robot.
        drivetrain: Per-joint drivetrain (default: :meth:`Drivetrain.for_model`).
        timestep: Physics step (s).
        gravity: ``(3,)`` gravity in the world frame.
        contacts: Let the robot's geoms touch what ``edit_spec`` adds (a gripper's pads, the
            collision shapes); False (default): contacts are off, the robot's geoms are visual.
        edit_spec: Called with the ``mujoco.MjSpec`` before it is compiled, to add a world
            (tables, free objects); the robot's names are :func:`~modman.export.mjcf.to_mjcf`'s.

    Attributes:
        model: The robot.
        drivetrain: Its drivetrain.
        mj_model: The compiled ``mujoco.MjModel``.
        mj_data: Its ``mujoco.MjData``.
    """

    def __init__(
        self,
        model: Model,
        drivetrain: Drivetrain | None = None,
        *,
        timestep: float = 5e-4,
        gravity: Sequence[float] = GRAVITY,
        contacts: bool = False,
        edit_spec: Callable[[Any], None] | None = None,
    ) -> None:
        import mujoco

        dt = drivetrain if drivetrain is not None else Drivetrain.for_model(model)
        if dt.dof != model.dof:
            raise ConfigurationError(f"drivetrain has {dt.dof} joints, the model {model.dof}")
        self.model = model
        self.drivetrain = dt
        rigid = not dt.compliant
        xml = to_mjcf(
            model,
            timestep=timestep,
            gravity=gravity,
            armature=dt.armature if rigid else 0.0,
            damping=dt.viscous if rigid else 0.0,
            frictionloss=dt.coulomb if rigid else 0.0,
            actuators=False,
            meshes=False,  # the capsules suffice to look at; meshes would slow every hot-plug rebuild
        )
        spec = mujoco.MjSpec.from_string(xml)
        if not contacts:  # the arm alone: its geoms are visual only
            spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        if edit_spec is not None:  # the world around the robot (a table, objects): added by the caller
            # every robot body has its inertial; added bodies may take theirs from their geoms
            spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO
            edit_spec(spec)
        for k in np.flatnonzero(model.node_joint >= 0):
            j = int(model.node_joint[k])
            name = model.joint_names[j]
            target = name
            spec.joint(name).solref_limit = [LIMIT_TIMECONST_FACTOR * timestep, 1.0]
            if not rigid:
                link_body = spec.body(model.links[k].name)
                link_joint = spec.joint(name)
                rotor = link_body.parent.add_body(
                    name=f"{name}_rotor",
                    pos=link_body.pos,
                    quat=link_body.quat,
                    mass=_ROTOR_MASS,
                    inertia=[_ROTOR_MASS * 1e-4] * 3,
                    explicitinertial=True,
                )
                rotor.add_joint(
                    name=f"{name}_rotor",
                    type=link_joint.type,
                    axis=link_joint.axis,
                    armature=dt.armature[j],
                    damping=dt.viscous[j],
                    frictionloss=dt.coulomb[j],
                )
                half = 0.5 * float(dt.backlash[j])
                tendon = spec.add_tendon(
                    name=f"{name}_gear",
                    stiffness=float(dt.stiffness[j]),
                    damping=float(dt.damping[j]),
                    springlength=[-half, half],
                )
                tendon.wrap_joint(f"{name}_rotor", 1.0)
                tendon.wrap_joint(name, -1.0)
                target = f"{name}_rotor"
            actuator = spec.add_actuator(name=name, target=target, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_motor()
            spec.add_equality(
                name=f"{name}_brake",
                type=mujoco.mjtEq.mjEQ_JOINT,
                name1=target,
                active=False,
                solref=[max(0.005, 2.0 * timestep), 1.0],
            )
        self.mj_model: Any = spec.compile()
        self.mj_data: Any = mujoco.MjData(self.mj_model)
        self._mujoco = mujoco
        m = self.mj_model

        def addresses(suffix: str, kind: Any) -> tuple[IntArray, IntArray]:
            ids = [mujoco.mj_name2id(m, kind, f"{n}{suffix}") for n in model.joint_names]
            return (
                np.array([m.jnt_qposadr[i] for i in ids], dtype=np.int64),
                np.array([m.jnt_dofadr[i] for i in ids], dtype=np.int64),
            )

        self._qadr, self._vadr = addresses("", mujoco.mjtObj.mjOBJ_JOINT)
        if rigid:
            self._rqadr, self._rvadr = self._qadr, self._vadr
        else:
            self._rqadr, self._rvadr = addresses("_rotor", mujoco.mjtObj.mjOBJ_JOINT)
        self._act = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in model.joint_names], dtype=np.int64
        )
        self._act_identity = bool(np.array_equal(self._act, np.arange(model.dof))) and m.nu == model.dof
        # views of mj_data's state (MjData builds a new view on every attribute access)
        self._qpos, self._qvel, self._ctrl = self.mj_data.qpos, self.mj_data.qvel, self.mj_data.ctrl
        index = np.array([self._qadr, self._vadr, self._rvadr, self._act], dtype=np.int64)
        index.setflags(write=False)
        self._index = index
        self._sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, e) for e in model.end_effectors]
        self._eq = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{n}_brake") for n in model.joint_names],
            dtype=np.int64,
        )
        mujoco.mj_forward(m, self.mj_data)

    # --- state ---------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Physics time (s)."""
        return float(self.mj_data.time)

    @property
    def timestep(self) -> float:
        """Physics step (s)."""
        return float(self.mj_model.opt.timestep)

    @property
    def index(self) -> IntArray:
        """``(4, n)`` read-only, model joint order: each link's ``qpos`` address, its ``qvel``
        address, its rotor's ``qvel`` address (the link's own when rigid), and its actuator.

        For loops that work on :attr:`mj_data` directly (:mod:`modman.sim.fused`).
        """
        return self._index

    @property
    def q(self) -> Array:
        """``(n,)`` true link-side joint positions."""
        out: Array = self._qpos[self._qadr]
        return out

    @property
    def qd(self) -> Array:
        """``(n,)`` true link-side joint velocities."""
        out: Array = self._qvel[self._vadr]
        return out

    @property
    def rotor_qd(self) -> Array:
        """``(n,)`` rotor velocities (link-side units): what the motor's back-EMF sees."""
        out: Array = self._qvel[self._rvadr]
        return out

    def state(self) -> JointState:
        """The joint state (copies)."""
        d = self.mj_data
        return JointState(
            q=d.qpos[self._qadr].copy(),
            qd=d.qvel[self._vadr].copy(),
            rotor_q=d.qpos[self._rqadr].copy(),
            rotor_qd=d.qvel[self._rvadr].copy(),
        )

    def set_state(
        self,
        q: ArrayLike,
        qd: ArrayLike | None = None,
        *,
        rotor_q: ArrayLike | None = None,
        rotor_qd: ArrayLike | None = None,
    ) -> None:
        """Set the joint state (rotors default to the links', i.e. an unloaded spring)."""
        n = self.model.dof
        q_arr = self.model.check_q(q)
        qd_arr = np.zeros(n) if qd is None else self.model.check_q(qd)
        d = self.mj_data
        d.qpos[self._rqadr] = q_arr if rotor_q is None else self.model.check_q(rotor_q)
        d.qvel[self._rvadr] = qd_arr if rotor_qd is None else self.model.check_q(rotor_qd)
        d.qpos[self._qadr] = q_arr
        d.qvel[self._vadr] = qd_arr
        d.qacc_warmstart[:] = 0.0
        engaged = d.eq_active[self._eq].astype(bool)
        self.mj_model.eq_data[self._eq[engaged], 0] = d.qpos[self._rqadr[engaged]]  # brakes move along
        self._mujoco.mj_forward(self.mj_model, d)

    def settle_springs(self) -> None:
        """Preload each transmission so the rotors hold the links against gravity at rest.

        Sets rotor = link + (gravity torque) / stiffness (plus half the lost motion on the loaded
        side), so a simulation started from rest does not begin with the springs unloaded.
        """
        if not self.drivetrain.compliant:
            return
        d = self.mj_data
        d.qvel[:] = 0.0
        self._mujoco.mj_forward(self.mj_model, d)
        g = d.qfrc_bias[self._vadr]  # the torque each link needs to be held at rest
        dt = self.drivetrain
        d.qpos[self._rqadr] = d.qpos[self._qadr] + g / dt.stiffness + np.sign(g) * 0.5 * dt.backlash
        engaged = d.eq_active[self._eq].astype(bool)
        self.mj_model.eq_data[self._eq[engaged], 0] = d.qpos[self._rqadr[engaged]]
        self._mujoco.mj_forward(self.mj_model, d)

    # --- stepping ------------------------------------------------------------------------------

    def step(self, tau: ArrayLike, nstep: int = 1) -> None:
        """Apply motor torques ``tau (n,)`` (link side, model order) for ``nstep`` physics steps."""
        ctrl = self._ctrl
        if self._act_identity:
            ctrl[:] = tau
        else:
            ctrl[self._act] = tau
        self._mujoco.mj_step(self.mj_model, self.mj_data, nstep)

    def set_brakes(self, engaged: ArrayLike) -> None:
        """Engage (True) or release (False) each joint's brake, ``(n,)`` bool or a scalar bool.

        Raises:
            ConfigurationError: Not a bool or ``n`` bools (numbers and strings are no brake
                commands: casting them to bool would engage a brake for ``"no"``).
        """
        mask = _brake_mask(engaged, self.model.dof)
        d = self.mj_data
        was = d.eq_active[self._eq].astype(bool)
        newly = mask & ~was
        # lock each newly engaged rotor where it is now
        self.mj_model.eq_data[self._eq[newly], 0] = d.qpos[self._rqadr[newly]]
        d.eq_active[self._eq] = mask

    @property
    def brakes(self) -> NDArray[np.bool_]:
        """``(n,)`` True where a brake is engaged."""
        out: NDArray[np.bool_] = self.mj_data.eq_active[self._eq].astype(bool)
        return out

    def ee_poses(self) -> Array:
        """``(n_ee, 4, 4)`` end-effector poses of the current true state."""
        d = self.mj_data
        self._mujoco.mj_kinematics(self.mj_model, d)  # mj_step leaves them one step behind
        T = np.tile(np.eye(4), (len(self._sites), 1, 1))
        for e, s in enumerate(self._sites):
            T[e, :3, :3] = d.site_xmat[s].reshape(3, 3)
            T[e, :3, 3] = d.site_xpos[s]
        return T

    def gravity_torques(self) -> Array:
        """``(n,)`` MuJoCo's bias force at the current positions with zero velocity (gravity)."""
        d = self.mj_data
        qvel = d.qvel.copy()
        d.qvel[:] = 0.0
        self._mujoco.mj_forward(self.mj_model, d)
        g: Array = d.qfrc_bias[self._vadr].copy()
        d.qvel[:] = qvel
        self._mujoco.mj_forward(self.mj_model, d)
        return g


def _brake_mask(engaged: object, n: int) -> NDArray[np.bool_]:
    """``(n,)`` bool mask of a brake command: a bool, or ``n`` of them (a sequence or an array)."""
    if type(engaged) is np.ndarray and engaged.dtype == np.bool_ and engaged.shape == (n,):
        return engaged  # the bus's path (on every change of a brake): no conversion, no copy
    if isinstance(engaged, bool | np.bool_):
        return np.full(n, bool(engaged))
    if type(engaged) is np.ndarray:
        arr = engaged
    elif isinstance(engaged, Sequence | np.ndarray) and not isinstance(engaged, str | bytes):
        try:
            arr = np.asarray(engaged)
        except ValueError:  # ragged
            arr = np.asarray(None)
    else:
        arr = np.asarray(None)
    if arr.dtype != np.bool_ or arr.shape not in ((n,), ()):
        got = f"shape {arr.shape} of {arr.dtype}" if arr.dtype != object else f"{shown(engaged)}"
        raise ConfigurationError(f"brakes must be a bool or {n} bools, got {got}")
    return np.broadcast_to(arr, (n,))


def return_freed_memory() -> None:
    """Hand memory freed by the C heap back to the system (glibc's ``malloc_trim``; a no-op
    elsewhere).

    A hot plug replaces the MuJoCo model and data: the old ones are freed, but glibc keeps the
    freed pages, and in a long run with many topology changes the heap's resident size crept up by
    about 0.1 MB per change (measured: +10 MB over 120 changes, flat with this call). Called once per
    topology change, beside a rebuild that takes tens of milliseconds: microseconds when little was
    freed, 22 ms once after freeing 160 MB.
    """
    global _TRIM
    if _TRIM is None:
        _TRIM = _find_trim()
    if _TRIM is not False:
        _TRIM(0)


_TRIM: Any = None


def _find_trim() -> Any:
    if not sys.platform.startswith("linux"):
        return False
    import ctypes
    import ctypes.util

    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    except (OSError, AttributeError):  # not glibc (musl has no malloc_trim)
        return False
