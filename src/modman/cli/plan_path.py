"""``modman plan path``: a collision-free, time-optimal motion around a scene's obstacles.

The work is :func:`modman.planning.path.plan_motion`; this module parses the options and prints.
Exit status: 0 with a path; 1 when no path was found within the time limit (the reason on
stderr); 2 for bad input, including a start or goal in collision (``error:`` naming the link and
the obstacle).
"""

from __future__ import annotations

import sys

import click
import numpy as np

from modman.cli import _options as opt
from modman.cli._common import emit_json, get_model, parse_floats, parse_q, rich_console
from modman.errors import ConfigurationError

__all__ = ["plan_path_cmd"]


@click.command("path")
@opt.codes_argument
@click.option("--from", "q_from", required=True, metavar="Q", help="Start configuration, comma separated.")
@click.option("--to", "q_to", default=None, metavar="Q", help="Goal configuration, comma separated.")
@click.option(
    "--to-pose",
    "to_pose",
    default=None,
    metavar="x,y,z,qw,qx,qy,qz",
    help="Goal pose of the end effector (world).",
)
@click.option("--ee", default=None, help="End effector of --to-pose (default: the first).")
@click.option("--deg", is_flag=True, help="Revolute values of --from/--to in degrees.")
@opt.path_option("--scene", "scene_path", required=True, help="Scene file (modman-scene/1, .yaml or .json).")
@click.option("--planner", default="RRTConnect", show_default=True, help="OMPL planner (14 names).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the planner, IK and shortcuts.")
@click.option(
    "--rate", type=float, default=100.0, show_default=True, help="Sample rate of the trajectory (Hz)."
)
@click.option("--time-limit", type=float, default=5.0, show_default=True, help="Longest search (s).")
@click.option("--padding", type=float, default=0.005, show_default=True, help="Least distance to keep (m).")
@opt.path_option(
    "--out", "out_path", help="Write the trajectory as a plan file (.npz or .json) for `simulate --plan`."
)
@opt.plot_option("Write a plot of the joint positions and velocities against time (PNG).")
@opt.catalog_option
@opt.calibration_option
@opt.json_option
def plan_path_cmd(
    codes: str,
    q_from: str,
    q_to: str | None,
    to_pose: str | None,
    ee: str | None,
    deg: bool,
    scene_path: str,
    planner: str,
    seed: int,
    rate: float,
    time_limit: float,
    padding: float,
    out_path: str | None,
    plot_path: str | None,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """A collision-free motion of CODES from --from to --to (or --to-pose) around --scene's
    obstacles: OMPL (RRTConnect by default; a built-in RRT-Connect without OMPL), shortcut,
    timed with toppra within the joint speed and acceleration limits, sampled at --rate.

    Exit status 0: a motion; 1: no path within --time-limit; 2: bad input, or the start or goal
    in collision.
    """
    from modman.planning.path import NoPathError, PathOptions, PoseGoal, plan_motion
    from modman.planning.scene_collision import SceneCollision
    from modman.scene import read_scene
    from modman.validate import pose_from_xyz_quat

    if (q_to is None) == (to_pose is None):
        raise ConfigurationError("give the goal with exactly one of --to and --to-pose")
    if ee is not None and to_pose is None:
        raise ConfigurationError("--ee applies to --to-pose only")
    if not (np.isfinite(rate) and rate > 0):
        raise ConfigurationError(f"--rate must be a positive number of Hz, got {rate!r}")
    model = get_model(codes, catalog_path, calibration_path)
    start = parse_q(q_from, model, deg=deg, option="--from")
    goal: object
    if q_to is not None:
        goal = parse_q(q_to, model, deg=deg, option="--to")
    else:
        values = parse_floats(to_pose or "", "--to-pose")
        if len(values) != 7:
            raise ConfigurationError(f"--to-pose: expected 7 numbers x,y,z,qw,qx,qy,qz, got {len(values)}")
        if ee is not None:
            model.ee_index(ee)  # an unknown end effector is refused before any work
        goal = PoseGoal(pose_from_xyz_quat(np.array(values), "--to-pose"), ee=ee)
    scene = read_scene(scene_path)
    options = PathOptions(planner=planner, seed=seed, time_limit=time_limit)
    checker = SceneCollision.for_model(model, scene, padding=padding)
    try:
        motion = plan_motion(checker, start, goal, rate_hz=rate, options=options)  # type: ignore[arg-type]
    except NoPathError as exc:
        click.echo(f"no path: {exc}", err=True)
        sys.exit(1)
    if out_path is not None:
        from modman.cli.plan import write_plan

        qdd = np.gradient(motion.qd, motion.t, axis=0)  # the plan file's qdd column (finite differences)
        write_plan(out_path, motion.t, motion.q, motion.qd, qdd, model.joint_names)
    if plot_path is not None:
        from modman.cli.plan import plot_trajectory

        plot_trajectory(
            plot_path,
            motion.t,
            motion.q,
            motion.qd,
            model.joint_names,
            f"{model.codes}: path around {scene_path}",
        )
    if as_json:
        emit_json(motion.doc())
        return
    console = rich_console()
    plan = motion.plan
    console.print(
        f"[bold]{model.codes}[/]: {plan.planner} found a path in {plan.planning_time_s * 1e3:.1f} ms "
        f"({len(plan.raw_waypoints)} -> {len(plan.waypoints)} waypoints, {plan.raw_length:.3f} -> "
        f"{plan.length:.3f} rad after shortcutting)"
    )
    clearance = (
        "no obstacles"
        if not np.isfinite(motion.min_clearance_m)
        else f"{motion.min_clearance_m * 1e3:.1f} mm"
    )
    console.print(
        f"trajectory {motion.timed.duration:.3f} s ({motion.timed.method}), {len(motion.t)} samples at "
        f"{rate:g} Hz, least clearance to the scene {clearance}"
    )
    for k, q in enumerate(plan.waypoints):
        console.print(f"  waypoint {k}: [" + ", ".join(f"{v:.4f}" for v in q) + "]")
    for label, path in (("trajectory", out_path), ("plot", plot_path)):
        if path is not None:
            console.print(f"wrote {label} {path}")
