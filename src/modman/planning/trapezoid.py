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
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.model import Model
from modman.planning._checks import (
    MAX_DURATION,
    limit_array,
    real_array,
    sample_times,
)
from modman.planning._trajectory import GridSampling
from modman.planning.errors import PlanningError
from modman.typing import Array
from modman.validate import array, number

__all__ = ["DEFAULT_RAMP_TIME", "JointTrajectory", "Sync", "joint_limits", "plan_joint_move"]

Sync = Literal["time", "phase"]

DEFAULT_RAMP_TIME = 1.0
"""s: default acceleration = rated speed / this. In simulation of the paper's 7-DOF arm under its
PID control, one second to full speed keeps the shoulder (up to 12 kg m^2 with the reflected rotor
inertia, and up to 125 Nm of gravity) within its 157 Nm peak torque on typical moves; half a second
saturated it on most of them."""


@dataclass(frozen=True, eq=False)
class JointTrajectory(GridSampling):
    """A synchronised trapezoidal move. Build it with :func:`plan_joint_move`.

    The move is one read-only table, ``profile (7, n)``, whose rows are read as the attributes
    below: the compiled sampler takes it as it is, and planning builds nothing else.

    Attributes:
        profile: ``(7, n)`` read-only rows ``q_from, q_to, t_acc, v_peak, a, v_max, a_max``.
        duration: Duration ``T`` of the move (s), the same for every joint.
        joint_names: Joint names when planned for a model, else ``None``.
        q_from: ``(n,)`` start configuration.
        q_to: ``(n,)`` goal configuration.
        t_acc: ``(n,)`` acceleration (and deceleration) time of each joint (s); ``T / 2`` for a
            triangular profile, 0 for a joint that does not move.
        v_peak: ``(n,)`` signed cruise (peak) velocity of each joint.
        a: ``(n,)`` signed acceleration of each joint during its first phase.
        v_max: ``(n,)`` speed limits the move respects.
        a_max: ``(n,)`` acceleration limits the move respects.
    """

    profile: Array
    duration: float
    joint_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        # a move built by hand (the planner skips __init__, see _of): the sampler trusts the table
        profile = array(self.profile, "profile", (7, None)).copy()
        profile.setflags(write=False)
        object.__setattr__(self, "profile", profile)
        object.__setattr__(self, "duration", number(self.duration, "duration", low=0.0))

    @classmethod
    def _of(cls, profile: Array, duration: float, joint_names: tuple[str, ...] | None) -> JointTrajectory:
        """The planner's constructor: fills ``__dict__`` directly, skipping the frozen
        ``__init__``'s ``object.__setattr__`` calls, a quarter of the cost of planning a move."""
        self = object.__new__(cls)
        fields = self.__dict__
        fields["profile"] = profile
        fields["duration"] = duration
        fields["joint_names"] = joint_names
        return self

    @property
    def q_from(self) -> Array:
        """``(n,)`` start configuration."""
        return self.profile[0]

    @property
    def q_to(self) -> Array:
        """``(n,)`` goal configuration."""
        return self.profile[1]

    @property
    def t_acc(self) -> Array:
        """``(n,)`` acceleration (and deceleration) time of each joint (s)."""
        return self.profile[2]

    @property
    def v_peak(self) -> Array:
        """``(n,)`` signed cruise (peak) velocity of each joint."""
        return self.profile[3]

    @property
    def a(self) -> Array:
        """``(n,)`` signed acceleration of each joint during its first phase."""
        return self.profile[4]

    @property
    def v_max(self) -> Array:
        """``(n,)`` speed limits the move respects."""
        return self.profile[5]

    @property
    def a_max(self) -> Array:
        """``(n,)`` acceleration limits the move respects."""
        return self.profile[6]

    @property
    def dof(self) -> int:
        """Number of joints ``n``."""
        return int(self.profile.shape[1])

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
        from modman.planning._trapezoid_kernel import sample

        tt = sample_times(t)
        ts = np.atleast_1d(tt)
        rows = self.profile
        n = rows.shape[1]
        q, qd, qdd = np.empty((len(ts), n)), np.empty((len(ts), n)), np.empty((len(ts), n))
        sample(ts, rows, self.duration, q, qd, qdd)
        if tt.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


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
    try:
        # One move of float64 vectors, the control loop's call: the kernel's entry point, without
        # numba's dispatch. It checks the rest itself (equal lengths, finite positions, finite
        # positive limits, the duration bound); dtype and ndim are tested here, as it would read
        # another 8-byte dtype as float64 bits and a 2-D array as its first column. Anything else
        # (lists, scalars, None: AttributeError; the kernels not loaded yet: TypeError) and a
        # refusal take the checks below, which explain it.
        if (
            model is None
            and type(sync) is str
            and (sync == "time" or sync == "phase")
            and q_from.dtype is _F64  # type: ignore[union-attr]
            and q_to.dtype is _F64  # type: ignore[union-attr]
            and v_max.dtype is _F64  # type: ignore[union-attr]
            and a_max.dtype is _F64  # type: ignore[union-attr]
            and q_from.ndim == 1  # type: ignore[union-attr]
            and q_to.ndim == 1  # type: ignore[union-attr]
            and v_max.ndim == 1  # type: ignore[union-attr]
            and a_max.ndim == 1  # type: ignore[union-attr]
        ):
            rows = np.empty((7, q_from.shape[0]))  # type: ignore[union-attr]
            T = _plan_direct(q_from, q_to, v_max, a_max, sync == "phase", rows)
            if T >= 0.0:
                rows.setflags(write=False)
                return JointTrajectory._of(rows, T, None)
    except (AttributeError, TypeError):
        pass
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

    kernels = _kernels or _load_kernels()
    rows = np.empty((7, n))
    T = kernels.plan(q0, q1, v, a, sync == "phase", rows)
    if T == kernels.TOO_LONG:
        _too_long(q0, q1, v, a)
    if T < 0.0:  # ROUNDED_PHASE (BAD_INPUT cannot follow the checks above)
        raise PlanningError(
            "v_max and a_max are too far apart in scale for this move: its acceleration phase "
            "rounds to 0 s in floating point"
        )
    rows.setflags(write=False)
    traj = JointTrajectory._of(rows, T, model.joint_names if model is not None else None)
    if model is not None and check_collisions:
        from modman.planning.collision import DEFAULT_RESOLUTION, check_configurations

        # uniform in time: no joint moves more than its peak speed (at most twice its mean) per step
        steps = max(1, math.ceil(2.0 * float(np.abs(q1 - q0).max(initial=0.0)) / DEFAULT_RESOLUTION))
        check_configurations(model, traj.sample(np.linspace(0.0, T, steps + 1))[0], what="joint move")
    return traj


_F64 = np.dtype(np.float64)
_kernels: Any = None
_plan_direct: Any = None  # the plan kernel's entry point, set with _kernels (calling None: TypeError)


def _load_kernels() -> Any:
    """The compiled kernels, imported on first use: importing numba costs the CLI's start-up."""
    global _kernels, _plan_direct
    from modman.planning import _trapezoid_kernel

    _kernels = _trapezoid_kernel
    _plan_direct = _trapezoid_kernel.plan_direct
    return _kernels


def _too_long(q0: Array, q1: Array, v: Array, a: Array) -> None:
    """Raise the :class:`PlanningError` for a move longer than :data:`MAX_DURATION`, with the
    kernel's lower bound on its duration (see :func:`_trapezoid_kernel.plan`)."""
    with np.errstate(over="ignore", divide="ignore"):
        d = np.abs(q1 - q0)
        lower = float(np.max(np.maximum(d / v, 2.0 * np.sqrt(d / a)), initial=0.0))
    raise PlanningError(
        f"the move would take at least {lower:.3g} s, more than {MAX_DURATION:g} s: "
        "v_max or a_max is too small"
    )
