"""``modman view``: the browser viewer, standalone (sliders, configurator) or following a stream."""

from __future__ import annotations

import click

from modman.cli._common import get_assembly, get_catalog
from modman.cli._options import catalog_option, number_option, port_option, seconds_option
from modman.cli.stream import _stop_on_signals
from modman.errors import ConfigurationError


@click.command("view")
@click.argument("codes", required=False, metavar="[CODES]")
@click.option(
    "--connect", "address", default=None, metavar="HOST:PORT", help="Follow a stream server instead."
)
@port_option("--port", default=8080, help="Web server port.")
@click.option(
    "--host",
    default="127.0.0.1",
    show_default=True,
    help="Address the web server binds; e.g. 0.0.0.0 to let other machines open the page.",
)
@number_option("--fps", low=1.0, high=120.0, default=30.0, help="Redraw rate.")
@click.option(
    "--allow-origin",
    "allow_origins",
    multiple=True,
    metavar="URL",
    help="Also accept the viewer's WebSocket from pages of this origin (e.g. a reverse proxy's "
    "https://robots.example.org); every other page is refused at the handshake. Repeatable.",
)
@seconds_option("--duration", help="Stop after S seconds.")
@click.option(
    "--scene", "scene_path", default=None, help="Obstacles to draw, with a tool gizmo that plans around them."
)
@catalog_option
def view_cmd(
    codes: str | None,
    address: str | None,
    port: int,
    host: str,
    fps: float,
    allow_origins: tuple[str, ...],
    duration: float | None,
    scene_path: str | None,
    catalog_path: str | None,
) -> None:
    """Serve the 3D viewer of CODES (default: the paper's 6-DOF arm) at http://127.0.0.1:8080.

    Standalone, joint sliders move the robot and the configurator attaches, inserts and removes
    modules (the codes update and the scene redraws at once). With --connect HOST:PORT the viewer
    follows a stream server (`modman stream-serve`, or the master of the simulated bus): the
    model is rebuilt on every topology change, with live plots of the joints. Ctrl-C stops.

    Only pages served by the viewer itself (and --allow-origin) may open its WebSocket. Anyone who
    can reach --host:--port can view and reconfigure the robot shown (there is no login): bind a
    remote viewer to a trusted network, or keep 127.0.0.1 and use an SSH tunnel.
    """
    from modman.stream.client import parse_address
    from modman.viz import Viewer

    if codes is not None and address is not None:
        raise ConfigurationError("view: give CODES or --connect HOST:PORT, not both")
    if address is not None:
        parse_address(address, option="--connect")
    if scene_path is not None and address is not None:
        raise ConfigurationError("view: --scene applies to a standalone viewer, not with --connect")
    from modman.scene import read_scene  # issue 14: obstacles and the tool gizmo

    scene = None if scene_path is None else read_scene(scene_path)
    catalog = get_catalog(catalog_path)
    asm = None if codes is None else get_assembly(codes, catalog_path)
    stop = _stop_on_signals()
    with Viewer(
        asm, connect=address, catalog=catalog, host=host, port=port, fps=fps, allow_origins=allow_origins
    ) as viewer:
        if scene is not None:
            from modman.viz.obstacles import ObstacleView

            ObstacleView(viewer, scene)
        what = f"following {address}" if address else (viewer.model.codes if viewer.model else "")
        moved = f" (port {port} was taken)" if port and viewer.port != port else ""
        click.echo(f"modman view: {what} at {viewer.url}{moved} (Ctrl-C stops)")
        stop.wait(duration)
