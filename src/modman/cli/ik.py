"""``modman ik``: inverse kinematics of connection codes, for one target, a tree, or a batch file."""

from __future__ import annotations

from pathlib import Path
from typing import Any, get_args

import click
import numpy as np

from modman.cli import _options as opt
from modman.cli._common import emit_json, get_model, load_npy, parse_floats, parse_q, rich_console, save_npy
from modman.errors import ConfigurationError
from modman.ik.task import MaskKind
from modman.model import Model
from modman.typing import Array
from modman.validate import number, pose_from_xyz_quat


def _target(text: str, k: int, position_only: bool) -> Array:
    option = f"--target {k}" if k else "--target"
    values = parse_floats(text, option)
    if position_only and len(values) == 3:
        values = [*values, 1.0, 0.0, 0.0, 0.0]  # the orientation is free: any will do
    if len(values) != 7:
        extra = " (or x,y,z with --mask position)" if not position_only else " or x,y,z"
        raise ConfigurationError(f"{option}: expected 7 numbers x,y,z,qw,qx,qy,qz{extra}, got {len(values)}")
    return pose_from_xyz_quat(np.array(values), option)


def load_targets(path: str, k: int) -> Array:
    """A batch of targets ``(B, k, 4, 4)`` from ``--targets``: CSV rows of ``7 k`` numbers (no
    header), or ``.npy`` of shape ``(B, 7)``, ``(B, 4, 4)``, ``(B, k, 7)`` or ``(B, k, 4, 4)``."""
    option = "--targets"
    if path.lower().endswith(".npy"):
        arr = load_npy(path, option)
        if not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
            raise ConfigurationError(f"{option}: {path!r} holds {arr.dtype} values, expected real numbers")
        arr = arr.astype(np.float64)
        if arr.ndim >= 1 and len(arr) == 0:
            raise ConfigurationError(f"{option}: {path!r} holds no targets")
        if arr.ndim in (2, 3) and arr.shape[-1] == 7 and (arr.ndim == 2 or arr.shape[1] == k):
            rows = arr.reshape(len(arr), -1, 7)
        elif arr.shape[-2:] == (4, 4) and (arr.ndim == 3 or (arr.ndim == 4 and arr.shape[1] == k)):
            T = arr.reshape(len(arr), -1, 4, 4)
            if T.shape[1] != k:
                raise ConfigurationError(
                    f"{option}: {path!r} has 1 pose per row, expected {k} (one per --ee)"
                )
            if not np.isfinite(T).all():
                raise ConfigurationError(f"{option}: {path!r} contains NaN or infinite values")
            return T
        else:
            shapes = f"(B, 7), (B, 4, 4), (B, {k}, 7) or (B, {k}, 4, 4)" if k > 1 else "(B, 7) or (B, 4, 4)"
            raise ConfigurationError(
                f"{option}: {path!r} must hold an array of shape {shapes}, got {arr.shape}"
            )
    else:
        rows = _read_csv(path, 7 * k).reshape(-1, k, 7)
    if rows.shape[1] != k:
        raise ConfigurationError(f"{option}: {path!r} has 1 pose per row, expected {k} (one per --ee)")
    if not np.isfinite(rows).all():
        raise ConfigurationError(f"{option}: {path!r} contains NaN or infinite values")
    return pose_from_xyz_quat(rows, f"{option} {path!r}")


def _read_csv(path: str, width: int) -> Array:
    try:
        lines = Path(path).read_text().splitlines()
    except FileNotFoundError:
        raise ConfigurationError(f"--targets: file {path!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigurationError(f"--targets: cannot read {path!r} ({exc})") from None
    rows = []
    for line_no, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        values = parse_floats(line, f"--targets {path!r}, line {line_no}")
        if len(values) != width:
            layout = "x,y,z,qw,qx,qy,qz" + (" per end effector" if width > 7 else "")
            raise ConfigurationError(
                f"--targets {path!r}, line {line_no}: expected {width} numbers ({layout}), got {len(values)}"
            )
        rows.append(values)
    if not rows:
        raise ConfigurationError(f"--targets: {path!r} holds no targets")
    return np.array(rows, dtype=np.float64)


def _entry(res: Any, index: tuple[int, ...]) -> dict[str, Any]:
    return {
        "success": bool(res.success[index]),
        "q": np.asarray(res.q[index], dtype=np.float64).tolist(),
        "position_error": float(res.position_error[index]),
        "orientation_error": float(res.orientation_error[index]),
        "iterations": int(res.iterations[index]),
        "attempts": int(res.attempts[index]),
    }


def _ee_names(model: Model, ee: tuple[str, ...], count: int, what: str) -> list[str]:
    if ee:
        names = [model.end_effectors[model.ee_index(int(e) if e.isdigit() else e)] for e in ee]
        if count and len(names) != count:
            raise ConfigurationError(f"give one --ee per {what}: {count} {what}(s) but {len(names)} --ee")
        return names
    if len(model.end_effectors) != 1:
        raise ConfigurationError(
            f"the model has {len(model.end_effectors)} end effectors ({', '.join(model.end_effectors)}): "
            f"name the one of each {what} with --ee"
        )
    return [model.end_effectors[0]] * max(count, 1)


def _print(model: Model, res: Any, names: list[str], batch: bool) -> None:
    from rich.table import Table

    console = rich_console()
    solved = int(np.sum(res.success))
    total = int(res.success.size)
    if not batch:
        state = "[green]solved[/]" if res.success else "[red]not solved[/]"
        console.print(
            f"{state} for {', '.join(names)} ({res.method}): "
            f"position error {float(res.position_error):.3g} m, "
            f"orientation error {float(res.orientation_error):.3g} rad, {int(res.iterations)} iterations, "
            f"{int(res.attempts)} attempt(s)"
        )
        table = Table(title="Joint values")
        for col in ("joint", "value", "lower", "upper"):
            table.add_column(col, justify="left" if col == "joint" else "right")
        for j, joint in enumerate(model.joints):
            unit = "rad" if joint.type == "revolute" else "m"
            table.add_row(
                joint.name,
                f"{res.q[j]:+.6f} {unit}",
                f"{joint.limits.lower:+.4f}",
                f"{joint.limits.upper:+.4f}",
            )
        console.print(table)
        return
    console.print(
        f"{solved}/{total} targets solved for {', '.join(names)} ({res.method}); "
        f"largest position error {float(np.max(res.position_error, initial=0.0)):.3g} m, "
        f"largest orientation error {float(np.max(res.orientation_error, initial=0.0)):.3g} rad, "
        f"{float(np.mean(res.iterations)) if total else 0.0:.1f} iterations per target"
    )
    table = Table(title="Targets" + (" (first 20)" if total > 20 else ""))
    for col in ("#", "solved", "position error (m)", "orientation error (rad)", "q"):
        table.add_column(col, justify="left" if col in ("solved", "q") else "right")
    for b in range(min(total, 20)):
        table.add_row(
            str(b),
            "yes" if res.success[b] else "[red]no[/]",
            f"{res.position_error[b]:.3g}",
            f"{res.orientation_error[b]:.3g}",
            ", ".join(f"{v:+.4f}" for v in res.q[b]),
        )
    console.print(table)


@click.command("ik")
@opt.codes_argument
@click.option(
    "--target",
    "target_texts",
    multiple=True,
    metavar="X,Y,Z,QW,QX,QY,QZ",
    help="Target pose: position (m) and unit quaternion. Repeat with --ee for a tree's end effectors.",
)
@click.option("--ee", "ee", multiple=True, metavar="NAME", help="End effector of each --target (e.g. ee1).")
@opt.path_option(
    "--targets",
    "targets_file",
    help="Batch: CSV of x,y,z,qw,qx,qy,qz rows (no header; 7 numbers per --ee), or .npy (B, 7) / (B, 4, 4).",
)
@click.option("--q0", "q0_text", metavar="Q", default=None, help="First guess, one value per joint.")
@opt.choice_option("--method", choices=("dls", "nr"), default="dls", help="Solver.")
@opt.choice_option(
    "--mask",
    choices=get_args(MaskKind),  # the solver's masks: one list of them
    default="pose",
    help="What to reach: the pose, the position only, or position + approach (z) axis.",
)
@opt.seed_option("Seed of the restarts.")
@opt.int_option("--restarts", low=0, high=10_000, default=100, help="Random restarts.")
@opt.int_option("--max-iterations", low=1, high=10_000, default=30, help="Per attempt.")
@click.option("--tol-position", type=float, default=1e-6, show_default=True, help="Success threshold, m.")
@click.option(
    "--tol-orientation", type=float, default=1e-6, show_default=True, help="Success threshold, rad."
)
@click.option("--rest", "rest_text", metavar="Q", default=None, help="Rest posture for redundant arms.")
@opt.path_option("--out", help="Batch: save q (B, n) to this .npy.")
@opt.catalog_option
@opt.calibration_option
@opt.json_option
def ik_cmd(
    codes: str,
    target_texts: tuple[str, ...],
    ee: tuple[str, ...],
    targets_file: str | None,
    q0_text: str | None,
    method: str,
    mask: str,
    seed: int,
    restarts: int,
    max_iterations: int,
    tol_position: float,
    tol_orientation: float,
    rest_text: str | None,
    out: str | None,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> int:
    """Inverse kinematics: joint values that reach target poses (exit 0 solved, 1 not solved).

    \b
    modman ik CODES --target 0.4,0.2,0.9,1,0,0,0
    modman ik TREE --target ... --ee ee0 --target ... --ee ee1     (solved together)
    modman ik CODES --targets poses.csv --json --out q.npy          (a batch)
    """
    from modman.ik import SolverOptions, solve

    model = get_model(codes, catalog_path, calibration_path)
    for name, tol in (("--tol-position", tol_position), ("--tol-orientation", tol_orientation)):
        number(tol, name, low=0.0, low_open=True)  # named by its option, before the solver sees it
    if targets_file is not None and target_texts:
        raise ConfigurationError("give either --target or --targets FILE, not both")
    if targets_file is None and not target_texts:
        raise ConfigurationError(
            "give a target pose with --target X,Y,Z,QW,QX,QY,QZ, or a batch with --targets FILE"
        )
    if out is not None and targets_file is None:
        raise ConfigurationError("--out is for batches: use it with --targets")
    batch = targets_file is not None
    if batch:
        names = _ee_names(model, ee, 0, "pose of a --targets row")
        T = load_targets(str(targets_file), len(names))
    else:
        names = _ee_names(model, ee, len(target_texts), "--target")
        T = np.stack(
            [
                _target(t, k + 1 if len(target_texts) > 1 else 0, mask == "position")
                for k, t in enumerate(target_texts)
            ]
        )
    q0 = None if q0_text is None else parse_q(q0_text, model, option="--q0")
    rest = None if rest_text is None else parse_q(rest_text, model, option="--rest")
    targets = {name: T[..., k, :, :] for k, name in enumerate(names)}
    if len(targets) != len(names):
        raise ConfigurationError(f"an end effector is given twice in --ee: {', '.join(names)}")
    options = SolverOptions(
        method=method,  # type: ignore[arg-type]  # click.Choice: dls or nr
        tol_position=tol_position,
        tol_orientation=tol_orientation,
        max_iterations=max_iterations,
        restarts=restarts,
        seed=seed,
    )
    res = solve(model, targets, q0=q0, mask=mask, rest=rest, options=options)
    if out is not None:
        save_npy(out, np.asarray(res.q))
    if as_json:
        if batch:
            emit_json([_entry(res, (b,)) for b in range(res.success.size)])
        else:
            emit_json(_entry(res, ()))
    else:
        _print(model, res, names, batch)
    return 0 if bool(np.all(res.success)) else 1
