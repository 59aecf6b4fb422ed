"""Core commands: catalog, model, fk, jacobian, urdf, codes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from modman.cli._common import (
    ASSEMBLY_SUFFIXES,
    emit_json,
    get_assembly,
    get_catalog,
    get_model,
    load_q_batch,
    matrix,
    parse_q,
    rich_console,
    save_npy,
)
from modman.cli._options import (
    calibration_option,
    catalog_option,
    choice_option,
    codes_argument,
    json_option,
    path_option,
)
from modman.errors import ConfigurationError, ModmanError
from modman.model import Model


def _fmt(x: float | None, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _limits_doc(model: Model) -> list[dict[str, Any]]:
    return [
        {
            "name": j.name,
            "type": j.type,
            "lower": j.limits.lower,
            "upper": j.limits.upper,
            "velocity": j.limits.velocity,
            "effort": j.limits.effort,
            "instance": j.instance,
            "module_joint": model.assembly.module(j.instance).joints[j.module_joint].name,
            "sign": j.sign,
        }
        for j in model.joints
    ]


def model_document(model: Model) -> dict[str, Any]:
    """The JSON description of a model (``modman model --json``)."""
    asm = model.assembly
    instances = []
    for i, inst in enumerate(asm.instances):
        spec = asm.module(i)
        instances.append(
            {
                "index": i,
                "module": spec.id,
                "name": spec.name,
                "kind": spec.kind,
                "parent": inst.parent,
                "parent_port": inst.parent_port,
                "port": inst.port,
                "offset_deg": 0 if inst.parent is None else (inst.offset - 1) * 90,
                "branches": list(model.branches[i]),
            }
        )
    return {
        "codes": model.codes,
        "dof": model.dof,
        "joints": list(model.joint_names),
        "joint_info": _limits_doc(model),
        "end_effectors": list(model.end_effectors),
        "links": [link.name for link in model.links],
        "instances": instances,
    }


@click.command("catalog")
@catalog_option
@json_option
def catalog_cmd(catalog_path: str | None, as_json: bool) -> None:
    """List the modules of the catalog: ID, name, kind, ports, DOF, mass."""
    catalog = get_catalog(catalog_path)
    rows: list[dict[str, Any]] = [
        {
            "id": spec.id,
            "name": spec.name,
            "kind": spec.kind,
            "ports": len(spec.ports),
            "dof": spec.dof,
            "mass": spec.mass,
            "branches": len(spec.branches),
        }
        for spec in catalog.values()
    ]
    if as_json:
        emit_json({"catalog": catalog.source, "modules": rows})
        return
    from rich.table import Table

    table = Table(title=f"Catalog {catalog.source}: {len(rows)} modules")
    for col in ("ID", "name", "kind", "ports", "DOF", "mass (kg)", "branches"):
        table.add_column(col, justify="right" if col in ("ports", "DOF", "mass (kg)", "branches") else "left")
    for r in rows:
        table.add_row(
            r["id"],
            r["name"],
            r["kind"],
            str(r["ports"]),
            str(r["dof"]),
            _fmt(r["mass"], 2),
            str(r["branches"]),
        )
    rich_console().print(table)


def print_model(model: Model, console: Any | None = None) -> None:
    """Human-readable tables of a model's instances, joints and end effectors."""
    from rich.table import Table

    console = console or rich_console()
    doc = model_document(model)
    console.print(
        f"[bold]{model.codes}[/]: {model.dof} DOF, {len(model.links)} link elements, "
        f"end effectors {', '.join(model.end_effectors)}"
    )
    inst = Table(title="Module instances")
    for col in ("#", "module", "kind", "parent:port", "own port", "offset", "branches"):
        inst.add_column(col)
    for r in doc["instances"]:
        parent = "-" if r["parent"] is None else f"{r['parent']}:{r['parent_port']}"
        inst.add_row(
            str(r["index"]),
            f"{r['module']} {r['name']}",
            r["kind"],
            parent,
            "-" if r["port"] is None else str(r["port"]),
            f"{r['offset_deg']} deg",
            ",".join(map(str, r["branches"])),
        )
    console.print(inst)
    joints = Table(title="Joints (model order)")
    for col in ("#", "name", "type", "lower", "upper", "velocity", "effort", "mount"):
        joints.add_column(col)
    for k, j in enumerate(doc["joint_info"]):
        joints.add_row(
            str(k),
            j["name"],
            j["type"],
            _fmt(j["lower"]),
            _fmt(j["upper"]),
            _fmt(j["velocity"], 3),
            _fmt(j["effort"], 1),
            "reversed" if j["sign"] < 0 else "forward",
        )
    console.print(joints)


@click.command("model")
@codes_argument
@catalog_option
@calibration_option
@json_option
def model_cmd(codes: str, catalog_path: str | None, calibration_path: str | None, as_json: bool) -> None:
    """Build the kinematic model of CODES and show its instances, branches, joints and end effectors."""
    model = get_model(codes, catalog_path, calibration_path)
    if as_json:
        emit_json(model_document(model))
    else:
        print_model(model)


def _q_inputs(model: Model, q_text: str | None, q_file: str | None, out: str | None, deg: bool) -> np.ndarray:
    if q_text is not None and q_file is not None:
        raise ConfigurationError("give either --q or --q-file, not both")
    if q_file is not None:
        if out is None:
            raise ConfigurationError("--q-file needs --out FILE.npy for the results")
        return load_q_batch(q_file, model, deg=deg)
    if out is not None:
        raise ConfigurationError("--out is for batches: use it with --q-file")
    if q_text is None:
        if model.dof == 0:
            return np.zeros(0)
        raise ConfigurationError(f"give --q with {model.dof} comma-separated joint values, or --q-file Q.npy")
    return parse_q(q_text, model, deg=deg)


_q_options = [
    click.option(
        "--q",
        "q_text",
        metavar="Q",
        default=None,
        help="Joint values, comma separated, one per joint (radians / metres); --q=-0.5,0.2 works.",
    ),
    click.option("--deg", is_flag=True, help="Revolute joint values in degrees."),
    path_option("--q-file", help="Batch of joint values: .npy of shape (B, n)."),
    path_option("--out", help="Output .npy for --q-file."),
]


def q_options(f: Any) -> Any:
    """Attach --q, --deg, --q-file and --out."""
    for option in reversed(_q_options):
        f = option(f)
    return f


def _pose_row(T: np.ndarray) -> tuple[str, str, str]:
    from modman import so3

    xyz = ", ".join(f"{v:+.6f}" for v in T[:3, 3])
    rpy = ", ".join(f"{np.rad2deg(v):+.3f}" for v in so3.to_rpy(T[:3, :3]))
    quat = ", ".join(f"{v:+.6f}" for v in so3.to_quaternion(T[:3, :3]))
    return xyz, rpy, quat


def print_poses(
    model: Model, T: np.ndarray, console: Any | None = None, title: str = "End-effector poses"
) -> None:
    """A table of end-effector poses ``T (n_ee, 4, 4)``."""
    from rich.table import Table

    table = Table(title=title)
    for col in ("end effector", "position x, y, z (m)", "roll, pitch, yaw (deg)", "quaternion w, x, y, z"):
        table.add_column(col)
    for e, name in enumerate(model.end_effectors):
        table.add_row(name, *_pose_row(T[e]))
    (console or rich_console()).print(table)


@click.command("fk")
@codes_argument
@q_options
@catalog_option
@calibration_option
@json_option
def fk_cmd(
    codes: str,
    q_text: str | None,
    deg: bool,
    q_file: str | None,
    out: str | None,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """Forward kinematics of CODES: end-effector poses in the base frame.

    Single configuration with --q; a batch with --q-file Q.npy (shape (B, n)) --out T.npy
    (shape (B, n_ee, 4, 4)).
    """
    from modman.kinematics import forward_kinematics

    model = get_model(codes, catalog_path, calibration_path)
    q = _q_inputs(model, q_text, q_file, out, deg)
    if q_file is not None:
        assert out is not None
        T = forward_kinematics(model, q)
        save_npy(out, T)
        if as_json:
            emit_json(
                {
                    "dof": model.dof,
                    "joints": list(model.joint_names),
                    "count": len(q),
                    "out": out,
                    "shape": list(T.shape),
                }
            )
        return
    T = forward_kinematics(model, q, backend="numpy")  # one configuration: skip importing numba
    if as_json:
        _emit_per_end_effector(model, q, "T", T)
        return
    console = rich_console()
    console.print(f"{model.codes}: q = [{', '.join(f'{v:.6g}' for v in q)}]")
    print_poses(model, T, console)
    for e, name in enumerate(model.end_effectors):
        console.print(f"T_base_{name} =")
        console.print(np.array2string(T[e], precision=6, suppress_small=True, floatmode="fixed"))


def _emit_per_end_effector(
    model: Model, q: NDArray[np.float64], key: str, mats: NDArray[Any], **head: Any
) -> None:
    """The JSON of one configuration: ``head``, the joints, ``q`` and one matrix per end effector."""
    emit_json(
        {
            **head,
            "dof": model.dof,
            "joints": list(model.joint_names),
            "q": q.tolist(),
            "end_effectors": [{"name": n, key: matrix(mats[e])} for e, n in enumerate(model.end_effectors)],
        }
    )


@click.command("jacobian")
@codes_argument
@q_options
@choice_option(
    "--frame",
    choices=("space", "body"),
    default="space",
    help="space: world frame (Modern Robotics J_s); body: end-effector frame (J_b).",
)
@catalog_option
@calibration_option
@json_option
def jacobian_cmd(
    codes: str,
    q_text: str | None,
    deg: bool,
    q_file: str | None,
    out: str | None,
    frame: str,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """Jacobians of CODES (6 x n per end effector, rows angular then linear).

    Single configuration with --q; a batch with --q-file Q.npy --out J.npy (shape (B, n_ee, 6, n)).
    """
    from modman.kinematics import fk_and_jacobian

    model = get_model(codes, catalog_path, calibration_path)
    q = _q_inputs(model, q_text, q_file, out, deg)
    if q_file is not None:
        assert out is not None
        _, J = fk_and_jacobian(model, q, frame=frame)  # type: ignore[arg-type]
        save_npy(out, J)
        if as_json:
            emit_json({"frame": frame, "count": len(q), "out": out, "shape": list(J.shape)})
        return
    _, J = fk_and_jacobian(model, q, frame=frame, backend="numpy")  # type: ignore[arg-type]
    if as_json:
        _emit_per_end_effector(model, q, "J", J, frame=frame)
        return
    console = rich_console()
    for e, name in enumerate(model.end_effectors):
        console.print(
            f"J_{frame} of {name} (rows wx wy wz vx vy vz; columns {', '.join(model.joint_names)}):"
        )
        console.print(
            np.array2string(J[e], precision=5, suppress_small=True, floatmode="fixed", max_line_width=160)
        )


@click.command("urdf")
@codes_argument
@path_option("-o", "--output", "output", required=True, help="URDF file to write.")
@click.option("--name", default="modman", show_default=True, help="Robot name.")
@click.option("--no-visuals", is_flag=True, help="Leave out the visual and collision geometry.")
@click.option(
    "--no-meshes",
    is_flag=True,
    help="Visuals as the catalog cylinders and spheres, in the one file (no mesh files).",
)
@catalog_option
@calibration_option
def urdf_cmd(
    codes: str,
    output: str,
    name: str,
    no_visuals: bool,
    no_meshes: bool,
    catalog_path: str | None,
    calibration_path: str | None = None,
) -> None:
    """Export the model of CODES as URDF (joint names and order as in `modman model`).

    Visuals are the viewer's meshes, written as STL files into OUTPUT's directory (robot.urdf:
    robot_meshes/, referenced by relative paths); collisions are capsules (a cylinder and two end
    spheres per catalog cylinder).
    """
    from modman.export.urdf import write_urdf

    model = get_model(codes, catalog_path, calibration_path)
    path = write_urdf(model, output, name=name, visuals=not no_visuals, meshes=not no_meshes)
    meshes = path.parent / f"{path.stem}_meshes"
    extra = (
        f" and {sum(1 for _ in meshes.glob('*.stl'))} meshes in {meshes}/"
        if not (no_visuals or no_meshes)
        else ""
    )
    click.echo(
        f"wrote {output}{extra}: {model.dof} joints, {len(model.links)} links, end effectors "
        f"{', '.join(model.end_effectors)}",
        err=True,
    )


@click.command("codes")
@codes_argument
@click.option(
    "--canonical", is_flag=True, help="Reorder chains canonically (depth first, child ports ascending)."
)
@path_option("--to-file", help="Write the assembly file (.json or .yaml) instead of printing codes.")
@catalog_option
@json_option
def codes_cmd(
    codes: str, canonical: bool, to_file: str | None, catalog_path: str | None, as_json: bool
) -> None:
    """Print the connection codes of CODES (codes or an assembly file), or write an assembly file."""
    asm = get_assembly(codes, catalog_path)
    if canonical:
        asm = asm.canonical()
    if to_file is not None and Path(to_file).suffix.lower() not in ASSEMBLY_SUFFIXES:
        raise ConfigurationError(
            f"--to-file: {to_file!r} must end in {', '.join(ASSEMBLY_SUFFIXES)} (the assembly file formats)"
        )
    if to_file is not None:
        data = asm.to_data()
        try:
            if to_file.lower().endswith(".json"):
                Path(to_file).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
            else:
                import yaml

                Path(to_file).write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        except OSError as exc:
            raise ModmanError(f"--to-file: cannot write {to_file!r}: {exc.strerror or exc}") from None
    if as_json:
        emit_json(
            {
                "codes": asm.codes(),
                "chains": [str(c) for c in asm.codes().split(";")],
                "instances": len(asm.instances),
            }
        )
    elif to_file is None:
        click.echo(asm.codes())
