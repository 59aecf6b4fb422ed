"""``modman pick-and-place``: the paper's vision-based pick-and-place, simulated."""

from __future__ import annotations

import contextlib
from typing import Any

import click

from modman.cli._common import emit_json, get_model, rich_console
from modman.cli._options import (
    calibration_option,
    catalog_option,
    json_option,
    path_option,
    port_option,
    seed_option,
)


@click.command("pick-and-place")
@click.argument("codes", metavar="[CODES]", required=False, default=None)
@click.option("--trials", type=int, default=1, show_default=True, help="Number of trials (at most 1000).")
@seed_option("Seed of the objects, the sensor noise and RANSAC.")
@path_option(
    "--scene", "scene_path", help="modman-scene/1 file with boxes 'table' and 'tray' (default: ours)."
)
@click.option(
    "--images",
    "images_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Existing directory for each trial's RGB (PNG) and depth (.npy, metres).",
)
@click.option(
    "--plot",
    "plot",
    is_flag=True,
    help="Also write a figure per trial (image, detections, grasp) into --images.",
)
@click.option(
    "--view", "view", is_flag=True, help="Show the trials live in the browser viewer (then wait for Ctrl-C)."
)
@port_option("--port", default=8080, help="The viewer's port, with --view.")
@catalog_option
@calibration_option
@json_option
def pick_and_place_cmd(
    codes: str | None,
    trials: int,
    seed: int,
    scene_path: str | None,
    images_dir: str | None,
    plot: bool,
    view: bool,
    port: int,
    catalog_path: str | None,
    calibration_path: str | None,
    as_json: bool,
) -> None:
    """Pick objects the wrist RGB-D camera sees on a table and place them in a tray.

    CODES defaults to the paper's 6-DOF arm with the gripper, 00010-21114-00212-22214-00512-23112-00401.
    Each trial puts 1-3 random boxes and cylinders (some soft) on the table, moves to a viewing
    pose, detects them in the rendered depth image, grasps the nearest under force control and
    carries it to the tray. Exit status 0 when every trial succeeds, 1 when some fail.
    """
    from modman.pickplace.task import DEFAULT_CODES, run_trials

    model = get_model(codes or DEFAULT_CODES, catalog_path, calibration_path)
    scene = None
    if scene_path is not None:
        from modman.scene import read_scene

        scene = read_scene(scene_path)
    console = None if as_json else rich_console()

    def progress(k: int, res: Any) -> None:
        if console is None:
            return
        verdict = "[green]success[/]" if res.success else f"[red]failed[/]: {res.failure}"
        det = "-" if res.detection_error_mm is None else f"{res.detection_error_mm:.2f} mm"
        place = "-" if res.place_error_mm is None else f"{res.place_error_mm:.2f} mm"
        force = "-" if res.grip_force_n is None else f"{res.grip_force_n:.2f} N"
        console.print(
            f"trial {k + 1}: {verdict} ({len(res.objects)} objects; detection error {det}, grip {force},"
            f" place error {place}; {res.sim_time_s:.1f} s simulated in {res.wall_time_s:.1f} s)"
        )

    def trials_with(observer: Any) -> Any:
        return run_trials(
            model,
            trials=trials,
            seed=seed,
            scene=scene,
            images_dir=images_dir,
            plot=plot,
            progress=progress,
            observer=observer,
        )

    if not view:
        report = trials_with(None)
    else:
        from modman.viz import Viewer
        from modman.viz.pickplace import LiveTrial

        with Viewer(model.assembly, port=port) as viewer:
            click.echo(f"modman pick-and-place: viewer at {viewer.url}", err=True)
            report = trials_with(LiveTrial(viewer))
            click.echo("modman pick-and-place: trials done; the viewer stays up until Ctrl-C", err=True)
            with contextlib.suppress(KeyboardInterrupt):
                viewer.wait()
    if as_json:
        emit_json(report.to_json())
    elif console is not None:
        ok = sum(t.success for t in report.trials)
        console.print(f"[bold]{ok} of {len(report.trials)} trials succeeded[/] ({report.wall_time_s:.1f} s)")
    raise SystemExit(0 if all(t.success for t in report.trials) else 1)
