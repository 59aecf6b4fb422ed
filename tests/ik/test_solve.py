"""IK round trips and guarantees, each answer checked with the numpy reference FK.

Targets are FK of random configurations within limits (reachable by construction), over the
paper's arms, random assemblies of the test catalog (prismatic joints, trees), and task masks.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics, se3
from modman.catalog import Catalog, load_catalog
from modman.ik import SolverOptions, solve
from modman.model import Model
from tests.conftest import DATA
from tests.ik.checks import axis_angle, pose_errors, reached
from tests.strategies import assemblies

TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")
DUAL = "00010-00311-21114-00212-22214-00512-23112-00101;00010-00321-21214-00212-22114-00512-23212-00101"
FORK = "90010-90511-90801;90010-90521-90801"  # turntable yaw and fork j0 shared, j1 / j2 (prismatic) not
PRISMATIC = "90010-90211-90111-90321-90111-90211-90704"  # 8 DOF, three prismatic joints


def targets_of(model: Model, rng: np.random.Generator, B: int) -> tuple[np.ndarray, np.ndarray]:
    q = rng.uniform(model.lower, model.upper, size=(B, model.dof))
    return q, forward_kinematics(model, q, backend="numpy")


def assert_solved(model: Model, res, T_target: np.ndarray, ee: int = 0, tol: float = 1e-6) -> None:  # type: ignore[no-untyped-def]
    dp, dw = pose_errors(reached(model, res.q, ee), T_target)
    assert np.all(dp <= tol + 1e-12), dp.max()
    assert np.all(dw <= tol + 1e-12), dw.max()
    assert np.all(model.within_limits(res.q))


@pytest.mark.parametrize("code", [PAPER_6DOF, PAPER_7DOF])
def test_paper_arms_reach_every_reachable_target(code: str) -> None:
    model = build_model(code)
    _, T = targets_of(model, np.random.default_rng(3), 300)
    res = solve(model, T[:, 0])
    assert res.success.all()
    assert res.q.shape == (300, model.dof) and res.success.shape == (300,)
    assert_solved(model, res, T[:, 0])
    # the reported errors are the true ones
    dp, dw = pose_errors(reached(model, res.q, 0), T[:, 0])
    np.testing.assert_allclose(res.position_error, dp, atol=1e-12)
    np.testing.assert_allclose(res.orientation_error, dw, atol=1e-9)


def test_single_target_shapes_and_tighter_tolerance() -> None:
    model = build_model(PAPER_6DOF)
    _, T = targets_of(model, np.random.default_rng(4), 1)
    res = solve(model, T[0, 0], options=SolverOptions(tol_position=1e-10, tol_orientation=1e-10))
    assert res.q.shape == (6,) and res.success.shape == () and bool(res.success)
    assert_solved(model, res, T[0, 0], tol=1e-10)
    assert res.ee == ("ee0",) and res.method == "dls"
    for a in (res.q, res.success, res.position_error, res.orientation_error, res.iterations, res.attempts):
        assert not a.flags.writeable  # the answer cannot be edited in place
    assert res.success.dtype == np.bool_ and res.iterations.dtype == np.int64
    with pytest.raises(ValueError, match="read-only"):
        res.q[0] = 1.0


@pytest.mark.parametrize("method", ["dls", "nr"])
def test_batched_and_single_solves_agree(method: str) -> None:
    model = build_model(PAPER_7DOF)
    _, T = targets_of(model, np.random.default_rng(5), 12)
    batch = solve(
        model, T[:, 0], options=SolverOptions(method=method, seed=7)
    )  # 12 targets: the parallel kernel
    for b in range(12):
        one = solve(model, T[b, 0], options=SolverOptions(method=method, seed=7))
        np.testing.assert_array_equal(one.q, batch.q[b])
        assert one.success == batch.success[b] and one.iterations == batch.iterations[b]
    # any leading batch shape
    grid = solve(model, T[:, 0].reshape(3, 4, 4, 4), options=SolverOptions(method=method, seed=7))
    np.testing.assert_array_equal(grid.q.reshape(12, 7), batch.q)


def test_nr_is_the_newton_raphson_of_the_paper() -> None:
    # from a nearby guess it converges in a few quadratic steps, without damping
    model = build_model(PAPER_6DOF)
    rng = np.random.default_rng(6)
    q_true, T = targets_of(model, rng, 50)
    q_true = np.clip(q_true, model.lower + 0.1, model.upper - 0.1)
    T = forward_kinematics(model, q_true)
    res = solve(
        model,
        T[:, 0],
        q0=q_true + rng.normal(0.0, 0.02, q_true.shape),
        options=SolverOptions(method="nr", restarts=0),
    )
    assert res.success.all() and res.method == "nr"
    assert np.median(res.iterations) <= 3 and res.iterations.max() <= 8
    assert_solved(model, res, T[:, 0])


def test_nr_reaches_random_targets_with_restarts() -> None:
    model = build_model(PAPER_7DOF)
    _, T = targets_of(model, np.random.default_rng(7), 30)
    res = solve(model, T[:, 0], options=SolverOptions(method="nr"))
    assert res.success.mean() >= 0.95
    ok = res.success
    dp, dw = pose_errors(reached(model, res.q[ok], 0), T[ok, 0])
    assert dp.max() <= 1e-6 and dw.max() <= 1e-6 and model.within_limits(res.q[ok]).all()


@settings(max_examples=30)
@given(data=st.data())
def test_round_trips_on_random_assemblies(data: st.DataObject) -> None:
    """Every end effector of random trees (prismatic joints included) solved together."""
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    _, T = targets_of(model, rng, 8)
    res = solve(model, {name: T[:, k] for k, name in enumerate(model.end_effectors)})
    assert res.success.all(), (model.codes, res)
    for k in range(len(model.end_effectors)):
        assert_solved(model, res, T[:, k], ee=k)


def test_tree_shared_joints_move_for_both_end_effectors() -> None:
    model = build_model(FORK, catalog=TEST_CATALOG)
    assert model.ee_mask[:, :2].all()  # yaw and j0 carry both end effectors
    _, T = targets_of(model, np.random.default_rng(8), 40)
    q0 = np.zeros(model.dof)  # start away from the answer
    res = solve(model, {"ee0": T[:, 0], "ee1": T[:, 1]}, q0=q0)
    assert res.success.all() and res.ee == ("ee0", "ee1")
    assert_solved(model, res, T[:, 0], ee=0)
    assert_solved(model, res, T[:, 1], ee=1)
    # the shared joints moved from q0 to serve both targets
    assert np.abs(res.q[:, :2] - q0[:2]).max() > 0.1
    # the same targets as a sequence matching ee=
    seq = solve(model, [T[:, 1], T[:, 0]], ee=["ee1", "ee0"], q0=q0)
    assert seq.success.all() and seq.ee == ("ee1", "ee0")
    assert_solved(model, seq, T[:, 0], ee=0)
    assert_solved(model, seq, T[:, 1], ee=1)


def test_dual_arm_solved_at_once() -> None:
    model = build_model(DUAL)
    _, T = targets_of(model, np.random.default_rng(9), 20)
    res = solve(model, {"ee0": T[:, 0], "ee1": T[:, 1]})
    assert res.success.all()
    assert_solved(model, res, T[:, 0], ee=0)
    assert_solved(model, res, T[:, 1], ee=1)


def test_a_tree_end_effector_without_target_is_free() -> None:
    model = build_model(DUAL)
    _, T = targets_of(model, np.random.default_rng(10), 10)
    res = solve(model, T[:, 1], ee="ee1")
    assert res.success.all() and res.ee == ("ee1",)
    assert_solved(model, res, T[:, 1], ee=1)


def test_prismatic_chain_all_masks() -> None:
    model = build_model(PRISMATIC, catalog=TEST_CATALOG)
    assert sum(j.type == "prismatic" for j in model.joints) == 3
    _, T = targets_of(model, np.random.default_rng(11), 40)
    res = solve(model, T[:, 0])
    assert res.success.all()
    assert_solved(model, res, T[:, 0])


def test_position_mask_reaches_positions_with_any_orientation() -> None:
    model = build_model(PAPER_6DOF)
    rng = np.random.default_rng(12)
    _, T = targets_of(model, rng, 50)
    # a random orientation with each reachable position: in general not reachable as a pose
    T_goal = T[:, 0].copy()
    T_goal[:, :3, :3] = se3.exp(np.c_[rng.normal(size=(50, 3)), np.zeros((50, 3))], 1.0)[:, :3, :3]
    res = solve(model, T_goal, mask="position")
    assert res.success.all()
    assert np.all(res.orientation_error == 0.0)
    dp, _ = pose_errors(reached(model, res.q, 0), T_goal)
    assert dp.max() <= 1e-6 and model.within_limits(res.q).all()


def test_axis_mask_aligns_the_approach_axis_and_leaves_the_roll_free() -> None:
    model = build_model(PAPER_6DOF)
    rng = np.random.default_rng(13)
    _, T = targets_of(model, rng, 50)
    # turn each target about its own z: same position and approach axis, another roll
    roll = se3.exp(np.c_[np.zeros((50, 2)), rng.uniform(-3, 3, 50), np.zeros((50, 3))], 1.0)
    T_goal = T[:, 0] @ roll
    res = solve(model, T_goal, mask="axis")
    assert res.success.all()
    T_got = reached(model, res.q, 0)
    dp, _ = pose_errors(T_got, T_goal)
    assert dp.max() <= 1e-6
    assert axis_angle(T_got[:, :3, 2], T_goal[:, :3, 2]).max() <= 1e-6
    np.testing.assert_allclose(
        res.orientation_error, axis_angle(T_got[:, :3, 2], T_goal[:, :3, 2]), atol=1e-9
    )


def test_axis_mask_with_another_tool_axis() -> None:
    model = build_model(PAPER_6DOF)
    _, T = targets_of(model, np.random.default_rng(14), 20)
    from modman.ik import TaskMask

    res = solve(model, T[:, 0], mask=TaskMask.approach((1.0, 0.0, 0.0)))
    assert res.success.all()
    T_got = reached(model, res.q, 0)
    assert axis_angle(T_got[:, :3, 0], T[:, 0, :3, 0]).max() <= 1e-6


def test_rest_posture_pulls_redundant_solutions_toward_it() -> None:
    model = build_model(PAPER_7DOF)
    rng = np.random.default_rng(15)
    q_true = rng.uniform(model.lower + 0.5, model.upper - 0.5, size=(100, 7))
    T = forward_kinematics(model, q_true)[:, 0]
    q0 = q_true + rng.normal(0.0, 0.15, q_true.shape)
    free = solve(model, T, q0=q0, options=SolverOptions(restarts=0))
    posed = np.stack(
        [
            solve(model, T[b], q0=q0[b], rest=q_true[b], options=SolverOptions(restarts=0)).q
            for b in range(len(T))
        ]
    )
    ok = free.success
    assert ok.mean() > 0.9
    dist_free = np.linalg.norm(free.q[ok] - q_true[ok], axis=1)
    dist_posed = np.linalg.norm(posed[ok] - q_true[ok], axis=1)
    assert np.median(dist_posed) < 0.7 * np.median(dist_free)
    # and the posture never costs the task
    res = solve(model, T, rest=q_true[0])
    assert res.success.all()
    assert_solved(model, res, T)


def test_unreachable_targets_fail_within_the_iteration_bound() -> None:
    model = build_model(PAPER_6DOF)
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, :3, 3] = [[3.0, 0.0, 0.5], [0.0, -4.0, 1.0], [0.0, 0.0, -5.0]]  # far outside the ~1.4 m reach
    t0 = time.perf_counter()
    res = solve(model, T, options=SolverOptions(max_iterations=20, restarts=15))
    assert time.perf_counter() - t0 < 5.0
    assert not res.success.any()
    assert np.all(res.attempts == 16)
    assert np.all(res.iterations <= 16 * 20)
    # the best residual is returned, with its true errors, and it is within limits
    dp, _ = pose_errors(reached(model, res.q, 0), T)
    np.testing.assert_allclose(res.position_error, dp, atol=1e-12)
    assert np.all(dp > 1.0) and model.within_limits(res.q).all()


@settings(max_examples=40)
@given(data=st.data())
def test_success_is_never_reported_above_tolerance(data: st.DataObject) -> None:
    """Property: whatever the target (reachable or not), success means within tolerance and limits."""
    catalog: Catalog = data.draw(st.sampled_from([TEST_CATALOG, build_model(PAPER_6DOF).assembly.catalog]))
    model = build_model(data.draw(assemblies(catalog, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    tol = data.draw(st.sampled_from([1e-3, 1e-6, 1e-9]))
    method = data.draw(st.sampled_from(["dls", "nr"]))
    mask = data.draw(st.sampled_from(["pose", "position", "axis"]))
    _, T = targets_of(model, rng, 6)
    T = T[:, 0]
    # perturb some targets so they may be unreachable
    T[:3, :3, 3] += rng.normal(0.0, 0.3, (3, 3))
    res = solve(
        model,
        T,
        ee=0,
        mask=mask,
        options=SolverOptions(method=method, tol_position=tol, tol_orientation=tol, restarts=5),
    )
    T_got = reached(model, res.q, 0)
    dp, dw = pose_errors(T_got, T)
    if mask == "axis":
        dw = axis_angle(T_got[:, :3, 2], T[:, :3, 2])
    elif mask == "position":
        dw = np.zeros_like(dw)
    ok = res.success
    assert np.all(dp[ok] <= tol + 1e-12) and np.all(dw[ok] <= tol + 1e-9)
    assert model.within_limits(res.q[ok]).all()
    # reported errors are the true ones, success or not
    np.testing.assert_allclose(res.position_error, dp, atol=1e-9)
    np.testing.assert_allclose(res.orientation_error, dw, atol=1e-7)


def test_targets_are_world_poses_with_a_moved_base_and_a_tool() -> None:
    T_world_base = se3.from_xyz_rpy([0.5, -0.3, 0.8], [0.2, -0.4, 1.1])
    T_tool = se3.from_xyz_rpy([0.0, 0.02, 0.1], [0.0, 0.3, 0.0])
    model = build_model(PAPER_7DOF, T_world_base=T_world_base, T_ee_tool=T_tool)
    _, T = targets_of(model, np.random.default_rng(16), 40)
    assert not np.allclose(T[:, 0, :3, 3], forward_kinematics(build_model(PAPER_7DOF), np.zeros(7))[0, :3, 3])
    res = solve(model, T[:, 0])
    assert res.success.all()
    assert_solved(model, res, T[:, 0])
