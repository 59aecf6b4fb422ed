"""The answer of an IK solve."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["IKResult"]


@dataclass(frozen=True, eq=False)
class IKResult:
    """Joint values and per-target convergence of :func:`modman.ik.solve`.

    Shapes follow the targets' leading batch shape ``lead``: ``()`` for one ``(4, 4)`` target,
    ``(B,)`` for ``(B, 4, 4)``. Errors are measured on what the task mask constrains; for a tree
    they are the largest over the end effectors solved together. Arrays are read-only.

    Attributes:
        q: ``(*lead, n)`` joint values: the solution, or the best configuration found when
            ``success`` is False (within limits if any was, then the smallest residual).
        success: ``lead`` True only when both errors are within tolerance and ``q`` is within the
            joint limits.
        position_error: ``lead`` distance between reached and target positions, m.
        orientation_error: ``lead`` angle between reached and target orientations (or between
            the tool axis and its target direction for an ``axis`` mask; 0 for ``position``), rad.
        iterations: ``lead`` steps taken over all attempts.
        attempts: ``lead`` attempts made (1 + restarts used).
        ee: Names of the end effectors solved for, in target order.
        method: ``dls`` or ``nr``.
    """

    q: NDArray[np.float64]
    success: NDArray[np.bool_]
    position_error: NDArray[np.float64]
    orientation_error: NDArray[np.float64]
    iterations: NDArray[np.int64]
    attempts: NDArray[np.int64]
    ee: tuple[str, ...]
    method: str

    def __post_init__(self) -> None:
        for name in ("q", "success", "position_error", "orientation_error", "iterations", "attempts"):
            a = getattr(self, name)
            if a.flags.writeable:  # views of read-only arrays are read-only already
                a.setflags(write=False)

    @property
    def success_rate(self) -> float:
        """Share of targets solved, in [0, 1]."""
        return float(np.mean(self.success)) if self.success.size else 1.0

    def __repr__(self) -> str:
        shape = self.success.shape
        return (
            f"IKResult({self.method}, ee={list(self.ee)}, targets={shape or 1}, "
            f"solved={int(np.sum(self.success))}/{self.success.size}, "
            f"max position error={np.max(self.position_error, initial=0.0):.3g} m, "
            f"max orientation error={np.max(self.orientation_error, initial=0.0):.3g} rad)"
        )
