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
from modman.export._files import check_name, write_document
from modman.export.urdf import link_offsets
from modman.inertia import link_mass_properties
from modman.meshes import link_color
from modman.model import Model
from modman.validate import is_finite_real

if TYPE_CHECKING:
    import mujoco
    import trimesh

__all__ = ["INTEGRATORS", "compile_mjcf", "joint_addresses", "to_mjcf", "write_mjcf"]

Array = NDArray[np.float64]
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

    with_meshes = visuals and meshes
    assets = _mesh_assets(model) if with_meshes else {}
    lines = [
        f"<!-- modman MJCF export of {model.codes} ({n} DOF). -->",
        f"<mujoco model={quoteattr(name)}>",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{_f(timestep)}" gravity="{_vec(g)}" integrator="{integrator}"/>',
        "  <default>",  # the robot's geoms have their own classes: geoms a user adds keep MuJoCo's defaults
        '    <site group="2" size="0.01" rgba="0.9 0.2 0.2 1"/>',
        '    <default class="visual"><geom type="mesh" contype="0" conaffinity="0" group="2"/></default>',
        '    <default class="collision"><geom contype="1" conaffinity="0" '
        f'group="{3 if with_meshes else 1}" rgba="0.75 0.75 0.78 1"/></default>',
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
        com = D_inv[k, :3, :3] @ mp.com + D_inv[k, :3, 3]
        I = D_inv[k, :3, :3] @ mp.inertia @ D_inv[k, :3, :3].T
        lines.append(
            f'{pad}  <inertial pos="{_vec(com)}" mass="{_f(mp.mass)}" fullinertia="'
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
    if actuators and n:
        peak = _peak_torques(model)
        lines.append("  <actuator>")
        for j, info in enumerate(model.joints):
            limit = f' ctrlrange="{_f(-peak[j])} {_f(peak[j])}"' if peak[j] > 0.0 else ""
            named = f"name={quoteattr(info.name)} joint={quoteattr(info.name)}"
            lines.append(f'    <motor {named} gear="1"{limit}/>')
        lines.append("  </actuator>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"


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
