"""Joint trajectories through timed knots: piecewise cubic Hermite in positions and velocities.

The interface is :class:`~modman.planning.trapezoid.JointTrajectory`'s: ``duration``,
``sample(t) -> (q, qd, qdd)`` and ``sampled(rate_hz)``, so controllers and simulators take either.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError
from modman.planning._checks import real_array, sample_times
from modman.planning._trajectory import GridSampling, KnotArrays
from modman.typing import Array

__all__ = ["HermiteTrajectory"]


@dataclass(frozen=True, eq=False)
class HermiteTrajectory(KnotArrays, GridSampling):
    """A joint trajectory through knots ``(t_k, q_k, qd_k)``, C1, cubic between knots.

    Attributes:
        t: ``(K,)`` strictly increasing knot times, ``t[0] == 0``.
        q: ``(K, n)`` positions at the knots.
        qd: ``(K, n)`` velocities at the knots.
        joint_names: Joint names, or ``None``.
    """

    t: Array
    q: Array
    qd: Array
    joint_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        t = real_array(self.t, "knot times t")
        q = real_array(self.q, "knot positions q")
        qd = real_array(self.qd, "knot velocities qd")
        if t.ndim != 1 or len(t) < 2 or q.ndim != 2 or q.shape[0] != len(t) or qd.shape != q.shape:
            raise ConfigurationError(
                f"knots must be t (K,), q (K, n), qd (K, n) with K >= 2, got shapes {t.shape}, "
                f"{q.shape}, {qd.shape}"
            )
        if not (np.isfinite(t).all() and np.isfinite(q).all() and np.isfinite(qd).all()):
            raise ConfigurationError("knots must be finite numbers (no NaN or inf)")
        if t[0] != 0.0 or not np.all(np.diff(t) > 0):
            raise ConfigurationError("knot times must start at 0 and increase strictly")
        for name, arr in (("t", t), ("q", q), ("qd", qd)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def q_from(self) -> Array:
        """``(n,)`` start configuration."""
        return self.q[0]

    @property
    def q_to(self) -> Array:
        """``(n,)`` final configuration."""
        return self.q[-1]

    def sample(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """``(q, qd, qdd)`` at times ``t`` (scalar -> ``(n,)``, ``(T,)`` -> ``(T, n)``).

        Outside ``[0, duration]`` the trajectory rests at its end points.

        Raises:
            ConfigurationError: ``t`` is not finite real numbers, or has more than one axis.
        """
        from modman.planning._hermite_kernel import sample

        tt = sample_times(t)
        ts = np.atleast_1d(tt)
        knots = self.t
        seg = np.clip(np.searchsorted(knots, ts, side="right") - 1, 0, len(knots) - 2)
        shape = (len(ts), self.q.shape[1])
        q, qd, qdd = np.empty(shape), np.empty(shape), np.empty(shape)
        sample(knots, self.q, self.qd, ts, seg, q, qd, qdd)
        if tt.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd
