"""``modman workspace`` and ``modman compare``: workspace volume, reach and dexterity of assemblies."""

from __future__ import annotations

import sys
from typing import Any

import click

from modman.cli._common import emit_json, get_model, rich_console
from modman.cli._options import (
    calibration_option,
    catalog_option,
    choice_option,
    codes_argument,
    int_option,
    json_option,
    plot_option,
    seed_option,
)
from modman.workspace.metrics import AXES


def _sampling_options(f: Any) -> Any:
    from modman.workspace.analysis import DEFAULT_SAMPLES, DEFAULT_VOXEL

    f = seed_option("Sample seed.")(f)
    f = click.option("--voxel", type=float, default=DEFAULT_VOXEL, show_default=True, help="Voxel edge, m.")(
        f
    )
    return int_option(
        "--samples", low=1, default=DEFAULT_SAMPLES, help="Joint-space samples, uniform within the limits."
    )(f)


@click.command("workspace")
@codes_argument
@_sampling_options
@click.option("--ee", default=None, metavar="NAME", help="End effector (default: ee0).")
@choice_option(
    "--axes",
    choices=tuple(AXES),
    default="all",
    help="Jacobian rows for manipulability and condition number.",
)
@plot_option("Save a PNG figure.")
@catalog_option
@calibration_option
@json_option
def workspace_cmd(
    codes: str,
    samples: int,
    voxel: float,
    seed: int,
    ee: str | None,
    axes: str,
    plot_path: str | None,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """Workspace of CODES by Monte-Carlo sampling: volume, reach, bounding box, dexterity.

    The volume is recorded after every doubling of the samples; the last relative change says how
    converged it is (voxel counting under-fills until every boundary voxel is hit).
    """
    from modman.workspace import analyze, plot

    model = get_model(codes, catalog_path, calibration_path)
    ws = analyze(
        model,
        ee=ee,
        samples=samples,
        voxel=voxel,
        seed=seed,
        axes=axes,  # type: ignore[arg-type]
        progress=sys.stderr.isatty(),
    )
    if plot_path is not None:
        plot(ws, plot_path)
    doc = ws.to_dict()
    if plot_path is not None:
        doc["plot"] = plot_path
    if as_json:
        emit_json(doc)
        return
    from rich.table import Table

    console = rich_console()
    size = f"{ws.volume_m3:.4f} m^3" if ws.dimension == 3 else f"{ws.area_m2:.4f} m^2 (planar)"
    console.print(
        f"[bold]{ws.codes}[/] {ws.ee}: {size} from {ws.samples:,} samples in {ws.voxel_m * 100:g} cm voxels "
        f"({ws.elapsed_s:.1f} s)"
    )
    summary = Table(show_header=False)
    summary.add_row("reach (from the base origin)", f"{ws.min_reach_m:.4f} .. {ws.max_reach_m:.4f} m")
    lo, hi = ws.bbox
    summary.add_row(
        "bounding box x, y, z", ", ".join(f"[{a:+.3f}, {b:+.3f}]" for a, b in zip(lo, hi, strict=True))
    )
    summary.add_row("occupied / boundary voxels", f"{doc['voxels']:,} / {doc['boundary_voxels']:,}")
    summary.add_row(f"manipulability median ({ws.axes})", f"{ws.manipulability_median:.4g}")
    summary.add_row("condition number median", f"{ws.condition_median:.4g}")
    summary.add_row("approach directions per voxel, median", f"{doc['orientation_share_median']:.1%}")
    change = doc["volume_change_last_doubling"]
    summary.add_row("change over the last doubling", "-" if change is None else f"{change:.2%}")
    console.print(summary)
    conv = Table(title="Volume against samples")
    conv.add_column("samples", justify="right")
    conv.add_column("m^3" if ws.dimension == 3 else "measure", justify="right")
    for n, v in ws.convergence:
        conv.add_row(f"{n:,}", f"{v:.4f}")
    console.print(conv)
    if plot_path is not None:
        console.print(f"plot written to {plot_path}")


@click.command("compare")
@click.argument("candidates", metavar="CODES_A CODES_B ...", nargs=-1, required=True)
@_sampling_options
@catalog_option
@json_option
def compare_cmd(
    candidates: tuple[str, ...],
    samples: int,
    voxel: float,
    seed: int,
    catalog_path: str | None,
    as_json: bool,
) -> None:
    """Compare candidate assemblies in one table: DOF, mass, max reach, volume, median manipulability.

    Each is characterised by the same Monte-Carlo workspace analysis (its first end effector).
    """
    from modman.workspace import compare

    models = [get_model(c, catalog_path) for c in candidates]
    rows = compare(models, samples=samples, voxel=voxel, seed=seed, progress=sys.stderr.isatty())
    if as_json:
        keep = ("codes", "dof", "mass_kg", "mass_known", "max_reach_m", "volume_m3", "area_m2")
        docs = []
        for r in rows:
            doc = {k: r[k] for k in keep}
            doc["manipulability_median"] = r["manipulability_median"]
            doc["volume_change_last_doubling"] = r["workspace"].to_dict()["volume_change_last_doubling"]
            docs.append(doc)
        emit_json({"samples": samples, "voxel_m": voxel, "seed": seed, "candidates": docs})
        return
    from rich.table import Table

    table = Table(title=f"Candidates ({samples:,} samples, {voxel * 100:g} cm voxels)")
    for col in ("codes", "DOF", "mass (kg)", "max reach (m)", "volume (m^3)", "manipulability (median)"):
        table.add_column(col, justify="left" if col == "codes" else "right", overflow="fold")
    for r in rows:
        mass = f"{r['mass_kg']:.2f}" + ("" if r["mass_known"] else "*")
        table.add_row(
            r["codes"],
            str(r["dof"]),
            mass,
            f"{r['max_reach_m']:.3f}",
            f"{r['volume_m3']:.3f}",
            f"{r['manipulability_median']:.4g}",
        )
    console = rich_console()
    console.print(table)
    if not all(r["mass_known"] for r in rows):
        console.print("* some modules have no catalog mass; each counts as 0.5 kg")
