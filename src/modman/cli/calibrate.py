"""``modman calibrate``: identify the assembled robot's geometry, or propose poses to measure."""

from __future__ import annotations

from typing import Any

import click

from modman.cli._common import emit_json, get_model, rich_console
from modman.cli._options import (
    catalog_option,
    codes_argument,
    int_option,
    json_option,
    number_option,
    path_option,
    plot_option,
    seed_option,
)


def _mm(x: float) -> str:
    return f"{x:.4f}"


def _print_run(run: Any, out: str) -> None:
    from rich.table import Table

    doc = run.document()
    console = rich_console()
    table = Table(title=f"calibration of {doc['codes']}")
    for col in (
        "measurements",
        "count",
        "RMS before (mm)",
        "max before (mm)",
        "RMS after (mm)",
        "max after (mm)",
    ):
        table.add_column(col, justify="right" if col != "measurements" else "left")
    for name, key in (("training", "train"), ("held out", "holdout")):
        d = doc[key]
        if d is None:
            continue
        b, a = d["before"], d["after"]
        table.add_row(
            name, str(a["count"]), _mm(b["rms_mm"]), _mm(b["max_mm"]), _mm(a["rms_mm"]), _mm(a["max_mm"])
        )
    console.print(table)
    console.print(
        f"identified {doc['identified']} parameters, fixed {len(doc['fixed'])} as unidentifiable; "
        f"condition number {doc['condition']:.3g}"
    )
    if doc["outlier_lines"]:
        console.print(f"outliers dropped (lines): {', '.join(map(str, doc['outlier_lines']))}")
    par = Table(title="parameters (local frame corrections; rx..rz in mrad, tx..tz in mm)")
    for col in ("parameter", "value", "std"):
        par.add_column(col, justify="left" if col == "parameter" else "right")
    for name, v in doc["parameters"].items():
        par.add_row(name, f"{v['value'] * 1e3:.4f}", f"{v['std'] * 1e3:.4f}")
    console.print(par)
    console.print(f"wrote {out}")


def _plot(run: Any, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from modman.calibration.identify import errors_of

    r = run.result
    sets = [("training", run.train)] + ([("held out", run.holdout)] if run.holdout is not None else [])
    fig, axes = plt.subplots(1, len(sets), figsize=(6 * len(sets), 4), squeeze=False)
    for ax, (name, m) in zip(axes[0], sets, strict=True):
        before = errors_of(r.before, m)[0] * 1e3
        after = errors_of(r.model, m)[0] * 1e3
        bins = np.logspace(
            np.log10(max(min(after.min(), before.min()), 1e-5)), np.log10(before.max() * 1.1), 40
        )
        ax.hist(before, bins=bins, alpha=0.6, label=f"before (RMS {np.sqrt(np.mean(before**2)):.3f} mm)")
        ax.hist(after, bins=bins, alpha=0.6, label=f"after (RMS {np.sqrt(np.mean(after**2)):.4f} mm)")
        ax.set_xscale("log")
        ax.set_xlabel("position error (mm)")
        ax.set_ylabel("measurements")
        ax.set_title(f"{name}: {len(m)} measurements")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


@click.command("calibrate")
@codes_argument
@path_option(
    "--measurements",
    "measurements_path",
    help="Measurement CSV: q_1..q_n,x,y,z[,qw,qx,qy,qz] per row (rad or m; m, device frame).",
)
@path_option(
    "-o", "--output", required=True, help="Calibration YAML to write (with --propose-poses: the poses CSV)."
)
@number_option(
    "--holdout",
    low=0.0,
    high=0.9,
    default=0.0,
    help="Share of the measurements held out (at random, --seed) to score the calibration.",
)
@int_option(
    "--propose-poses",
    "propose",
    low=1,
    high=1_000,
    help="Instead of calibrating: choose N poses to measure (D-optimal, O1 index).",
)
@click.option(
    "--simulate",
    is_flag=True,
    help="The whole loop in the simulator: a hidden real robot (perturbed catalog, zero offsets), a "
    "simulated tracker (--position-sigma its noise), calibration, ISO 9283 AP and RP before and after.",
)
@int_option("--poses", low=2, high=10_000, default=60, help="With --simulate: poses measured.")
@int_option(
    "--cycles",
    low=2,
    high=1_000,
    default=10,
    help="With --simulate: approaches of each of the 5 ISO 9283 test poses.",
)
@click.option(
    "--full-pose", is_flag=True, help="With --propose-poses: the device measures frames, not points."
)
@number_option(
    "--position-sigma",
    low=0.0,
    above=True,
    default=0.01,
    help="Position noise of the device (mm): the weight of the residuals.",
)
@seed_option("Seed of the held-out split and of the pose candidates.")
@plot_option("Histogram of the errors before and after (PNG unless the extension says otherwise).")
@catalog_option
@json_option
def calibrate_cmd(
    codes: str,
    measurements_path: str | None,
    output: str,
    holdout: float,
    propose: int | None,
    simulate: bool,
    poses: int,
    cycles: int,
    full_pose: bool,
    position_sigma: float,
    seed: int,
    plot_path: str | None,
    catalog_path: str | None,
    as_json: bool,
) -> None:
    """Identify the geometry of the assembled robot CODES from measured positions (or poses), or
    propose the poses to measure.

    \b
    modman calibrate CODES --measurements m.csv -o cal.yaml [--holdout 0.25] [--json] [--plot e.png]
    modman calibrate CODES --propose-poses 60 -o poses.csv
    modman calibrate CODES --simulate -o cal.yaml [--poses 60] [--cycles 10]
    """
    from modman.calibration import CalibrationError, CalibrationOptions, read_measurements, save_calibration
    from modman.calibration.identify import calibrate

    if simulate:
        if measurements_path is not None or propose is not None or catalog_path is not None:
            raise CalibrationError("--simulate uses the built-in catalog and makes its own measurements")
        _simulate(codes, output, poses, cycles, position_sigma, seed, as_json)
        return
    model = get_model(codes, catalog_path)
    if propose is not None:
        if measurements_path is not None:
            raise CalibrationError(
                "give either --measurements (calibrate) or --propose-poses (plan), not both"
            )
        _propose(model, propose, output, full_pose, seed, as_json)
        return
    if measurements_path is None:
        raise CalibrationError("--measurements FILE is required (or --propose-poses N)")
    m = read_measurements(measurements_path, model.dof)
    run = calibrate(
        model, m, holdout=holdout, seed=seed, options=CalibrationOptions(position_sigma=position_sigma * 1e-3)
    )
    save_calibration(output, run.calibration)
    if plot_path is not None:
        _plot(run, plot_path)
    if as_json:
        emit_json({**run.document(), "output": output})
    else:
        _print_run(run, output)


def _propose(model: Any, count: int, output: str, full_pose: bool, seed: int, as_json: bool) -> None:
    from modman.calibration import write_poses
    from modman.calibration.poses import propose_poses

    prop = propose_poses(model, count, full_pose=full_pose, seed=seed)
    header = (
        f"poses to measure for {model.codes} ({'frames' if full_pose else 'points'}), modman calibrate\n"
        f"observability O1 (geometric mean of the singular values, maximised) {prop.o1:.6g}; "
        f"random poses {prop.o1_random:.6g}; O3 (smallest, unit columns) {prop.o3:.6g}\n"
        f"{prop.identifiable} identifiable parameters; joint values in rad (m for prismatic joints)"
    )
    write_poses(output, prop.q, header=header)
    doc = {
        "codes": model.codes,
        "poses": count,
        "index": "O1",
        "o1": prop.o1,
        "o1_random": prop.o1_random,
        "o3": prop.o3,
        "identifiable": prop.identifiable,
        "output": output,
    }
    if as_json:
        emit_json(doc)
    else:
        click.echo(
            f"wrote {count} poses to {output}: observability O1 {prop.o1:.4g} "
            f"(random poses {prop.o1_random:.4g}), O3 {prop.o3:.4g}, "
            f"{prop.identifiable} identifiable parameters"
        )


def _simulate(
    codes: str, output: str, poses: int, cycles: int, noise_mm: float, seed: int, as_json: bool
) -> None:
    from modman.calibration import save_calibration
    from modman.sim.accuracy import AccuracyOptions, run_accuracy

    asm_codes = get_model(codes, None).codes
    opts = AccuracyOptions(poses=poses, cycles=cycles, noise=noise_mm * 1e-3)
    res = run_accuracy(asm_codes, options=opts, seed=seed)
    save_calibration(output, res.result.calibration)
    if as_json:
        emit_json({**res.document(), "output": output})
        return
    from rich.table import Table

    console = rich_console()
    table = Table(title=f"ISO 9283 in the simulator, {asm_codes} ({cycles} cycles per pose)")
    for col in ("pose", "AP before (mm)", "RP before (mm)", "AP after (mm)", "RP after (mm)"):
        table.add_column(col, justify="right")
    b, a = res.before, res.after
    for k in range(len(b.ap)):
        table.add_row(f"P{k + 1}", _mm(b.ap[k]), _mm(b.rp[k]), _mm(a.ap[k]), _mm(a.rp[k]))
    console.print(table)
    r = res.result
    console.print(
        f"calibrated from {poses} simulated tracker measurements: training RMS "
        f"{r.before_train.rms * 1e3:.3f} -> {r.after_train.rms * 1e3:.4f} mm, "
        f"{len(r.parameters)} parameters; "
        f"{res.sim_time:.0f} s simulated in {res.wall_time:.1f} s; wrote {output}"
    )
