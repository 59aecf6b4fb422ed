"""A plot of the Pareto front: mass against worst manipulability, coloured by DOF, sized by margin."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from modman.design.errors import DesignError

__all__ = ["plot_front"]


def plot_front(result: Any, path: str | Path) -> None:
    """Write a scatter plot of every feasible assembly, the Pareto front highlighted and labelled.

    Raises:
        DesignError: The file cannot be written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    ranked = list(result.ranked)
    others = [e for f, e in ranked if f > 0]
    front = [e for f, e in ranked if f == 0]
    if others:
        ax.scatter(
            [e.mass for e in others],
            [e.min_manipulability for e in others],
            c="0.75",
            s=12,
            label=f"feasible ({len(others)})",
        )
    if front:
        sc = ax.scatter(
            [e.mass for e in front],
            [e.min_manipulability for e in front],
            c=[e.dof for e in front],
            s=[30 + 120 * max(0.0, e.torque_margin) for e in front],
            cmap="viridis",
            edgecolors="k",
            label=f"Pareto front ({len(front)})",
        )
        fig.colorbar(sc, ax=ax, label="DOF")
        best = ranked[0][1]
        ax.annotate(
            best.codes,
            (best.mass, best.min_manipulability),
            fontsize=7,
            xytext=(5, 5),
            textcoords="offset points",
        )
    ax.set_xlabel("mass (kg)")
    ax.set_ylabel("worst manipulability over the goals")
    ax.set_title(
        f"{result.task}: {result.feasible} feasible of {result.evaluated} evaluated (size: torque margin)"
    )
    ax.grid(alpha=0.3)
    if ranked:
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no feasible assembly", ha="center", va="center", transform=ax.transAxes)
    try:
        fig.savefig(path)
    except OSError as exc:
        raise DesignError(f"--plot: cannot write {str(path)!r}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
