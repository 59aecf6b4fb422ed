"""MJCF (MuJoCo) export of a model.

The body tree follows the URDF export (:mod:`modman.export.urdf`): one body per link element,
named ``m{instance}_{link}``, its frame placed on its joint axis by
:func:`~modman.export.urdf.link_offsets` (``U_k = T_k @ D_k``), so MuJoCo body poses equal the
URDF link poses and each joint sits at its body's origin. Model joints are ``hinge`` or ``slide``
joints with the model's names, axes and limits; off-branch joints and module connections are
rigid (no joint). Each end effector is a site named like it (``ee0``, ``ee1``, ...), so
``data.site("ee0")`` is ``modman.forward_kinematics(model, q)[..., 0, :, :]``.

Masses and inertias are the estimates of :func:`modman.inertia.link_mass_properties`. Geometry
per link element: **visuals** are the viewer's procedural meshes (:mod:`modman.meshes`), inline
mesh assets (vertex and face data, one per module and link, no files), class ``visual``: group 2,
no contacts, the viewer's colours; **collisions** are the catalog cylinders as capsules and its
spheres as spheres, class ``collision``: group 3, ``contype = 1, conaffinity = 0``, so they
collide with whatever a user adds to the world (default ``contype = conaffinity = 1``) but never
with each other: the estimated shapes of neighbouring link elements overlap at their joints, and
self-collision is the planners' check. Without meshes the capsules are drawn (group 1). One
``motor`` actuator per model joint (gear 1, in model joint order) takes link-side torque in
``data.ctrl``.

MuJoCo orders joints depth first through the body tree, which for trees differs from the model's
chain-by-chain order: use :func:`joint_addresses` to map between the two.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import se3, so3
from modman.catalog import joint_rating
from modman.catalog.geometry import Cylinder
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.export._files import check_name, remaining_mass, write_document
from modman.export.urdf import link_offsets
from modman.inertia import link_mass_properties
from modman.meshes import link_color
from modman.model import GripperInfo, Model
from modman.typing import Array
from modman.validate import is_finite_real

if TYPE_CHECKING:
    import mujoco
    import trimesh

__all__ = ["INTEGRATORS", "compile_mjcf", "joint_addresses", "to_mjcf", "write_mjcf"]

INTEGRATORS = ("Euler", "implicitfast", "implicit", "RK4")
GRAVITY = (0.0, 0.0, -9.81)


def _f(x: float) -> str:
    return repr(float(x)) if x != 0.0 else "0"


def _vec(v: ArrayLike) -> str:
    return " ".join(_f(x) for x in np.asarray(v, dtype=np.float64).ravel())


def _pose(T: Array) -> str:
    """``pos``/``quat`` attributes of a transform (omitted when they are the identity)."""
    out = []
    if np.any(T[:3, 3] != 0.0):
        out.append(f'pos="{_vec(T[:3, 3])}"')
    if not np.array_equal(T[:3, :3], np.eye(3)):
        out.append(f'quat="{_vec(so3.to_quaternion(T[:3, :3]))}"')
    return (" " + " ".join(out)) if out else ""


def _per_joint(value: float | ArrayLike, n: int, name: str) -> Array:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigurationError(
            f"{name} must be a number or {n} values (one per joint), got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ConfigurationError(f"{name} must be finite and non-negative")
    return arr


def _peak_torques(model: Model) -> Array:
    """Per model joint: its peak torque (:func:`modman.catalog.joint_rating`), 0 where unbounded."""
    out = np.zeros(model.dof)
    for k, joint in enumerate(model.joints):
        peak = joint_rating(model.assembly.module(joint.instance), joint.module_joint).peak_torque
        out[k] = peak if math.isfinite(peak) else 0.0  # 0: no ctrlrange (the motor is unlimited)
    return out


def to_mjcf(
    model: Model,
    *,
    name: str = "modman",
    timestep: float = 1e-3,
    gravity: Sequence[float] = GRAVITY,
    integrator: str = "implicitfast",
    armature: float | ArrayLike = 0.0,
    damping: float | ArrayLike = 0.0,
    frictionloss: float | ArrayLike = 0.0,
    actuators: bool = True,
    visuals: bool = True,
    meshes: bool = True,
) -> str:
    """The MJCF document of a model, as a string.

    Args:
        model: The model to export.
        name: Model name.
        timestep: Physics time step (s).
        gravity: ``(3,)`` gravity in the world frame (m/s^2).
        integrator: MuJoCo integrator, one of :data:`INTEGRATORS`.
        armature: Reflected rotor inertia per joint (kg m^2, scalar or ``(n,)``, model order).
        damping: Viscous joint damping (Nm s/rad, scalar or ``(n,)``).
        frictionloss: Coulomb joint friction (Nm, scalar or ``(n,)``).
        actuators: Add one ``motor`` per model joint, ctrl = link-side torque, ``ctrlrange`` the
            joint's peak torque (:func:`modman.catalog.joint_rating`) when bounded.
        visuals: Add geometry: collision capsules and spheres from the catalog geometry, and
            the meshes with ``meshes``; False: no geoms (the sites stay).
        meshes: Add the link meshes as visuals (inline assets); False: the capsules are drawn.

    Raises:
        ConfigurationError: A non-positive time step, bad gravity or per-joint values, an empty
            name.
        UnknownNameError: An unknown integrator.
    """
    if not (is_finite_real(timestep) and timestep > 0.0):
        raise ConfigurationError(f"timestep must be a positive number of seconds, got {timestep!r}")
    check_name(name)
    try:
        g = np.asarray(gravity, dtype=np.float64)
    except (TypeError, ValueError):
        g = np.full(0, np.nan)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ConfigurationError(f"gravity must be 3 finite numbers, got {gravity!r}")
    if integrator not in INTEGRATORS:
        raise UnknownNameError(f"unknown integrator {integrator!r}, {one_of(INTEGRATORS)}")
    n = model.dof
    arm = _per_joint(armature, n, "armature")
    damp = _per_joint(damping, n, "damping")
    fric = _per_joint(frictionloss, n, "frictionloss")

    asm = model.assembly
    D = link_offsets(model)
    D_inv = se3.inverse(D)
    mass_props = {i: link_mass_properties(asm.module(i)) for i in range(len(asm.instances))}
    children: list[list[int]] = [[] for _ in model.links]
    for k, p in enumerate(model.node_parent):
        if p >= 0:
            children[p].append(k)
    sites: dict[int, list[int]] = {}
    for e, k in enumerate(model.ee_node):
        sites.setdefault(int(k), []).append(e)

    grippers: dict[int, list[GripperInfo]] = {}
    for grip in model.grippers:
        grippers.setdefault(grip.node, []).append(grip)

    with_meshes = visuals and meshes
    assets = _mesh_assets(model) if with_meshes else {}
    lines = [
        f"<!-- modman MJCF export of {model.codes} ({n} DOF). -->",
        f"<mujoco model={quoteattr(name)}>",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(timestep)}" gravity="{_vec(g)}" integrator="{integrator}"'
        f"{_GRIPPER_OPTION if model.grippers else ''}/>",
        "  <default>",  # the robot's geoms have their own classes: geoms a user adds keep MuJoCo's defaults
        '    <site group="2" size="0.01" rgba="0.9 0.2 0.2 1"/>',
        '    <default class="visual"><geom type="mesh" contype="0" conaffinity="0" group="2"/></default>',
        '    <default class="collision"><geom contype="1" conaffinity="0" '
        f'group="{3 if with_meshes else 1}" rgba="0.75 0.75 0.78 1"/></default>',
        *_gripper_defaults(model),
        "  </default>",
    ]
    if assets:
        lines.append("  <asset>")
        for asset, mesh in assets.items():
            vertex = " ".join(f"{x:.9g}" for x in np.asarray(mesh.vertices).ravel())
            face = " ".join(str(int(i)) for i in np.asarray(mesh.faces).ravel())
            lines.append(f'    <mesh name={quoteattr(asset)} vertex="{vertex}" face="{face}"/>')
        lines.append("  </asset>")
    lines.append("  <worldbody>")

    def open_body(k: int, depth: int) -> None:
        """The body's opening tag and everything in it but its child bodies."""
        pad = "  " * depth
        link = model.links[k]
        p = int(model.node_parent[k])
        T_parent_body = (model.T_world_base if p < 0 else D_inv[p] @ model.node_X[k]) @ D[k]
        lines.append(f"{pad}<body name={quoteattr(link.name)}{_pose(T_parent_body)}>")
        mp = mass_props[link.instance][link.module_link]
        mass, com_module = mp.mass, mp.com
        for grip in grippers.get(k, ()):  # the jaws' and the drive's share is in their own bodies
            parts = (*grip.spec.jaw_masses(), (DRIVE_MASS, np.zeros(3)))
            mass, com_module = remaining_mass(mass, com_module, parts, f"gripper module {link.name}")
        com = D_inv[k, :3, :3] @ com_module + D_inv[k, :3, 3]
        I = D_inv[k, :3, :3] @ mp.inertia @ D_inv[k, :3, :3].T
        lines.append(
            f'{pad}  <inertial pos="{_vec(com)}" mass="{_f(mass)}" fullinertia="'
            f'{_vec([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>'
        )
        j = int(model.node_joint[k])
        if j >= 0:
            info = model.joints[j]
            S = model.node_screw[k]
            kind = "hinge" if info.type == "revolute" else "slide"
            axis = S[:3] if info.type == "revolute" else S[3:]
            extras = "".join(
                f' {attr}="{_f(v[j])}"'
                for attr, v in (("armature", arm), ("damping", damp), ("frictionloss", fric))
                if v[j] > 0.0
            )
            lines.append(
                f"{pad}  <joint name={quoteattr(info.name)} type={quoteattr(kind)} "
                f'axis="{_vec(axis)}" range="{_f(info.limits.lower)} {_f(info.limits.upper)}"{extras}/>'
            )
        if visuals:
            spec = asm.module(link.instance)
            asset = _asset_name(spec.id, spec.links[link.module_link])
            if asset in assets:
                rgba = _vec(np.array([*link_color(spec, link.module_link), 255]) / 255.0)
                lines.append(
                    f'{pad}  <geom name={quoteattr(link.name + "_visual")} class="visual" '
                    f'mesh={quoteattr(asset)}{_pose(D_inv[k])} rgba="{rgba}"/>'
                )
            for shape in spec.geometry.get(spec.links[link.module_link], ()):
                if isinstance(shape, Cylinder):
                    a = D_inv[k, :3, :3] @ np.asarray(shape.start) + D_inv[k, :3, 3]
                    b = D_inv[k, :3, :3] @ np.asarray(shape.end) + D_inv[k, :3, 3]
                    ends, size = _vec(np.concatenate([a, b])), _f(shape.radius)
                    lines.append(
                        f'{pad}  <geom class="collision" type="capsule" fromto="{ends}" size="{size}"/>'
                    )
                else:
                    c = D_inv[k, :3, :3] @ shape.center + D_inv[k, :3, 3]
                    size = _f(shape.radius)
                    lines.append(
                        f'{pad}  <geom class="collision" type="sphere" pos="{_vec(c)}" size="{size}"/>'
                    )
        for e in sites.get(k, ()):
            ee = model.end_effectors[e]
            lines.append(f"{pad}  <site name={quoteattr(ee)}{_pose(D_inv[k] @ model.ee_X[e])}/>")
        for grip in grippers.get(k, ()):
            lines.extend(_gripper_bodies(grip, D_inv[k], pad + "  ", visuals))

    # depth first without recursion (a deep tree must not meet Python's recursion limit):
    # (node, depth) opens a body, (-1, depth) closes one
    stack = [(0, 2)]
    while stack:
        k, depth = stack.pop()
        if k < 0:
            lines.append(f"{'  ' * depth}</body>")
            continue
        open_body(k, depth)
        stack.append((-1, depth))
        stack.extend((child, depth + 1) for child in reversed(children[k]))
    lines.append("  </worldbody>")
    lines.extend(_gripper_coupling(model, timestep))
    if (actuators and n) or model.grippers:
        lines.append("  <actuator>")
        if actuators:
            peak = _peak_torques(model)
            for j, info in enumerate(model.joints):
                limit = f' ctrlrange="{_f(-peak[j])} {_f(peak[j])}"' if peak[j] > 0.0 else ""
                named = f"name={quoteattr(info.name)} joint={quoteattr(info.name)}"
                lines.append(f'    <motor {named} gear="1"{limit}/>')
        lines.extend(_gripper_actuator(grip) for grip in model.grippers)
        lines.append("  </actuator>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


# --- grippers (catalog ``gripper`` sections; modman.catalog.GripperSpec) ---------------------------

_GRIPPER_OPTION = ' cone="elliptic" impratio="10" noslip_iterations="3"'
"""With a gripper (OUR CHOICE, measured): elliptic friction cones, ``impratio`` 10 (friction
constraints stiffer than the normal ones, MuJoCo's advice for grasping) and 3 ``noslip``
iterations: without them a 0.3 kg box held at 15 N under gravity crept 1.4 mm/s, with them 3 um/s.
What remains over a fast move (0.6 mm over the paper arm's 1 s six-joint move at rated speed) does
not depend on the grip force, the friction or these options but grows with the time step and the
contacts' ``solref`` time constant: MuJoCo's contacts constrain accelerations ``J qddot`` and leave
the velocity-product (centripetal, Coriolis) part ``Jdot qdot`` to their velocity feedback
(``b ~ 1/tau``), and friction holds velocities, not positions, so a held object lags along the pads
at ``v = c tau |a_vp|`` (``a_vp`` its centre's velocity-product acceleration; ``c = 1/4`` measured
on four pick-and-place carries, 0.1-2.8 mm, within 6 %) and the lag adds up. ``tau`` is already
MuJoCo's smallest (``2 timestep``): keep moves that swing a held object short (the pick-and-place
carry takes the shortest move of its candidates)."""

DRIVE_MASS = 0.2
"""kg: the gripper drive's reflected inertia (motor and lead screw at the jaw), OUR ESTIMATE."""
DRIVE_STIFFNESS = 1.0e5
"""N/m: stiffness of the drive's own position servo (its ``position`` actuator), OUR CHOICE: 12x
the two jaws' springs, so the spring, not the servo, sets the grip force; the drive is critically
damped (``kv = 2 sqrt(kp m)``)."""
JAW_DAMPING = 4.0
"""N s/m: viscous damping of each jaw slide, OUR ESTIMATE (0.14 of critical for a 50 g jaw on the
4000 N/m spring; a jaw moving freely at 50 mm/s reads 0.2 N of drag on the spring)."""
DRIVE_MARGIN = 1.25
"""OUR CHOICE: the drive's travel past the closed end and its force limit leave 25 % over what the
rated grip force needs (``max_force / stiffness`` of spring travel, ``max_force`` per jaw), so the
force controller, not the limits, sets the force up to the rating."""
MIMIC_SOLIMP = (0.9999, 0.9999, 0.001)
"""Impedance of the jaw coupling (``<equality joint>``), OUR CHOICE: nearly hard, so the jaws stay
symmetric to about 1e-7 m under the full grip force (measured in the tests)."""


def _gripper_defaults(model: Model) -> list[str]:
    if not model.grippers:
        return []
    c = model.grippers[0].spec.contact  # one class per document: the first gripper's pads
    return [
        '    <default class="gripper_pad"><geom type="box" contype="0" conaffinity="0" group="2" '
        'rgba="0.15 0.15 0.15 1"/></default>',
        '    <default class="gripper_contact"><geom contype="1" conaffinity="0" group="3" '
        f'priority="1" condim="{c.condim}" friction="{_vec(c.friction)}" solref="{_vec(c.solref)}" '
        f'solimp="{_vec(c.solimp)}" rgba="0.1 0.1 0.1 1"/></default>',
        '    <default class="gripper_finger"><geom type="box" contype="1" conaffinity="0" group="2" '
        'rgba="0.6 0.62 0.66 1"/></default>',
    ]


def _gripper_bodies(grip: GripperInfo, D_inv: Array, pad: str, visuals: bool) -> list[str]:
    """The jaw bodies (slide joints, pads, fingers) and the drive body, inside the palm's body.

    The jaw body's frame is the module frame (at zero travel); ``D_inv`` maps it into the palm
    body's frame (the identity for a link without a joint, as a palm is).
    """
    g = grip.spec
    out = []
    origin = _pose(D_inv)
    m = g.jaw_mass
    for i, jaw in enumerate(g.jaws):
        name = grip.joint_name(i)
        boxes = g.jaw_boxes(i)
        com = boxes[0][1][:3, 3]  # the pad's centre: a jaw is mostly its pad and finger tip
        out.append(f"{pad}<body name={quoteattr(name)}{origin}>")
        out.append(
            f'{pad}  <inertial pos="{_vec(com)}" mass="{_f(m)}" diaginertia="{_vec([g.jaw_inertia] * 3)}"/>'
        )
        lim = jaw.limits
        out.append(
            f'{pad}  <joint name={quoteattr(name)} type="slide" axis="{_vec(jaw.axis)}" '
            f'range="{_f(lim.lower)} {_f(lim.upper)}" damping="{_f(JAW_DAMPING)}"/>'
        )
        if visuals:
            for part, T, half in boxes:
                out.append(
                    f'{pad}  <geom name={quoteattr(f"{name}_{part}")} class="gripper_{part}"'
                    f'{_pose(T)} size="{_vec(half)}"/>'
                )
            for c, centre in enumerate(g.pad_contacts(i)):
                out.append(
                    f'{pad}  <geom name={quoteattr(f"{name}_pad{c}")} class="gripper_contact" type="sphere" '
                    f'pos="{_vec(centre)}" size="{_f(g.pad_half_size[1])}"/>'
                )
        out.append(f"{pad}</body>")
    drive = g.driven
    lo = drive.limits.lower - DRIVE_MARGIN * g.max_force / g.stiffness  # the drive goes past a blocked jaw
    name = grip.drive_name
    out.append(f"{pad}<body name={quoteattr(name)}{origin}>")
    # the drive only slides: its rotational inertia only has to be positive (OUR CHOICE, 1e-6 kg m^2)
    out.append(f'{pad}  <inertial pos="0 0 0" mass="{_f(DRIVE_MASS)}" diaginertia="1e-06 1e-06 1e-06"/>')
    out.append(
        f'{pad}  <joint name={quoteattr(name)} type="slide" axis="{_vec(drive.axis)}" '
        f'range="{_f(lo)} {_f(drive.limits.upper)}"/>'
    )
    out.append(f"{pad}</body>")
    return out


def _gripper_coupling(model: Model, timestep: float) -> list[str]:
    """The series springs (fixed tendons jaw - drive) and the jaw couplings (``<equality joint>``)."""
    if not model.grippers:
        return []
    out = ["  <tendon>"]
    for grip in model.grippers:
        g = grip.spec
        for i, jaw in enumerate(g.jaws):
            # the spring of each jaw: length = q_jaw - (its mimic of the drive's position)
            mult, off = (1.0, 0.0) if jaw.mimic is None else (jaw.mimic.multiplier, jaw.mimic.offset)
            name = grip.joint_name(i)
            out.append(
                f'    <fixed name={quoteattr(name + "_spring")} stiffness="{_f(g.stiffness)}" '
                f'springlength="{_f(off)}">'
            )
            out.append(f'      <joint joint={quoteattr(name)} coef="1"/>')
            out.append(f'      <joint joint={quoteattr(grip.drive_name)} coef="{_f(-mult)}"/>')
            out.append("    </fixed>")
    out.append("  </tendon>")
    out.append("  <equality>")
    for grip in model.grippers:
        g = grip.spec
        lead = grip.joint_name(g.jaws.index(g.driven))
        for i, jaw in enumerate(g.jaws):
            if jaw.mimic is None:
                continue
            name = grip.joint_name(i)
            out.append(
                f"    <joint name={quoteattr(name + '_mimic')} joint1={quoteattr(name)} "
                f"joint2={quoteattr(lead)} "
                f'polycoef="{_f(jaw.mimic.offset)} {_f(jaw.mimic.multiplier)} 0 0 0" '
                f'solref="{_f(2.0 * timestep)} 1" solimp="{_vec(MIMIC_SOLIMP)}"/>'
            )
    out.append("  </equality>")
    return out


def _gripper_actuator(grip: GripperInfo) -> str:
    """The drive's position servo: ctrl = drive position (m), force limited to both jaws' pull."""
    g = grip.spec
    kv = 2.0 * math.sqrt(DRIVE_STIFFNESS * DRIVE_MASS)
    f = DRIVE_MARGIN * g.max_force * len(g.jaws)
    lo = g.driven.limits.lower - DRIVE_MARGIN * g.max_force / g.stiffness
    return (
        f"    <position name={quoteattr(grip.actuator_name)} joint={quoteattr(grip.drive_name)} "
        f'kp="{_f(DRIVE_STIFFNESS)}" kv="{_f(kv)}" ctrlrange="{_f(lo)} {_f(g.driven.limits.upper)}" '
        f'forcerange="{_f(-f)} {_f(f)}"/>'
    )


def _asset_name(module_id: str, link: str) -> str:
    return f"{module_id}_{link}"


def _mesh_assets(model: Model) -> dict[str, trimesh.Trimesh]:
    """The mesh of every module link with geometry in the model, by asset name (first use order)."""
    from modman.meshes import link_mesh

    asm = model.assembly
    out: dict[str, trimesh.Trimesh] = {}
    seen: set[str] = set()
    for link in model.links:
        spec = asm.module(link.instance)
        name = _asset_name(spec.id, spec.links[link.module_link])
        if name not in seen:
            seen.add(name)
            mesh = link_mesh(spec, link.module_link)
            if mesh is not None:
                out[name] = mesh
    return out


def write_mjcf(model: Model, path: str | Path, **kwargs: Any) -> Path:
    """Write :func:`to_mjcf` to ``path`` and return it.

    Raises:
        ModmanError: The directory does not exist or the file cannot be written (and what
            :func:`to_mjcf` raises).
    """
    return write_document(path, lambda: to_mjcf(model, **kwargs))


def compile_mjcf(model: Model, **kwargs: Any) -> mujoco.MjModel:
    """The compiled ``mujoco.MjModel`` of :func:`to_mjcf` (keyword arguments as there)."""
    import mujoco

    return mujoco.MjModel.from_xml_string(to_mjcf(model, **kwargs))


def joint_addresses(model: Model, mj_model: mujoco.MjModel) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Where each model joint lives in MuJoCo's arrays.

    Returns:
        ``(qpos_adr (n,), dof_adr (n,))``: ``data.qpos[qpos_adr]`` and ``data.qvel[dof_adr]`` are
        the joint positions and velocities in model order.
    """
    import mujoco

    qpos = np.empty(model.dof, dtype=np.int64)
    dof = np.empty(model.dof, dtype=np.int64)
    for k, name in enumerate(model.joint_names):
        jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise UnknownNameError(f"MuJoCo model has no joint {name!r} (not exported from this model)")
        qpos[k] = mj_model.jnt_qposadr[jid]
        dof[k] = mj_model.jnt_dofadr[jid]
    return qpos, dof
