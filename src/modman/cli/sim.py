"""Simulation commands: mjcf, simulate, repeatability."""

from __future__ import annotations

from pathlib import Path

import click

from modman.cli._common import catalog_option, codes_argument, get_model
from modman.errors import ModmanError


@click.command("mjcf")
@codes_argument
@click.option(
    "-o", "--output", "output", type=click.Path(dir_okay=False), required=True, help="MJCF file to write."
)
@click.option("--name", default="modman", show_default=True, help="Model name.")
@click.option("--timestep", type=float, default=1e-3, show_default=True, help="Physics time step (s).")
@click.option("--no-visuals", is_flag=True, help="Leave out the capsules from the catalog geometry.")
@catalog_option
def mjcf_cmd(
    codes: str, output: str, name: str, timestep: float, no_visuals: bool, catalog_path: str | None
) -> None:
    """Export the model of CODES as a MuJoCo MJCF file (joint names as in `modman model`)."""
    from modman.export.mjcf import to_mjcf

    model = get_model(codes, catalog_path)
    text = to_mjcf(model, name=name, timestep=timestep, visuals=not no_visuals)
    try:
        Path(output).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ModmanError(f"-o: cannot write {output!r}: {exc.strerror or exc}") from None
    click.echo(
        f"wrote {output}: {model.dof} joints, {len(model.links)} bodies, sites "
        f"{', '.join(model.end_effectors)}",
        err=True,
    )
