"""Cartesian (task-space) paths: B-spline through waypoints, IK along it, timing within the limits.

The path starts at the end-effector pose of ``q_start`` and passes through the waypoints:

- **position**: an interpolating B-spline (cubic from 4 points on; ``scipy.interpolate``) over the
  chord length of the poses, so collinear waypoints give a straight line;
- **orientation**: without waypoint orientations the start orientation is kept (``"constant"``,
  the paper's Fig. 12 experiment); with them it is interpolated between the waypoints'
  orientations along the same parameter (``"slerp"``);
- **IK**: the path is sampled every ``step`` (1 mm, or 1 mm-equivalent of rotation) and each sample
  solved by Newton steps ``dq = J^+ e`` seeded with the previous solution, ``J^+`` the
  Moore-Penrose pseudo-inverse of the task Jacobian (the space Jacobian of the compiled
  kinematics, at the tool point): the minimum-norm solution of the 6x7 case for a redundant arm.
  All samples are solved in one compiled call (:mod:`modman.planning._ik_path`);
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
trajectory, evaluated by forward kinematics at 1 kHz against the reference pose when first read.

The options (tool limits, sampling, checks) are one validated value, :class:`CartesianOptions`,
whose defaults are the planner's defaults everywhere (the CLI and the waypoint files read them).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike

from modman import so3
from modman.errors import ConfigurationError
from modman.kinematics import forward_kinematics
from modman.model import Model
from modman.planning._checks import MAX_DURATION, RealNumber, limit_array, real_array, time_grid
from modman.planning.errors import CollisionError, PlanningError
from modman.planning.hermite import HermiteTrajectory
from modman.planning.trapezoid import check_within_limits, joint_limits
from modman.typing import Array
from modman.validate import array, boolean, choice, is_integer, number, shown, unit_quaternion

__all__ = [
    "MAX_PATH_LENGTH",
    "MAX_PATH_SAMPLES",
    "ROTATION_LENGTH",
    "CartesianOptions",
    "CartesianPath",
    "CartesianPlan",
    "OrientationMode",
    "Task",
    "plan_cartesian",
]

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


@dataclass(frozen=True, eq=False)  # eq: v_max and a_max may be arrays
class CartesianOptions:
    """The options of :func:`plan_cartesian`, validated when built; the defaults are the planner's.

    ``CartesianOptions(speed=0.2, check_collisions=False)``; change one with
    :func:`dataclasses.replace`. Numbers may be Python or numpy reals, not bools or text.

    Attributes:
        ee: End effector (name or index).
        task: ``"pose"`` (position and orientation, needs 6 DOF) or ``"position"`` only.
        speed: Tool speed limit (m/s).
        acceleration: Tool acceleration limit along the path (m/s^2).
        angular_speed: Tool angular speed limit (rad/s).
        step: Path sampling for the IK (m of the path parameter).
        v_max: Joint speed limits, a number or one per joint; default (``None``) the rated speeds.
        a_max: Joint acceleration limits, a number or one per joint; default: the rated speed /
            ramp time of :func:`~modman.planning.joint_limits`, whatever ``v_max`` is.
        min_singular: Stop before the task Jacobian's smallest singular value (orientation rows
            scaled by :data:`ROTATION_LENGTH`, m/rad) falls below this.
        max_joint_step: Stop where a joint would move more than this (rad) between samples.
        check_collisions: Reject a path that makes the robot collide with itself.
        rate_hz: Rate at which the executed trajectory's accuracy is evaluated (Hz).

    Raises:
        ConfigurationError: A value of the wrong kind, or not positive where it must be.
        UnknownNameError: An unknown ``task``.
    """

    ee: str | int = 0
    task: Task = "pose"
    speed: float = 0.1
    acceleration: float = 0.5
    angular_speed: float = 1.0
    step: float = 1e-3
    v_max: float | Array | None = None
    a_max: float | Array | None = None
    min_singular: float = 0.005
    max_joint_step: float = 0.05
    check_collisions: bool = True
    rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        if not (isinstance(self.ee, str) or (is_integer(self.ee) and self.ee >= 0)):
            raise ConfigurationError(
                f"ee must be an end-effector name or a non-negative index, got {shown(self.ee)}"
            )
        put("ee", self.ee if isinstance(self.ee, str) else int(self.ee))
        choice(self.task, "task", ("pose", "position"))
        for name in _POSITIVE:
            put(name, number(getattr(self, name), name, low=0.0, low_open=True))
        put("check_collisions", boolean(self.check_collisions, "check_collisions"))
        for name in ("v_max", "a_max"):
            put(name, _joint_limit(getattr(self, name), name))


_POSITIVE = ("speed", "acceleration", "angular_speed", "step", "min_singular", "max_joint_step", "rate_hz")


def _joint_limit(value: object, name: str) -> float | Array | None:
    """``None``, a positive number, or a read-only 1-D array of them (its length is checked
    against the model when planning)."""
    if value is None:
        return None
    arr = array(cast(ArrayLike, value), name, finite=False)
    if arr.ndim > 1:
        raise ConfigurationError(f"{name} must be a positive number or one per joint, got shape {arr.shape}")
    if not (np.isfinite(arr).all() and (arr > 0.0).all()):
        raise ConfigurationError(f"{name} must be positive and finite, got {arr.tolist()}")
    if arr.ndim == 0:
        return float(arr)
    out = arr.copy()
    out.setflags(write=False)
    return out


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

    def poses(self, s: ArrayLike, *, constant_as_one: bool = False) -> tuple[Array, Array]:
        """``(p (..., 3), R (..., 3, 3))`` at path parameters ``s``; with ``constant_as_one`` and
        a constant orientation, ``R`` is that one ``(1, 3, 3)`` (not a copy per sample)."""
        u = self.u(s)
        p = self._spline(u)
        if self._slerp is None:
            if constant_as_one:
                return p, self.rotations[:1]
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

    The accuracy report (deviation, orientation error, joint speed ratio and accelerations, all
    at ``rate_hz``) is computed on first access and kept: it is a check of the plan, not part of
    it, and costs as much as the IK along the path (forward kinematics at every 1 kHz sample).

    Attributes:
        model: The robot.
        ee: End-effector index.
        path: The geometric path.
        trajectory: The joint trajectory (``duration``, ``sample``, ``sampled``).
        s: ``(K,)`` path parameter of the IK samples (m).
        s_dot: ``(K,)`` path speed at the samples (m/s).
        q: ``(K, n)`` IK solutions at the samples.
        min_singular: Smallest singular value of the task Jacobian along the path (m/rad).
        position_length: Length travelled by the tool (m).
        v_max: ``(n,)`` joint speed limits the path was timed with.
        rate_hz: Rate of the accuracy report (Hz).
    """

    model: Model
    ee: int
    path: CartesianPath
    trajectory: HermiteTrajectory
    s: Array
    s_dot: Array
    q: Array
    min_singular: float
    position_length: float
    v_max: Array
    rate_hz: float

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

    @property
    def max_deviation_mm(self) -> float:
        """Largest distance between the executed and the reference position (mm), at ``rate_hz``."""
        return self._report[0]

    @property
    def mean_deviation_mm(self) -> float:
        """Mean distance between the executed and the reference position (mm), at ``rate_hz``."""
        return self._report[1]

    @property
    def max_orientation_error(self) -> float:
        """Largest angle between executed and reference orientation (rad), at ``rate_hz``."""
        return self._report[2]

    @property
    def max_joint_speed_ratio(self) -> float:
        """Largest ``|qd| / v_max`` over the joints, at ``rate_hz``."""
        return self._report[3]

    @property
    def max_joint_accel(self) -> Array:
        """``(n,)`` largest ``|qdd|`` per joint, at ``rate_hz``."""
        return self._report[4]

    @functools.cached_property
    def _report(self) -> tuple[float, float, float, float, Array]:
        # FK of the interpolated joints against the reference pose at the interpolated path
        # parameter, at the control rate
        from scipy.interpolate import CubicHermiteSpline

        from modman.planning._ik_path import accuracy

        traj, tree = self.trajectory, self.model.tree
        tt = time_grid(traj.duration, self.rate_hz)
        knots = traj.t
        seg = np.clip(np.searchsorted(knots, tt, side="right") - 1, 0, len(knots) - 2)
        s_of_t = CubicHermiteSpline(knots, self.s, self.s_dot)(np.clip(tt, 0.0, traj.duration))
        p_at, R_at = self.path.poses(s_of_t, constant_as_one=True)
        max_accel = np.empty(self.model.dof)
        n_ee = len(self.model.end_effectors)
        max_dev, mean_dev, max_angle, ratio = accuracy(
            knots,
            traj.q,
            traj.qd,
            tt,
            seg,
            self.v_max,
            tree.idx,
            tree.Cs,
            n_ee,
            self.ee,
            p_at,
            R_at,
            max_accel,
        )
        max_accel.setflags(write=False)
        return float(max_dev * 1000.0), float(mean_dev * 1000.0), float(max_angle), float(ratio), max_accel


def _rotations(R0: Array, count: int, orientations: ArrayLike | None) -> Array:
    if orientations is None:
        return np.broadcast_to(R0, (count + 1, 3, 3)).copy()
    arr = real_array(orientations, "orientations")
    if arr.shape == (count, 4):
        arr = so3.from_quaternion(unit_quaternion(arr, "orientations"))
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
    orientations: ArrayLike | None = None,
    *,
    options: CartesianOptions | None = None,
) -> CartesianPlan:
    """Plan a Cartesian path from the pose of ``q_start`` through ``waypoints``.

    Args:
        model: The robot.
        q_start: ``(n,)`` configuration where the path starts.
        waypoints: ``(k, 3)`` positions in the world frame (m) after the start.
        orientations: The waypoints' orientations, ``(k, 3, 3)`` rotations or ``(k, 4)`` unit
            quaternions ``(w, x, y, z)``, slerped between; without them (``None``) the start
            orientation is kept along the whole path.
        options: The limits, sampling and checks (:class:`CartesianOptions`; its defaults when
            ``None``).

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
    opts = _DEFAULTS if options is None else options
    if not isinstance(opts, CartesianOptions):
        raise ConfigurationError(f"options must be CartesianOptions, got {shown(options)}")
    e = model.ee_index(opts.ee)
    if opts.task == "pose" and model.dof < 6:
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
    v_max, a_max = opts.v_max, opts.a_max
    v_default, a_default = joint_limits(model) if v_max is None or a_max is None else (v_max, a_max)
    v_lim = limit_array(v_default if v_max is None else v_max, model.dof, "v_max")
    a_lim = limit_array(a_default if a_max is None else a_max, model.dof, "a_max")

    T0 = forward_kinematics(model, q0)[e]
    rotations = _rotations(T0[:3, :3], len(pts), orientations)
    points = np.concatenate([T0[None, :3, 3], pts])
    path = CartesianPath.through(points, rotations, "constant" if orientations is None else "slerp")

    intervals = path.length / opts.step  # compared first: a tiny step would allocate terabytes
    if not intervals <= MAX_PATH_SAMPLES - 1:
        raise ConfigurationError(
            f"step={opts.step:g} m would sample the {path.length:.4g} m path at {intervals:.3g} "
            f"points, more than {MAX_PATH_SAMPLES}: increase step"
        )
    K = max(2, math.ceil(intervals) + 1)
    s = np.linspace(0.0, path.length, K)
    p_ref, R_ref = path.poses(s)
    q, sigma = _ik_along(model, e, q0, s, p_ref, R_ref, path, opts)

    position_length = float(np.sum(np.linalg.norm(np.diff(p_ref, axis=0), axis=1)))
    if opts.check_collisions:
        from modman.planning.collision import collision_model

        hit = np.flatnonzero(collision_model(model).in_collision(q))
        if len(hit):
            k = int(hit[0])
            a, b, _ = collision_model(model).colliding(q[k])[0]
            raise CollisionError(f"{_where(path, s[k], position_length, s)}: {a} and {b} collide")

    s_dot, t = _timing(q, s, p_ref, R_ref, v_lim, a_lim, opts, orientations is None)
    if not t[-1] <= MAX_DURATION:  # also inf or NaN, from speeds that underflow to 0
        raise PlanningError(
            f"the path would take {t[-1]:.3g} s, more than {MAX_DURATION:g} s: speed, acceleration, "
            "angular_speed, v_max or a_max is too small"
        )
    dq_ds = np.gradient(q, s, axis=0, edge_order=2)
    qd = dq_ds * s_dot[:, None]
    qd[0] = qd[-1] = 0.0
    traj = HermiteTrajectory(t=t, q=q, qd=qd, joint_names=model.joint_names)

    time_grid(traj.duration, opts.rate_hz)  # the report's grid: refused now, not when read
    v_lim.setflags(write=False)
    return CartesianPlan(
        model=model,
        ee=e,
        path=path,
        trajectory=traj,
        s=s,
        s_dot=s_dot,
        q=q,
        min_singular=float(sigma.min()),
        position_length=position_length,
        v_max=v_lim,
        rate_hz=opts.rate_hz,
    )


_DEFAULTS = CartesianOptions()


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
    opts: CartesianOptions,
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
        opts.task == "position",
        ROTATION_LENGTH,
        _IK_TOL,
        _IK_ITERATIONS,
        opts.min_singular,
        opts.max_joint_step,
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
            f"{value:.4g} m/rad < {opts.min_singular:g})"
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
            f"(> {opts.max_joint_step:g}): near a singularity"
        )
    raise PlanningError(f"{where}: {reason}")


def _timing(
    q: Array,
    s: Array,
    p_ref: Array,
    R_ref: Array,
    v_lim: Array,
    a_lim: Array,
    opts: CartesianOptions,
    constant: bool,
) -> tuple[Array, Array]:
    """Path speed ``s_dot (K,)`` and times ``t (K,)``: rest to rest within the limits."""
    from modman.planning._ik_path import speed_profile

    dq = np.abs(np.gradient(q, s, axis=0, edge_order=2))  # (K, n) |dq/ds|
    dp = np.linalg.norm(np.gradient(p_ref, s, axis=0, edge_order=2), axis=1)
    if constant:  # no rotation along the path
        dth = np.zeros(len(s))
    else:
        rel = np.einsum("kji,kjl->kil", R_ref[:-1], R_ref[1:])
        dth_seg = np.linalg.norm(so3.log(rel), axis=1) / np.diff(s)
        dth = np.concatenate([dth_seg[:1], np.maximum(dth_seg[1:], dth_seg[:-1]), dth_seg[-1:]])
    tiny = 1e-12
    cap = np.minimum(opts.speed / np.maximum(dp, tiny), opts.angular_speed / np.maximum(dth, tiny))
    cap = np.minimum(cap, np.min(_VELOCITY_MARGIN * v_lim / np.maximum(dq, tiny), axis=1))
    acc = np.minimum(opts.acceleration / np.maximum(dp, tiny), np.min(a_lim / np.maximum(dq, tiny), axis=1))
    ds = np.diff(s)
    v = np.empty(len(s))
    speed_profile(cap, acc, ds, v)
    with np.errstate(divide="ignore", over="ignore"):  # inf: the caller rejects such a duration
        dt = 2.0 * ds / (v[1:] + v[:-1])
    return v, np.concatenate([[0.0], np.cumsum(dt)])
