"""Ranking feasible assemblies: Pareto fronts over mass, DOF, module count, manipulability, margin.

Objectives (each compared after rounding to 9 significant digits, so assemblies that differ only
by floating-point noise tie): mass, DOF and module count are minimised; the worst manipulability
over the goals and the worst torque margin are maximised. Assemblies are sorted by front (0: the
non-dominated ones, 1: non-dominated once front 0 is removed, ...), then within a front by the
preference a robot builder has when all else is equal: fewer joints, fewer modules, lighter,
more manipulable, more torque margin; the connection code breaks the remaining ties, so the
order never depends on the order the evaluations finished in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from modman.design.evaluate import Evaluation

__all__ = ["OBJECTIVES", "objectives", "pareto_fronts", "rank"]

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
    """Front index ``(N,)`` of each row of ``points (N, k)`` (all minimised); 0 is non-dominated."""
    N = len(points)
    front = np.full(N, -1, dtype=np.int64)
    left = np.arange(N)
    level = 0
    while len(left):
        P = points[left]
        dominated = np.zeros(len(P), dtype=bool)
        for s in range(0, len(P), 256):  # chunks keep the pairwise table small
            A = P[s : s + 256, None, :]
            le = np.all(P[None, :, :] >= A, axis=2)
            lt = np.any(P[None, :, :] > A, axis=2)
            dominated |= np.any(le & lt, axis=0)  # column j is dominated by some row of A
        front[left[~dominated]] = level
        left = left[dominated]
        level += 1
    return front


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
