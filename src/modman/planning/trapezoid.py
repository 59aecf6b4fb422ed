"""Trapezoidal joint-space moves: every joint starts and stops together, within its limits.

Each joint ``i`` follows a symmetric trapezoidal velocity profile (a triangle when the move is too
short to reach the cruise speed) from ``q_from[i]`` to ``q_to[i]``:

- accelerate at ``a_i`` for ``t_acc[i]``, cruise at ``v_i``, decelerate at ``a_i`` for ``t_acc[i]``;
- the duration ``T`` is the same for every joint: the time-optimal one, ``max_i T_i`` with
  ``T_i = D_i / vmax_i + vmax_i / amax_i`` (or ``2 sqrt(D_i / amax_i)`` for a triangle);
- joints that could finish earlier are slowed down to finish at ``T``. Among the profiles that do,
  each joint takes the one whose acceleration time is closest to the slowest joint's, so the move
  is a straight line in joint space whenever the limits allow it (``sync="time"``, the default,
  like ruckig's phase synchronisation at infinite jerk). ``sync="phase"`` always gives the straight
  line, at the cost of a longer move when the limiting joints for speed and acceleration differ.

End points are exact: ``sample(0)`` is ``q_from`` and ``sample(T)`` is ``q_to`` bit for bit.

Defaults from the model: the speed limit is the joint's ``limits.velocity`` (the rated speed of
Table 2 at the link side) and the acceleration limit is the speed limit reached in
:data:`DEFAULT_RAMP_TIME` seconds (4.43 rad/s^2 for the large joints, 10.8 for the small ones).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.model import Model
from modman.planning._checks import (
    MAX_DURATION,
    RealNumber,
    limit_array,
    real_array,
    sample_times,
    time_grid,
)
from modman.planning.errors import PlanningError

__all__ = ["DEFAULT_RAMP_TIME", "JointTrajectory", "Sync", "joint_limits", "plan_joint_move"]

Array = NDArray[np.float64]
Sync = Literal["time", "phase"]

DEFAULT_RAMP_TIME = 1.0
"""s: default acceleration = rated speed / this. In simulation of the paper's 7-DOF arm under its
PID control, one second to full speed keeps the shoulder (up to 12 kg m^2 with the reflected rotor
inertia, and up to 125 Nm of gravity) within its 157 Nm peak torque on typical moves; half a second
saturated it on most of them."""


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """A synchronised trapezoidal move. Build it with :func:`plan_joint_move`.

    Attributes:
        q_from: ``(n,)`` start configuration.
        q_to: ``(n,)`` goal configuration.
        duration: Duration ``T`` of the move (s), the same for every joint.
        t_acc: ``(n,)`` acceleration (and deceleration) time of each joint (s); ``T / 2`` for a
            triangular profile, 0 for a joint that does not move.
        v_peak: ``(n,)`` signed cruise (peak) velocity of each joint.
        a: ``(n,)`` signed acceleration of each joint during its first phase.
        v_max: ``(n,)`` speed limits the move respects.
        a_max: ``(n,)`` acceleration limits the move respects.
        joint_names: Joint names when planned for a model, else ``None``.
    """

    q_from: Array
    q_to: Array
    duration: float
    t_acc: Array
    v_peak: Array
    a: Array
    v_max: Array
    a_max: Array
    joint_names: tuple[str, ...] | None = None

    @property
    def dof(self) -> int:
        """Number of joints ``n``."""
        return len(self.q_from)

    @property
    def is_straight(self) -> bool:
        """True when every moving joint shares one profile shape: a straight line in joint space."""
        moving = self.v_peak != 0.0
        if not moving.any():
            return True
        ta = self.t_acc[moving]
        return bool(np.allclose(ta, ta[0], rtol=1e-9, atol=1e-12))

    def sample(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Positions, velocities and accelerations at times ``t``.

        Args:
            t: Scalar or ``(T,)`` times in seconds; times outside ``[0, duration]`` give the end
                points at rest.

        Returns:
            ``(q, qd, qdd)``, each ``(n,)`` for a scalar ``t`` or ``(T, n)``.

        Raises:
            ConfigurationError: ``t`` is not finite real numbers, or has more than one axis.
        """
        tt = sample_times(t)
        ts = np.atleast_1d(tt)[:, None]
        T = self.duration
        ta, v, a = self.t_acc, self.v_peak, self.a
        q0, q1 = self.q_from, self.q_to
        tc = np.clip(ts, 0.0, T)
        rest = T - tc
        accel = tc < ta
        decel = ~accel & (rest < ta)
        q = np.where(
            accel, q0 + 0.5 * a * tc**2, np.where(decel, q1 - 0.5 * a * rest**2, q0 + v * (tc - 0.5 * ta))
        )
        qd = np.where(accel, a * tc, np.where(decel, a * rest, v))
        qdd = np.where(accel, a, np.where(decel, -a, 0.0))
        before, after = ts < 0.0, ts >= T
        q = np.where(before, q0, np.where(after, q1, q))
        qd = np.where(before | after, 0.0, qd)
        qdd = np.where(before | after, 0.0, qdd)
        if tt.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def times(self, rate_hz: RealNumber = 1000.0) -> Array:
        """``(T,)`` sample times ``k / rate_hz`` from 0 up to the first one at or after the end.

        Raises:
            ConfigurationError: ``rate_hz`` is not a positive number, or the grid would hold more
                than :data:`~modman.planning.MAX_SAMPLES` samples.
        """
        return time_grid(self.duration, rate_hz)

    def sampled(self, rate_hz: RealNumber = 1000.0) -> tuple[Array, Array, Array, Array]:
        """The move sampled on a uniform grid at ``rate_hz`` (1 kHz, the joint control rate).

        Returns:
            ``(t (T,), q (T, n), qd (T, n), qdd (T, n))``; the last sample is the first grid time at
            or after the end, where the robot rests exactly at ``q_to``.

        Raises:
            ConfigurationError: As :meth:`times`.
        """
        t = self.times(rate_hz)
        q, qd, qdd = self.sample(t)
        return t, q, qd, qdd


def joint_limits(model: Model) -> tuple[Array, Array]:
    """Default ``(v_max, a_max)`` of a model's joints: rated speed, and rated speed / ramp time.

    Raises:
        PlanningError: A joint has no velocity limit in the catalog.
    """
    v = []
    for j in model.joints:
        if j.limits.velocity is None:
            raise PlanningError(
                f"joint {j.name} has no velocity limit in the catalog: pass v_max to the planner"
            )
        v.append(j.limits.velocity)
    v_max = np.array(v, dtype=np.float64)
    return v_max, v_max / DEFAULT_RAMP_TIME


def _configuration(q: ArrayLike, name: str, model: Model | None) -> Array:
    arr = real_array(q, name)
    # one configuration, checked before the model: Model.check_q takes batches (..., n), whose
    # comparisons against the joint limits would then be ambiguous
    if arr.ndim != 1 or not np.isfinite(arr).all():
        raise ConfigurationError(f"{name} must be a 1-D array of finite joint values, got shape {arr.shape}")
    if model is not None:
        try:
            return model.check_q(arr)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{name}: {exc}") from None
    return arr


def check_within_limits(model: Model, q: Array, what: str, tol: float = 1e-9) -> None:
    """Raise :class:`PlanningError` naming the first joint of ``q (n,)`` outside its limits."""
    for k, j in enumerate(model.joints):
        if not (j.limits.lower - tol <= q[k] <= j.limits.upper + tol):
            raise PlanningError(
                f"{what}: joint {j.name} = {q[k]:.6g} is outside its limits "
                f"[{j.limits.lower:.6g}, {j.limits.upper:.6g}]"
            )


def plan_joint_move(
    q_from: ArrayLike,
    q_to: ArrayLike,
    *,
    model: Model | None = None,
    v_max: ArrayLike | None = None,
    a_max: ArrayLike | None = None,
    sync: Sync = "time",
    check_collisions: bool = True,
) -> JointTrajectory:
    """Plan a synchronised trapezoidal move from rest at ``q_from`` to rest at ``q_to``.

    Args:
        q_from: ``(n,)`` start configuration.
        q_to: ``(n,)`` goal configuration.
        model: The robot: gives the default limits, checks both ends against the joint position
            limits and (with ``check_collisions``) the path against self-collision.
        v_max: Speed limits, a scalar or ``(n,)`` (rad/s or m/s); default: the model's rated speeds.
        a_max: Acceleration limits, a scalar or ``(n,)``; default: ``v_max / DEFAULT_RAMP_TIME``.
        sync: ``"time"``: time-optimal, straight in joint space whenever the limits allow it;
            ``"phase"``: always straight, possibly slower.

    Returns:
        The :class:`JointTrajectory`.

    Raises:
        ConfigurationError: Bad shapes or limits.
        PlanningError: An end point outside the joint limits, no limits to plan with, or limits so
            small that the move would take more than :data:`~modman.planning.MAX_DURATION`.
        CollisionError: The path collides (with a model and ``check_collisions``).
    """
    if not isinstance(sync, str) or sync not in ("time", "phase"):
        raise UnknownNameError(f"unknown synchronisation {sync!r}, {one_of(('time', 'phase'))}")
    q0 = _configuration(q_from, "q_from", model)
    q1 = _configuration(q_to, "q_to", model)
    if q0.shape != q1.shape:
        raise ConfigurationError(f"q_from and q_to differ in shape: {q0.shape} and {q1.shape}")
    n = len(q0)
    if model is not None:
        check_within_limits(model, q0, "start configuration")
        check_within_limits(model, q1, "goal configuration")
    if v_max is None or a_max is None:
        if model is None:
            raise ConfigurationError("give v_max and a_max, or a model to take the joints' limits from")
        v_default, _ = joint_limits(model)
    v = limit_array(v_default if v_max is None else v_max, n, "v_max")
    a = limit_array(v / DEFAULT_RAMP_TIME if a_max is None else a_max, n, "a_max")
    _check_duration(q0, q1, v, a)

    from modman.planning._trapezoid_kernel import profiles

    t_acc, v_peak, acc = np.zeros(n), np.zeros(n), np.zeros(n)
    T = float(profiles(q0, q1, v, a, sync == "phase", t_acc, v_peak, acc))
    if T < 0.0:  # the kernel's sentinel: a phase time rounded to 0, the profile would divide by it
        raise PlanningError(
            "v_max and a_max are too far apart in scale for this move: its acceleration phase "
            "rounds to 0 s in floating point"
        )
    traj = JointTrajectory(
        q_from=_frozen(q0),
        q_to=_frozen(q1),
        duration=T,
        t_acc=_frozen(t_acc, copy=False),
        v_peak=_frozen(v_peak, copy=False),
        a=_frozen(acc, copy=False),
        v_max=_frozen(v, copy=False),
        a_max=_frozen(a, copy=False),
        joint_names=model.joint_names if model is not None else None,
    )
    if model is not None and check_collisions:
        from modman.planning.collision import DEFAULT_RESOLUTION, check_configurations

        # uniform in time: no joint moves more than its peak speed (at most twice its mean) per step
        steps = max(1, math.ceil(2.0 * float(np.abs(q1 - q0).max(initial=0.0)) / DEFAULT_RESOLUTION))
        check_configurations(model, traj.sample(np.linspace(0.0, T, steps + 1))[0], what="joint move")
    return traj


def _check_duration(q0: Array, q1: Array, v: Array, a: Array) -> None:
    """Reject limits that make the move longer than :data:`MAX_DURATION` (or overflow).

    The bound used, ``max_i max(D_i / v_i, 2 sqrt(D_i / a_i))``, never exceeds the duration: no
    joint can travel ``D_i`` faster at its speed limit, or from rest to rest at its acceleration
    limit. It is checked before the kernel, whose ``T**2`` and ``D / a`` would overflow.
    """
    # plain floats over n joints: cheaper than numpy's errstate, and an overflow to inf is what
    # the check below catches
    lower = 0.0
    for d, vi, ai in zip(np.abs(q1 - q0).tolist(), v.tolist(), a.tolist(), strict=True):
        lower = max(lower, d / vi, 2.0 * math.sqrt(d / ai))
    if not lower <= MAX_DURATION:
        raise PlanningError(
            f"the move would take at least {lower:.3g} s, more than {MAX_DURATION:g} s: "
            "v_max or a_max is too small"
        )


def _frozen(a: Array, copy: bool = True) -> Array:
    out = np.array(a, dtype=np.float64) if copy else a
    out.setflags(write=False)
    return out
