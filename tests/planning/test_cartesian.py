"""Cartesian planning on the paper's 7-DOF arm (Fig. 12), checked with pinocchio's kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import null_space
from scipy.spatial.transform import Rotation

from modman import PAPER_7DOF, build_model, forward_kinematics, jacobian
from modman.catalog import load_catalog
from modman.errors import ConfigurationError, UnknownNameError
from modman.export import to_urdf
from modman.planning import MAX_SAMPLES, CollisionError, PlanningError
from modman.planning.cartesian import MAX_PATH_LENGTH, MAX_PATH_SAMPLES, CartesianOptions, plan_cartesian
from modman.planning.trapezoid import joint_limits
from tests.conftest import DATA

MODEL = build_model(PAPER_7DOF)
Q0 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])
P0 = forward_kinematics(MODEL, Q0)[0, :3, 3]
NO_CHECK = CartesianOptions(check_collisions=False)


class PinFK:
    """End-effector poses from pinocchio on the exported URDF: the independent reference."""

    def __init__(self) -> None:
        self.pm = pin.buildModelFromXML(to_urdf(MODEL))
        self.pd = self.pm.createData()
        self.fid = self.pm.getFrameId("ee0")
        self.order = [self.pm.joints[self.pm.getJointId(n)].idx_q for n in MODEL.joint_names]

    def __call__(self, qs: np.ndarray) -> np.ndarray:
        out = np.empty((len(qs), 4, 4))
        for k, q in enumerate(qs):
            qp = np.zeros(self.pm.nq)
            qp[self.order] = q
            pin.framesForwardKinematics(self.pm, self.pd, qp)
            out[k] = self.pd.oMf[self.fid].homogeneous
        return out


@pytest.fixture(scope="module")
def pin_fk() -> PinFK:
    return PinFK()


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(np.einsum("...ji,...jk->...ik", R_a, R_b)).magnitude()  # type: ignore[no-any-return]


def test_straight_line_constant_orientation_on_the_7dof_arm(pin_fk: PinFK) -> None:
    end = P0 + np.array([0.15, 0.1, -0.2])
    plan = plan_cartesian(MODEL, Q0, [end], options=CartesianOptions(speed=0.1))
    _, q, qd, _ = plan.sampled(1000.0)
    T = pin_fk(q)
    # distance of every executed tool position (1 kHz) from the straight segment P0 -> end
    u = (end - P0) / np.linalg.norm(end - P0)
    rel = T[:, :3, 3] - P0
    along = rel @ u
    off_line = np.linalg.norm(rel - along[:, None] * u, axis=1)
    assert off_line.max() < 1e-4  # 0.1 mm
    assert along.min() > -1e-6 and along.max() < np.linalg.norm(end - P0) + 1e-6
    np.testing.assert_allclose(T[-1, :3, 3], end, atol=1e-7)
    # orientation constant to 1e-3 rad
    R0 = forward_kinematics(MODEL, Q0)[0, :3, :3]
    assert rotation_angle(R0, T[:, :3, :3]).max() < 1e-3
    # the plan's own report agrees with pinocchio
    assert plan.max_deviation_mm < 0.1 and plan.max_orientation_error < 1e-3
    # timing: joints within their speed limits, the tool within its speed, rest to rest
    v_max, _ = joint_limits(MODEL)
    assert np.all(np.abs(qd) <= v_max)
    tool_speed = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) * 1000.0
    assert tool_speed.max() < 0.1 * 1.01
    assert not qd[0].any() and not qd[-1].any()
    assert plan.duration > np.linalg.norm(end - P0) / 0.1


def test_curved_path_passes_through_the_waypoints(pin_fk: PinFK) -> None:
    waypoints = P0 + np.array([[0.1, 0.0, 0.0], [0.1, 0.15, 0.0], [0.0, 0.15, -0.1], [0.0, 0.0, 0.0]])
    plan = plan_cartesian(MODEL, Q0, waypoints)
    _, q, _, _ = plan.sampled(1000.0)
    T = pin_fk(q)
    for w in waypoints:
        assert np.linalg.norm(T[:, :3, 3] - w, axis=1).min() < 1e-4
    assert plan.max_deviation_mm < 0.1
    assert plan.position_length > 0.45  # at least the polygon's length through the corners


def test_slerp_reaches_each_waypoint_orientation(pin_fk: PinFK) -> None:
    R0 = forward_kinematics(MODEL, Q0)[0, :3, :3]
    R1 = R0 @ Rotation.from_rotvec([0.0, 0.0, 0.4]).as_matrix()
    R2 = R1 @ Rotation.from_rotvec([0.3, 0.0, 0.0]).as_matrix()
    waypoints = P0 + np.array([[0.05, 0.05, 0.0], [0.1, 0.0, -0.05]])
    plan = plan_cartesian(MODEL, Q0, waypoints, orientations=np.stack([R1, R2]))
    _, q, _, _ = plan.sampled(1000.0)
    T = pin_fk(q)
    np.testing.assert_allclose(T[-1, :3, 3], waypoints[-1], atol=1e-7)
    assert rotation_angle(T[-1, :3, :3], R2) < 1e-6
    k = int(np.argmin(np.linalg.norm(T[:, :3, 3] - waypoints[0], axis=1)))
    assert rotation_angle(T[k, :3, :3], R1) < 1e-2  # the nearest 1 kHz sample to the waypoint
    assert plan.max_orientation_error < 1e-3 and plan.max_deviation_mm < 0.1
    # quaternions (w, x, y, z) give the same plan
    quats = np.roll(Rotation.from_matrix(np.stack([R1, R2])).as_quat(), 1, axis=1)
    same = plan_cartesian(MODEL, Q0, waypoints, quats)
    np.testing.assert_allclose(same.q, plan.q, atol=1e-9)


def test_redundancy_is_resolved_with_the_minimum_norm_step() -> None:
    plan = plan_cartesian(MODEL, Q0, [P0 + np.array([0.0, 0.1, 0.1])])
    dq = np.diff(plan.q, axis=0)
    # each step between samples lies in the row space of the 6x7 Jacobian: its null-space part is
    # second order in the step
    for k in range(0, len(dq), 25):
        J = jacobian(MODEL, plan.q[k])[0]
        N = null_space(J)
        assert N.shape == (7, 1)
        assert abs(float(N[:, 0] @ dq[k])) < 1e-2 * np.linalg.norm(dq[k])


def test_reported_singular_value_is_that_of_the_task_jacobian(pin_fk: PinFK) -> None:
    """``min_singular`` against numpy's SVD of pinocchio's Jacobian at every IK sample: angular
    rows scaled by ROTATION_LENGTH, linear rows at the tool point (LOCAL_WORLD_ALIGNED)."""
    from modman.planning.cartesian import ROTATION_LENGTH

    plan = plan_cartesian(MODEL, Q0, [P0 + np.array([0.1, 0.1, -0.1])], options=NO_CHECK)
    pm, pd = pin_fk.pm, pin_fk.pd
    cols = [pm.joints[pm.getJointId(n)].idx_v for n in MODEL.joint_names]
    sigma = []
    for q in plan.q:
        qp = np.zeros(pm.nq)
        qp[pin_fk.order] = q
        J = pin.computeFrameJacobian(pm, pd, qp, pin_fk.fid, pin.LOCAL_WORLD_ALIGNED)[:, cols]
        task = np.vstack([ROTATION_LENGTH * J[3:], J[:3]])
        sigma.append(np.linalg.svd(task, compute_uv=False)[-1])
    assert plan.min_singular == pytest.approx(min(sigma), rel=1e-9)


def test_stops_before_a_singularity_without_a_jump() -> None:
    # straight out of reach: the arm stretches towards its singular straight pose
    direction = P0 / np.linalg.norm(P0)
    with pytest.raises(
        PlanningError, match=r"Cartesian path infeasible at 0\.\d+ m of 1\.000 m .*singularity"
    ):
        plan_cartesian(MODEL, Q0, [P0 + 1.0 * direction], options=NO_CHECK)


def test_stops_at_a_joint_limit() -> None:
    q = Q0.copy()
    q[3] = 2.0  # m4_j1 near its upper limit 2.0944; a line along +y needs more of it
    p = forward_kinematics(MODEL, q)[0, :3, 3]
    pattern = r"infeasible at 0\.049 m of 0\.300 m .*: joint m4_j1 would reach 2\.09\d+, outside its limits"
    with pytest.raises(PlanningError, match=pattern):
        plan_cartesian(MODEL, q, [p + np.array([0.0, 0.3, 0.0])], options=NO_CHECK)
    # the line back along -y is fine
    assert plan_cartesian(MODEL, q, [p - np.array([0.0, 0.3, 0.0])], options=NO_CHECK).duration > 0


def test_rejects_a_colliding_path() -> None:
    # found by search: along this line the forearm's medium module folds onto link B
    q = np.array([-0.1, -1.19, 0.97, -0.7, 1.24, -1.1, 0.21])
    end = forward_kinematics(MODEL, q)[0, :3, 3] + np.array([0.0192, -0.24, 0.0672])
    with pytest.raises(
        CollisionError, match=r"infeasible at 0\.09\d m of 0\.250 m .*: m4_l0 and m5_tube collide"
    ):
        plan_cartesian(MODEL, q, [end])
    assert plan_cartesian(MODEL, q, [end], options=NO_CHECK).duration > 0


def test_position_only_on_a_planar_arm() -> None:
    model = build_model("91010-91111", catalog=load_catalog(DATA / "test_catalog.yaml"))
    q0 = np.array([0.3, 0.9])
    p0 = forward_kinematics(model, q0)[0, :3, 3]
    arc = np.array([[np.cos(a), np.sin(a), 0.0] for a in np.linspace(0.2, 1.0, 5)]) * 0.1
    plan = plan_cartesian(
        model, q0, p0 + arc - arc[0] + np.array([0.01, 0.0, 0.0]), options=CartesianOptions(task="position")
    )
    assert plan.max_deviation_mm < 0.1
    with pytest.raises(ConfigurationError, match="task='position'"):
        plan_cartesian(model, q0, [p0 + 0.01])


def test_errors() -> None:
    with pytest.raises(ConfigurationError, match=r"waypoints must be a \(k, 3\) array"):
        plan_cartesian(MODEL, Q0, [[0.0, 0.0]])
    with pytest.raises(ConfigurationError, match=r"waypoints 1 and 2 .* coincide"):
        plan_cartesian(MODEL, Q0, [P0 + 0.05, P0 + 0.05])
    with pytest.raises(ConfigurationError, match=r"orientations must be \(1, 3, 3\) rotation matrices"):
        plan_cartesian(MODEL, Q0, [P0 + 0.05], np.eye(3)[None].repeat(2, axis=0))
    with pytest.raises(ConfigurationError, match="must be rotation matrices"):
        plan_cartesian(MODEL, Q0, [P0 + 0.05], [2.0 * np.eye(3)])
    with pytest.raises(ConfigurationError, match=r"unit length within 0\.001"):
        plan_cartesian(MODEL, Q0, [P0 + 0.05], [[1.0, 0.1, 0.0, 0.0]])
    with pytest.raises(PlanningError, match="start configuration: joint m1_j2"):
        plan_cartesian(MODEL, np.array([0, 3.0, 0, 0, 0, 0, 0]), [P0])
    with pytest.raises(ConfigurationError, match="options must be CartesianOptions, got"):
        plan_cartesian(MODEL, Q0, [P0 + 0.05], options={"speed": 0.1})  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match="unknown end effector"):
        plan_cartesian(MODEL, Q0, [P0 + 0.05], options=CartesianOptions(ee="ee9"))


def test_options_are_checked_when_built() -> None:
    with pytest.raises(ConfigurationError, match=r"speed must be a positive number, got 0\.0"):
        CartesianOptions(speed=0.0)
    # booleans and text are not numbers; numpy numbers are
    with pytest.raises(ConfigurationError, match="speed must be a positive number, got True"):
        CartesianOptions(speed=True)
    with pytest.raises(ConfigurationError, match="step must be a positive number, got '1'"):
        CartesianOptions(step="1")  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match=r"unknown task .*one of: pose, position"):
        CartesianOptions(task=np.array([1, 2]))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="check_collisions must be true or false, got 1"):
        CartesianOptions(check_collisions=1)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="ee must be an end-effector name or a non-negative index"):
        CartesianOptions(ee=-1)
    with pytest.raises(ConfigurationError, match=r"a_max must be positive and finite"):
        CartesianOptions(a_max=[1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0])
    with pytest.raises(ConfigurationError, match="v_max must be real numbers"):
        CartesianOptions(v_max="fast")  # type: ignore[arg-type]
    opts = CartesianOptions(speed=np.float32(0.25), ee=np.int64(0), v_max=[1.0] * 7)  # type: ignore[arg-type]
    assert type(opts.speed) is float and opts.speed == pytest.approx(0.25) and opts.ee == 0
    assert isinstance(opts.v_max, np.ndarray) and not opts.v_max.flags.writeable


def test_argument_errors_are_configuration_errors() -> None:
    end = [P0 + 0.05]
    # each used to escape as a numpy ValueError
    with pytest.raises(ConfigurationError, match=r"v_max must be a positive number or 7 positive numbers"):
        plan_cartesian(MODEL, Q0, end, options=CartesianOptions(v_max=[1.0, 2.0]))
    for bad in ("abc", [[0.1, 0.2, 0.3], [0.1, 0.2]]):
        with pytest.raises(ConfigurationError, match="waypoints must be real numbers"):
            plan_cartesian(MODEL, Q0, bad)
    for orientations in ("x", [[1.0, 0.0, 0.0, 0.0], [1.0, 0.0]]):
        with pytest.raises(ConfigurationError, match="orientations must be real numbers"):
            plan_cartesian(MODEL, Q0, end, orientations)


def test_numpy_scalars_are_accepted_as_numbers() -> None:
    end = [P0 + np.array([0.05, 0.0, 0.0])]
    plan = plan_cartesian(MODEL, Q0, end, options=CartesianOptions(speed=0.1))
    options = CartesianOptions(
        speed=np.float32(0.1),  # type: ignore[arg-type]
        acceleration=np.float64(0.5),
        step=np.float32(1e-3),  # type: ignore[arg-type]
        rate_hz=np.int64(1000),  # type: ignore[arg-type]
    )
    same = plan_cartesian(MODEL, Q0, end, options=options)
    assert same.duration == pytest.approx(plan.duration, rel=1e-6)


def test_sizes_and_durations_are_bounded() -> None:
    end = [P0 + np.array([0.05, 0.0, 0.0])]
    # used to be a MemoryError: 1.6 TiB of path samples
    with pytest.raises(
        ConfigurationError, match=f"step=1e-12 m would sample .* more than {MAX_PATH_SAMPLES}"
    ):
        plan_cartesian(MODEL, Q0, end, options=CartesianOptions(step=1e-12))
    with pytest.raises(ConfigurationError, match=f"more than {MAX_PATH_LENGTH:g} m"):
        plan_cartesian(MODEL, Q0, [P0 + np.array([1e9, 0.0, 0.0])])
    # tiny limits: the duration, not numpy's "Maximum allowed size exceeded"
    for kwargs in ({"v_max": 1e-300}, {"a_max": 1e-300}, {"speed": 1e-300}, {"acceleration": 1e-300}):
        with pytest.raises(PlanningError, match=r"the path would take .* s, more than 1e\+06 s"):
            plan_cartesian(MODEL, Q0, end, options=CartesianOptions(**kwargs))  # type: ignore[arg-type]
    with pytest.raises(
        ConfigurationError, match=f"rate_hz=1e\\+12 would give .* more than the limit {MAX_SAMPLES}"
    ):
        plan_cartesian(MODEL, Q0, end, options=CartesianOptions(rate_hz=1e12))


def test_smallest_eigenvalue_kernel_against_numpy() -> None:
    """The Jacobi fallback for Gram matrices singular to working precision, against LAPACK."""
    from modman.planning._ik_path import min_eigenvalue

    rng = np.random.default_rng(5)
    for rank in (6, 5, 3):
        J = rng.normal(size=(6, rank)) @ rng.normal(size=(rank, 7))
        G = J @ J.T
        low = min_eigenvalue(G, np.empty((6, 6)))
        assert low == pytest.approx(np.linalg.eigvalsh(G)[0], abs=1e-12 * np.abs(G).max())
