"""One pick-and-place trial, and a series of them.

A trial (:func:`run_trial`) builds the world (:mod:`modman.pickplace.world`) around the simulated
arm (:class:`modman.sim.SimulatedHardware` with contacts, the gripper's force controller running
every period, :class:`modman.control.JointController` on the joints) and then:

1. moves (trapezoidal, :func:`modman.planning.plan_joint_move`) from its home posture to the
   **viewing pose**: the camera ``view_height`` above the pick area's centre, looking down;
2. **captures** an RGB-D image and **detects** the objects (:func:`modman.perception.detect`),
   the camera's pose from the forward kinematics of the measured joints;
3. **chooses a grasp** (:func:`modman.grasp.grasp_candidates`) of the detection nearest the view's
   centre that has one, opens the jaws to the grasp's opening, moves to the pre-grasp
   (trapezoidal) and **descends** along a straight line (:func:`modman.planning.plan_cartesian`);
4. **closes under force control** to ``grip_force_n`` and waits until the hold settles (or the
   jaws close on nothing), **lifts** straight up, **carries** the object (trapezoidal: the shortest
   move of the tray-pose candidates, see :func:`_plan_carry`) above the tray, descends,
   **releases** and retreats.

Scoring uses the simulator's ground truth (never fed back): ``detection_error_mm`` is the
distance from the chosen detection's centre to the nearest true object centre at capture time;
``place_error_mm`` the horizontal distance of the object's final centre from the tray's centre
(where it was to go); ``slip_mm`` the largest change of the object's centre (a soft box's: midway
between its halves) in the TCP frame between the settled grasp and the release (sampled after the
lift, the carry and the descent);
``success`` that the object rests inside the tray.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from modman import validate
from modman.errors import ConfigurationError, ModmanError
from modman.grasp import Grasp, GraspError, GraspOptions, grasp_candidates, tool_down
from modman.model import Model
from modman.perception.camera import SR300, Camera, CameraIntrinsics, DepthNoise, PerceptionError, RGBDImage
from modman.perception.segment import Detection, PerceptionOptions, Scan, detect
from modman.pickplace.world import (
    CAMERA_MOUNT,
    CAMERA_NAME,
    SOFT_CRUSH_FORCE_N,
    ObjectSpec,
    Workcell,
    add_objects,
    random_objects,
)
from modman.typing import Array

__all__ = ["Observer", "PickPlaceOptions", "TrialResult", "check_gripper", "run_trial"]


@dataclass(frozen=True, slots=True, kw_only=True)
class PickPlaceOptions:
    """The task's parameters (all OUR CHOICE).

    Attributes:
        pick_center: ``(x, y)`` centre of the area the objects are put in (m, world).
        pick_half: ``(x, y)`` half-size of that area (m): inside the camera's view from the
            viewing pose (its footprint at 0.45 m is about +-0.23 x +-0.30 m).
        objects: ``(min, max)`` objects per trial.
        soft_fraction: Share of boxes that are soft.
        view_height: Camera height above the table at the viewing pose (m).
        grip_force_n: Grip force per jaw (N): below the soft boxes' 8 N crush limit (perception
            cannot tell a soft box), 5x the weight of the heaviest object with friction 1.
        lift: Height of the lift and of the approach above the tray (m).
        release_gap: Height of the object's bottom above the tray floor when released (m).
        speed: Tool speed of the straight descents and lifts (m/s).
        carry_speed: Share of the rated joint speeds and accelerations for the carry to the tray:
            a margin (OUR CHOICE): the slip along the pads grows in proportion to the speed
            (docs/sim-bus.md, the gripper). Seed-0 benchmark: worst slip 0.13 mm at
            half the rates; at the full rates 50/50 succeeded too, worst 0.53 mm scored with the
            soft box's outer half instead of its centre (see :meth:`_Trial.object_pose`).
        grip_timeout: Longest wait for the hold to settle (s).
        settle: Time the arm is held at each trajectory's end (s).
        home: ``(n,)`` home posture, or None for the viewing pose's IK from zero.
        intrinsics: The camera's.
        noise: Its depth noise.
        perception: Perception thresholds.
        grasp: Grasp options.
    """

    pick_center: tuple[float, float] = (0.65, 0.0)
    pick_half: tuple[float, float] = (0.09, 0.14)
    objects: tuple[int, int] = (1, 3)
    soft_fraction: float = 0.3
    view_height: float = 0.45
    grip_force_n: float = 5.0
    lift: float = 0.12
    release_gap: float = 0.004
    speed: float = 0.15
    carry_speed: float = 0.5
    grip_timeout: float = 2.0
    settle: float = 0.25
    intrinsics: CameraIntrinsics = SR300
    noise: DepthNoise = field(default_factory=DepthNoise)
    perception: PerceptionOptions = field(default_factory=PerceptionOptions)
    grasp: GraspOptions = field(default_factory=GraspOptions)

    def __post_init__(self) -> None:
        validate.array(self.pick_center, "pick_center", (2,))
        half = validate.array(self.pick_half, "pick_half", (2,))
        if np.any(half < 0):
            raise ConfigurationError(f"pick_half must be >= 0, got {half.tolist()}")
        lo, hi = self.objects
        validate.integer(lo, "objects (min)", low=1, high=3)
        validate.integer(hi, "objects (max)", low=lo, high=3)
        validate.number(self.soft_fraction, "soft_fraction", low=0.0, high=1.0)
        validate.number(self.view_height, "view_height", low=0.2, high=1.5)
        validate.number(self.grip_force_n, "grip_force_n", low=0.0, low_open=True, high=100.0)
        validate.number(self.lift, "lift", low=0.0, low_open=True, high=1.0)
        validate.number(self.release_gap, "release_gap", low=0.0, high=0.1)
        validate.number(self.speed, "speed", low=0.0, low_open=True, high=1.0)
        validate.number(self.carry_speed, "carry_speed", low=0.0, low_open=True, high=1.0)
        validate.number(self.grip_timeout, "grip_timeout", low=0.0, low_open=True, high=60.0)
        validate.number(self.settle, "settle", low=0.0, high=10.0)


@dataclass(frozen=True, slots=True)
class TrialResult:
    """The outcome of one trial (scored against the simulator's ground truth).

    Attributes:
        success: The object rests inside the tray.
        detected: A detection lies within 20 mm of a true object (the one picked).
        detection_error_mm: Distance of the chosen detection's centre from the nearest true
            object's centre (mm), or None.
        grasped: The gripper holds the object (force reached, jaws not closed fully).
        grip_force_n: The gripper's sensed force per jaw when the hold settled (N), or None.
        place_error_mm: Horizontal distance of the object's final centre from the tray's centre
            (mm), or None.
        failure: Why it failed, or None.
        slip_mm: Largest motion of the object in the TCP frame while carried (mm), or None.
        crushed: A soft object was squeezed beyond its rated force.
        objects: The objects of the trial (ground truth).
        scan: What perception found, or None.
        grasp: The grasp executed, or None.
        image: The RGB-D image, or None.
        sim_time_s: Simulated time (s).
        wall_time_s: Wall time of the trial (s), rendering included.
    """

    success: bool
    detected: bool
    detection_error_mm: float | None
    grasped: bool
    grip_force_n: float | None
    place_error_mm: float | None
    failure: str | None
    slip_mm: float | None = None
    crushed: bool = False
    objects: tuple[ObjectSpec, ...] = ()
    scan: Scan | None = None
    grasp: Grasp | None = None
    image: RGBDImage | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0

    def to_json(self) -> dict[str, Any]:
        """The trial's JSON record: exactly the keys of ``modman pick-and-place --json``."""

        def r(x: float | None, nd: int) -> float | None:
            return None if x is None else round(float(x), nd)

        return {
            "success": self.success,
            "detected": self.detected,
            "detection_error_mm": r(self.detection_error_mm, 3),
            "grasped": self.grasped,
            "grip_force_n": r(self.grip_force_n, 3),
            "place_error_mm": r(self.place_error_mm, 3),
            "failure": self.failure,
        }


class Observer(Protocol):
    """What a viewer is told while a trial runs (all in the world frame; for display only)."""

    def world(self, workcell: Workcell, objects: tuple[ObjectSpec, ...]) -> None:
        """The trial's world, before the arm moves."""

    def image(self, image: RGBDImage, scan: Scan | None) -> None:
        """The camera's picture and what perception found in it (``None``: it found no table)."""

    def motion(self, period: float, q: Array, objects: Mapping[str, Array]) -> None:
        """One run of the arm: ``q (T, n)`` measured joints every ``period`` s; ``objects`` the
        ``(T, 4, 4)`` poses of the object held (if any) and the final ``(4, 4)`` pose of every
        other object."""


class _TrialFailedError(Exception):
    """A trial's failure reason (internal: becomes ``TrialResult.failure``)."""


class _Hold:
    """A constant joint trajectory (the reference held while the gripper works)."""

    def __init__(self, q: Array, duration: float) -> None:
        self.q = q
        self.duration = duration

    def sample(self, t: Any) -> tuple[Array, Array, Array]:
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        q = np.broadcast_to(self.q, (len(tt), len(self.q))).copy()
        z = np.zeros_like(q)
        if np.ndim(t) == 0:
            return q[0], z[0], z[0]
        return q, z, z


def check_gripper(model: Model) -> None:
    """Refuse a model without a gripper at its first end effector.

    Raises:
        ConfigurationError: No gripper module, or none ending chain 0 (its TCP must be ``ee0``).
    """
    if not any(g.ee == 0 for g in model.grippers):
        codes = model.assembly.codes()
        raise ConfigurationError(
            f"pick-and-place needs a gripper (module 004) at the end of the first chain; {codes} has none"
        )


class _Trial:
    """The state of one trial while it runs."""

    def __init__(
        self,
        model: Model,
        cell: Workcell,
        objects: tuple[ObjectSpec, ...],
        opts: PickPlaceOptions,
        seed: int,
        q_view: Array,
        observer: Observer | None = None,
    ):
        import mujoco

        from modman.control import JointController
        from modman.sim import SimConfig, SimulatedHardware

        self.model = model
        self.cell = cell
        self.objects = objects
        self.opts = opts
        self.q_view = q_view
        self.hw = SimulatedHardware(
            model,
            config=SimConfig(contacts=True),
            q0=model.zero(),
            seed=seed,
            edit_spec=lambda spec: add_objects(spec, cell, objects, intrinsics=opts.intrinsics),
        )
        self.gripper = next(g for g in self.hw.grippers if g.info.ee == 0)
        self.ctrl = JointController.for_model(model)
        self.q_ref = np.array(model.zero(), dtype=np.float64)
        self.seed = seed
        self._mujoco = mujoco
        m = self.hw.physics.mj_model
        self._bodies = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, o.name) for o in objects]
        self._squeeze = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{o.name}_squeeze") if o.soft else -1
            for o in objects
        ]
        self.max_squeeze_force = 0.0
        self.observer = observer
        self.held: tuple[int, Array] | None = None  # (object, its pose in the TCP frame) while gripped
        if observer is not None:
            observer.world(cell, objects)

    # --- motion ----------------------------------------------------------------------------------

    def _run(self, trajectory: Any) -> None:
        from modman.sim import run

        log = run(self.hw, self.ctrl, trajectory, settle=self.opts.settle)
        if self.observer is not None:
            self._tell(log.period, log.q_meas)
        fault = self.ctrl.fault
        if fault is not None:
            raise _TrialFailedError(f"controller fault: {fault}")
        self._watch_squeeze()

    def _tell(self, period: float, q: Array) -> None:
        """The observer's view of a run: the held object follows the TCP by FK (display only)."""
        from modman.kinematics import forward_kinematics

        assert self.observer is not None
        poses: dict[str, Array] = {o.name: self.object_pose(k) for k, o in enumerate(self.objects)}
        if self.held is not None:
            k, T_tcp_obj = self.held
            poses[self.objects[k].name] = forward_kinematics(self.model, q)[:, 0] @ T_tcp_obj
        self.observer.motion(period, q, poses)

    def plan_move(self, q: ArrayLike, *, via: ArrayLike | None = None, carrying: bool = False) -> list[Any]:
        """Plan (not run) a trapezoidal move to ``q``; through ``via`` when the direct move would
        self-collide; at ``carry_speed`` of the rated joint speeds and accelerations when
        ``carrying``."""
        from modman.planning import CollisionError, joint_limits, plan_joint_move

        v, a = joint_limits(self.model)
        scale = self.opts.carry_speed if carrying else 1.0
        vv, aa = scale * v, scale * a
        q_to = np.array(q, dtype=np.float64)
        try:
            return [plan_joint_move(self.q_ref, q_to, model=self.model, v_max=vv, a_max=aa)]
        except CollisionError:
            if via is None:
                raise
            q_via = np.array(via, dtype=np.float64)
            return [
                plan_joint_move(self.q_ref, q_via, model=self.model, v_max=vv, a_max=aa),
                plan_joint_move(q_via, q_to, model=self.model, v_max=vv, a_max=aa),
            ]

    def move_to(self, q: ArrayLike, *, via: ArrayLike | None = None) -> None:
        """Trapezoidal move to ``q`` (see :meth:`plan_move`)."""
        for leg in self.plan_move(q, via=via):
            self._run(leg)
        self.q_ref = np.array(q, dtype=np.float64)

    def plan_approach(self, grasp: Grasp) -> tuple[Any, Array, Any]:
        """Plan (not run) the move to the pre-grasp and the straight descent to the grasp.

        The move is trapezoidal in joint space; where that would self-collide, a Cartesian move
        (the pose slerped), which stays on the arm's current IK branch.

        Returns:
            The move, the configuration it ends at, and the descent.
        """
        from modman.planning import CartesianOptions, CollisionError, plan_cartesian, plan_joint_move

        q_pre = np.array(grasp.q_pregrasp)
        try:
            to_pre: Any = plan_joint_move(self.q_ref, q_pre, model=self.model)
        except CollisionError:
            to_pre = plan_cartesian(
                self.model,
                self.q_ref,
                grasp.T_pregrasp[None, :3, 3],
                grasp.T_pregrasp[None, :3, :3],
                options=CartesianOptions(speed=2.0 * self.opts.speed, angular_speed=1.0),
            )
            q_pre = np.array(to_pre.sample(to_pre.duration)[0], dtype=np.float64)
        descent = plan_cartesian(
            self.model,
            q_pre,
            grasp.T_grasp[None, :3, 3],
            options=CartesianOptions(speed=self.opts.speed, check_collisions=False),
        )
        return to_pre, q_pre, descent

    def run_plan(self, plan: Any, q_end: ArrayLike) -> None:
        """Run a planned trajectory that ends at ``q_end``."""
        self._run(plan)
        self.q_ref = np.array(q_end, dtype=np.float64)

    def line_to(self, position: ArrayLike) -> None:
        """Straight line of the TCP to ``position`` at constant orientation."""
        from modman.planning import CartesianOptions, plan_cartesian

        plan = plan_cartesian(
            self.model,
            self.q_ref,
            np.asarray(position, dtype=np.float64)[None, :],
            options=CartesianOptions(speed=self.opts.speed, check_collisions=False),
        )
        self._run(plan)
        self.q_ref = np.array(plan.sample(plan.duration)[0], dtype=np.float64)

    def hold(self, duration: float) -> None:
        self._run(_Hold(self.q_ref, duration))

    # --- ground truth, for scoring ---------------------------------------------------------------

    def forward(self) -> None:
        """Bring the MuJoCo data's derived quantities (poses) up to date with its state, for a
        picture taken now."""
        self._mujoco.mj_forward(self.hw.physics.mj_model, self.hw.physics.mj_data)

    def object_pose(self, k: int) -> Array:
        """Object ``k``'s pose in the world: its body's frame, and its centre as position.

        A soft box's body frame is its outer half's (:func:`modman.sim.gripper.add_soft_box`):
        squeezing by ``s`` (the slide's ``q = -s``) moves that frame by ``s / 2`` along the box's y
        from the box's centre, midway between its halves, which is what is scored. (Scoring the
        frame counted a soft box's settling as slip: when the lift took it off the table, whose
        friction had carried 0.8 N of the squeeze, the jaws pressed it 1 mm further, 0.5 mm of
        "slip" with nothing sliding.)
        """
        m, d = self.hw.physics.mj_model, self.hw.physics.mj_data
        self._mujoco.mj_kinematics(m, d)
        T = np.eye(4)
        b = self._bodies[k]
        T[:3, :3] = d.xmat[b].reshape(3, 3)
        T[:3, 3] = d.xpos[b]
        j = self._squeeze[k]
        if j >= 0:
            T[:3, 3] += 0.5 * float(d.qpos[m.jnt_qposadr[j]]) * T[:3, 1]
        return T

    def object_in_tcp(self, k: int) -> Array:
        T_tcp = self.hw.physics.ee_poses()[0]
        p = self.object_pose(k)[:3, 3]
        out: Array = T_tcp[:3, :3].T @ (p - T_tcp[:3, 3])
        return out

    def _watch_squeeze(self) -> None:
        d = self.hw.physics.mj_data
        m = self.hw.physics.mj_model
        for j in self._squeeze:
            if j >= 0:
                force = float(m.jnt_stiffness[j]) * max(0.0, -float(d.qpos[m.jnt_qposadr[j]]))
                self.max_squeeze_force = max(self.max_squeeze_force, force)


def _viewing_configuration(model: Model, cell: Workcell, opts: PickPlaceOptions) -> Array:
    """IK of the viewing pose (camera above the pick centre, looking down) that the arm can reach
    from its upright home posture by a trapezoidal move without self-collision: four yaws, each
    from the seed table and then from random starts."""
    from modman.ik import SolverOptions, solve
    from modman.planning import plan_joint_move

    cx, cy = opts.pick_center
    cam = np.array([cx, cy, cell.table_height + opts.view_height])
    why = ""
    for yaw in (0.0, math.pi, math.pi / 2, -math.pi / 2):
        T = tool_down(np.zeros(3), yaw)
        T[:3, 3] = cam - T[:3, :3] @ CAMERA_MOUNT[:3, 3]
        for ik_opts in (None, *(SolverOptions(start="random", seed=k) for k in range(1, 6))):
            res = solve(model, T, options=ik_opts)
            if not bool(res.success):
                continue
            q = np.array(res.q, dtype=np.float64)
            try:
                plan_joint_move(model.zero(), q, model=model)
            except ModmanError as exc:
                why = str(exc)
                continue
            return q
    if why:
        raise _TrialFailedError(f"no collision-free move from the upright posture to the viewing pose: {why}")
    raise _TrialFailedError(f"out of reach: no IK solution for the viewing pose above ({cx:.3f}, {cy:.3f}) m")


def _match(det: Detection, truth: list[Array]) -> tuple[int, float]:
    dist = [float(np.linalg.norm(det.center_world - p)) for p in truth]
    k = int(np.argmin(dist))
    return k, dist[k]


def _plan_carry(t: _Trial, grasp: Grasp, table_height: float) -> tuple[list[Any], Array, Array, Array]:
    """Plan the carry from the lifted pose to above the tray: the tray's pose candidates (8 yaws),
    each with IK above the tray and at the release on one branch clear of self-collision
    (:func:`modman.grasp.solve_pair`), and a trapezoidal move there (via the viewing pose when the
    direct one would self-collide); of those, the **shortest move** (least duration).

    Why the shortest and not the first found: a held object lags the jaws in the simulation by
    ``v = tau/4 * |a_vp|`` along the pads (``tau`` the contacts' ``solref`` time constant, ``a_vp``
    the velocity-product (centripetal and Coriolis) acceleration of the object's centre, which
    MuJoCo's acceleration-level contacts leave to their velocity feedback), and friction keeps no
    memory of position, so the lag adds up over the move. Measured on the seed-0 benchmark: a
    candidate on another wrist branch (3.6 rad of joint travel, the tool turned 173 deg from
    pointing down and back, 2.65 s) slipped 2.7-2.8 mm; the shortest (0.5 rad, 0.95 s, the tool
    within 1 deg of down) 0.11 mm.

    Returns:
        ``(legs, q_above, T_above, T_release)``.
    """
    from modman.grasp import solve_pair

    opts, cell = t.opts, t.cell
    tcp_above_bottom = grasp.T_grasp[2, 3] - table_height
    c = cell.tray_center
    z_release = cell.tray_floor + tcp_above_bottom + opts.release_gap
    why = ""
    best: tuple[float, list[Any], Array, Array, Array] | None = None
    for dyaw in np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False):
        T_rel = tool_down((c[0], c[1], z_release), grasp.yaw + float(dyaw))
        T_above = T_rel.copy()
        T_above[2, 3] += opts.lift
        pair = solve_pair(t.model, T_above, T_rel, t.q_ref, opts.grasp)
        if pair is None:
            continue
        try:
            legs = t.plan_move(pair[0], via=t.q_view, carrying=True)
        except ModmanError as exc:
            why = str(exc)
            continue
        duration = float(sum(leg.duration for leg in legs))
        if best is None or duration < best[0]:
            best = (duration, legs, pair[0], T_above, T_rel)
    if best is not None:
        return best[1], best[2], best[3], best[4]
    if why:
        raise _TrialFailedError(f"planning the carry: {why}")
    raise _TrialFailedError(f"out of reach: no IK solution above the tray at ({c[0]:.3f}, {c[1]:.3f}) m")


def feasible_for(
    model: Model, cell: Workcell, opts: PickPlaceOptions, q_view: Array
) -> Callable[[ObjectSpec], bool]:
    """``feasible(obj)``: a top-down grasp of the object's true pose has an IK solution."""

    def feasible(obj: ObjectSpec) -> bool:
        z = cell.table_height + 0.5 * float(obj.size[2])
        det = Detection(
            kind=obj.kind,
            center_cam=np.zeros(3),
            center_world=np.array([obj.xy[0], obj.xy[1], z]),
            size=np.asarray(obj.size),
            yaw=float(obj.yaw),
            pixels=0,
            color=np.zeros(3),
            truncated=False,
        )
        try:
            grasp_candidates(model, det, q0=q_view, table_height=cell.table_height, options=opts.grasp)
        except GraspError:
            return False
        return True

    return feasible


def run_trial(
    model: Model,
    *,
    workcell: Workcell,
    seed: int,
    options: PickPlaceOptions | None = None,
    objects: tuple[ObjectSpec, ...] | None = None,
    observer: Observer | None = None,
) -> TrialResult:
    """Run one trial (see the module docstring).

    Args:
        model: The arm with a gripper ending its first chain.
        workcell: Table and tray.
        seed: Seeds the objects, the sensor noise and RANSAC (an integer >= 0).
        options: :class:`PickPlaceOptions`.
        objects: The objects, or None to draw them (:func:`~modman.pickplace.world.random_objects`).
        observer: Told the world, the image and every run of the arm (a viewer), or None.

    Returns:
        The :class:`TrialResult`; a failure is a reason in it, not an exception.

    Raises:
        ConfigurationError: No gripper, or bad options.
    """
    opts = options if options is not None else PickPlaceOptions()
    if not isinstance(opts, PickPlaceOptions):
        raise ConfigurationError(f"options must be PickPlaceOptions, got {type(opts).__name__}")
    seed = validate.integer(seed, "seed", low=0)
    check_gripper(model)
    wall0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    state: dict[str, Any] = {"detected": False, "det_err": None, "grasped": False, "force": None}
    trial: _Trial | None = None
    try:
        q_view = _viewing_configuration(model, workcell, opts)
        if objects is None:
            lo, hi = opts.objects
            objects = random_objects(
                rng,
                center=opts.pick_center,
                half=opts.pick_half,
                count=int(rng.integers(lo, hi + 1)),
                soft_fraction=opts.soft_fraction,
                feasible=feasible_for(model, workcell, opts, q_view),
            )
        trial = _Trial(model, workcell, objects, opts, seed, q_view, observer)
        return _execute(trial, state, wall0)
    except _TrialFailedError as exc:
        return _failed(str(exc), state, trial, objects or (), wall0)
    except ModmanError as exc:  # a planning or perception error mid-trial: the trial fails, not the run
        return _failed(f"{type(exc).__name__}: {exc}", state, trial, objects or (), wall0)


def _failed(
    reason: str, state: dict[str, Any], trial: _Trial | None, objects: tuple[ObjectSpec, ...], wall0: float
) -> TrialResult:
    return TrialResult(
        success=False,
        detected=state["detected"],
        detection_error_mm=state["det_err"],
        grasped=state["grasped"],
        grip_force_n=state["force"],
        place_error_mm=None,
        failure=reason,
        objects=objects,
        scan=state.get("scan"),
        grasp=state.get("grasp"),
        image=state.get("image"),
        sim_time_s=trial.hw.time() if trial is not None else 0.0,
        wall_time_s=time.perf_counter() - wall0,
        crushed=bool(trial is not None and trial.max_squeeze_force > SOFT_CRUSH_FORCE_N),
    )


def _execute(t: _Trial, state: dict[str, Any], wall0: float) -> TrialResult:
    from modman.kinematics import forward_kinematics
    from modman.planning import PlanningError

    opts, model, cell = t.opts, t.model, t.cell
    try:
        t.move_to(t.q_view)  # from the upright home posture
    except ModmanError as exc:
        raise _TrialFailedError(f"planning the move to the viewing pose: {exc}") from None
    t.hold(0.2)  # let the arm come to rest before the picture
    # 1. capture and detect (the camera's pose from FK of the measured joints)
    with Camera(
        t.hw.physics.mj_model, CAMERA_NAME, intrinsics=opts.intrinsics, noise=opts.noise, seed=t.seed
    ) as cam:
        t.forward()
        image = cam.capture(t.hw.physics.mj_data)
    state["image"] = image
    T_cam = forward_kinematics(model, t.hw.read_encoders())[0] @ CAMERA_MOUNT
    try:
        scan = detect(image, T_cam, options=opts.perception)
    except PerceptionError as exc:
        if t.observer is not None:
            t.observer.image(image, None)
        raise _TrialFailedError(str(exc)) from None
    state["scan"] = scan
    if t.observer is not None:
        t.observer.image(image, scan)
    truth = [t.object_pose(k)[:3, 3] for k in range(len(t.objects))]
    candidates = [d for d in scan.detections if not d.truncated]
    if not candidates:
        raise _TrialFailedError(
            "no object detected"
            if not scan.detections
            else "every detected object is cut by the image border"
        )
    view_xy = T_cam[:2, 3]
    candidates.sort(key=lambda d: float(np.linalg.norm(d.center_world[:2] - view_xy)))
    table_z = float(-scan.plane_world.offset / scan.plane_world.normal[2])
    # 2. the grasp: the nearest detection with a grasp whose approach plans
    chosen: tuple[Detection, Grasp, Any, Array, Any] | None = None
    reasons: list[str] = []
    for det in candidates:
        try:
            grasps = grasp_candidates(model, det, q0=t.q_ref, table_height=table_z, options=opts.grasp)
        except GraspError as exc:
            reasons.append(str(exc))
            continue
        for g in grasps:
            try:
                legs = t.plan_approach(g)
            except (PlanningError, ConfigurationError) as exc:
                reasons.append(f"planning the approach: {exc}")
                continue
            chosen = (det, g, *legs)
            break
        if chosen is not None:
            break
    if chosen is None:
        raise _TrialFailedError(f"no grasp: {reasons[0]}")
    det, grasp, to_pregrasp, q_pregrasp, descent = chosen
    k, err = _match(det, truth)
    state["detected"] = err < 0.02
    state["det_err"] = err * 1e3
    state["grasp"] = grasp
    # 3. approach, descend, grip
    t.gripper.open(width_m=grasp.opening)
    t.run_plan(to_pregrasp, q_pregrasp)
    t.run_plan(descent, descent.sample(descent.duration)[0])
    t.gripper.close(force_n=opts.grip_force_n)
    waited = 0.0
    while waited < opts.grip_timeout:
        t.hold(0.05)
        waited += 0.05 + opts.settle
        s = t.gripper.state()
        if s.no_object or s.settled:
            break
    s = t.gripper.state()
    state["force"] = s.force_n
    if s.no_object:
        raise _TrialFailedError("the jaws closed on nothing")
    if not s.settled:
        raise _TrialFailedError(f"the grip did not settle within {opts.grip_timeout:g} s")
    state["grasped"] = True
    rel0 = t.object_in_tcp(k)
    slip = 0.0
    T_tcp = t.hw.physics.ee_poses()[0]
    t.held = (k, np.linalg.inv(T_tcp) @ t.object_pose(k))
    try:
        t.line_to(grasp.T_grasp[:3, 3] + [0.0, 0.0, opts.lift])
        slip = max(slip, float(np.linalg.norm(t.object_in_tcp(k) - rel0)))
        carry, _, T_above, T_release = _plan_carry(t, grasp, table_z)
        for leg in carry:
            t.run_plan(leg, leg.q_to)
        slip = max(slip, float(np.linalg.norm(t.object_in_tcp(k) - rel0)))
        t.line_to(T_release[:3, 3])
        slip = max(slip, float(np.linalg.norm(t.object_in_tcp(k) - rel0)))
    except PlanningError as exc:
        raise _TrialFailedError(f"planning the carry: {exc}") from None
    if t.gripper.state().no_object:
        raise _TrialFailedError("the object was dropped while carried")
    # 4. release and retreat
    t.gripper.open()
    t.held = None
    t.hold(0.3)
    try:
        t.line_to(T_above[:3, 3])
    except PlanningError as exc:
        raise _TrialFailedError(f"planning the retreat: {exc}") from None
    t.hold(0.3)
    p = t.object_pose(k)[:3, 3]
    place_err = float(np.linalg.norm(p[:2] - cell.tray_center)) * 1e3
    obj = t.objects[k]
    resting = abs(p[2] - (cell.tray_floor + 0.5 * float(obj.size[2]))) < 0.01
    success = bool(cell.in_tray(p) and resting)
    return TrialResult(
        success=success,
        detected=state["detected"],
        detection_error_mm=state["det_err"],
        grasped=True,
        grip_force_n=state["force"],
        place_error_mm=place_err,
        failure=None if success else "the object did not come to rest in the tray",
        slip_mm=slip * 1e3,
        crushed=t.max_squeeze_force > SOFT_CRUSH_FORCE_N,
        objects=t.objects,
        scan=scan,
        grasp=grasp,
        image=image,
        sim_time_s=t.hw.time(),
        wall_time_s=time.perf_counter() - wall0,
    )
