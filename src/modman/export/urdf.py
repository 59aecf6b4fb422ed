"""URDF export of a model.

URDF moves a child link by a rotation about an axis through its joint frame's origin, while a
modman link frame is the module frame (the axis need not pass through it). Each moving link's URDF
frame is therefore placed on its joint axis: ``U_k = T_k @ D_k`` with ``D_k = Tr(p_k)``, ``p_k`` the
point of the axis closest to the node origin. Inertials, visuals and child joint origins are
expressed in ``U_k``; link poses in the world are unchanged, so FK from any URDF library matches
``modman fk``.

Names: link elements ``m{instance}_{link}``, model joints ``m{instance}_{joint}`` (movable, in model
order), off-branch joints ``m{instance}_{joint}`` as ``fixed``, module connections
``m{instance}_mount``, and one fixed frame link ``ee{k}`` per end effector (joint ``ee{k}_fixed``).
Numbers are written with full double precision.

Geometry per link element, from the catalog's cylinders and spheres: **visuals** are the viewer's
procedural meshes (:mod:`modman.meshes`, with their colours as materials) when the URDF is written
with its mesh files (:func:`write_urdf`: binary STL, ``{module}_{link}.stl`` in a directory next
to the URDF, referenced by relative paths without ``package://``), else the cylinders and spheres
themselves (:func:`to_urdf` without ``mesh_dir``: one self-contained file). **Collisions** are
capsules: URDF has no capsule, so each cylinder is written as the cylinder plus a sphere of its
radius at each end (their union is the capsule), spheres as spheres. With mesh files, a
``<mujoco>`` element tells MuJoCo's URDF importer to keep the visuals; other parsers ignore it.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from modman import se3
from modman.catalog.geometry import Cylinder, Shape
from modman.export._files import check_name, remaining_mass, write_document
from modman.inertia import link_mass_properties
from modman.meshes import link_color
from modman.model import GripperInfo, Model
from modman.typing import Array

__all__ = ["link_offsets", "mesh_file_name", "to_urdf", "write_link_meshes", "write_urdf"]


def _f(x: float) -> str:
    return repr(float(x)) if x != 0.0 else "0"


def _vec(v: Array) -> str:
    return " ".join(_f(x) for x in v)


def _origin(T: Array) -> str:
    xyz, rpy = se3.to_xyz_rpy(T)
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'


def link_offsets(model: Model) -> Array:
    """``D_k (n_links, 4, 4)``: node frame -> URDF link frame (a translation onto the joint axis)."""
    D = np.broadcast_to(np.eye(4), (len(model.links), 4, 4)).copy()
    for k in range(len(model.links)):
        if model.node_joint[k] >= 0:
            w, v = model.node_screw[k, :3], model.node_screw[k, 3:]
            if w @ w > 1e-24:
                D[k, :3, 3] = np.cross(w, v)
    return D


def mesh_file_name(module_id: str, link: str) -> str:
    """File name of a link element's mesh: one file per module and link, shared by instances."""
    return f"{module_id}_{link}.stl"


def _collision_shapes(shapes: Iterable[Shape], Dk: Array, link: str) -> list[str]:
    """Capsules as cylinder + end spheres, spheres as spheres: ``<collision>`` elements.

    The link's cylinders and spheres come first, then the capsules' end spheres, so each catalog
    shape keeps its place among the link's collision elements. Named ``{link}_collision{i}``.
    """
    count = [0]

    def element(T: Array, geometry: str) -> str:
        count[0] += 1
        tag = f"collision name={quoteattr(f'{link}_collision{count[0] - 1}')}"
        return f"<{tag}>{_origin(T)}<geometry>{geometry}</geometry></collision>"

    out, ends = [], []
    for shape in shapes:
        r = _f(shape.radius)
        if isinstance(shape, Cylinder):
            out.append(element(Dk @ shape.frame(), f'<cylinder radius="{r}" length="{_f(shape.length)}"/>'))
            for end in (shape.start, shape.end):
                T = np.eye(4)
                T[:3, 3] = end
                ends.append(element(Dk @ T, f'<sphere radius="{r}"/>'))
        else:
            out.append(element(Dk @ shape.frame(), f'<sphere radius="{r}"/>'))
    return out + ends  # numbered in the order made: the names are unique, not sequential


def _jaw_links(grip: GripperInfo, visuals: bool) -> list[str]:
    """A link per jaw of a gripper: its mass at the pad, its pad and finger boxes.

    URDF has no springs and no second actuator: the drive and the series spring are the MJCF's
    (:mod:`modman.export.mjcf`); here the jaws are the coupled joints a URDF consumer moves.
    """
    g = grip.spec
    out = []
    m = g.jaw_mass
    for i in range(len(g.jaws)):
        name = grip.joint_name(i)
        boxes = g.jaw_boxes(i)
        com = np.eye(4)
        com[:3, 3] = boxes[0][1][:3, 3]
        out.append(f"  <link name={quoteattr(name)}>")
        out.append(
            f'    <inertial>{_origin(com)}<mass value="{_f(m)}"/><inertia ixx="{_f(g.jaw_inertia)}" ixy="0" '
            f'ixz="0" iyy="{_f(g.jaw_inertia)}" iyz="0" izz="{_f(g.jaw_inertia)}"/></inertial>'
        )
        if visuals:
            for part, T, half in boxes:
                geom = f'<geometry><box size="{_vec(2.0 * np.asarray(half))}"/></geometry>'
                out.append(f"    <visual name={quoteattr(f'{name}_{part}')}>{_origin(T)}{geom}</visual>")
                out.append(
                    f"    <collision name={quoteattr(f'{name}_{part}')}>{_origin(T)}{geom}</collision>"
                )
        out.append("  </link>")
    return out


def to_urdf(model: Model, *, name: str = "modman", visuals: bool = True, mesh_dir: str | None = None) -> str:
    """The URDF document of a model, as a string.

    Args:
        model: The model to export.
        name: Robot name.
        visuals: Write visual and collision geometry (see the module docstring); False: none.
        mesh_dir: Directory of the mesh files relative to the URDF file (``/``-separated), e.g.
            ``"robot_meshes"``: the visuals reference ``{mesh_dir}/{module}_{link}.stl``
            (:func:`write_urdf` writes them). ``None``: the visuals are the catalog's cylinders
            and spheres, and the document stands alone.

    Raises:
        ConfigurationError: An empty or non-string name.
    """
    check_name(name)
    asm = model.assembly
    D = link_offsets(model)
    D_inv = se3.inverse(D)
    mass_props = {i: link_mass_properties(asm.module(i)) for i in range(len(asm.instances))}
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- modman URDF export of {model.codes} ({model.dof} DOF). -->",
        f"<robot name={quoteattr(name)}>",
    ]
    if visuals and mesh_dir is not None:
        # MuJoCo's URDF importer drops visual geometry unless told otherwise
        lines.append('  <mujoco><compiler discardvisual="false"/></mujoco>')
    base = model.T_world_base
    has_world = not np.allclose(base, np.eye(4), atol=0.0)
    if has_world:
        lines.append('  <link name="world"/>')

    palms = {grip.node: grip for grip in model.grippers}
    for k, link in enumerate(model.links):
        spec = asm.module(link.instance)
        mp = mass_props[link.instance][link.module_link]
        mass, com = mp.mass, mp.com
        if k in palms:  # the jaws' share of the module's mass is in their own links
            jaws = palms[k].spec.jaw_masses()
            mass, com = remaining_mass(mass, com, jaws, f"gripper module {spec.id} ({link.name})")
        Dk = D_inv[k]
        com_T = np.eye(4)
        com_T[:3, 3] = com
        inertial_T = Dk @ com_T
        I = mp.inertia
        lines.append(f"  <link name={quoteattr(link.name)}>")
        lines.append("    <inertial>")
        lines.append(f"      {_origin(inertial_T)}")
        lines.append(f'      <mass value="{_f(mass)}"/>')
        lines.append(
            f'      <inertia ixx="{_f(I[0, 0])}" ixy="{_f(I[0, 1])}" ixz="{_f(I[0, 2])}" '
            f'iyy="{_f(I[1, 1])}" iyz="{_f(I[1, 2])}" izz="{_f(I[2, 2])}"/>'
        )
        lines.append("    </inertial>")
        shapes = spec.geometry.get(spec.links[link.module_link], ())
        if visuals and shapes:
            rgba = _vec(np.array([*link_color(spec, link.module_link), 255]) / 255.0)
            material = f'<material name={quoteattr(link.name)}><color rgba="{rgba}"/></material>'
            if mesh_dir is not None:
                path = f"{mesh_dir.rstrip('/')}/{mesh_file_name(spec.id, spec.links[link.module_link])}"
                lines.append(
                    f"    <visual name={quoteattr(link.name)}>{_origin(Dk)}<geometry>"
                    f"<mesh filename={quoteattr(path)}/></geometry>{material}</visual>"
                )
            else:
                for i, shape in enumerate(shapes):
                    geom = (
                        f'<cylinder radius="{_f(shape.radius)}" length="{_f(shape.length)}"/>'
                        if isinstance(shape, Cylinder)
                        else f'<sphere radius="{_f(shape.radius)}"/>'
                    )
                    pose = _origin(Dk @ shape.frame())
                    tag = f"visual name={quoteattr(f'{link.name}_{i}')}"
                    lines.append(f"    <{tag}>{pose}<geometry>{geom}</geometry>{material}</visual>")
            lines.extend(f"    {c}" for c in _collision_shapes(shapes, Dk, link.name))
        lines.append("  </link>")
    for ee in model.end_effectors:
        lines.append(f"  <link name={quoteattr(ee)}/>")
    for grip in model.grippers:
        lines.extend(_jaw_links(grip, visuals))

    def joint_xml(name: str, jtype: str, parent: str, child: str, origin: Array, extra: str = "") -> None:
        lines.append(f"  <joint name={quoteattr(name)} type={quoteattr(jtype)}>")
        lines.append(f"    <parent link={quoteattr(parent)}/>")
        lines.append(f"    <child link={quoteattr(child)}/>")
        lines.append(f"    {_origin(origin)}")
        if extra:
            lines.append(f"    {extra}")
        lines.append("  </joint>")

    # Moving joints first in model order, then the fixed ones: the file lists joints in the
    # model's order (trees are walked by parent/child links, whatever the order in the file).
    order = sorted(range(len(model.links)), key=lambda k: (model.node_joint[k] < 0, model.node_joint[k], k))
    for k in order:
        link = model.links[k]
        p = model.node_parent[k]
        if p < 0:
            if has_world:
                joint_xml("world_fixed", "fixed", "world", link.name, base)
            continue
        origin = D_inv[p] @ model.node_X[k] @ D[k]
        j = model.node_joint[k]
        parent_name = model.links[p].name
        if j >= 0:
            info = model.joints[j]
            S = model.node_screw[k]
            axis = S[:3] if info.type == "revolute" else S[3:]
            lim = info.limits
            extra = (
                f'<axis xyz="{_vec(axis)}"/>\n    <limit lower="{_f(lim.lower)}" upper="{_f(lim.upper)}" '
                f'effort="{_f(lim.effort or 0.0)}" velocity="{_f(lim.velocity or 0.0)}"/>'
            )
            joint_xml(info.name, info.type, parent_name, link.name, origin, extra)
        else:
            if link.via_joint < 0:
                jname = f"m{link.instance}_mount"
            else:  # a joint of the module that no chain in use crosses: drawn at zero
                jname = f"m{link.instance}_{asm.module(link.instance).joints[link.via_joint].name}"
            joint_xml(jname, "fixed", parent_name, link.name, origin)
    for e, ee in enumerate(model.end_effectors):
        k = int(model.ee_node[e])
        joint_xml(f"{ee}_fixed", "fixed", model.links[k].name, ee, D_inv[k] @ model.ee_X[e])
    for grip in model.grippers:  # the jaws: prismatic, the followers with <mimic> of the driven jaw
        g = grip.spec
        lead = grip.joint_name(g.jaws.index(g.driven))
        for i, jaw in enumerate(g.jaws):
            lim = jaw.limits
            extra = (
                f'<axis xyz="{_vec(np.asarray(jaw.axis, dtype=np.float64))}"/>\n'
                f'    <limit lower="{_f(lim.lower)}" '
                f'upper="{_f(lim.upper)}" effort="{_f(g.max_force)}" velocity="{_f(g.speed)}"/>'
            )
            if jaw.mimic is not None:
                extra += (
                    f"\n    <mimic joint={quoteattr(lead)} multiplier={quoteattr(_f(jaw.mimic.multiplier))} "
                    f"offset={quoteattr(_f(jaw.mimic.offset))}/>"
                )
            name = grip.joint_name(i)
            joint_xml(name, "prismatic", model.links[grip.node].name, name, D_inv[grip.node], extra)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_urdf(
    model: Model, path: str | Path, *, name: str = "modman", visuals: bool = True, meshes: bool = True
) -> Path:
    """Write the URDF to ``path``, with its mesh files, and return the path.

    Args:
        model: The model to export.
        path: The URDF file.
        name: Robot name.
        visuals: Write visual and collision geometry.
        meshes: Write the link meshes as binary STL into ``{stem}_meshes/`` next to the file and
            use them as visuals (see :func:`to_urdf`); False: cylinders and spheres, no files.

    Raises:
        ModmanError: A file cannot be written.
    """
    p = Path(path)
    mesh_dir = f"{p.stem}_meshes" if visuals and meshes else None
    check_name(name)  # before any mesh file is written
    return write_document(
        p,
        lambda: to_urdf(model, name=name, visuals=visuals, mesh_dir=mesh_dir),
        before=None if mesh_dir is None else lambda: write_link_meshes(model, p.parent / mesh_dir),
    )


def write_link_meshes(model: Model, directory: str | Path) -> list[Path]:
    """Write the mesh of every link element with geometry as ``{module}_{link}.stl``; returns the files."""
    from modman.meshes import link_mesh

    out = Path(directory)
    out.mkdir(exist_ok=True)
    asm = model.assembly
    written: dict[str, Path] = {}
    for link in model.links:
        spec = asm.module(link.instance)
        file = mesh_file_name(spec.id, spec.links[link.module_link])
        if file in written:
            continue
        mesh = link_mesh(spec, link.module_link)
        if mesh is not None:
            target = out / file
            data = mesh.export(file_type="stl")  # binary STL: bytes
            assert isinstance(data, bytes)
            target.write_bytes(data)
            written[file] = target
    return list(written.values())
