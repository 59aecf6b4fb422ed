"""``modman loads``: can an assembly hold its poses and payload? Where does it fail?

Static joint torques (:func:`modman.statics.gravity_torques`) against the rated (continuous) and
peak torques of Table 2, and connector loads against the paper's FEM-validated 1000 N / 160 Nm,
over given configurations or a seeded uniform sample of the joint ranges (self-colliding samples
left out unless ``--include-colliding``). Verdicts per joint: ``ok`` (within rated torque in every
pose), ``peak only`` (above rated somewhere, within peak: it can hold that pose only briefly),
``fails`` (above peak somewhere). The command exits 0 whatever the verdict; ``--json`` carries a
``holds`` flag.
"""

from __future__ import annotations

import math
from typing import Any

import click
import numpy as np

from modman.cli._common import (
    catalog_option,
    codes_argument,
    emit_json,
    get_model,
    json_option,
    load_q_batch,
    parse_q,
    rich_console,
    seed_option,
)
from modman.errors import ConfigurationError

__all__ = ["loads_cmd"]


def _fmt_q(q: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in q) + "]"


@click.command("loads")
@codes_argument
@click.option(
    "--payload", type=float, default=0.0, show_default=True, help="Payload at every end effector (kg)."
)
@click.option("--q", "q_text", default=None, metavar="Q", help="One configuration, comma separated.")
@click.option("--q-file", default=None, type=click.Path(dir_okay=False), help="Configurations: .npy (B, n).")
@click.option("--deg", is_flag=True, help="Revolute values of --q / --q-file in degrees.")
@click.option("--samples", type=int, default=2000, show_default=True, help="Workspace sample size.")
@seed_option("Seed of the workspace sample.")
@click.option(
    "--include-colliding", is_flag=True, help="Keep self-colliding samples in the workspace sample."
)
@catalog_option
@json_option
def loads_cmd(
    codes: str,
    payload: float,
    q_text: str | None,
    q_file: str | None,
    deg: bool,
    samples: int,
    seed: int,
    include_colliding: bool,
    catalog_path: str | None,
    as_json: bool,
) -> None:
    """Static joint torques and connector loads of CODES holding --payload, against the ratings.

    Over --q, --q-file, or a uniform sample of the joint ranges (--samples, --seed).
    """
    from modman.statics import (
        CONNECTOR_BENDING_NM,
        CONNECTOR_TENSILE_N,
        CONNECTOR_TORSION_NM,
        check_loads,
    )

    model = get_model(codes, catalog_path)
    if not (math.isfinite(payload) and payload >= 0):
        raise ConfigurationError(f"--payload must be a non-negative mass in kg, got {payload!r}")
    if q_text is not None and q_file is not None:
        raise ConfigurationError("give either --q or --q-file, not both")
    dropped = 0
    if q_text is not None:
        q = parse_q(q_text, model, deg=deg)[None]
        source = "given configuration"
    elif q_file is not None:
        q = load_q_batch(q_file, model, deg=deg)
        if len(q) == 0:
            raise ConfigurationError(f"--q-file: {q_file!r} holds no configurations")
        source = f"{len(q)} configurations from {q_file}"
    else:
        if samples < 1:
            raise ConfigurationError(f"--samples must be at least 1, got {samples}")
        q = np.random.default_rng(seed).uniform(model.lower, model.upper, (samples, model.dof))
        if not include_colliding:
            from modman.planning.collision import collision_model

            free = ~collision_model(model).in_collision(q)
            dropped = int((~free).sum())
            q = q[free]
            if len(q) == 0:
                raise ConfigurationError("every sampled configuration collides: try --include-colliding")
        source = f"workspace sample of {len(q)} configurations (seed {seed}" + (
            f", {dropped} self-colliding left out)" if dropped else ")"
        )
    check = check_loads(model, q, payload_kg=payload)
    ratio = check.torque_ratio
    rows: list[dict[str, Any]] = []
    for j, name in enumerate(model.joint_names):
        tau = np.abs(check.tau[:, j])
        worst = int(np.argmax(tau))
        rated, peak = float(check.rated_torque[j]), float(check.peak_torque[j])
        verdict = "ok" if tau[worst] <= rated else ("peak only" if tau[worst] <= peak else "fails")
        rows.append(
            {
                "joint": name,
                "max_torque": float(tau[worst]),
                "rated_torque": rated if math.isfinite(rated) else None,
                "peak_torque": peak if math.isfinite(peak) else None,
                "max_ratio_rated": float(ratio[worst, j]) if math.isfinite(rated) else None,
                "within_rated_fraction": float(np.mean(tau <= rated)),
                "verdict": verdict,
                "worst_q": q[worst].tolist(),
            }
        )
    loads = check.loads
    conn_ratios = check.connector_ratios()
    fos = check.connector_safety_factor()
    connectors: list[dict[str, Any]] = []
    for c, (parent, child) in enumerate(loads.connections):
        worst = int(np.argmin(fos[:, c]))
        connectors.append(
            {
                "parent": parent,
                "child": child,
                "modules": f"{model.assembly.module(parent).id}->{model.assembly.module(child).id}",
                "max_force_n": float(loads.force_magnitude[:, c].max()),
                "max_tension_n": float(loads.tension[:, c].max()),
                "max_bending_nm": float(loads.bending[:, c].max()),
                "max_torsion_nm": float(loads.torsion[:, c].max()),
                "max_ratio": float(max(conn_ratios[k][:, c].max() for k in conn_ratios)),
                "min_safety_factor": float(fos[worst, c]),
                "within_validated": bool(all(conn_ratios[k][:, c].max() <= 1.0 for k in conn_ratios)),
                "worst_q": q[worst].tolist(),
            }
        )
    holds = bool(np.all(check.within_rated) and np.all(check.connectors_within))
    holds_peak = bool(np.all(check.within_peak) and np.all(check.connectors_within))
    doc = {
        "codes": model.codes,
        "payload_kg": payload,
        "source": source,
        "configurations": len(q),
        "holds": holds,
        "holds_at_peak": holds_peak,
        "within_rated_fraction": float(np.mean(check.within_rated)),
        "within_peak_fraction": float(np.mean(check.within_peak)),
        "joints": rows,
        "connectors": connectors,
        "connector_ratings": {
            "tensile_n": CONNECTOR_TENSILE_N,
            "bending_nm": CONNECTOR_BENDING_NM,
            "torsion_nm": CONNECTOR_TORSION_NM,
        },
    }
    if as_json:
        emit_json(doc)
        return
    _print(doc)


def _print(doc: dict[str, Any]) -> None:
    from rich.table import Table

    console = rich_console()
    console.print(f"[bold]{doc['codes']}[/] holding {doc['payload_kg']:g} kg, {doc['source']}")
    joints = Table(title="Static joint torques (Nm) against Table 2")
    for col in ("joint", "max |tau|", "rated", "peak", "max / rated", "poses within rated", "verdict"):
        joints.add_column(col, justify="left" if col in ("joint", "verdict") else "right")
    colour = {"ok": "green", "peak only": "yellow", "fails": "red"}
    for r in doc["joints"]:
        joints.add_row(
            r["joint"],
            f"{r['max_torque']:.1f}",
            "-" if r["rated_torque"] is None else f"{r['rated_torque']:.1f}",
            "-" if r["peak_torque"] is None else f"{r['peak_torque']:.1f}",
            "-" if r["max_ratio_rated"] is None else f"{r['max_ratio_rated']:.2f}",
            f"{100 * r['within_rated_fraction']:.1f} %",
            f"[{colour[r['verdict']]}]{r['verdict']}[/]",
        )
    console.print(joints)
    conns = Table(title="Connector loads against the FEM-validated 1000 N / 160 Nm")
    for col in ("connection", "modules", "force (N)", "bending (Nm)", "torsion (Nm)", "max ratio", "min FoS"):
        conns.add_column(col, justify="left" if col in ("connection", "modules") else "right")
    for c in doc["connectors"]:
        conns.add_row(
            f"{c['parent']} -> {c['child']}",
            c["modules"],
            f"{c['max_force_n']:.1f}",
            f"{c['max_bending_nm']:.1f}",
            f"{c['max_torsion_nm']:.1f}",
            f"{c['max_ratio']:.2f}",
            f"{c['min_safety_factor']:.1f}",
        )
    console.print(conns)
    if doc["holds"]:
        console.print(
            "[green]holds[/]: every pose within the rated torques and the validated connector loads"
        )
        return
    for r in doc["joints"]:
        if r["verdict"] != "ok":
            what = (
                "beyond its peak torque" if r["verdict"] == "fails" else "above its rated (continuous) torque"
            )
            console.print(
                f"[{colour[r['verdict']]}]{r['joint']}[/]: {r['max_torque']:.1f} Nm {what} at q = "
                f"{_fmt_q(np.array(r['worst_q']))}; within rated in {100 * r['within_rated_fraction']:.1f} % "
                "of the poses"
            )
    for c in doc["connectors"]:
        if c["max_ratio"] > 1.0:
            console.print(
                f"[red]connection {c['parent']} -> {c['child']}[/] ({c['modules']}): "
                f"{c['max_ratio']:.2f} x the validated load at q = {_fmt_q(np.array(c['worst_q']))}"
            )
    verdict = "holds at peak torque only (not continuously)" if doc["holds_at_peak"] else "cannot hold"
    console.print(
        f"[bold]{verdict}[/]: within rated torques in {100 * doc['within_rated_fraction']:.1f} % of the poses"
    )
