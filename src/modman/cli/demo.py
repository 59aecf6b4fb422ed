"""``modman demo``: the main job on the paper's 6-DOF right arm."""

from __future__ import annotations

import click
import numpy as np

from modman.cli._common import catalog_option, get_model


@click.command("demo")
@click.option("--codes", default=None, help="Connection codes to use instead of the paper's 6-DOF right arm.")
@catalog_option
def demo_cmd(codes: str | None, catalog_path: str | None) -> None:
    """Build the paper's 6-DOF right arm from its codes, print the model and a pose table."""
    import sys

    from rich.console import Console

    from modman import PAPER_6DOF
    from modman.cli.core import print_model, print_poses
    from modman.kinematics import forward_kinematics

    console = Console(highlight=False, width=None if sys.stdout.isatty() else 120)
    model = get_model(codes or PAPER_6DOF, catalog_path)
    print_model(model, console)
    rng = np.random.default_rng(0)
    poses = {"zero": model.zero(), "half limits": 0.5 * model.upper}
    poses.update({f"random {k}": rng.uniform(model.lower, model.upper) for k in range(3)})
    for label, q in poses.items():
        T = forward_kinematics(model, q, backend="numpy")
        print_poses(model, T, console, title=f"{label}: q = [{', '.join(f'{v:+.3f}' for v in q)}] rad")
