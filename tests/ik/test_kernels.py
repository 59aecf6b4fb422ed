"""The compiled kernels against the numpy reference, and both against independent formulas.

The two implementations run the same algorithm: each building block agrees to rounding, and whole
solves agree target by target (same restarts, same iterations, same answer).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model, fk_and_jacobian, forward_kinematics, so3
from modman.catalog import load_catalog
from modman.errors import UnknownNameError
from modman.ik import compiled, reference, solve
from modman.ik.layout import LOWER, REVOLUTE, UPPER
from modman.ik.options import SolverOptions
from modman.ik.seeds import ORIENTATION_WEIGHT, cell_keys, seed_table
from modman.ik.solver import joint_table
from modman.ik.task import build_task
from tests.conftest import DATA
from tests.ik.test_solve import DUAL
from tests.strategies import assemblies

TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")


def random_rotations(rng: np.random.Generator, B: int) -> np.ndarray:
    w = rng.normal(size=(B, 3))
    w *= rng.uniform(0.0, np.pi, (B, 1)) / np.linalg.norm(w, axis=1, keepdims=True)
    return so3.exp(w)


def test_random_starts_are_uniform_within_limits_and_reproducible() -> None:
    model = build_model(PAPER_7DOF)
    joint = joint_table(model)
    attempts = np.arange(40000)
    q = reference.random_start(3, attempts, joint)
    assert np.all((q >= model.lower) & (q <= model.upper))
    u = (q - model.lower) / (model.upper - model.lower)
    # odd attempts: uniform over each range; even ones: uniform over its middle half
    for rows, lo, hi in ((attempts % 2 == 1, 0.0, 1.0), (attempts % 2 == 0, 0.25, 0.75)):
        v = (u[rows] - lo) / (hi - lo)
        assert v.min() >= 0.0 and v.max() <= 1.0
        counts = np.stack([np.histogram(v[:, j], bins=10, range=(0, 1))[0] for j in range(7)])
        assert np.abs(counts / rows.sum() - 0.1).max() < 0.015
        assert abs(np.corrcoef(v[:, 0], v[:, 1])[0, 1]) < 0.03
    row = np.empty(7)
    for a in (0, 1, 777):
        compiled.random_start(3, a, joint, row)
        np.testing.assert_array_equal(row, q[a])
    assert not np.allclose(reference.random_start(4, attempts[:5], joint), q[:5])


def test_projection_wraps_whole_turns_and_clamps() -> None:
    model = build_model("90010-90211-90321-90211-90801", catalog=TEST_CATALOG)
    joint = joint_table(model)
    rng = np.random.default_rng(0)
    q = rng.uniform(-10.0, 10.0, (500, model.dof))
    for clamp in (False, True):
        qp, inside = reference.project(q, joint, clamp)
        rev = joint[REVOLUTE] != 0.0
        turns = (qp[:, rev] - q[:, rev]) / (2 * np.pi)
        if not clamp:
            np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)  # whole turns only
            np.testing.assert_array_equal(qp[:, ~rev], q[:, ~rev])
            np.testing.assert_array_equal(inside, np.all((qp >= joint[LOWER]) & (qp <= joint[UPPER]), axis=1))
        else:
            assert np.all((qp >= joint[LOWER]) & (qp <= joint[UPPER])) and inside.all()
        for b in range(0, 500, 50):
            row = q[b].copy()
            assert compiled.project(row, joint, clamp) == inside[b]
            np.testing.assert_array_equal(row, qp[b])


def test_rotation_log_and_axis_error_match_independent_formulas() -> None:
    rng = np.random.default_rng(1)
    R = random_rotations(rng, 400)
    R[:10] = so3.exp(rng.normal(size=(10, 3)) * 1e-9)  # near identity
    axis = rng.normal(size=(10, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    R[10:20] = so3.exp(axis * (np.pi - rng.uniform(0, 1e-7, (10, 1))))  # near pi
    w, th = reference.rotation_log(R)
    np.testing.assert_allclose(so3.exp(w), R, atol=1e-9)  # exp(log R) = R
    np.testing.assert_allclose(th, np.linalg.norm(w, axis=1), atol=1e-12)
    for b in range(0, 400, 7):
        out = compiled.rotation_log(*R[b].ravel())
        np.testing.assert_allclose(out[:3], w[b], atol=1e-12)
        assert abs(out[3] - th[b]) < 1e-12
    a = np.array([0.0, 0.0, 1.0])
    u = np.array([1.0, 0.0, 0.0])
    t = R[:, :, 2]
    w, th = reference.axis_error(a, t, u)
    np.testing.assert_allclose(th, np.arccos(np.clip(t @ a, -1, 1)), atol=1e-7)
    np.testing.assert_allclose((so3.exp(w) @ a), t, atol=1e-9)  # the rotation turns a onto t
    for b in range(0, 400, 7):
        out = compiled.axis_error(*a, *t[b], *u)
        np.testing.assert_allclose(out[:3], w[b], atol=1e-12)
    # opposite axes: a half turn about u
    w, th = reference.axis_error(a, -a[None], u)
    np.testing.assert_allclose(w[0], np.pi * u) and np.testing.assert_allclose(th, np.pi)
    np.testing.assert_allclose(compiled.axis_error(*a, *(-a), *u)[:3], np.pi * u)


@settings(max_examples=25)
@given(data=st.data())
def test_residuals_and_steps_agree(data: st.DataObject) -> None:
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    k = len(model.end_effectors)
    masks = {name: data.draw(st.sampled_from(["pose", "position", "axis"])) for name in model.end_effectors}
    q = rng.uniform(model.lower, model.upper, (5, model.dof))
    T_goal, _ = fk_and_jacobian(model, rng.uniform(model.lower, model.upper, (5, model.dof)))
    task = build_task(model, {name: T_goal[:, e] for e, name in enumerate(model.end_effectors)}, mask=masks)
    T, J = fk_and_jacobian(model, q, frame="body", backend="numpy")
    e, A, sq, pe, oe, errs = reference.residual(T, J, task.T_world_target, task.ee, task.kinds, task.frames)
    assert e.shape == (5, task.rows) and A.shape == (5, task.rows, model.dof)
    joint = joint_table(model, rest=rng.uniform(model.lower, model.upper))
    fp, ip = SolverOptions().packed(has_q0=False, has_rest=True)
    z = reference.posture(q, joint, fp, ip)
    dq_ref = reference.dls_step(q, A, e, sq, z, joint, fp)
    m, n = task.rows, model.dof
    for b in range(5):
        ek, Ak, errs_k = np.empty(m), np.empty((m, n)), np.empty((k, 2))
        out = compiled.residual(
            T[b].reshape(k, 16),
            J[b],
            task.T_world_target[b].reshape(k, 16),
            task.ee,
            task.kinds,
            task.frames,
            ek,
            Ak,
            errs_k,
        )
        np.testing.assert_allclose(errs_k, errs[b], atol=1e-12)
        # the per-target errors are the true ones (independent of the residual rows)
        for i, eidx in enumerate(task.ee):
            G = task.T_world_target[b, i]
            assert errs_k[i, 0] == pytest.approx(np.linalg.norm(G[:3, 3] - T[b, eidx, :3, 3]), abs=1e-12)
        np.testing.assert_allclose(ek, e[b], atol=1e-12)
        np.testing.assert_allclose(Ak, A[b], atol=1e-12)
        np.testing.assert_allclose(out, [sq[b], pe[b], oe[b]], atol=1e-12)
        zk, dq = np.empty(n), np.empty(n)
        compiled.posture(q[b], joint, fp, ip, zk)
        np.testing.assert_allclose(zk, z[b], atol=1e-15)
        d = max(min(m, n), 1)
        compiled.dls_step(q[b], Ak, ek, m, sq[b], zk, joint, fp, np.empty((d, d)), np.empty(max(m, n)), dq)
        np.testing.assert_allclose(dq, dq_ref[b], atol=1e-9)
        if n:
            Gk, yk = np.empty((d, d)), np.empty(max(m, n))
            compiled.nr_step(A[b].copy(), e[b].copy(), m, z[b].copy(), Gk, yk, dq)
            ref = reference.nr_step(A[b : b + 1], e[b : b + 1], z[b : b + 1])[0]
            np.testing.assert_allclose(dq, ref, rtol=1e-7, atol=1e-8)


def test_damped_step_is_the_regularised_least_squares_solution() -> None:
    rng = np.random.default_rng(2)
    for m, n in [(6, 7), (6, 6), (6, 4), (3, 8)]:
        A = rng.normal(size=(20, m, n))
        e = rng.normal(size=(20, m))
        z = rng.normal(size=(20, n))
        lam = rng.uniform(1e-6, 1.0, 20)
        dq = reference.step(A, e, lam, z)
        for b in range(20):
            # argmin |A dq - e|^2 + lam |dq - z|^2 as a stacked least-squares problem (lstsq: SVD)
            M = np.vstack([A[b], np.sqrt(lam[b]) * np.eye(n)])
            rhs = np.concatenate([e[b], np.sqrt(lam[b]) * z[b]])
            np.testing.assert_allclose(dq[b], np.linalg.lstsq(M, rhs, rcond=None)[0], atol=1e-9)
            G, y, out = np.empty((min(m, n),) * 2), np.empty(max(m, n)), np.empty(n)
            assert compiled.step(A[b], e[b], m, lam[b], z[b], G, y, out)
            np.testing.assert_allclose(out, dq[b], atol=1e-9)
        # the Newton-Raphson step is the minimum-norm least-squares solution, also where A is
        # rank deficient (the kernel's SVD fallback; its Cholesky path otherwise)
        if m <= n:
            A[10:, 1] = A[10:, 0]  # a repeated row
        else:
            A[10:, :, 1] = A[10:, :, 0]  # a repeated column
        zero = np.zeros((20, n))
        nr = reference.nr_step(A, e, zero)
        for b in range(20):
            min_norm = np.linalg.lstsq(A[b], e[b], rcond=None)[0]
            np.testing.assert_allclose(nr[b], min_norm, atol=1e-9)
            G, y, out = np.empty((min(m, n),) * 2), np.empty(max(m, n)), np.empty(n)
            compiled.nr_step(A[b].copy(), e[b], m, zero[b], G, y, out)
            np.testing.assert_allclose(out, min_norm, atol=1e-8)


def test_locked_joints_do_not_move_and_steps_are_limited() -> None:
    model = build_model(PAPER_7DOF)
    joint = joint_table(model)
    fp, _ = SolverOptions(max_step=0.2).packed(has_q0=False, has_rest=False)
    rng = np.random.default_rng(3)
    q = rng.uniform(model.lower, model.upper, (200, 7))
    q[:, 1] = model.lower[1]  # joint 1 at its lower limit
    T_goal, _ = fk_and_jacobian(model, rng.uniform(model.lower, model.upper, (200, 7)))
    task = build_task(model, T_goal[:, 0])
    T, J = fk_and_jacobian(model, q, frame="body")
    e, A, sq, _, _, _ = reference.residual(T, J, task.T_world_target, task.ee, task.kinds, task.frames)
    dq = reference.dls_step(q, A, e, sq, np.zeros_like(q), joint, fp)
    assert np.all(dq[:, 1] >= 0.0)  # never pushed further out
    assert np.abs(dq).max() <= 0.2 + 1e-15
    free = reference.step(A, e, fp[3] * 0.5 * sq + fp[2], np.zeros_like(q))
    pushed = free[:, 1] < 0.0
    assert pushed.sum() > 20 and np.all(dq[pushed, 1] == 0.0)


@settings(max_examples=15)
@given(data=st.data())
def test_whole_solves_agree(data: st.DataObject) -> None:
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    mask = data.draw(st.sampled_from(["pose", "position", "axis"]))
    q = rng.uniform(model.lower, model.upper, (10, model.dof))
    T, _ = fk_and_jacobian(model, q)
    targets = {name: T[:, e] for e, name in enumerate(model.end_effectors)}
    targets["ee0"] = targets["ee0"].copy()
    targets["ee0"][:3, :3, 3] += 0.5  # some unreachable ones too
    kw = dict(mask=mask, restarts=4, max_iterations=15)
    fast = solve(model, targets, **kw)  # type: ignore[arg-type]
    slow = solve(model, targets, backend="numpy", **kw)  # type: ignore[arg-type]
    # the same answer, target by target, up to rounding differences that a few chaotic
    # trajectories may amplify
    same = (fast.success == slow.success) & (fast.iterations == slow.iterations)
    same &= np.abs(fast.q - slow.q).max(axis=1, initial=0.0) < 1e-6
    assert same.mean() >= 0.8, (model.codes, same)


@settings(max_examples=15)
@given(data=st.data())
def test_whole_newton_raphson_solves_agree_near_a_solution(data: st.DataObject) -> None:
    # undamped Newton steps amplify rounding far from a solution (the two pseudo-inverses come
    # from different LAPACK builds), so the comparison runs where Newton converges: near one
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    q = rng.uniform(model.lower, model.upper, (10, model.dof))
    T, _ = fk_and_jacobian(model, q)
    targets = {name: T[:, e] for e, name in enumerate(model.end_effectors)}
    q0 = q + rng.normal(0.0, 0.01, q.shape)
    kw = dict(method="nr", q0=q0, restarts=0, max_iterations=10)
    fast = solve(model, targets, **kw)  # type: ignore[arg-type]
    slow = solve(model, targets, backend="numpy", **kw)  # type: ignore[arg-type]
    np.testing.assert_array_equal(fast.success, slow.success)
    np.testing.assert_array_equal(fast.iterations, slow.iterations)
    np.testing.assert_allclose(fast.q, slow.q, atol=1e-8)


@settings(max_examples=15)
@given(data=st.data())
def test_seed_lookup_agrees_and_picks_the_nearest_in_the_cell(data: st.DataObject) -> None:
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    table = seed_table(model)
    # the table: configurations within limits, their FK poses, keys sorted per end effector
    assert model.within_limits(table.q).all()
    T = forward_kinematics(model, table.q)
    np.testing.assert_allclose(table.poses, T[:, :, :3, :].reshape(len(table.q), -1, 12), atol=1e-12)
    assert np.all(np.diff(table.keys, axis=1) >= 0)
    np.testing.assert_array_equal(
        table.keys, cell_keys(T[:, :, :3, 3], table.cell).T[np.arange(len(table.keys))[:, None], table.order]
    )
    masks = {name: data.draw(st.sampled_from(["pose", "position", "axis"])) for name in model.end_effectors}
    T_goal = forward_kinematics(model, rng.uniform(model.lower, model.upper, (20, model.dof)))
    task = build_task(model, {name: T_goal[:, e] for e, name in enumerate(model.end_effectors)}, mask=masks)
    q_ref, found = reference.seed_start(task.T_world_target, task.ee, task.kinds, task.frames, table.packed())
    k = len(task.ee)
    for b in range(20):
        q = np.zeros(model.dof)
        hit = compiled.seed_start(
            task.T_world_target[b].reshape(k, 16), task.ee, task.kinds, task.frames, table.packed(), q
        )
        assert hit == found[b]
        if hit:
            np.testing.assert_array_equal(q, q_ref[b])
            # brute force over the entries in the same cell: none is nearer
            e0 = task.ee[0]
            same = cell_keys(T[:, e0, :3, 3], table.cell) == cell_keys(
                task.T_world_target[b, 0, :3, 3], table.cell
            )
            assert same[np.flatnonzero((table.q == q).all(axis=1))[0]]
            d = np.zeros(len(table.q))
            for i, e in enumerate(task.ee):
                G = task.T_world_target[b, i]
                d += np.sum((T[:, e, :3, 3] - G[:3, 3]) ** 2, axis=1)
                if task.kinds[i] == 0:
                    d += ORIENTATION_WEIGHT * (3 - np.einsum("kij,ij->k", T[:, e, :3, :3], G[:3, :3]))
                elif task.kinds[i] == 2:
                    a = task.frames[i, 0]
                    d += ORIENTATION_WEIGHT * 2 * (1 - (T[:, e, :3, :3] @ a) @ (G[:3, :3] @ a))
            assert d[(table.q == q).all(axis=1)].min() <= d[same].min() + 1e-12


def test_nearest_starts_save_work_over_random_ones() -> None:
    model = build_model(PAPER_6DOF)
    T = forward_kinematics(model, np.random.default_rng(4).uniform(model.lower, model.upper, (300, 6)))[:, 0]
    nearest = solve(model, T)
    random = solve(model, T, start="random")
    assert nearest.success.all() and random.success.all()
    assert nearest.iterations.mean() < 0.8 * random.iterations.mean()
    with pytest.raises(UnknownNameError, match="unknown IK start 'best', one of: nearest, random"):
        solve(model, T[0], start="best")  # type: ignore[arg-type]


def test_restarts_of_a_tree_keep_the_chains_already_solved() -> None:
    model = build_model("90010-90511-90801;90010-90521-90801", catalog=TEST_CATALOG)  # yaw, j0 shared
    dep = model.ee_mask  # joints: yaw, j0 (both chains), j1 (ee0), j2 (ee1)
    fp, _ = SolverOptions().packed(has_q0=False, has_rest=False)
    errs = np.array([[[1e-9, 1e-9], [0.1, 0.0]]])  # ee0 solved, ee1 not
    np.testing.assert_array_equal(reference.keep_solved(errs, dep, fp), [[False, False, True, False]])
    keep = np.zeros(4, dtype=bool)
    compiled.keep_solved(errs[0], dep, fp, np.zeros(4), keep)
    np.testing.assert_array_equal(keep, [False, False, True, False])
    both = np.array([[[1e-9, 1e-9], [1e-9, 0.0]]])
    assert reference.keep_solved(both, dep, fp).all()


def test_dual_arm_targets_are_all_reached() -> None:
    model = build_model(DUAL)
    T = forward_kinematics(model, np.random.default_rng(3).uniform(model.lower, model.upper, (100, 12)))
    res = solve(model, {"ee1": T[:, 1], "ee0": T[:, 0]})
    assert res.success.all()
