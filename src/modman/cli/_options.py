"""The command line's shared options and arguments (click decorators), one declaration each."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

F = TypeVar("F", bound=Callable[..., Any])


def catalog_option(f: F) -> F:
    """``--catalog PATH``: use another catalog file instead of the built-in one."""
    return path_option(
        "--catalog", "catalog_path", help="Catalog YAML file to use instead of the built-in ModMan catalog."
    )(f)


def calibration_option(f: F) -> F:
    """``--calibration FILE``: apply a ``modman-calibration/1`` file (poses in the device's frame)."""
    help = "Calibration YAML (modman calibrate) to apply: identified geometry, poses in the device frame."
    return path_option("--calibration", "calibration_path", help=help)(f)


def json_option(f: F) -> F:
    """``--json``: print one JSON document on stdout and nothing else."""
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON document on stdout.")(f)


PLOT_FORMATS = (
    *("eps", "jpeg", "jpg", "pdf", "pgf", "png", "ps"),
    *("raw", "rgba", "svg", "svgz", "tif", "tiff", "webp"),
)
"""File types matplotlib writes without extra packages (by the file's extension; none: PNG)."""


def _check_plot_path(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    # checked before the work, so a long run does not end on a path it cannot write
    if value is None:
        return None
    path = Path(value)
    suffix = path.suffix.lower().lstrip(".")
    if suffix and suffix not in PLOT_FORMATS:
        raise click.BadParameter(f"cannot write a .{suffix} figure, use one of: {', '.join(PLOT_FORMATS)}")
    if not path.parent.is_dir():
        raise click.BadParameter(f"directory {str(path.parent)!r} does not exist")
    return value


def seed_option(help: str) -> Callable[[F], F]:
    """``--seed N``: a non-negative seed, 0 by default."""
    return click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help=help)


def plot_option(help: str) -> Callable[[F], F]:
    """``--plot PATH``: write a matplotlib figure (PNG unless the extension says otherwise)."""
    return click.option(
        "--plot",
        "plot_path",
        type=click.Path(dir_okay=False),
        default=None,
        callback=_check_plot_path,
        help=help,
    )


def path_option(
    *decls: str, help: str, required: bool = False, metavar: str | None = None
) -> Callable[[F], F]:
    """A file path option (not a directory); ``None`` when not given."""
    return click.option(
        *decls, type=click.Path(dir_okay=False), required=required, default=None, metavar=metavar, help=help
    )


def _typed(
    decls: tuple[str, ...], kind: click.ParamType, default: object, help: str, metavar: str | None = None
) -> Callable[[F], F]:
    """An option of the click type ``kind``; its default, when there is one, is shown in the help."""
    return click.option(
        *decls, type=kind, default=default, show_default=default is not None, metavar=metavar, help=help
    )


def int_option(
    *decls: str, low: int | None = None, high: int | None = None, default: int | None = None, help: str
) -> Callable[[F], F]:
    """An integer in ``[low, high]``."""
    return _typed(decls, click.IntRange(low, high), default, help)


def number_option(
    *decls: str,
    low: float | None = None,
    high: float | None = None,
    above: bool = False,
    default: float | None = None,
    help: str,
) -> Callable[[F], F]:
    """A number in ``[low, high]`` (``(low, high]`` with ``above``)."""
    return _typed(decls, click.FloatRange(low, high, min_open=above), default, help)


def choice_option(*decls: str, choices: tuple[str, ...], default: str | None, help: str) -> Callable[[F], F]:
    """One of ``choices``."""
    return _typed(decls, click.Choice(choices), default, help)


def port_option(*decls: str, default: int | None, help: str) -> Callable[[F], F]:
    """A TCP port, 0 to 65535 (0 asks the system for a free one)."""
    return _typed(decls, click.IntRange(0, 65535), default, help)


def seconds_option(
    *decls: str,
    at_least: float = 0.0,
    above: bool = False,
    at_most: float | None = None,
    default: float | None = None,
    metavar: str | None = None,
    help: str,
) -> Callable[[F], F]:
    """A duration in seconds, ``>= at_least`` (``> at_least`` with ``above``) and ``<= at_most``."""
    return _typed(decls, click.FloatRange(at_least, at_most, min_open=above), default, help, metavar)


HOST_HELP = "Address to bind (default 127.0.0.1, this machine only); e.g. 0.0.0.0 for every interface."
REALTIME_HELP = (
    "Run the timing-critical thread under SCHED_FIFO priority 10 when the system permits it, else"
    " at normal priority with the reason printed (default: on; it is what keeps the 10 ms period"
    " on a busy machine)."
)


def host_option(f: F) -> F:
    """``--host ADDR``: the address a server binds, this machine only by default."""
    return click.option("--host", default="127.0.0.1", show_default=True, help=HOST_HELP)(f)


def realtime_option(applies_to: str = "") -> Callable[[F], F]:
    """``--realtime/--no-realtime``: real-time priority for the timing-critical thread, on by default.

    Args:
        applies_to: A sentence appended to the help, saying which threads it concerns.
    """
    help = REALTIME_HELP + (f" {applies_to}" if applies_to else "")
    return click.option("--realtime/--no-realtime", default=True, help=help)


def codes_argument(f: F) -> F:
    """The ``CODES`` argument: connection codes, or an assembly file path."""
    return click.argument("codes", metavar="CODES")(f)
