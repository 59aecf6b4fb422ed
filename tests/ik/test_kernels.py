"""The compiled kernels' building blocks against independent formulas.

Each block is checked by what it must compute: rotation logs by ``exp(log R) = R``, residual rows
by so3 and the body Jacobian of :mod:`modman.kinematics`, damped and Newton steps by least-squares
problems solved with ``numpy.linalg.lstsq``, seed lookups by brute force, the padded batch of
trees by FK of its answers.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model, fk_and_jacobian, forward_kinematics, so3
from modman.catalog import load_catalog
from modman.errors import ConfigurationError
from modman.ik import SolverOptions, compiled, layout, solve
from modman.ik.layout import LOWER, REST, REVOLUTE, UPPER
from modman.ik.seeds import ORIENTATION_WEIGHT, cell_keys, seed_table
from modman.ik.solver import kernel_tree
from modman.ik.task import build_task
from tests.conftest import DATA
from tests.ik.checks import pose_errors
from tests.ik.test_solve import DUAL
from tests.strategies import assemblies

TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")


def random_rotations(rng: np.random.Generator, B: int) -> np.ndarray:
    w = rng.normal(size=(B, 3))
    w *= rng.uniform(0.0, np.pi, (B, 1)) / np.linalg.norm(w, axis=1, keepdims=True)
    return so3.exp(w)


def joint_table(model, rest=None):  # type: ignore[no-untyped-def]
    """The kernels' joint table, written out from the model (not from the packing)."""
    table = np.zeros((4, model.dof))
    table[LOWER], table[UPPER] = model.lower, model.upper
    table[REVOLUTE] = [j.type == "revolute" for j in model.joints]
    if rest is not None:
        table[REST] = rest
    return table


def test_the_packing_is_the_model() -> None:
    model = build_model(DUAL)
    tree = kernel_tree(model)
    np.testing.assert_array_equal(tree.joint, joint_table(model))
    np.testing.assert_array_equal(tree.dep, model.ee_mask)  # walked up the tree, not copied
    assert not tree.joint.flags.writeable and tree.dof == 12 and tree.n_ee == 2


def test_random_starts_are_uniform_within_limits_and_reproducible() -> None:
    model = build_model(PAPER_7DOF)
    joint = joint_table(model)
    attempts = np.arange(20000)
    q = np.empty((len(attempts), 7))
    for a in attempts:
        compiled.random_start(3, a, joint, q[a])
    assert np.all((q >= model.lower) & (q <= model.upper))
    u = (q - model.lower) / (model.upper - model.lower)
    # odd attempts: uniform over each range; even ones: uniform over its middle half
    for rows, lo, hi in ((attempts % 2 == 1, 0.0, 1.0), (attempts % 2 == 0, 0.25, 0.75)):
        v = (u[rows] - lo) / (hi - lo)
        assert v.min() >= 0.0 and v.max() <= 1.0
        counts = np.stack([np.histogram(v[:, j], bins=10, range=(0, 1))[0] for j in range(7)])
        assert np.abs(counts / rows.sum() - 0.1).max() < 0.02
        assert abs(np.corrcoef(v[:, 0], v[:, 1])[0, 1]) < 0.04
    row = np.empty(7)
    for a in (0, 1, 777):
        compiled.random_start(3, a, joint, row)
        np.testing.assert_array_equal(row, q[a])  # a function of (seed, attempt) only
        compiled.random_start(4, a, joint, row)
        assert not np.allclose(row, q[a])


def test_projection_wraps_whole_turns_and_clamps() -> None:
    model = build_model("90010-90211-90321-90211-90801", catalog=TEST_CATALOG)
    joint = joint_table(model)
    rev = joint[REVOLUTE] != 0.0
    middle = 0.5 * (joint[LOWER] + joint[UPPER])
    rng = np.random.default_rng(0)
    for q in rng.uniform(-10.0, 10.0, (300, model.dof)):
        wrapped = q.copy()
        inside = compiled.project(wrapped, joint, False)
        turns = (wrapped[rev] - q[rev]) / (2 * np.pi)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)  # whole turns only
        assert np.all(np.abs(wrapped[rev] - middle[rev]) <= np.pi + 1e-12)  # the nearest turn
        np.testing.assert_array_equal(wrapped[~rev], q[~rev])
        assert inside == bool(np.all((wrapped >= joint[LOWER]) & (wrapped <= joint[UPPER])))
        clamped = q.copy()
        assert compiled.project(clamped, joint, True)
        np.testing.assert_array_equal(clamped, np.clip(wrapped, joint[LOWER], joint[UPPER]))


def test_rotation_log_and_axis_error_match_independent_formulas() -> None:
    rng = np.random.default_rng(1)
    R = random_rotations(rng, 400)
    R[:10] = so3.exp(rng.normal(size=(10, 3)) * 1e-9)  # near identity
    axis = rng.normal(size=(10, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    R[10:20] = so3.exp(axis * (np.pi - rng.uniform(0, 1e-7, (10, 1))))  # near pi
    for b in range(400):
        wx, wy, wz, th = compiled.rotation_log(*R[b].ravel())
        np.testing.assert_allclose(so3.exp(np.array([wx, wy, wz])), R[b], atol=1e-9)  # exp(log R) = R
        assert th == pytest.approx(np.linalg.norm([wx, wy, wz]), abs=1e-12)
        assert 0.0 <= th <= np.pi
    a = np.array([0.0, 0.0, 1.0])
    u = np.array([1.0, 0.0, 0.0])
    for t in R[:, :, 2]:
        out = compiled.axis_error(*a, *t, *u)
        w = np.array(out[:3])
        assert out[3] == pytest.approx(np.arctan2(np.linalg.norm(np.cross(a, t)), a @ t), abs=1e-12)
        np.testing.assert_allclose(so3.exp(w) @ a, t, atol=1e-9)  # the rotation turns a onto t
        assert abs(w @ a) < 1e-12  # about an axis normal to a
    # opposite axes: a half turn about u
    np.testing.assert_allclose(compiled.axis_error(*a, *(-a), *u)[:3], np.pi * u)


@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_residual_rows_are_the_pose_errors_and_the_body_jacobian(data: st.DataObject) -> None:
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    k = len(model.end_effectors)
    masks = {name: data.draw(st.sampled_from(["pose", "position", "axis"])) for name in model.end_effectors}
    q = rng.uniform(model.lower, model.upper, (5, model.dof))
    T_goal, _ = fk_and_jacobian(model, rng.uniform(model.lower, model.upper, (5, model.dof)))
    task = build_task(model, {name: T_goal[:, e] for e, name in enumerate(model.end_effectors)}, mask=masks)
    T, J = fk_and_jacobian(model, q, frame="body", backend="numpy")
    m, n = task.rows, model.dof
    for b in range(5):
        e, A, errs = np.empty(m), np.empty((m, n)), np.empty((k, 2))
        sq, pe, oe = compiled.residual(
            T[b].reshape(k, 16),
            J[b],
            task.T_world_target[b].reshape(k, 16),
            task.ee,
            task.kinds,
            task.frames,
            e,
            A,
            errs,
        )
        r = 0
        for i, ei in enumerate(task.ee):
            G, Tk, Jk = task.T_world_target[b, i], T[b, ei], J[b, ei]
            R = Tk[:3, :3]
            v = R.T @ (G[:3, 3] - Tk[:3, 3])  # the position error in the end-effector frame
            assert errs[i, 0] == pytest.approx(np.linalg.norm(G[:3, 3] - Tk[:3, 3]), abs=1e-12)
            if task.kinds[i] == 0:
                w = so3.log(R.T @ G[:3, :3])
                np.testing.assert_allclose(e[r : r + 6], np.r_[w, v], atol=1e-9)
                np.testing.assert_allclose(A[r : r + 6], Jk, atol=1e-12)
                assert errs[i, 1] == pytest.approx(np.linalg.norm(w), abs=1e-9)
                r += 6
            elif task.kinds[i] == 1:
                np.testing.assert_allclose(e[r : r + 3], v, atol=1e-12)
                np.testing.assert_allclose(A[r : r + 3], Jk[3:], atol=1e-12)
                assert errs[i, 1] == 0.0
                r += 3
            else:
                a, u, w_ = task.frames[i]
                t = R.T @ G[:3, :3] @ a  # the target axis in the end-effector frame
                angle = np.arctan2(np.linalg.norm(np.cross(a, t)), a @ t)
                rot = np.cross(a, t) / max(np.linalg.norm(np.cross(a, t)), 1e-300) * angle
                np.testing.assert_allclose(e[r : r + 2], [u @ rot, w_ @ rot], atol=1e-9)
                np.testing.assert_allclose(e[r + 2 : r + 5], v, atol=1e-12)
                np.testing.assert_allclose(A[r : r + 2], np.stack([u, w_]) @ Jk[:3], atol=1e-12)
                np.testing.assert_allclose(A[r + 2 : r + 5], Jk[3:], atol=1e-12)
                assert errs[i, 1] == pytest.approx(angle, abs=1e-9)
                r += 5
        assert r == m
        assert sq == pytest.approx(float(e @ e), rel=1e-12, abs=1e-300)
        assert pe == pytest.approx(errs[:, 0].max(initial=0.0)) and oe == pytest.approx(
            errs[:, 1].max(initial=0.0)
        )


def test_damped_step_is_the_regularised_least_squares_solution() -> None:
    rng = np.random.default_rng(2)
    for m, n in [(6, 7), (6, 6), (6, 4), (3, 8)]:
        A = rng.normal(size=(20, m, n))
        e = rng.normal(size=(20, m))
        z = rng.normal(size=(20, n))
        lam = rng.uniform(1e-6, 1.0, 20)
        for b in range(20):
            # argmin |A dq - e|^2 + lam |dq - z|^2 as a stacked least-squares problem (lstsq: SVD)
            M = np.vstack([A[b], np.sqrt(lam[b]) * np.eye(n)])
            rhs = np.concatenate([e[b], np.sqrt(lam[b]) * z[b]])
            G, y, out = np.empty((min(m, n),) * 2), np.empty(max(m, n)), np.empty(n)
            assert compiled.step(A[b], e[b], m, lam[b], z[b], G, y, out)
            np.testing.assert_allclose(out, np.linalg.lstsq(M, rhs, rcond=None)[0], atol=1e-9)
        # the Newton-Raphson step is the minimum-norm least-squares solution, also where A is
        # rank deficient (the kernel's SVD fallback; its Cholesky path otherwise)
        if m <= n:
            A[10:, 1] = A[10:, 0]  # a repeated row
        else:
            A[10:, :, 1] = A[10:, :, 0]  # a repeated column
        for b in range(20):
            min_norm = np.linalg.lstsq(A[b], e[b], rcond=None)[0]
            G, y, out = np.empty((min(m, n),) * 2), np.empty(max(m, n)), np.empty(n)
            compiled.nr_step(A[b].copy(), e[b], m, np.zeros(n), G, y, out)
            np.testing.assert_allclose(out, min_norm, atol=1e-8)


def test_locked_joints_do_not_move_and_steps_are_limited() -> None:
    model = build_model(PAPER_7DOF)
    joint = joint_table(model)
    opts = SolverOptions(max_step=0.2)
    fp, _ = opts.packed(has_q0=False, has_rest=False)
    rng = np.random.default_rng(3)
    q = rng.uniform(model.lower, model.upper, (200, 7))
    q[:, 1] = model.lower[1]  # joint 1 at its lower limit
    T_goal, _ = fk_and_jacobian(model, rng.uniform(model.lower, model.upper, (200, 7)))
    task = build_task(model, T_goal[:, 0])
    T, J = fk_and_jacobian(model, q, frame="body")
    pushed = 0
    for b in range(200):
        e, A, errs = np.empty(6), np.empty((6, 7)), np.empty((1, 2))
        sq, _, _ = compiled.residual(
            T[b].reshape(1, 16), J[b], task.T_world_target[b].reshape(1, 16), task.ee, task.kinds,
            task.frames, e, A, errs,
        )  # fmt: skip
        lam = opts.damping_scale * 0.5 * sq + opts.damping
        # the free step: the regularised least-squares solution
        free = np.linalg.lstsq(np.vstack([A, np.sqrt(lam) * np.eye(7)]), np.r_[e, np.zeros(7)], rcond=None)[0]
        dq = np.empty(7)
        compiled.dls_step(q[b], A.copy(), e, 6, sq, np.zeros(7), joint, fp, np.empty((6, 6)), np.empty(7), dq)
        assert dq[1] >= 0.0  # never pushed further out
        assert np.abs(dq).max() <= 0.2 + 1e-15
        if free[1] < 0.0:
            pushed += 1
            assert dq[1] == 0.0
    assert pushed > 20


@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_seed_lookup_picks_the_nearest_in_the_cell(data: st.DataObject) -> None:
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    table = seed_table(model)
    # the table: configurations within limits, their FK poses, keys sorted per end effector
    assert model.within_limits(table.q).all()
    T = forward_kinematics(model, table.q, backend="numpy")
    np.testing.assert_allclose(table.poses, T[:, :, :3, :].reshape(len(table.q), -1, 12), atol=1e-12)
    assert np.all(np.diff(table.keys, axis=1) >= 0)
    # keys from the table's own positions: numpy's FK may differ in the last bit, and a position
    # exactly on a cell boundary (a joint-less assembly's tool at 0.0, say) then falls in the next cell
    p_table = table.poses.reshape(len(table.q), -1, 3, 4)[..., 3]
    np.testing.assert_array_equal(
        table.keys, cell_keys(p_table, table.cell).T[np.arange(len(table.keys))[:, None], table.order]
    )
    masks = {name: data.draw(st.sampled_from(["pose", "position", "axis"])) for name in model.end_effectors}
    T_goal = forward_kinematics(model, rng.uniform(model.lower, model.upper, (20, model.dof)))
    task = build_task(model, {name: T_goal[:, e] for e, name in enumerate(model.end_effectors)}, mask=masks)
    k = len(task.ee)
    e0 = task.ee[0]
    for b in range(20):
        q = np.zeros(model.dof)
        hit = compiled.seed_start(
            task.T_world_target[b].reshape(k, 16), task.ee, task.kinds, task.frames, *table.packed(), q
        )
        # brute force: the entries whose first end effector shares the target's cell
        same = cell_keys(p_table[:, e0], table.cell) == cell_keys(
            task.T_world_target[b, 0, :3, 3], table.cell
        )
        assert hit == bool(same.any())
        if hit:
            d = np.zeros(len(table.q))
            for i, e in enumerate(task.ee):
                G = task.T_world_target[b, i]
                d += np.sum((T[:, e, :3, 3] - G[:3, 3]) ** 2, axis=1)
                if task.kinds[i] == 0:
                    d += ORIENTATION_WEIGHT * (3 - np.einsum("kij,ij->k", T[:, e, :3, :3], G[:3, :3]))
                elif task.kinds[i] == 2:
                    a = task.frames[i, 0]
                    d += ORIENTATION_WEIGHT * 2 * (1 - (T[:, e, :3, :3] @ a) @ (G[:3, :3] @ a))
            picked = (table.q == q).all(axis=1)
            assert same[picked].any()
            assert d[picked].min() <= d[same].min() + 1e-12


def test_nearest_starts_save_work_over_random_ones() -> None:
    model = build_model(PAPER_6DOF)
    T = forward_kinematics(model, np.random.default_rng(4).uniform(model.lower, model.upper, (300, 6)))[:, 0]
    nearest = solve(model, T)
    random = solve(model, T, options=SolverOptions(start="random"))
    assert nearest.success.all() and random.success.all()
    assert nearest.iterations.mean() < 0.8 * random.iterations.mean()


def test_restarts_of_a_tree_keep_the_chains_already_solved() -> None:
    model = build_model("90010-90511-90801;90010-90521-90801", catalog=TEST_CATALOG)  # yaw, j0 shared
    dep = model.ee_mask  # joints: yaw, j0 (both chains), j1 (ee0), j2 (ee1)
    fp, _ = SolverOptions().packed(has_q0=False, has_rest=False)
    keep = np.zeros(4, dtype=bool)
    compiled.keep_solved(np.array([[1e-9, 1e-9], [0.1, 0.0]]), dep, fp, np.zeros(4), keep)  # ee1 not solved
    np.testing.assert_array_equal(keep, [False, False, True, False])
    compiled.keep_solved(np.array([[1e-9, 1e-9], [1e-9, 0.0]]), dep, fp, np.zeros(4), keep)
    assert keep.all()


def test_dual_arm_targets_are_all_reached() -> None:
    model = build_model(DUAL)
    T = forward_kinematics(model, np.random.default_rng(3).uniform(model.lower, model.upper, (100, 12)))
    res = solve(model, {"ee1": T[:, 1], "ee0": T[:, 0]})
    assert res.success.all()


def test_a_padded_batch_of_trees_solves_each_tree() -> None:
    """The design search's entry: the same targets on several assemblies in one kernel call."""
    codes = [PAPER_6DOF, PAPER_7DOF, "00010-21114-00212-22214-00101"]
    models = [build_model(c) for c in codes]
    trees = layout.pack_trees([m.tree for m in models], [m.lower for m in models], [m.upper for m in models])
    assert trees.batch and trees.dof == 7 and trees.counts.tolist() == [[6, 1], [7, 1], [4, 1]]
    rng = np.random.default_rng(5)
    T = forward_kinematics(models[0], rng.uniform(models[0].lower, models[0].upper, (6, 6)))[:, 0]
    opts = SolverOptions(start="random", restarts=30)
    out_q, out_f, out_i = layout.run(layout.pack(trees, T[:, None], options=opts))
    assert out_q.shape == (3, 6, 7) and out_f.shape == out_i.shape == (3, 6, 3)
    for b, model in enumerate(models):
        q = out_q[b, :, : model.dof]
        assert np.all(out_q[b, :, model.dof :] == 0.0)
        dp, dw = pose_errors(forward_kinematics(model, q, backend="numpy")[:, 0], T)
        np.testing.assert_allclose(out_f[b, :, 0], dp, atol=1e-9)  # the reported errors are true
        np.testing.assert_allclose(out_f[b, :, 1], dw, atol=1e-7)
        ok = out_i[b, :, 0] == 1
        assert np.all(dp[ok] <= 1e-6) and np.all(dw[ok] <= 1e-6) and model.within_limits(q).all()
        # and each tree gets what a solve of its own model gets (same random starts)
        alone = solve(model, T, options=opts)
        np.testing.assert_array_equal(alone.success, ok)
        np.testing.assert_allclose(alone.q, q, atol=1e-12)
    assert (out_i[:2, :, 0] == 1).all()  # the 6- and 7-DOF arms reach the 6-DOF arm's poses
    with pytest.raises(ConfigurationError, match="random starts only"):
        layout.pack(trees, T[:, None], options=opts, q0=np.zeros(7))


def test_the_packing_refuses_what_would_crash_the_kernel() -> None:
    model = build_model(PAPER_6DOF)
    tree = kernel_tree(model)
    opts = SolverOptions()
    T = np.tile(np.eye(4), (2, 1, 1, 1))  # (2, 1, 4, 4)
    for kw, message in (
        ({"ee": (1,)}, "ee must be 1 end-effector indices in"),
        ({"kinds": (3,)}, "kinds must be 1 task kinds"),
        ({"frames": np.zeros((1, 3))}, "frames must have shape"),
        ({"q0": np.zeros((3, 6))}, "3 first guesses for 2 targets"),
        ({"q0": np.zeros(5)}, "q0 must have shape"),
        ({"rest": np.zeros(7)}, "rest must have shape"),
    ):
        with pytest.raises(ConfigurationError, match=message):
            layout.pack(tree, T, options=opts, **kw)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="targets must have shape"):
        layout.pack(tree, np.eye(4), options=opts)
    inputs = layout.pack(tree, T, options=opts)
    with pytest.raises(ConfigurationError, match="targets must be a float64 array"):
        layout.run(inputs, targets=np.tile(np.eye(4), (2, 2, 1, 1)))  # two end effectors for one
    # other targets for the same packed call: the same answers as packing them afresh
    T2 = forward_kinematics(model, np.random.default_rng(9).uniform(model.lower, model.upper, (3, 6)))[:, :1]
    again = layout.run(inputs, targets=np.ascontiguousarray(T2))
    fresh = layout.run(layout.pack(tree, T2, options=opts))
    for a, b in zip(again, fresh, strict=True):
        np.testing.assert_array_equal(a, b)
