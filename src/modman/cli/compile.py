"""``modman compile``: compile and cache the numba kernels ahead of use (:mod:`modman.precompile`)."""

from __future__ import annotations

import os
import sys

import click


@click.command("compile")
@click.option("--fresh", is_flag=True, help="Delete modman's cached kernels first (a clean build).")
def compile_cmd(fresh: bool) -> None:
    """Compile every numba kernel once and cache it, so no later command waits for compilation.

    `make` runs this after installing. Prints one line per step; exit status 1 if a step failed.
    """
    from modman import precompile

    def echo(line: str) -> None:
        click.echo(line)
        sys.stdout.flush()

    if fresh:
        echo(f"modman: deleted {precompile.clear_cache()} cached kernel files")
    os.environ.setdefault("MPLBACKEND", "Agg")
    if precompile.run(echo=echo):
        raise SystemExit(1)
