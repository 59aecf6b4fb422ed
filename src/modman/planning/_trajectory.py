"""What every joint trajectory offers on top of its own ``sample``: the uniform time grid.

:class:`~modman.planning.trapezoid.JointTrajectory` and
:class:`~modman.planning.hermite.HermiteTrajectory` (and the simulator's sampled plans) share one
interface, ``duration``, ``dof``, ``sample(t) -> (q, qd, qdd)``, ``times(rate_hz)`` and
``sampled(rate_hz)``; the parts that do not depend on how a trajectory is stored are written here
once, as mixins of those frozen dataclasses.
"""

from __future__ import annotations

from typing import Protocol

from numpy.typing import ArrayLike

from modman.planning._checks import RealNumber, time_grid
from modman.typing import Array

__all__ = ["GridSampling", "KnotArrays"]


class _Sampler(Protocol):
    @property
    def duration(self) -> float: ...

    def sample(self, t: ArrayLike) -> tuple[Array, Array, Array]: ...


class _Knots(Protocol):
    @property
    def t(self) -> Array: ...

    @property
    def q(self) -> Array: ...


class GridSampling:
    """``times`` and ``sampled`` for a trajectory with ``duration`` and ``sample``."""

    __slots__ = ()

    def times(self: _Sampler, rate_hz: RealNumber = 1000.0) -> Array:
        """``(T,)`` sample times ``k / rate_hz`` from 0 up to the first one at or after the end.

        Raises:
            ConfigurationError: ``rate_hz`` is not a positive number, or the grid would hold more
                than :data:`~modman.planning.MAX_SAMPLES` samples.
        """
        return time_grid(self.duration, rate_hz)

    def sampled(self: _Sampler, rate_hz: RealNumber = 1000.0) -> tuple[Array, Array, Array, Array]:
        """The trajectory sampled on a uniform grid at ``rate_hz`` (1 kHz, the joint control rate).

        Returns:
            ``(t (T,), q (T, n), qd (T, n), qdd (T, n))``; the last sample is the first grid time at
            or after the end, where the robot rests exactly at its final configuration.

        Raises:
            ConfigurationError: As :meth:`times`.
        """
        t = time_grid(self.duration, rate_hz)
        q, qd, qdd = self.sample(t)
        return t, q, qd, qdd


class KnotArrays:
    """``duration`` and ``dof`` of a trajectory stored as times ``t (K,)`` and positions ``q (K, n)``."""

    __slots__ = ()

    @property
    def duration(self: _Knots) -> float:
        """Duration (s): the last time ``t[-1]`` (the first is 0)."""
        return float(self.t[-1])

    @property
    def dof(self: _Knots) -> int:
        """Number of joints."""
        return int(self.q.shape[1])
