"""The ``modman`` command line.

Subcommands live in their own modules and are imported only when invoked, so ``modman fk`` does
not pay for numba, MuJoCo or viser. Every error from bad input is printed as one line
``error: <message>`` on stderr with exit status 2, never a traceback.
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

import click

from modman.errors import ModmanError

__all__ = ["cli", "main"]

# name -> (module, attribute, one-line help shown in `modman --help`)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "catalog": ("modman.cli.core", "catalog_cmd", "List the modules of a catalog."),
    "model": ("modman.cli.core", "model_cmd", "Show the kinematic model built from connection codes."),
    "fk": ("modman.cli.core", "fk_cmd", "Forward kinematics: end-effector poses for joint values."),
    "jacobian": ("modman.cli.core", "jacobian_cmd", "Space or body Jacobians for joint values."),
    "urdf": ("modman.cli.core", "urdf_cmd", "Export the model as URDF."),
    "codes": ("modman.cli.core", "codes_cmd", "Convert between connection codes and assembly files."),
    "demo": ("modman.cli.demo", "demo_cmd", "The live system: simulated ModMan, stream, browser viewer."),
    "compile": ("modman.cli.compile", "compile_cmd", "Compile and cache the numba kernels ahead of use."),
    # --- ik and workspace (issue 3) ---
    "ik": ("modman.cli.ik", "ik_cmd", "Inverse kinematics: joint values that reach target poses."),
    "workspace": ("modman.cli.workspace", "workspace_cmd", "Workspace volume, reach and dexterity."),
    "compare": ("modman.cli.workspace", "compare_cmd", "Compare assemblies: DOF, mass, reach, volume."),
    # --- planning, control, simulation, bus (issue 4) ---
    "plan": ("modman.cli.plan", "plan_group", "Plan trapezoidal joint moves and Cartesian paths."),
    "loads": ("modman.cli.loads", "loads_cmd", "Static joint torques and connector loads against ratings."),
    "mjcf": ("modman.cli.sim", "mjcf_cmd", "Export the model as MuJoCo MJCF."),
    "simulate": ("modman.cli.sim", "simulate_cmd", "Simulate the arm under joint PID in MuJoCo."),
    "repeatability": ("modman.cli.sim", "repeatability_cmd", "The paper's repeatability test, simulated."),
    # --- stream and viewer (issue 5) ---
    "view": ("modman.cli.view", "view_cmd", "Serve the 3D browser viewer and configurator."),
    "stream-serve": ("modman.cli.stream", "stream_serve_cmd", "Serve a scripted robot on the TCP stream."),
    "stream-check": ("modman.cli.stream", "stream_check_cmd", "Measure the stream timing and losses."),
    # --- assembly search (issue 6) ---
    "design": ("modman.cli.design", "design_cmd", "Find the assemblies of an inventory that best do a task."),
    # --- gripper, camera and pick-and-place (issue 11) ---
    "pick-and-place": ("modman.cli.pickplace", "pick_and_place_cmd", "Pick what the wrist camera sees."),
    # --- calibration (issue 12) ---
    "calibrate": ("modman.cli.calibrate", "calibrate_cmd", "Identify the robot's geometry from poses."),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        module, attr, _ = COMMANDS[cmd_name]
        command = getattr(importlib.import_module(module), attr)
        assert isinstance(command, click.Command)
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # Help from the table, so `modman --help` imports no subcommand module.
        rows = [(name, COMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(
    cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100}
)
@click.version_option(package_name="modman", prog_name="modman")
def cli() -> None:
    """modman: kinematic models of reconfigurable modular manipulators (ModMan).

    CODES are connection codes, five digits per module (module ID, branch, offset), joined by '-'
    base first, chains of a tree separated by ';', e.g. the paper's 6-DOF right arm
    00010-21114-00212-22214-00512-23112-00101. CODES may also be an assembly file (.json/.yaml).
    """


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``modman`` console script."""
    try:
        code = cli.main(args=argv, prog_name="modman", standalone_mode=False)
    except ModmanError as exc:
        click.echo(f"error: {_one_line(str(exc))}", err=True)
        sys.exit(2)
    except click.exceptions.NoArgsIsHelpError as exc:
        click.echo(exc.ctx.get_help() if exc.ctx else str(exc))
        sys.exit(2)
    except click.ClickException as exc:
        ctx: Any = getattr(exc, "ctx", None)
        where = f"{ctx.command_path}: " if ctx is not None else ""
        click.echo(f"error: {where}{_one_line(exc.format_message())}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("error: aborted", err=True)
        sys.exit(130)
    except KeyboardInterrupt:
        sys.exit(130)
    except BrokenPipeError:  # e.g. `modman catalog | head`
        sys.exit(0)
    sys.exit(code if isinstance(code, int) else 0)
