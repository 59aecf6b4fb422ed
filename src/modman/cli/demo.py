"""``modman demo``: the whole system, live: simulated ModMan, the stream, the browser viewer."""

from __future__ import annotations

import sys

import click

from modman.cli._options import host_option, port_option, realtime_option, seconds_option, seed_option
from modman.cli.stream import _stop_on_signals


def _echo(line: str) -> None:
    click.echo(line)
    sys.stdout.flush()


@click.command("demo")
@port_option("--port", default=8080, help="Web page port (0: a free one).")
@port_option("--stream-port", default=5800, help="TCP stream port (0: a free one).")
@host_option
@seconds_option(
    "--duration",
    above=True,
    help="Run the story for S seconds, then stop and exit 0 (default: until Ctrl-C).",
)
@click.option(
    "--quick",
    is_flag=True,
    help="The short story: shorter pauses and lines, 7 DOF about 5 s after the start.",
)
@click.option("--no-viewer", is_flag=True, help="Do not start the viewer process (the stream only).")
@seed_option("Seed of the simulated encoder noise.")
@realtime_option("Applies to the stream publisher.")
def demo_cmd(
    port: int,
    stream_port: int,
    host: str,
    duration: float | None,
    quick: bool,
    no_viewer: bool,
    seed: int,
    realtime: bool,
) -> None:
    """Run the simulated ModMan and watch it live in the browser (http://127.0.0.1:8080).

    Starts the simulated modules (slaves on a bus) and their master (model from the slaves' codes,
    joint PID at 1 kHz, MuJoCo physics), the stream server publishing the joints at 100 Hz, and the
    viewer in its own process (`modman view --connect`). Then it runs the paper's story paced to
    the wall clock, printing each step: the 6-DOF right arm on a trapezoidal joint move, a
    Cartesian line at constant tool orientation (Fig. 12), the 1-DOF module plugged in after the
    large 2-DOF module with the model rebuilt live to 7 DOF (Fig. 11), the 7-DOF arm moving and
    on the Fig. 12 line, a pick-and-place trial of the 6-DOF arm with the gripper (section II-C,
    its own simulation, shown on the stream with the table, tray, objects and the wrist camera's
    picture), and the module unplugged again; it loops until Ctrl-C, which stops everything
    cleanly.
    """
    from modman.demo.story import Pace
    from modman.demo.system import Demo

    stop = _stop_on_signals()
    demo = Demo(
        pace=Pace.quick() if quick else Pace(),
        host=host,
        port=port,
        stream_port=stream_port,
        viewer=not no_viewer,
        seed=seed,
        realtime=realtime,
        out=_echo,
    )
    report = demo.run(stop, duration=duration)
    if not report.clean:
        raise SystemExit(1)
