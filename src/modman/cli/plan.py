"""``modman plan joint`` and ``modman plan cartesian``: planned joint trajectories.

Both write the sampled trajectory with ``--out`` as a plan file that ``modman simulate --plan``
reads: ``.npz`` (arrays ``t``, ``q``, ``qd``, ``qdd``, ``joints``) or ``.json`` (``{"t", "q", "qd",
"joints"}``), sampled at ``--rate`` (1 kHz).

Waypoint files (``.yaml``/``.yml``/``.json``) for ``modman plan cartesian`` are read by
:func:`modman.planning.load_waypoints` (the format, ``modman-waypoints/1``, is described there);
the commands parse arguments, call the planners and print.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
import numpy as np

from modman.cli import _options as opt
from modman.cli._common import emit_json, get_model, parse_floats, parse_q, rich_console
from modman.errors import ConfigurationError, ModmanError
from modman.model import Model
from modman.planning.cartesian import CartesianOptions
from modman.typing import Array

__all__ = ["plan_group"]

_DEFAULTS = CartesianOptions()  # the planner's defaults, shown in the help texts


@click.group("plan")
def plan_group() -> None:
    """Plan joint trajectories: trapezoidal joint moves and Cartesian paths."""


def _limits(text: str | None, model: Model, option: str) -> Array | None:
    if text is None:
        return None
    values = parse_floats(text, option)
    if len(values) not in (1, model.dof):
        raise ConfigurationError(
            f"{option}: give one value or {model.dof} (one per joint), got {len(values)}"
        )
    return np.array(values, dtype=np.float64)


def write_plan(path: str, t: Array, q: Array, qd: Array, qdd: Array, joints: tuple[str, ...]) -> None:
    """Write sampled trajectories as a plan file (``.npz`` or ``.json``)."""
    try:
        if path.lower().endswith(".npz"):
            np.savez(path, t=t, q=q, qd=qd, qdd=qdd, joints=np.array(joints))
        elif path.lower().endswith(".json"):
            doc = {"t": t.tolist(), "q": q.tolist(), "qd": qd.tolist(), "joints": list(joints)}
            Path(path).write_text(json.dumps(doc) + "\n", encoding="utf-8")
        else:
            raise ConfigurationError(f"--out: {path!r} must end in .npz or .json")
    except OSError as exc:
        raise ModmanError(f"--out: cannot write {path!r}: {exc.strerror or exc}") from None


def plot_trajectory(path: str, t: Array, q: Array, qd: Array, joints: tuple[str, ...], title: str) -> None:
    """Joint positions and velocities against time, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_q, ax_v) = plt.subplots(2, 1, sharex=True, figsize=(9, 6))
    for j, name in enumerate(joints):
        ax_q.plot(t, q[:, j], label=name)
        ax_v.plot(t, qd[:, j], label=name)
    ax_q.set_ylabel("position (rad)")
    ax_v.set_ylabel("velocity (rad/s)")
    ax_v.set_xlabel("time (s)")
    ax_q.set_title(title)
    ax_q.legend(fontsize=7, ncol=min(len(joints), 4), loc="best")
    for ax in (ax_q, ax_v):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise ModmanError(f"--plot: cannot write {path!r}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)


def _rate(rate: float) -> float:
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigurationError(f"--rate must be a positive number of Hz, got {rate!r}")
    return rate


_out_options = [
    click.option("--rate", type=float, default=1000.0, show_default=True, help="Sample rate of --out (Hz)."),
    opt.path_option(
        "--out",
        "out_path",
        help="Write the sampled trajectory (.npz or .json), a plan file for `modman simulate --plan`.",
    ),
    opt.plot_option("Write a plot of joint positions and velocities (PNG)."),
    click.option("--no-collision-check", is_flag=True, help="Do not reject self-colliding paths."),
]


@dataclasses.dataclass(frozen=True)
class PlanOutputs:
    """What --rate, --out, --plot and --no-collision-check ask of a plan command."""

    rate: float
    out_path: str | None
    plot_path: str | None
    check_collisions: bool

    def write(self, plan: Any, model: Model, title: str) -> Array:
        """Sample ``plan`` at --rate, write --out and --plot; returns the sample times."""
        t, q, qd, qdd = plan.sampled(_rate(self.rate))
        if self.out_path is not None:
            write_plan(self.out_path, t, q, qd, qdd, model.joint_names)
        if self.plot_path is not None:
            plot_trajectory(self.plot_path, t, q, qd, model.joint_names, f"{model.codes}: {title}")
        return t

    def doc(self, samples: int) -> dict[str, Any]:
        """The JSON keys of the outputs (``rate_hz``, ``samples``, ``out``, ``plot``)."""
        return {"rate_hz": self.rate, "samples": samples, "out": self.out_path, "plot": self.plot_path}

    def report(self, console: Any) -> None:
        """Say which files were written."""
        for label, path in (("trajectory", self.out_path), ("plot", self.plot_path)):
            if path is not None:
                console.print(f"wrote {label} {path}")


def out_options(f: Callable[..., Any]) -> Any:
    """Attach --rate, --out, --plot and --no-collision-check, passed to ``f`` as one ``out: PlanOutputs``."""

    @functools.wraps(f)
    def command(
        *args: Any,
        rate: float,
        out_path: str | None,
        plot_path: str | None,
        no_collision_check: bool,
        **kw: Any,
    ) -> Any:
        return f(*args, out=PlanOutputs(rate, out_path, plot_path, not no_collision_check), **kw)

    wrapped: Any = command
    for option in reversed(_out_options):
        wrapped = option(wrapped)
    return wrapped


@plan_group.command("joint")
@opt.codes_argument
@click.option("--from", "q_from", default=None, metavar="Q", help="Start configuration (default: zeros).")
@click.option("--to", "q_to", required=True, metavar="Q", help="Goal configuration, comma separated.")
@click.option("--deg", is_flag=True, help="Revolute values of --from/--to in degrees.")
@click.option("--v-max", "v_max", default=None, help="Speed limits: one value or one per joint (rad/s).")
@click.option("--a-max", "a_max", default=None, help="Acceleration limits: one value or one per joint.")
@opt.choice_option(
    "--sync",
    choices=("time", "phase"),
    default="time",
    help="time: time-optimal (straight when possible); phase: always a straight line in joint space.",
)
@out_options
@opt.catalog_option
@opt.calibration_option
@opt.json_option
def plan_joint_cmd(
    codes: str,
    q_from: str | None,
    q_to: str,
    deg: bool,
    v_max: str | None,
    a_max: str | None,
    sync: str,
    out: PlanOutputs,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """A synchronised trapezoidal move of CODES from --from to --to (rated speeds by default)."""
    from modman.planning.trapezoid import plan_joint_move

    model = get_model(codes, catalog_path, calibration_path)
    start = model.zero() if q_from is None else parse_q(q_from, model, deg=deg, option="--from")
    goal = parse_q(q_to, model, deg=deg, option="--to")
    traj = plan_joint_move(
        start,
        goal,
        model=model,
        v_max=_limits(v_max, model, "--v-max"),
        a_max=_limits(a_max, model, "--a-max"),
        sync=sync,  # type: ignore[arg-type]
        check_collisions=out.check_collisions,
    )
    t = out.write(traj, model, "trapezoidal move")
    if as_json:
        emit_json(
            {
                "codes": model.codes,
                "joints": list(model.joint_names),
                "duration": traj.duration,
                "sync": sync,
                "straight": traj.is_straight,
                "q_from": traj.q_from.tolist(),
                "q_to": traj.q_to.tolist(),
                "t_acc": traj.t_acc.tolist(),
                "v_peak": traj.v_peak.tolist(),
                "a": traj.a.tolist(),
                "v_max": traj.v_max.tolist(),
                "a_max": traj.a_max.tolist(),
                **out.doc(len(t)),
            }
        )
        return
    from rich.table import Table

    console = rich_console()
    shape = "straight line in joint space" if traj.is_straight else "time-synchronised (not straight)"
    console.print(
        f"[bold]{model.codes}[/]: {traj.duration:.4f} s, {shape}, {len(t)} samples at {out.rate:g} Hz"
    )
    table = Table(title="Joint profiles")
    for col in ("joint", "from", "to", "t_acc (s)", "v_peak", "v_max", "accel", "a_max"):
        table.add_column(col, justify="left" if col == "joint" else "right")
    for j, name in enumerate(model.joint_names):
        table.add_row(
            name,
            f"{traj.q_from[j]:.4f}",
            f"{traj.q_to[j]:.4f}",
            f"{traj.t_acc[j]:.4f}",
            f"{traj.v_peak[j]:+.4f}",
            f"{traj.v_max[j]:.4f}",
            f"{traj.a[j]:+.4f}",
            f"{traj.a_max[j]:.4f}",
        )
    console.print(table)
    out.report(console)


@plan_group.command("cartesian")
@opt.codes_argument
@opt.path_option(
    "--waypoints", "waypoints_path", required=True, help="Waypoint file (.yaml or .json), format above."
)
@click.option("--from", "q_from", default=None, metavar="Q", help="Start configuration (else the file's).")
@click.option("--deg", is_flag=True, help="Revolute values of --from in degrees.")
@click.option(
    "--speed",
    type=float,
    default=None,
    help=f"Tool speed limit (m/s, default the file's, else {_DEFAULTS.speed:g}).",
)
@click.option(
    "--acceleration",
    type=float,
    default=None,
    help=f"Tool acceleration limit (m/s^2, default the file's, else {_DEFAULTS.acceleration:g}).",
)
@click.option(
    "--step",
    type=float,
    default=_DEFAULTS.step,
    show_default=True,
    help="IK sample spacing along the path (m).",
)
@out_options
@opt.catalog_option
@opt.calibration_option
@opt.json_option
def plan_cartesian_cmd(
    codes: str,
    waypoints_path: str,
    q_from: str | None,
    deg: bool,
    speed: float | None,
    acceleration: float | None,
    step: float,
    out: PlanOutputs,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """A Cartesian path of CODES through the waypoints of a file, solved and timed.

    The path starts at the end-effector pose of the start configuration (--from, or the file's
    'start'); positions follow a B-spline through the waypoints, the orientation stays constant or
    is slerped between the waypoints' orientations. Waypoint file (YAML or JSON):

    \b
      start: [0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0]   # optional, rad (else --from)
      end_effector: ee0                 # optional
      orientation: constant             # or slerp: then rpy or quat_wxyz on every waypoint
      relative: true                    # xyz offsets from the start position
      speed: 0.1                        # optional, m/s
      waypoints:
        - {xyz: [0.1, 0.0, 0.0]}
        - {xyz: [0.1, 0.1, 0.0]}        # slerp: rpy: [0, 0, 0.3] (rad) or quat_wxyz: [w, x, y, z]
    """
    from modman.planning.waypoints import load_waypoints

    model = get_model(codes, catalog_path, calibration_path)
    spec = load_waypoints(waypoints_path)
    file_start = None if spec.start is None else spec.start_for(model)  # checked even if --from is given
    if q_from is not None:
        start = parse_q(q_from, model, deg=deg, option="--from")
    elif file_start is not None:
        start = file_start
    else:
        raise ConfigurationError("give the start configuration with --from, or 'start' in the waypoint file")
    options = dataclasses.replace(spec.options(), step=step, check_collisions=out.check_collisions)
    if speed is not None:  # the command line's limits replace the file's
        options = dataclasses.replace(options, speed=speed)
    if acceleration is not None:
        options = dataclasses.replace(options, acceleration=acceleration)
    plan = spec.plan(model, start, options=options)
    e = plan.ee
    t = out.write(plan, model, "Cartesian path")
    summary = {
        "codes": model.codes,
        "joints": list(model.joint_names),
        "end_effector": model.end_effectors[e],
        "orientation": spec.orientation,
        "duration": plan.duration,
        "length_m": plan.position_length,
        "ik_samples": len(plan.s),
        "max_deviation_mm": plan.max_deviation_mm,
        "mean_deviation_mm": plan.mean_deviation_mm,
        "max_orientation_error_rad": plan.max_orientation_error,
        "min_singular_value": plan.min_singular,
        "max_joint_speed_ratio": plan.max_joint_speed_ratio,
        "max_joint_accel": plan.max_joint_accel.tolist(),
        "q_start": plan.q[0].tolist(),
        "q_end": plan.q[-1].tolist(),
        **out.doc(len(t)),
    }
    if as_json:
        emit_json(summary)
        return

    console = rich_console()
    console.print(
        f"[bold]{model.codes}[/] {model.end_effectors[e]}: {plan.position_length:.4f} m in "
        f"{plan.duration:.3f} s ({len(plan.s)} IK samples, orientation {spec.orientation})"
    )
    console.print(
        f"path deviation max {plan.max_deviation_mm:.2e} mm, mean {plan.mean_deviation_mm:.2e} mm; "
        f"orientation error max {plan.max_orientation_error:.2e} rad"
    )
    console.print(
        f"smallest singular value {plan.min_singular:.4f} m/rad; joint speed up to "
        f"{100 * plan.max_joint_speed_ratio:.1f} % of the limits"
    )
    console.print("end configuration: [" + ", ".join(f"{v:.5f}" for v in plan.q[-1]) + "]")
    out.report(console)


from modman.cli.plan_path import plan_path_cmd  # noqa: E402 (issue 14: `modman plan path`)

plan_group.add_command(plan_path_cmd)
