"""Simulation commands: mjcf, simulate, repeatability."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from modman.cli import _options as opt
from modman.cli._common import emit_json, get_model, parse_q, rich_console
from modman.errors import ConfigurationError, ModmanError


@click.command("mjcf")
@opt.codes_argument
@opt.path_option("-o", "--output", "output", required=True, help="MJCF file to write.")
@click.option("--name", default="modman", show_default=True, help="Model name.")
@click.option("--timestep", type=float, default=1e-3, show_default=True, help="Physics time step (s).")
@click.option("--no-visuals", is_flag=True, help="Leave out all geometry (meshes and capsules).")
@click.option("--no-meshes", is_flag=True, help="Leave out the visual meshes (the capsules are drawn).")
@opt.catalog_option
@opt.calibration_option
def mjcf_cmd(
    codes: str,
    output: str,
    name: str,
    timestep: float,
    no_visuals: bool,
    no_meshes: bool,
    catalog_path: str | None,
    calibration_path: str | None,
) -> None:
    """Export the model of CODES as a MuJoCo MJCF file (joint names as in `modman model`).

    Visuals are the viewer's meshes, inline in the file; collisions are capsules that collide
    with what you add to the world, not with each other.
    """
    from modman.export.mjcf import to_mjcf

    model = get_model(codes, catalog_path, calibration_path)
    text = to_mjcf(model, name=name, timestep=timestep, visuals=not no_visuals, meshes=not no_meshes)
    try:
        Path(output).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ModmanError(f"-o: cannot write {output!r}: {exc.strerror or exc}") from None
    click.echo(
        f"wrote {output}: {model.dof} joints, {len(model.links)} bodies, sites "
        f"{', '.join(model.end_effectors)}",
        err=True,
    )


def _sim_config(noise: float | None, rigid: bool) -> Any:
    from modman.sim.simulated import DEFAULT_ENCODER_NOISE, SimConfig

    if noise is not None and not (math.isfinite(noise) and noise >= 0):
        raise ConfigurationError(f"--noise must be a non-negative number of radians, got {noise!r}")
    return SimConfig(
        compliance=not rigid, encoder_noise=DEFAULT_ENCODER_NOISE if noise is None else float(noise)
    )


def _plot_and_emit(
    doc: dict[str, Any], plot_path: str | None, plot: Callable[[Any, str], object], as_json: bool
) -> bool:
    """Write the figure with ``plot(modman.sim.plots, path)`` and, with --json, print ``doc``.

    Returns:
        True when ``doc`` was printed (the command is done), False when the table is still to print.
    """
    if plot_path is not None:
        from modman.sim import plots  # matplotlib only when a figure is asked for

        plot(plots, plot_path)
        doc["plot"] = plot_path
    if as_json:
        emit_json(doc)
    return as_json


@click.command("simulate")
@opt.codes_argument
@opt.path_option(
    "--plan",
    "plan_path",
    help="Joint trajectory to follow: JSON {t, q[, qd, joints]} or .npz with t and q.",
)
@opt.path_option(
    "--scene", "scene_path", help="Obstacles (modman-scene/1) added to the MuJoCo world as static bodies."
)
@click.option("--from", "q_from", default=None, help="Start configuration (comma-separated; default zeros).")
@click.option("--to", "q_to", default=None, help="Plan a trapezoidal move from --from to this configuration.")
@click.option("--deg", is_flag=True, help="--from/--to revolute values are in degrees.")
@click.option(
    "--duration",
    type=float,
    default=None,
    help="Seconds to simulate (default: the trajectory plus 0.5 s, or 1 s holding).",
)
@opt.seed_option("Seed of the encoder noise.")
@click.option("--noise", type=float, default=None, help="Encoder noise standard deviation (rad).")
@click.option("--rigid", is_flag=True, help="Rigid transmissions (no compliance, no backlash).")
@opt.plot_option("Write a plot of positions, velocities, tracking error and PWM (PNG).")
@opt.catalog_option
@opt.calibration_option
@opt.json_option
def simulate_cmd(
    codes: str,
    plan_path: str | None,
    scene_path: str | None,
    q_from: str | None,
    q_to: str | None,
    deg: bool,
    duration: float | None,
    seed: int,
    noise: float | None,
    rigid: bool,
    plot_path: str | None,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """Simulate CODES under joint PID at 1 kHz in MuJoCo and report tracking error, torque, saturation.

    The robot starts at rest at --from (zeros by default) and follows --plan, or a trapezoidal move
    --to a configuration, or holds its start pose.
    """
    import numpy as np

    from modman.control import JointController
    from modman.kinematics import forward_kinematics
    from modman.planning.trapezoid import plan_joint_move
    from modman.sim.plan_file import load_plan
    from modman.sim.runner import run
    from modman.sim.simulated import SimulatedHardware

    model = get_model(codes, catalog_path, calibration_path)
    if plan_path is not None and q_to is not None:
        raise ConfigurationError("give --plan or --to, not both")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ConfigurationError(f"--duration must be a positive number of seconds, got {duration!r}")
    start = model.zero() if q_from is None else parse_q(q_from, model, deg=deg, option="--from")
    trajectory: Any = None
    if plan_path is not None:
        trajectory = load_plan(plan_path, model)
        if q_from is None:
            start = np.asarray(trajectory.q[0], dtype=np.float64)
    elif q_to is not None:
        trajectory = plan_joint_move(start, parse_q(q_to, model, deg=deg, option="--to"), model=model)
    if duration is None and trajectory is None:
        duration = 1.0
    from modman.sim.scene import scene_editor  # issue 14: --scene

    editor = scene_editor(scene_path)
    config = _sim_config(noise, rigid)
    if editor is not None:  # the obstacles are bodies the robot's geoms touch
        config = dataclasses.replace(config, contacts=True)
    hw = SimulatedHardware(model, config=config, q0=start, seed=seed, edit_spec=editor)
    log = run(hw, JointController.for_model(model), trajectory, duration=duration)
    summary = log.summary()
    assert log.q is not None and log.tau is not None
    from modman.control import ActuatorModel

    act = ActuatorModel.for_model(model)
    p = forward_kinematics(model, log.q)[:, :, :3, 3]
    p_ref = forward_kinematics(model, log.q_ref)[:, :, :3, 3]
    tcp_err = np.linalg.norm(p - p_ref, axis=-1) * 1e3  # (T, n_ee) mm
    doc: dict[str, Any] = {
        "codes": model.codes,
        "dof": model.dof,
        "duration_s": log.duration,
        "trajectory_s": None if trajectory is None else float(trajectory.duration),
        "seed": seed,
        "compliance": not rigid,
        "real_time_factor": log.real_time_factor,
        "joints": [
            {
                "name": s.name,
                "max_error_rad": s.max_error,
                "rms_error_rad": s.rms_error,
                "final_error_rad": s.final_error,
                "max_torque_nm": s.max_torque,
                "rated_torque_nm": float(act.rated_torque[k]),
                "peak_torque_nm": float(act.peak_torque[k]),
                "saturation_s": s.saturation_time,
            }
            for k, s in enumerate(summary)
        ],
        "end_effectors": [
            {"name": ee, "max_error_mm": float(tcp_err[:, e].max()), "final_error_mm": float(tcp_err[-1, e])}
            for e, ee in enumerate(model.end_effectors)
        ],
    }
    title = f"{model.codes}: simulated under PID at 1 kHz"
    if _plot_and_emit(doc, plot_path, lambda plots, path: plots.plot_run(log, path, title=title), as_json):
        return
    from rich.table import Table

    console = rich_console()
    console.print(
        f"[bold]{model.codes}[/]: {log.duration:.3f} s simulated at 1 kHz "
        f"({log.real_time_factor:.1f}x real time), {'rigid' if rigid else 'compliant'} transmissions"
    )
    table = Table()
    for col in (
        "joint",
        "max err (mrad)",
        "rms err (mrad)",
        "final err (mrad)",
        "max |tau| (Nm)",
        "rated / peak (Nm)",
        "saturated (s)",
    ):
        table.add_column(col, justify="left" if col == "joint" else "right")
    for row in doc["joints"]:
        table.add_row(
            row["name"],
            f"{1e3 * row['max_error_rad']:.3f}",
            f"{1e3 * row['rms_error_rad']:.3f}",
            f"{1e3 * row['final_error_rad']:.4f}",
            f"{row['max_torque_nm']:.2f}",
            f"{row['rated_torque_nm']:.1f} / {row['peak_torque_nm']:.1f}",
            f"{row['saturation_s']:.3f}",
        )
    console.print(table)
    for ee in doc["end_effectors"]:
        console.print(
            f"{ee['name']}: tool position error max {ee['max_error_mm']:.3f} mm, "
            f"final {ee['final_error_mm']:.4f} mm"
        )
    if plot_path is not None:
        console.print(f"wrote {plot_path}")


@click.command("repeatability")
@click.argument("codes", metavar="[CODES]", required=False, default=None)
@click.option("--trials", type=int, default=20, show_default=True, help="Number of trials.")
@opt.seed_option("Seed of the encoder noise.")
@click.option(
    "--dwell",
    type=float,
    default=1.0,
    show_default=True,
    help="Seconds at the second posture before the gauge is read.",
)
@click.option("--rigid", is_flag=True, help="Rigid transmissions (no compliance, no backlash).")
@opt.plot_option("Write a plot of the readings beside the paper's (PNG).")
@opt.catalog_option
@opt.json_option
def repeatability_cmd(
    codes: str | None,
    trials: int,
    seed: int,
    dwell: float,
    rigid: bool,
    plot_path: str | None,
    catalog_path: str | None,
    as_json: bool,
) -> None:
    """The paper's repeatability test (Table 3) in the simulator, with ISO 9283 RP.

    CODES defaults to the left 6-DOF arm 00010-21214-00212-22114-00512-23212-00101. The arm moves
    between two postures with the trapezoidal planner under PID; a dial gauge at the second
    posture reads the tool's displacement along its approach direction in every trial.
    """
    from modman.sim.repeatability import (
        LEFT_ARM,
        PAPER_MAX_DIFF_MM,
        PAPER_STD_MM,
        UR5_REPEATABILITY_MM,
        run_repeatability,
    )

    model = get_model(codes or LEFT_ARM, catalog_path)
    result = run_repeatability(
        model.assembly.codes(),
        trials=trials,
        seed=seed,
        dwell=dwell,
        config=_sim_config(None, rigid),
        catalog=model.assembly.catalog,
    )
    s, p = result.stats, result.paper
    doc: dict[str, Any] = {
        "codes": result.codes,
        "seed": seed,
        "trials": [{"trial": k + 1, "displacement_mm": float(x)} for k, x in enumerate(result.readings_mm)],
        "postures": {"a": result.q_a.tolist(), "b": result.q_b.tolist()},
        "gauge": {
            "point_m": list(result.gauge.point),
            "axis": list(result.gauge.axis),
            "preload_mm": result.gauge.preload_mm,
            "resolution_mm": result.gauge.resolution_mm,
        },
        "dwell_s": dwell,
        "simulated": _stats_doc(s),
        "paper_table3": {
            **_stats_doc(p),
            "stated_std_mm": PAPER_STD_MM,
            "stated_max_diff_mm": PAPER_MAX_DIFF_MM,
        },
        "ur5_repeatability_mm": UR5_REPEATABILITY_MM,
        "sim_time_s": result.sim_time,
        "wall_time_s": result.wall_time,
    }
    if _plot_and_emit(doc, plot_path, lambda plots, path: plots.plot_repeatability(result, path), as_json):
        return
    from rich.table import Table

    console = rich_console()
    console.print(
        f"[bold]{result.codes}[/]: {len(result.readings_mm)} trials A -> B -> A, gauge read {dwell:g} s "
        f"after each arrival at B (seed {seed}, {result.sim_time:.0f} s simulated in "
        f"{result.wall_time:.0f} s)"
    )
    half = (len(result.readings_mm) + 1) // 2
    trials_table = Table(title="Displacements (mm), like Table 3")
    for col in ("trial", "mm", "trial ", "mm "):
        trials_table.add_column(col, justify="right")
    for k in range(half):
        right = k + half
        trials_table.add_row(
            str(k + 1),
            f"{result.readings_mm[k]:.3f}",
            str(right + 1) if right < len(result.readings_mm) else "",
            f"{result.readings_mm[right]:.3f}" if right < len(result.readings_mm) else "",
        )
    console.print(trials_table)
    cmp = Table(title="Repeatability (mm)")
    for col in ("", "std", "max diff", "RP (ISO 9283)"):
        cmp.add_column(col, justify="left" if not col else "right")
    cmp.add_row("simulated", f"{s.std:.4f}", f"{s.max_diff:.3f}", f"{s.rp:.4f}")
    cmp.add_row(
        "paper, Table 3", f"{PAPER_STD_MM:.4f}", f"{PAPER_MAX_DIFF_MM:.3f}", f"{p.rp:.4f} (from its readings)"
    )
    cmp.add_row("UR5 datasheet", "", "", f"+-{UR5_REPEATABILITY_MM:.1f}")
    console.print(cmp)
    if plot_path is not None:
        console.print(f"wrote {plot_path}")


def _stats_doc(s: Any) -> dict[str, float]:
    return {
        "mean_mm": s.mean,
        "std_mm": s.std,
        "std_sample_mm": s.std_sample,
        "max_diff_mm": s.max_diff,
        "l_mean_mm": s.l_mean,
        "s_l_mm": s.s_l,
        "rp_mm": s.rp,
    }
