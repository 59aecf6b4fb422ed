"""The answer of an IK solve."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from modman._attributes import Attribute
from modman.typing import Array, IntArray

__all__ = ["IKResult"]

S = TypeVar("S", bound=np.generic)


def _column(a: NDArray[S], c: int, lead: tuple[int, ...]) -> NDArray[S]:
    # one target: a 0-d view (indexing with ... is cheaper than reshaping)
    return a[0, c, ...] if not lead else a[:, c].reshape(lead)


@dataclass(frozen=True, eq=False)
class IKResult:
    """Joint values and per-target convergence of :func:`modman.ik.solve`.

    Shapes follow the targets' leading batch shape ``lead``: ``()`` for one ``(4, 4)`` target,
    ``(B,)`` for ``(B, 4, 4)``. Errors are measured on what the task mask constrains; for a tree
    they are the largest over the end effectors solved together. Arrays are read-only views of the
    kernel's outputs, made when read (a single solve then pays only for what it reads).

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
        lead: The targets' leading batch shape.
    """

    ee: tuple[str, ...]
    method: str
    lead: tuple[int, ...]
    # the kernel's outputs, (B, n), (B, 3) errors and (B, 3) success, iterations, attempts
    out_q: NDArray[np.float64] = field(repr=False)
    out_f: NDArray[np.float64] = field(repr=False)
    out_i: NDArray[np.int64] = field(repr=False)

    def __post_init__(self) -> None:
        for a in (self.out_q, self.out_f, self.out_i):
            if a.flags.writeable:  # read-only, so that every view of them is
                a.setflags(write=False)

    @property
    def q(self) -> NDArray[np.float64]:
        """``(*lead, n)`` joint values."""
        return self.out_q[0] if not self.lead else self.out_q.reshape(*self.lead, self.out_q.shape[1])

    @property
    def success(self) -> NDArray[np.bool_]:
        """``lead`` True where solved (within both tolerances and the joint limits)."""
        ok = _column(self.out_i, 0, self.lead).astype(np.bool_)
        ok.setflags(write=False)
        return ok

    position_error = Attribute[Array](lambda r: _column(r.out_f, 0, r.lead), "``lead`` position errors, m.")
    orientation_error = Attribute[Array](
        lambda r: _column(r.out_f, 1, r.lead), "``lead`` orientation (or axis) errors, rad."
    )
    iterations = Attribute[IntArray](
        lambda r: _column(r.out_i, 1, r.lead), "``lead`` steps over all attempts."
    )
    attempts = Attribute[IntArray](lambda r: _column(r.out_i, 2, r.lead), "``lead`` attempts made.")

    @property
    def success_rate(self) -> float:
        """Share of targets solved, in [0, 1]."""
        return float(np.mean(self.out_i[:, 0] == 1)) if len(self.out_i) else 1.0

    def __repr__(self) -> str:
        shape = self.lead
        n = len(self.out_i)
        return (
            f"IKResult({self.method}, ee={list(self.ee)}, targets={shape or 1}, "
            f"solved={int(np.sum(self.out_i[:, 0]))}/{n}, "
            f"max position error={np.max(self.out_f[:, 0], initial=0.0):.3g} m, "
            f"max orientation error={np.max(self.out_f[:, 1], initial=0.0):.3g} rad)"
        )
