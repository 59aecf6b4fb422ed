"""``modman design TASK.yaml``: the assembly search on the command line."""

from __future__ import annotations

import signal
import subprocess
import sys
from typing import Any

import click

from modman.cli._common import emit_json, rich_console
from modman.cli._options import (
    catalog_option,
    choice_option,
    json_option,
    path_option,
    plot_option,
    port_option,
    seconds_option,
)
from modman.design.errors import DesignError


@click.command("design")
@click.argument("task_file", metavar="TASK.yaml", type=click.Path(dir_okay=False))
@click.option(
    "--max-modules",
    type=int,
    default=None,
    help="Most modules per assembly (base and end effector included).",
)
@click.option(
    "--top", type=int, default=5, show_default=True, help="Rows of the table (and of 'best' in --json)."
)
@plot_option("Write a plot of the Pareto front.")
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDR",
    help="Evaluate on a running Dask scheduler, e.g. tcp://HOST:8786.",
)
@click.option(
    "--dask-local", type=int, default=None, metavar="N", help="Evaluate on a Dask LocalCluster of N workers."
)
@click.option("--workers", type=int, default=None, help="Processes of the local pool (default: every core).")
@choice_option(
    "--method",
    choices=("auto", "exhaustive", "genetic"),
    default=None,
    help="Override the task's search method.",
)
@click.option("--seed", type=int, default=None, help="Override the task's seed.")
@click.option(
    "--timeout", type=float, default=10.0, show_default=True, help="Seconds to wait for a Dask scheduler."
)
@path_option(
    "--checkpoint",
    "checkpoint_path",
    metavar="FILE",
    help="Exhaustive search: append finished partitions to this SQLite file (must not exist).",
)
@path_option(
    "--resume",
    "resume_path",
    metavar="FILE",
    help="Continue the exhaustive search checkpointed in FILE (started there when missing).",
)
@click.option("--view", is_flag=True, help="Open the best assembly in the viewer (modman view).")
@port_option(
    "--view-port",
    default=8080,
    help="--view: web server port (the next free one when taken; 0: any free port).",
)
@seconds_option(
    "--view-duration", metavar="S", help="--view: stop the viewer after S seconds (default: Ctrl-C stops it)."
)
@catalog_option
@json_option
def design_cmd(
    task_file: str,
    max_modules: int | None,
    top: int,
    plot_path: str | None,
    scheduler: str | None,
    dask_local: int | None,
    workers: int | None,
    method: str | None,
    seed: int | None,
    timeout: float,
    checkpoint_path: str | None,
    resume_path: str | None,
    view: bool,
    view_port: int,
    view_duration: float | None,
    catalog_path: str | None,
    as_json: bool,
) -> None:
    """Find the assemblies of an inventory that best do the task in TASK.yaml.

    Enumerates every distinct serial assembly (symmetry-pruned) or runs a seeded genetic search,
    filters them cheapest first (reach, wrist torque, IK of every goal, joint limits, torques,
    connector loads, keep-out boxes) and ranks the feasible ones on a Pareto front over mass,
    DOF, module count, worst manipulability and worst torque margin.

    Exit status 0 when the search found feasible assemblies, 1 when none is feasible or some
    candidates could not be evaluated, 2 on bad input.
    """
    from modman.design import ExecutorSpec, load_task
    from modman.design.executor import default_workers

    if top < 1:
        raise DesignError(f"--top must be positive, got {top}")
    if scheduler is not None and dask_local is not None:
        raise DesignError("give either --scheduler or --dask-local, not both")
    if dask_local is not None and dask_local < 1:
        raise DesignError(f"--dask-local must be a positive number of workers, got {dask_local}")
    if workers is not None and workers < 1:
        raise DesignError(f"--workers must be positive, got {workers}")
    if workers is not None and (scheduler is not None or dask_local is not None):
        raise DesignError("--workers sets the local pool; with Dask give --dask-local N instead")
    if checkpoint_path is not None and resume_path is not None:
        raise DesignError("give either --checkpoint FILE (a new search) or --resume FILE, not both")
    task = load_task(task_file, catalog_path=catalog_path)
    if max_modules is not None and max_modules < 2:
        raise DesignError(f"--max-modules must be at least 2 (a base and an end effector), got {max_modules}")
    task = task.with_search(max_modules=max_modules, method=method, seed=seed)
    if scheduler is not None or dask_local is not None:
        spec = ExecutorSpec(kind="dask", scheduler=scheduler, workers=dask_local or 1, timeout=timeout)
    else:
        spec = ExecutorSpec(kind="local", workers=workers or default_workers())
    from modman.design.executor import open_pool

    with open_pool(spec) as pool:
        pool.warm_up()  # workers fork before the progress display starts its thread
        result = _search_with_progress(
            task, pool, checkpoint=checkpoint_path or resume_path, resume=resume_path is not None
        )
    if plot_path is not None:
        from modman.design.ranking import plot_front

        plot_front(result, plot_path)
    if as_json:
        emit_json(result.to_json(top))
    else:
        _print(result, top, plot_path)
    if result.failed:
        click.echo(
            f"warning: {len(result.failed)} candidate(s) could not be evaluated (see 'failed'); "
            "the ranking covers the others",
            err=True,
        )
    if view:
        _view(result, catalog_path=catalog_path, port=view_port, duration=view_duration, as_json=as_json)
    if result.failed or result.feasible == 0:
        sys.exit(1)  # as `modman ik` for "not solved": searched, and found nothing (or not all)


def _search_with_progress(task: Any, pool: Any, *, checkpoint: str | None, resume: bool) -> Any:
    """The search with a progress bar on stderr (rate and ETA); stdout stays for the result."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from modman.design import search

    console = Console(stderr=True)
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TextColumn("{task.fields[what]}"),
        TextColumn("{task.fields[rate]:>10,.0f}/s"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console, transient=True) as progress:
        bar = progress.add_task("starting", total=None, rate=0.0, what="")
        start = [0.0, -1]

        def on_method(method: str, raw: int, distinct: int | None) -> None:
            console.print(f"{task.name}: {raw:,} assemblies before pruning; method {method}")
            what = "raw assemblies" if method == "exhaustive" else "evaluations"
            progress.update(bar, description=method, what=what)

        def on_progress(done: int, total: int) -> None:
            elapsed = progress.tasks[0].elapsed or 0.0
            if start[1] < 0:  # a resumed search starts part done: rate and ETA from what is new
                start[0], start[1] = elapsed, done
            dt = elapsed - start[0]
            rate = (done - start[1]) / dt if dt > 0 else 0.0
            progress.update(bar, completed=done, total=total, rate=rate)

        return search(
            task, pool=pool, progress=on_progress, on_method=on_method, checkpoint=checkpoint, resume=resume
        )


def _print(result: Any, top: int, plot_path: str | None) -> None:
    from rich.table import Table

    console = rich_console()
    after = "" if result.distinct is None else f", {result.distinct:,} after pruning"
    console.print(
        f"[bold]{result.task}[/]: {result.raw_count:,} assemblies before pruning{after}; "
        f"{result.method} search evaluated {result.evaluated:,} in {result.elapsed:.1f} s "
        f"({result.rate:.0f}/s, {result.backend}); {result.feasible:,} feasible, "
        f"{len(result.front())} on the Pareto front"
    )
    need, goal = result.dof_needed
    if need is None:
        console.print(f"reach bound: no assembly of the inventory reaches goal {goal!r}")
    elif need > 0:
        console.print(f"reach bound: every assembly that reaches goal {goal!r} has at least {need} joints")
    if result.rejected:
        console.print("rejected by: " + ", ".join(f"{k} {v:,}" for k, v in result.rejected.items()))
    if not result.ranked:
        console.print("no assembly of the inventory does the task")
        return
    table = Table(title=f"Top {min(top, result.feasible)} assemblies")
    for col in (
        "#",
        "front",
        "codes",
        "DOF",
        "modules",
        "mass (kg)",
        "min manip.",
        "torque margin",
        "conn. margin",
    ):
        if col == "codes":  # never cut: the codes are what the user builds from
            width = max(len(e.codes) for _, e in result.ranked[:top])
            table.add_column(col, justify="left", no_wrap=True, min_width=width)
        else:
            table.add_column(col, justify="right")
    for k, (front, e) in enumerate(result.ranked[:top], start=1):
        table.add_row(
            str(k),
            str(front),
            e.codes,
            str(e.dof),
            str(e.modules),
            f"{e.mass:.2f}",
            f"{e.min_manipulability:.4f}",
            f"{100 * e.torque_margin:.0f}%",
            f"{100 * e.connector_margin:.0f}%",
        )
    console.print(table)
    if plot_path:
        console.print(f"Pareto front plotted to {plot_path}")


def view_command(code: str, *, catalog_path: str | None, port: int, duration: float | None) -> list[str]:
    """The command ``--view`` runs: ``modman view CODE`` in this interpreter, same catalog."""
    cmd = [sys.executable, "-c", "from modman.cli import main; main()", "view", code, "--port", str(port)]
    if catalog_path is not None:
        cmd += ["--catalog", catalog_path]
    if duration is not None:
        cmd += ["--duration", f"{duration:g}"]
    return cmd


def _view(result: Any, *, catalog_path: str | None, port: int, duration: float | None, as_json: bool) -> None:
    from modman.cli import COMMANDS

    if not result.ranked:
        raise DesignError("--view: no feasible assembly to show")
    if "view" not in COMMANDS:
        raise DesignError("--view: the viewer ('modman view') is not installed in this version")
    code = result.ranked[0][1].codes
    click.echo(f"opening {code} in the viewer (modman view)", err=True)
    # its own process: the viewer serves until interrupted (or --view-duration), and needs none
    # of this one's state; with --json its banner goes to stderr, so stdout stays one document
    cmd = view_command(code, catalog_path=catalog_path, port=port, duration=duration)
    done = subprocess.run(cmd, check=False, stdout=_stderr_fd() if as_json else None)
    if done.returncode not in (0, -signal.SIGINT, 130):
        raise DesignError(f"--view: the viewer exited with status {done.returncode}")


def _stderr_fd() -> int:
    """This process's stderr as a file descriptor (fd 2 when ``sys.stderr`` is not a file)."""
    try:
        return sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # io.UnsupportedOperation is an OSError
        return 2
