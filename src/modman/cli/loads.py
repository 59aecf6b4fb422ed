"""``modman loads``: can an assembly hold its poses and payload? Where does it fail?

Static joint torques (:func:`modman.statics.gravity_torques`) against the rated (continuous) and
peak torques of Table 2, and connector loads against the paper's FEM-validated 1000 N / 160 Nm,
over given configurations or a seeded uniform sample of the joint ranges (self-colliding samples
left out unless ``--include-colliding``). Verdicts per joint: ``ok`` (within rated torque in every
pose), ``peak only`` (above rated somewhere, within peak: it can hold that pose only briefly),
``fails`` (above peak somewhere); the rules are :mod:`modman.statics.report`'s. The command exits
0 whatever the verdict; ``--json`` carries a ``holds`` flag.
"""

from __future__ import annotations

from typing import Any

import click
import numpy as np

from modman.cli._common import emit_json, get_model, load_q_batch, parse_q, rich_console
from modman.cli._options import (
    calibration_option,
    catalog_option,
    codes_argument,
    json_option,
    path_option,
    seed_option,
)
from modman.errors import ConfigurationError
from modman.validate import number

__all__ = ["loads_cmd"]


def _fmt_q(q: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in q) + "]"


@click.command("loads")
@codes_argument
@click.option(
    "--payload", type=float, default=0.0, show_default=True, help="Payload at every end effector (kg)."
)
@click.option("--q", "q_text", default=None, metavar="Q", help="One configuration, comma separated.")
@path_option("--q-file", help="Configurations: .npy (B, n).")
@click.option("--deg", is_flag=True, help="Revolute values of --q / --q-file in degrees.")
@click.option("--samples", type=int, default=2000, show_default=True, help="Workspace sample size.")
@seed_option("Seed of the workspace sample.")
@click.option(
    "--include-colliding", is_flag=True, help="Keep self-colliding samples in the workspace sample."
)
@catalog_option
@calibration_option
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
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """Static joint torques and connector loads of CODES holding --payload, against the ratings.

    Over --q, --q-file, or a uniform sample of the joint ranges (--samples, --seed).
    """
    from modman.statics import MAX_PAYLOAD_KG, check_loads
    from modman.statics.report import load_report

    model = get_model(codes, catalog_path, calibration_path)
    number(payload, "--payload", low=0.0, high=MAX_PAYLOAD_KG)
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
    report = load_report(model, q, check_loads(model, q, payload_kg=payload)).to_dict()
    doc = {"codes": report.pop("codes"), "payload_kg": payload, "source": source, **report}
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
