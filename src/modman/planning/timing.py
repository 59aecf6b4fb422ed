"""Time-optimal timing of a joint-space path within velocity and acceleration limits (toppra).

:func:`time_path` turns the waypoints of a :class:`~modman.planning.path.PathPlan` into a
trajectory that starts and ends at rest, traversed as fast as the joint velocity and acceleration
limits allow (TOPP-RA: Pham and Pham, "A new approach to time-optimal path parameterization based
on reachability analysis", T-RO 2018, the ``toppra`` package): the path ``q(s)`` is fixed and
only the speed along it, ``s(t)``, is chosen.

**The geometric path.** toppra needs a twice differentiable path; the planner's path is straight
segments. Each segment is divided into pieces of at most ``knot_spacing`` (rad; OUR CHOICE 0.05),
and a cubic spline through those points (toppra's ``SplineInterpolator``, not-a-knot) follows the
segments closely and rounds the corners. The samples of the timed trajectory are then checked
again, every motion between consecutive samples certified by the scene check; if one is not free
(a rounded corner cut too close to an obstacle), the knots are made 4x denser (twice), and at the
last resort each segment is timed alone, from rest to rest (exactly the certified segments).

**Why toppra and not ruckig.** ruckig is time-optimal per joint between states, but through
intermediate waypoints only in its commercial version, and its joints do not stay on the straight
line between two states (each joint follows its own profile), so its motion would leave the
certified path. toppra is time-optimal *along a given path*, which is what a collision-free path
needs, with the velocity and acceleration limits as constraints (met at its grid points, with
constant acceleration between them, ``ParametrizeConstAccel``; where the spline's corners make
the result overshoot a limit between grid points, measured at 1 kHz, it is re-run once with the
limits scaled down by the overshoot).

**The 2 degree rule.** Consecutive samples at ``rate_hz`` must be at most
:data:`MAX_SAMPLE_STEP` apart on every joint, so the velocity limits are capped at
``0.95 * MAX_SAMPLE_STEP * rate_hz`` (at 100 Hz 3.32 rad/s, below the large joints' rated
4.43 rad/s).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError
from modman.planning._checks import RealNumber, positive_number, sample_times, time_grid
from modman.planning._trajectory import GridSampling
from modman.planning.errors import PlanningError
from modman.typing import Array
from modman.validate import frozen

__all__ = ["MAX_SAMPLE_STEP", "TimedPath", "time_path"]


MAX_SAMPLE_STEP = math.radians(2.0)
"""Largest joint change between consecutive samples (rad): the issue's 2 degrees."""
DEFAULT_KNOT_SPACING = 0.05
"""Largest distance between spline knots along a segment (rad, OUR CHOICE)."""
_SPEED_MARGIN = 0.95  # of the 2-degree cap: room for toppra's between-grid-point overshoot


@dataclass(frozen=True, eq=False)
class TimedPath(GridSampling):
    """A trajectory along a path, at rest at both ends.

    Attributes:
        duration: Duration (s).
        q_from: ``(n,)`` start, exactly the path's first waypoint.
        q_to: ``(n,)`` end, exactly the path's last waypoint.
        pieces: The toppra trajectories played one after the other (one unless each segment was
            timed alone) and their start times.
        method: ``"spline"`` (one spline through the path) or ``"segments"`` (rest to rest).
    """

    duration: float
    q_from: Array
    q_to: Array
    pieces: tuple[tuple[float, Any], ...]
    method: str

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.q_from.shape[0])

    def sample(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """``(q, qd, qdd)`` at times ``t`` (scalar -> ``(n,)``, ``(T,)`` -> ``(T, n)``); at rest at
        the end points outside ``[0, duration]``, which are met exactly."""
        tt = sample_times(t)
        ts = np.atleast_1d(tt)
        n = self.dof
        q = np.empty((len(ts), n))
        qd = np.zeros((len(ts), n))
        qdd = np.zeros((len(ts), n))
        for i, (t0, traj) in enumerate(self.pieces):
            t1 = self.pieces[i + 1][0] if i + 1 < len(self.pieces) else self.duration
            inside = (ts >= t0) & ((ts < t1) if i + 1 < len(self.pieces) else (ts <= t1))
            if inside.any():
                local = np.clip(ts[inside] - t0, 0.0, traj.duration)
                q[inside] = traj(local)
                qd[inside] = traj(local, 1)
                qdd[inside] = traj(local, 2)
        q[ts <= 0.0] = self.q_from
        q[ts >= self.duration] = self.q_to
        for arr in (qd, qdd):
            arr[(ts <= 0.0) | (ts >= self.duration)] = 0.0
        if tt.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


def _toppra(waypoints: Array, v: Array, a: Array, spacing: float) -> Any:
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    dense = [waypoints[0]]
    for p, q in itertools.pairwise(waypoints):
        pieces = max(1, math.ceil(float(np.linalg.norm(q - p)) / spacing))
        for k in range(1, pieces + 1):
            dense.append(p + (q - p) * (k / pieces))
    pts = np.array(dense)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if len(pts) == 2:  # a straight line: the spline through its two ends is that line
        pts = np.array([pts[0], 0.5 * (pts[0] + pts[1]), pts[1]])
        s = np.array([0.0, 0.5 * s[-1], s[-1]])
    path = ta.SplineInterpolator(s, pts)
    grid = np.linspace(0.0, s[-1], max(100, min(2000, 4 * len(pts))))
    instance = algo.TOPPRA(
        [constraint.JointVelocityConstraint(np.stack([-v, v], axis=1)),
         constraint.JointAccelerationConstraint(np.stack([-a, a], axis=1))],
        path,
        gridpoints=grid,
        parametrizer="ParametrizeConstAccel",
    )  # fmt: skip
    traj = instance.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise PlanningError("toppra found no time parametrisation of the path within the limits")
    return traj


def time_path(
    waypoints: ArrayLike,
    v_max: ArrayLike,
    a_max: ArrayLike,
    *,
    rate_hz: RealNumber = 100.0,
    checker: Any = None,
    knot_spacing: RealNumber = DEFAULT_KNOT_SPACING,
) -> TimedPath:
    """The time-optimal trajectory along ``waypoints`` (module docstring), at rest at both ends.

    Args:
        waypoints: ``(k, n)``, k >= 2, of a free path.
        v_max: ``(n,)`` joint speed limits (> 0), capped by the 2-degree rule at ``rate_hz``.
        a_max: ``(n,)`` joint acceleration limits (> 0).
        rate_hz: The sampling rate the trajectory is for (Hz).
        checker: A :class:`~modman.planning.scene_collision.SceneCollision`: the samples at
            ``rate_hz`` are certified against it (with the fallbacks of the module docstring);
            ``None``: no check.
        knot_spacing: Knot spacing of the spline along each segment (rad).

    Raises:
        ConfigurationError: Bad shapes or limits.
        PlanningError: toppra finds no parametrisation, or even the segment-by-segment timing
            leaves a sample step that is not free.
    """
    W = np.asarray(waypoints, dtype=np.float64)
    if W.ndim != 2 or len(W) < 2 or not np.all(np.isfinite(W)):
        raise ConfigurationError(f"waypoints must be a finite (k, n) array with k >= 2, got shape {W.shape}")
    n = W.shape[1]
    v = np.broadcast_to(np.asarray(v_max, dtype=np.float64), (n,)).copy()
    a = np.broadcast_to(np.asarray(a_max, dtype=np.float64), (n,)).copy()
    if not (np.all(np.isfinite(v)) and np.all(v > 0) and np.all(np.isfinite(a)) and np.all(a > 0)):
        raise ConfigurationError("v_max and a_max must be positive finite numbers per joint")
    rate = positive_number(rate_hz, "rate_hz")
    spacing = positive_number(knot_spacing, "knot_spacing")
    v = np.minimum(v, _SPEED_MARGIN * MAX_SAMPLE_STEP * rate)
    # consecutive duplicates would give a zero-length spline piece
    keep = np.concatenate([[True], np.linalg.norm(np.diff(W, axis=0), axis=1) > 1e-12])
    W = W[keep]
    if len(W) == 1:
        return TimedPath(0.0, frozen(W[0]), frozen(W[0]), (), "spline")
    for attempt in range(3):
        traj = _toppra(W, v, a, spacing / 4**attempt)
        # toppra meets the limits at its grid points; between them (at the spline's corners)
        # speed and acceleration may overshoot by a few %: one re-run with the limits scaled down
        over = _overshoot(traj, v, a)
        if over > 1.0 + 1e-6:
            traj = _toppra(W, v / over, a / over, spacing / 4**attempt)
        timed = TimedPath(float(traj.duration), frozen(W[0]), frozen(W[-1]), ((0.0, traj),), "spline")
        if _acceptable(timed, rate, checker):
            return timed
    pieces = []
    t0 = 0.0
    for p, q in itertools.pairwise(W):
        traj = _toppra(np.stack([p, q]), v, a, spacing)
        pieces.append((t0, traj))
        t0 += float(traj.duration)
    timed = TimedPath(t0, frozen(W[0]), frozen(W[-1]), tuple(pieces), "segments")
    if not _acceptable(timed, rate, checker):
        raise PlanningError("the timed path's samples are not collision-free, even segment by segment")
    return timed


def _overshoot(traj: Any, v: Array, a: Array) -> float:
    """The largest ratio of speed or acceleration to its limit, on a fine time grid."""
    t = np.linspace(0.0, float(traj.duration), max(200, int(traj.duration * 1000)))
    return float(max(np.max(np.abs(traj(t, 1)) / v), np.max(np.abs(traj(t, 2)) / a)))


def _acceptable(timed: TimedPath, rate: float, checker: Any) -> bool:
    """The samples at ``rate`` are at most 2 degrees apart, and (with a checker) every motion
    between consecutive samples is free."""
    q = timed.sample(time_grid(timed.duration, rate))[0]
    if np.max(np.abs(np.diff(q, axis=0)), initial=0.0) > MAX_SAMPLE_STEP:
        return False
    if checker is None:
        return True
    return bool(np.all(checker.motion_free(q[:-1], q[1:])))
