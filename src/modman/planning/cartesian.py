"""Cartesian (task-space) paths: B-spline through waypoints, IK along it, timing within the limits.

The path starts at the end-effector pose of ``q_start`` and passes through the waypoints:

- **position**: an interpolating B-spline (cubic from 4 points on; ``scipy.interpolate``) over the
  chord length of the poses, so collinear waypoints give a straight line;
- **orientation**: ``"constant"`` keeps the start orientation (the paper's Fig. 12 experiment),
  ``"slerp"`` interpolates between the waypoints' orientations along the same parameter;
- **IK**: the path is sampled every ``step`` (1 mm, or 1 mm-equivalent of rotation) and each sample
  solved by Newton steps ``dq = J^+ e`` seeded with the previous solution, ``J^+`` the
  Moore-Penrose pseudo-inverse of the task Jacobian (from :func:`modman.jacobian`): the
  minimum-norm solution of the 6x7 case for a redundant arm;
- **checks**, stopping with a :class:`~modman.planning.errors.PlanningError` that says where along
  the path (never a jump): the task Jacobian's smallest singular value falling below
  ``min_singular`` (approaching a singularity), a joint leaving its limits, a joint step larger than
  ``max_joint_step`` between samples, IK not converging, and self-collision;
- **timing**: the path speed is the largest that keeps the tool within ``speed`` (m/s) and
  ``angular_speed`` (rad/s) and every joint within 95 % of its velocity limit, from rest to rest,
  with the path acceleration bounded by ``acceleration`` and by the joints' acceleration limits
  along the path tangent (the curvature terms are not bounded; the maximum joint acceleration is
  reported). The joint trajectory is a cubic Hermite through the samples.

The plan reports the path deviation (mm) and orientation error (rad) of the executed joint
trajectory, evaluated by forward kinematics at 1 kHz against the reference pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import so3
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.kinematics import forward_kinematics
from modman.model import Model
from modman.planning._checks import MAX_DURATION, RealNumber, limit_array, positive_number, real_array
from modman.planning.errors import CollisionError, PlanningError
from modman.planning.hermite import HermiteTrajectory
from modman.planning.trapezoid import check_within_limits, joint_limits

__all__ = [
    "MAX_PATH_LENGTH",
    "MAX_PATH_SAMPLES",
    "ROTATION_LENGTH",
    "CartesianPath",
    "CartesianPlan",
    "OrientationMode",
    "plan_cartesian",
]

Array = NDArray[np.float64]
OrientationMode = Literal["constant", "slerp"]
Task = Literal["pose", "position"]

ROTATION_LENGTH = 0.1
"""m per rad: how rotation counts in the path parameter (1 rad of rotation weighs as 0.1 m)."""
MAX_PATH_LENGTH = 200.0
"""m: the longest path parameter accepted (position plus :data:`ROTATION_LENGTH` per radian), far
beyond any arm's reach; it bounds the arc-length table (an entry every 0.2 mm) at 1e6 entries."""
MAX_PATH_SAMPLES = 1_000_000
"""The most IK samples along a path (``length / step``): 1 km at the default 1 mm ``step``."""
_VELOCITY_MARGIN = 0.95  # of the joint speed limits: the Hermite interpolation may overshoot a little
_IK_TOL = 1e-10  # m and rad
_IK_ITERATIONS = 25


@dataclass(frozen=True, eq=False)
class CartesianPath:
    """The geometric path: pose as a function of the path parameter ``s`` in ``[0, length]``.

    ``s`` is the arc length of ``(p, ROTATION_LENGTH * rotation)``: metres of travel, plus
    :data:`ROTATION_LENGTH` metres per radian of rotation.

    Attributes:
        points: ``(m, 3)`` positions the path passes through (start pose first).
        rotations: ``(m, 3, 3)`` orientations at those points.
        knots: ``(m,)`` spline parameter of each point (chord length).
        orientation: ``"constant"`` or ``"slerp"``.
    """

    points: Array
    rotations: Array
    knots: Array
    orientation: OrientationMode
    _spline: Any
    _slerp: Any
    _u_of_s: tuple[Array, Array]

    @classmethod
    def through(cls, points: Array, rotations: Array, orientation: OrientationMode) -> CartesianPath:
        """The path through ``points (m, 3)`` with ``rotations (m, 3, 3)``.

        Raises:
            ConfigurationError: Two consecutive points coincide, or the path is longer than
                :data:`MAX_PATH_LENGTH`.
        """
        from scipy.interpolate import make_interp_spline
        from scipy.spatial.transform import Rotation, Slerp

        m = len(points)
        dp = np.linalg.norm(np.diff(points, axis=0), axis=1)
        rel = np.einsum("kji,kjl->kil", rotations[:-1], rotations[1:])
        dth = np.linalg.norm(so3.log(rel), axis=1)
        chord = np.hypot(dp, ROTATION_LENGTH * dth)
        for k in np.flatnonzero(chord < 1e-9):
            raise ConfigurationError(f"waypoints {k} and {k + 1} (counting the start as 0) coincide")
        knots = np.concatenate([[0.0], np.cumsum(chord)])
        if not knots[-1] <= MAX_PATH_LENGTH:  # also inf: the table below would not fit in memory
            raise ConfigurationError(
                f"the path through the waypoints is {knots[-1]:.4g} m long (rotation counted at "
                f"{ROTATION_LENGTH:g} m/rad), more than {MAX_PATH_LENGTH:g} m"
            )
        spline = make_interp_spline(knots, points, k=min(3, m - 1), axis=0)
        slerp = Slerp(knots, Rotation.from_matrix(rotations)) if orientation == "slerp" else None
        # arc length of the spline, tabulated densely enough for interpolation to sub-micrometre
        u = np.linspace(0.0, knots[-1], max(200, int(knots[-1] / 2e-4)) + 1)
        dp_du = spline(u, 1)
        speed = np.linalg.norm(dp_du, axis=1)
        if slerp is not None:  # slerp turns at a constant rate per segment: add it in quadrature
            seg = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, m - 2)
            speed = np.hypot(speed, ROTATION_LENGTH * dth[seg] / chord[seg])
        s = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 * np.diff(u))])
        return cls(
            points=points,
            rotations=rotations,
            knots=knots,
            orientation=orientation,
            _spline=spline,
            _slerp=slerp,
            _u_of_s=(s, u),
        )

    @property
    def length(self) -> float:
        """Length of the path parameter ``s`` (m)."""
        return float(self._u_of_s[0][-1])

    def u(self, s: ArrayLike) -> Array:
        """Spline parameter at path parameters ``s``."""
        table_s, table_u = self._u_of_s
        return np.interp(np.asarray(s, dtype=np.float64), table_s, table_u)  # type: ignore[no-any-return]

    def poses(self, s: ArrayLike) -> tuple[Array, Array]:
        """``(p (..., 3), R (..., 3, 3))`` at path parameters ``s``."""
        u = self.u(s)
        p = self._spline(u)
        if self._slerp is None:
            R = np.broadcast_to(self.rotations[0], (*np.shape(u), 3, 3)).copy()
        else:
            R = self._slerp(np.clip(u, 0.0, self.knots[-1])).as_matrix().reshape(*np.shape(u), 3, 3)
        return p, R

    def segment(self, s: float) -> int:
        """Index of the waypoint a path parameter comes after (0: the start)."""
        return int(np.searchsorted(self.knots, self.u(s), side="right") - 1)


@dataclass(frozen=True, eq=False)
class CartesianPlan:
    """A timed Cartesian path with its joint trajectory and its accuracy.

    Attributes:
        model: The robot.
        ee: End-effector index.
        path: The geometric path.
        trajectory: The joint trajectory (``duration``, ``sample``, ``sampled``).
        s: ``(K,)`` path parameter of the IK samples (m).
        s_dot: ``(K,)`` path speed at the samples (m/s).
        q: ``(K, n)`` IK solutions at the samples.
        min_singular: Smallest singular value of the task Jacobian along the path (m/rad).
        max_deviation_mm: Largest distance between the executed and the reference position (mm),
            at 1 kHz.
        mean_deviation_mm: Mean of that distance (mm).
        max_orientation_error: Largest angle between executed and reference orientation (rad).
        max_joint_speed_ratio: Largest ``|qd| / v_max`` over the joints at 1 kHz.
        max_joint_accel: ``(n,)`` largest ``|qdd|`` per joint at 1 kHz.
        position_length: Length travelled by the tool (m).
    """

    model: Model
    ee: int
    path: CartesianPath
    trajectory: HermiteTrajectory
    s: Array
    s_dot: Array
    q: Array
    min_singular: float
    max_deviation_mm: float
    mean_deviation_mm: float
    max_orientation_error: float
    max_joint_speed_ratio: float
    max_joint_accel: Array
    position_length: float

    @property
    def duration(self) -> float:
        """Duration (s)."""
        return self.trajectory.duration

    def sample(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Joint ``(q, qd, qdd)`` at times ``t`` (see :meth:`HermiteTrajectory.sample`)."""
        return self.trajectory.sample(t)

    def sampled(self, rate_hz: RealNumber = 1000.0) -> tuple[Array, Array, Array, Array]:
        """Joint samples ``(t, q, qd, qdd)`` at ``rate_hz``."""
        return self.trajectory.sampled(rate_hz)


def _rotations(R0: Array, count: int, orientations: ArrayLike | None, mode: str) -> Array:
    if mode == "constant":
        if orientations is not None:
            raise ConfigurationError(
                "orientation='constant' keeps the start orientation: give no waypoint orientations, "
                "or use orientation='slerp'"
            )
        return np.broadcast_to(R0, (count + 1, 3, 3)).copy()
    if orientations is None:
        raise ConfigurationError("orientation='slerp' needs an orientation for every waypoint")
    arr = real_array(orientations, "orientations")
    if arr.shape == (count, 4):
        norms = np.linalg.norm(arr, axis=1)
        if not np.all(np.abs(norms - 1.0) < 1e-6):
            raise ConfigurationError("waypoint quaternions (w, x, y, z) must have unit length")
        arr = so3.from_quaternion(arr)
    if arr.shape != (count, 3, 3) or not np.all(np.isfinite(arr)):
        raise ConfigurationError(
            f"orientations must be ({count}, 3, 3) rotation matrices or ({count}, 4) quaternions, "
            f"got shape {arr.shape}"
        )
    ortho = np.einsum("kji,kjl->kil", arr, arr)
    if not (np.allclose(ortho, np.eye(3), atol=1e-6) and np.allclose(np.linalg.det(arr), 1.0, atol=1e-6)):
        raise ConfigurationError("waypoint orientations must be rotation matrices")
    return np.concatenate([R0[None], arr])


def plan_cartesian(
    model: Model,
    q_start: ArrayLike,
    waypoints: ArrayLike,
    *,
    orientations: ArrayLike | None = None,
    orientation: OrientationMode = "constant",
    ee: str | int = 0,
    task: Task = "pose",
    speed: RealNumber = 0.1,
    acceleration: RealNumber = 0.5,
    angular_speed: RealNumber = 1.0,
    step: RealNumber = 1e-3,
    v_max: ArrayLike | None = None,
    a_max: ArrayLike | None = None,
    min_singular: RealNumber = 0.005,
    max_joint_step: RealNumber = 0.05,
    check_collisions: bool = True,
    rate_hz: RealNumber = 1000.0,
) -> CartesianPlan:
    """Plan a Cartesian path from the pose of ``q_start`` through ``waypoints``.

    Args:
        model: The robot.
        q_start: ``(n,)`` configuration where the path starts.
        waypoints: ``(k, 3)`` positions in the world frame (m) after the start.
        orientations: With ``orientation="slerp"``: ``(k, 3, 3)`` rotations or ``(k, 4)``
            quaternions ``(w, x, y, z)`` of the waypoints.
        orientation: ``"constant"`` (the start orientation throughout) or ``"slerp"``.
        ee: End effector (name or index).
        task: ``"pose"`` (position and orientation, needs 6 DOF) or ``"position"`` only.
        speed: Tool speed limit (m/s).
        acceleration: Tool acceleration limit along the path (m/s^2).
        angular_speed: Tool angular speed limit (rad/s).
        step: Path sampling for the IK (m of the path parameter).
        v_max: Joint speed limits, default the rated speeds.
        a_max: Joint acceleration limits; default: the rated speed / ramp time of
            :func:`~modman.planning.joint_limits`, whatever ``v_max`` is.
        min_singular: Stop before the task Jacobian's smallest singular value (orientation rows
            scaled by :data:`ROTATION_LENGTH`, m/rad) falls below this.
        max_joint_step: Stop where a joint would move more than this (rad) between samples.
        check_collisions: Reject a path that makes the robot collide with itself.
        rate_hz: Rate at which the executed trajectory's accuracy is evaluated.

    Returns:
        The :class:`CartesianPlan`.

    Raises:
        ConfigurationError: Bad arguments (shapes, limits, coinciding waypoints, a path longer than
            :data:`MAX_PATH_LENGTH` or sampled at more than :data:`MAX_PATH_SAMPLES` points).
        PlanningError: The path is infeasible (singularity, joint limit, IK); the message says
            where along the path. Or the limits are so low that it would take longer than
            :data:`~modman.planning.MAX_DURATION`.
        CollisionError: The path makes the robot collide with itself.
    """
    if not isinstance(orientation, str) or orientation not in ("constant", "slerp"):
        raise UnknownNameError(f"unknown orientation mode {orientation!r}, {one_of(('constant', 'slerp'))}")
    if not isinstance(task, str) or task not in ("pose", "position"):
        raise UnknownNameError(f"unknown task {task!r}, {one_of(('pose', 'position'))}")
    speed = positive_number(speed, "speed")
    acceleration = positive_number(acceleration, "acceleration")
    angular_speed = positive_number(angular_speed, "angular_speed")
    step = positive_number(step, "step")
    min_singular = positive_number(min_singular, "min_singular")
    max_joint_step = positive_number(max_joint_step, "max_joint_step")
    rate_hz = positive_number(rate_hz, "rate_hz")
    e = model.ee_index(ee)
    if task == "pose" and model.dof < 6:
        raise ConfigurationError(
            f"a {model.dof}-DOF arm cannot follow a pose path: use task='position' (position only)"
        )
    q0 = model.check_q(q_start)
    if q0.shape != (model.dof,):
        raise ConfigurationError(f"q_start must have shape ({model.dof},), got {q0.shape}")
    check_within_limits(model, q0, "start configuration")
    pts = real_array(waypoints, "waypoints")
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
        raise ConfigurationError(
            f"waypoints must be a (k, 3) array of finite positions, got shape {pts.shape}"
        )
    # the catalog's limits only when needed: a joint without one is fine if the caller gives both
    v_default, a_default = joint_limits(model) if v_max is None or a_max is None else (v_max, a_max)
    v_lim = limit_array(v_default if v_max is None else v_max, model.dof, "v_max")
    a_lim = limit_array(a_default if a_max is None else a_max, model.dof, "a_max")

    T0 = forward_kinematics(model, q0, backend="numpy")[e]
    rotations = _rotations(T0[:3, :3], len(pts), orientations, orientation)
    points = np.concatenate([T0[None, :3, 3], pts])
    path = CartesianPath.through(points, rotations, orientation)

    intervals = path.length / step  # compared first: a tiny step would allocate terabytes
    if not intervals <= MAX_PATH_SAMPLES - 1:
        raise ConfigurationError(
            f"step={step:g} m would sample the {path.length:.4g} m path at {intervals:.3g} points, "
            f"more than {MAX_PATH_SAMPLES}: increase step"
        )
    K = max(2, math.ceil(intervals) + 1)
    s = np.linspace(0.0, path.length, K)
    p_ref, R_ref = path.poses(s)
    q, sigma = _ik_along(model, e, q0, s, p_ref, R_ref, path, task, min_singular, max_joint_step)

    position_length = float(np.sum(np.linalg.norm(np.diff(p_ref, axis=0), axis=1)))
    if check_collisions:
        from modman.planning.collision import collision_model

        hit = np.flatnonzero(collision_model(model).in_collision(q))
        if len(hit):
            k = int(hit[0])
            a, b, _ = collision_model(model).colliding(q[k])[0]
            raise CollisionError(f"{_where(path, s[k], position_length, s)}: {a} and {b} collide")

    s_dot, t = _timing(q, s, p_ref, R_ref, v_lim, a_lim, speed, acceleration, angular_speed)
    if not t[-1] <= MAX_DURATION:  # also inf or NaN, from speeds that underflow to 0
        raise PlanningError(
            f"the path would take {t[-1]:.3g} s, more than {MAX_DURATION:g} s: speed, acceleration, "
            "angular_speed, v_max or a_max is too small"
        )
    dq_ds = np.gradient(q, s, axis=0, edge_order=2)
    qd = dq_ds * s_dot[:, None]
    qd[0] = qd[-1] = 0.0
    traj = HermiteTrajectory(t=t, q=q, qd=qd, joint_names=model.joint_names)

    # accuracy of what is executed: FK of the interpolated joints against the reference pose at the
    # interpolated path parameter, at the control rate
    from scipy.interpolate import CubicHermiteSpline

    tt = traj.times(rate_hz)
    s_of_t = CubicHermiteSpline(t, s, s_dot)(np.clip(tt, 0.0, t[-1]))
    qs, qds, qdds = traj.sample(tt)
    T_exec = forward_kinematics(model, qs)[:, e]
    p_at, R_at = path.poses(s_of_t)
    dev = np.linalg.norm(T_exec[:, :3, 3] - p_at, axis=1)
    rel = np.einsum("kji,kjl->kil", R_at, T_exec[:, :3, :3])
    ang = np.linalg.norm(so3.log(rel), axis=1)
    return CartesianPlan(
        model=model,
        ee=e,
        path=path,
        trajectory=traj,
        s=s,
        s_dot=s_dot,
        q=q,
        min_singular=float(sigma.min()),
        max_deviation_mm=float(dev.max() * 1000.0),
        mean_deviation_mm=float(dev.mean() * 1000.0),
        max_orientation_error=float(ang.max()),
        max_joint_speed_ratio=float(np.max(np.abs(qds) / v_lim)),
        max_joint_accel=np.abs(qdds).max(axis=0),
        position_length=position_length,
    )


def _where(path: CartesianPath, s_k: float, position_length: float, s: Array) -> str:
    along = position_length * s_k / path.length if path.length > 0 else 0.0
    return (
        f"Cartesian path infeasible at {along:.3f} m of {position_length:.3f} m "
        f"(s = {s_k:.4f} of {path.length:.4f}, after waypoint {path.segment(s_k)})"
    )


def _ik_along(
    model: Model,
    e: int,
    q0: Array,
    s: Array,
    p_ref: Array,
    R_ref: Array,
    path: CartesianPath,
    task: Task,
    min_singular: float,
    max_joint_step: float,
) -> tuple[Array, Array]:
    """Newton IK at every path sample, seeded with the previous one: ``(q (K, n), sigma_min (K,))``.

    Runs the compiled kernel :func:`modman.planning._ik_path.ik_path` and turns its status into a
    :class:`PlanningError` that says where along the path and why.
    """
    from modman.planning._ik_path import ik_path

    K, n = len(s), model.dof
    q = np.zeros((K, n))
    sigma = np.zeros(K)
    tree = model.tree
    status, k, j, value = ik_path(
        np.ascontiguousarray(q0),
        tree.idx,
        tree.Cs,
        len(model.end_effectors),
        e,
        np.ascontiguousarray(p_ref),
        np.ascontiguousarray(R_ref),
        model.lower,
        model.upper,
        task == "position",
        ROTATION_LENGTH,
        _IK_TOL,
        _IK_ITERATIONS,
        min_singular,
        max_joint_step,
        q,
        sigma,
    )
    if status == 0:
        return q, sigma
    position_length = float(np.sum(np.linalg.norm(np.diff(p_ref, axis=0), axis=1)))
    where = _where(path, float(s[k]), position_length, s)
    if status == 1:
        reason = (
            f"the arm comes too close to a singularity (smallest singular value of the task Jacobian "
            f"{value:.4g} m/rad < {min_singular:g})"
        )
    elif status == 2:
        reason = f"inverse kinematics did not converge (residual {value:.3g})"
    elif status == 3:
        lim = model.joints[j].limits
        reason = (
            f"joint {model.joints[j].name} would reach {value:.4f}, outside its limits "
            f"[{lim.lower:.4f}, {lim.upper:.4f}]"
        )
    else:
        reason = (
            f"joint {model.joints[j].name} would jump by {value:.4f} rad between samples "
            f"(> {max_joint_step:g}): near a singularity"
        )
    raise PlanningError(f"{where}: {reason}")


def _timing(
    q: Array,
    s: Array,
    p_ref: Array,
    R_ref: Array,
    v_lim: Array,
    a_lim: Array,
    speed: float,
    acceleration: float,
    angular_speed: float,
) -> tuple[Array, Array]:
    """Path speed ``s_dot (K,)`` and times ``t (K,)``: rest to rest within the limits."""
    dq = np.abs(np.gradient(q, s, axis=0, edge_order=2))  # (K, n) |dq/ds|
    dp = np.linalg.norm(np.gradient(p_ref, s, axis=0, edge_order=2), axis=1)
    rel = np.einsum("kji,kjl->kil", R_ref[:-1], R_ref[1:])
    dth_seg = np.linalg.norm(so3.log(rel), axis=1) / np.diff(s)
    dth = np.concatenate([dth_seg[:1], np.maximum(dth_seg[1:], dth_seg[:-1]), dth_seg[-1:]])
    tiny = 1e-12
    cap = np.full(len(s), np.inf)
    cap = np.minimum(cap, speed / np.maximum(dp, tiny))
    cap = np.minimum(cap, angular_speed / np.maximum(dth, tiny))
    cap = np.minimum(cap, np.min(_VELOCITY_MARGIN * v_lim / np.maximum(dq, tiny), axis=1))
    acc = np.minimum(acceleration / np.maximum(dp, tiny), np.min(a_lim / np.maximum(dq, tiny), axis=1))
    ds = np.diff(s)
    v = cap.copy()
    v[0] = v[-1] = 0.0
    for k in range(1, len(s)):  # forward: accelerate from rest
        v[k] = min(v[k], math.sqrt(v[k - 1] ** 2 + 2.0 * min(acc[k - 1], acc[k]) * ds[k - 1]))
    for k in range(len(s) - 2, -1, -1):  # backward: brake to rest
        v[k] = min(v[k], math.sqrt(v[k + 1] ** 2 + 2.0 * min(acc[k], acc[k + 1]) * ds[k]))
    with np.errstate(divide="ignore", over="ignore"):  # inf: the caller rejects such a duration
        dt = 2.0 * ds / (v[1:] + v[:-1])
    return v, np.concatenate([[0.0], np.cumsum(dt)])
