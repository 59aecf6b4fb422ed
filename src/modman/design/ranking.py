"""Ranking feasible assemblies: Pareto fronts over mass, DOF, module count, manipulability, margin.

Objectives (each compared after rounding to 9 significant digits, so assemblies that differ only
by floating-point noise tie): mass, DOF and module count are minimised; the worst manipulability
over the goals and the worst torque margin are maximised. Assemblies are sorted by front (0: the
non-dominated ones, 1: non-dominated once front 0 is removed, ...), then within a front by the
preference a robot builder has when all else is equal: fewer joints, fewer modules, lighter,
more manipulable, more torque margin; the connection code breaks the remaining ties, so the
order never depends on the order the evaluations finished in.

**The plot** (:func:`plot_front`): mass against worst manipulability, coloured by DOF, sized by
margin, the Pareto front highlighted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modman.design.errors import DesignError
from modman.design.evaluate import Evaluation

__all__ = [
    "OBJECTIVES",
    "objectives",
    "pareto_fronts",
    "plot_front",
    "rank",
]

OBJECTIVES: tuple[tuple[str, str], ...] = (
    ("mass", "min"),
    ("dof", "min"),
    ("modules", "min"),
    ("min_manipulability", "max"),
    ("torque_margin", "max"),
)


def _round(x: float) -> float:
    if not math.isfinite(x) or x == 0.0:
        return x if math.isfinite(x) else (math.inf if x > 0 else -math.inf)
    return float(f"{x:.9g}")


def objectives(e: Evaluation) -> tuple[float, ...]:
    """The objective vector of an evaluation, every entry to be minimised (maxima negated)."""
    out = []
    for name, sense in OBJECTIVES:
        v = float(getattr(e, name))
        v = -math.inf if math.isnan(v) else v
        out.append(_round(v) if sense == "min" else -_round(v))
    return tuple(out)


def pareto_fronts(points: NDArray[np.float64]) -> NDArray[np.int64]:
    """Front index ``(N,)`` of each row of ``points (N, k)`` (all minimised); 0 is non-dominated.

    A point's front is 0 without dominators, else one more than its dominators' highest front
    (which is what peeling the non-dominated set front by front gives). A dominator is smaller in
    lexicographic order, so one pass in that order over the earlier points settles each point:
    ``O(k N^2 / 2)`` comparisons in compiled code and no ``N^2`` table (peeling by pairwise tables
    took minutes on 9,000 points with hundreds of fronts).
    """
    P = np.ascontiguousarray(points, dtype=np.float64)
    P = P.reshape(len(P), 1) if P.ndim == 1 else P
    order = np.lexsort(P.T[::-1]) if len(P) else np.zeros(0, dtype=np.int64)
    front = np.full(len(P), -1, dtype=np.int64)
    _fronts(np.ascontiguousarray(P[order]), order.astype(np.int64), front)
    return front


@njit(cache=True, boundscheck=False)
def _fronts(
    P: NDArray[np.float64], order: NDArray[np.int64], front: NDArray[np.int64]
) -> None:  # pragma: no cover
    """``P`` in lexicographic order; ``front[order[j]]`` for each row ``j``."""
    N, k = P.shape
    f = np.zeros(N, dtype=np.int64)
    for j in range(N):
        best = 0
        for i in range(j):
            if f[i] < best:
                continue  # cannot raise j's front
            strict = False
            dominated = True
            for c in range(k):
                if P[i, c] > P[j, c]:
                    dominated = False
                    break
                if P[i, c] < P[j, c]:
                    strict = True
            if dominated and strict:
                best = f[i] + 1
        f[j] = best
        front[order[j]] = best


def rank(evaluations: Sequence[Evaluation]) -> list[tuple[int, Evaluation]]:
    """Feasible evaluations as ``(front, evaluation)``, best first (see the module docstring)."""
    feasible = [e for e in evaluations if e.feasible]
    if not feasible:
        return []
    obj = np.array([objectives(e) for e in feasible], dtype=np.float64)
    fronts = pareto_fronts(obj)
    order = sorted(
        range(len(feasible)),
        key=lambda i: (
            int(fronts[i]),
            obj[i][1],
            obj[i][2],
            obj[i][0],
            obj[i][3],
            obj[i][4],
            feasible[i].genes,
        ),
    )
    return [(int(fronts[i]), feasible[i]) for i in order]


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
