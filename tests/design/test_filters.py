"""The compiled filters agree with an independent evaluation, quantity by quantity.

The search evaluates candidates with batch kernels and no model (:mod:`modman.design.evaluate`);
the reference (:mod:`tests.design.reference`) builds the model and calls :func:`modman.ik.solve`,
:mod:`modman.statics` and a numpy keep-out. Both run here on random assemblies of the built-in
catalog and of the test catalog (prismatic joints, a base with a joint, skewed axes, three-port
modules used in any port pair) and must agree; the placed batch is checked against
:func:`modman.build_model` (forward kinematics and the link masses' placed centres).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modman import build_model, forward_kinematics, link_poses, se3, so3
from modman.catalog import load_catalog
from modman.design import Candidate, task_from_dict
from modman.design.bounds import cheap_bounds
from modman.design.enumerate import codes_of
from modman.design.evaluate import (
    ROWS,
    evaluate_many,
    keep_out,
    loads,
    manipulability,
    rows_of,
    solve_batch_goals,
    why_missed,
)
from modman.design.genetic import _Space
from modman.design.skeleton import build_steps, place, skeleton_of
from modman.inertia import link_mass_properties
from modman.kinematics import compiled as kinematics_kernels
from modman.statics import check_loads, gravity_torques
from tests.design import reference
from tests.design.reference import body_poses, keep_out_clearance, segment_box_distance

DATA = Path(__file__).parent.parent / "data"
EXAMPLES = Path(__file__).parent.parent.parent / "examples"
BASE = se3.from_xyz_rpy([0.1, -0.2, 0.05], [0.0, 0.0, 0.4])
ARMS = {"builtin": "00010-21114-00212-22214-00512-23112-00101", "test": "90010-90111-90312-90211-90531-90701"}


def goals_of(codes: str, catalog: Any, base: np.ndarray) -> list[dict[str, Any]]:
    """A pose, a point and an axis goal that ``codes`` reaches (FK of configurations in limits)."""
    model = build_model(codes, catalog=catalog, T_world_base=base)
    rng = np.random.default_rng(11)
    T = forward_kinematics(model, rng.uniform(0.6 * model.lower, 0.6 * model.upper, (3, model.dof)))[:, 0]
    quat = so3.to_quaternion(T[0, :3, :3]).tolist()
    return [
        {"name": "pose", "xyz": T[0, :3, 3].tolist(), "quat_wxyz": quat, "tol_position": 2e-3},
        {"name": "point", "xyz": T[1, :3, 3].tolist(), "tol_position": 2e-3},
        {"name": "down", "xyz": T[2, :3, 3].tolist(), "axis": T[2, :3, 2].tolist(), "tol_position": 2e-3},
    ]


def make_task(catalog: str, inventory: dict[str, int], **extra: Any) -> Any:
    path = None if catalog == "builtin" else DATA / "test_catalog.yaml"
    data = {
        "name": catalog,
        "base": {"xyz": BASE[:3, 3].tolist(), "rpy": [0.0, 0.0, 0.4]},
        "payload_kg": 0.7,
        "inventory": inventory,
        "goals": goals_of(ARMS[catalog], load_catalog(path), BASE),
        "keep_out": [
            {"name": "floor", "min": [-2.0, -2.0, -1.0], "max": [2.0, 2.0, 0.04]},
            {"name": "post", "min": [0.15, -0.1, 0.0], "max": [0.3, 0.05, 0.6]},
        ],
        "search": {"max_modules": 6},
        "ik": {"restarts": 4, "max_iterations": 80},
        **extra,
    }
    return task_from_dict(data, catalog_path=path)


BUILTIN = {"000": 1, "211": 1, "221": 1, "231": 1, "111": 1, "002": 1, "005": 1, "003": 1, "004": 1, "001": 1}
TEST = {"900": 1, "901": 1, "902": 1, "903": 1, "905": 1, "906": 1, "904": 1, "907": 1, "908": 1}


@pytest.fixture(scope="module", params=["builtin", "test"])
def task(request: pytest.FixtureRequest) -> Any:
    return make_task(request.param, BUILTIN if request.param == "builtin" else TEST)


def random_genes(task: Any, n: int, seed: int = 0) -> list[tuple[tuple[str, int, int], ...]]:
    space = _Space(task, np.random.default_rng(seed))
    return [space.random() for _ in range(n)]


def test_cheap_kernel_agrees_with_the_readable_bounds(task: Any) -> None:
    genes = random_genes(task, 600)
    b = cheap_bounds(genes, task)
    for i, g in enumerate(genes):
        sk = skeleton_of(build_steps(g, task.catalog, task.T_world_base), task.catalog)
        centre, radius = reference.reach_bound(sk)
        assert b.radius[i] == pytest.approx(radius, abs=1e-12)
        excess = max(float(np.linalg.norm(x.position - centre)) - radius - x.tol_position for x in task.goals)
        assert b.reach_excess[i] == pytest.approx(excess, abs=1e-12)
        tau = np.abs(reference.wrist_torques(sk, task))
        assert b.wrist_torque[i] == pytest.approx(np.nanmax(tau) if np.isfinite(tau).any() else 0.0, abs=1e-9)
        assert b.wrist_rated[i] == (sk.rated[-1] if sk.dof else math.inf)
        assert b.dof[i] == sk.dof and b.mass[i] == pytest.approx(sk.mass, rel=1e-12)


def test_placed_batch_agrees_with_the_steps_and_the_model(task: Any) -> None:
    genes = random_genes(task, 200, seed=1)
    placed = place(genes, task)
    rng = np.random.default_rng(2)
    for i, g in enumerate(genes):
        ref = skeleton_of(build_steps(g, task.catalog, task.T_world_base, digest=False), task.catalog)
        sk = placed.skeleton(i)
        assert sk.genes == ref.genes and (sk.base_nodes, sk.base_caps) == (ref.base_nodes, ref.base_caps)
        for name in (
            "screws",
            "M",
            "lower",
            "upper",
            "rated",
            "node_mass",
            "node_com",
            "cap_a",
            "cap_b",
            "cap_r",
        ):
            np.testing.assert_allclose(getattr(sk, name), getattr(ref, name), atol=1e-12, err_msg=name)
        np.testing.assert_allclose(sk.conn_T, ref.conn_T, atol=1e-12)
        for name in ("node_seg", "cap_seg", "conn_seg", "conn_node"):
            np.testing.assert_array_equal(getattr(sk, name), getattr(ref, name), err_msg=name)
        if i % 10 == 0:
            model = build_model(codes_of(g), catalog=task.catalog, T_world_base=task.T_world_base)
            # the batch's joint tree moves the tool as the model does
            chain = placed.chain(i)
            q = rng.uniform(model.lower, model.upper, (3, model.dof))
            T = np.empty((3, 1, 16))
            kinematics_kernels.fk_jac(q, chain.idx, chain.Cs, 0, T, np.empty((1, 1, 6, model.dof)))
            np.testing.assert_allclose(T.reshape(3, 4, 4), forward_kinematics(model, q)[:, 0], atol=1e-12)
            # every link element's centre of mass where the model puts that link at q = 0 (the
            # model's link order is the pieces' walk, module by module)
            P = link_poses(model, np.zeros(model.dof))
            expect = []
            for k, link in enumerate(model.links):
                spec = model.assembly.module(link.instance)
                c = link_mass_properties(spec)[link.module_link].com
                expect.append(P[k, :3, :3] @ c + P[k, :3, 3])
            np.testing.assert_allclose(sk.node_com, np.array(expect), atol=1e-12)
            np.testing.assert_allclose(sk.M, forward_kinematics(model, np.zeros(model.dof))[0], atol=1e-12)


def _survivors(task: Any, n: int, seed: int) -> list[tuple[tuple[str, int, int], ...]]:
    genes = random_genes(task, n, seed)
    b = cheap_bounds(genes, task)
    ok = (b.reach_excess <= 0) & ~((b.wrist_goal >= 0) & (b.wrist_torque > b.wrist_rated))
    return [g for g, k in zip(genes, ok, strict=True) if k]


def test_batch_ik_is_modman_ik_on_the_model(task: Any) -> None:
    arm = tuple((c[:3], int(c[3]), int(c[4])) for c in ARMS[task.name].split("-"))
    genes = [arm, *_survivors(task, 400, seed=3)[:30]]
    assert len(genes) >= 20
    placed = place(genes, task)
    q, reached, within, err = solve_batch_goals(placed, task)
    reached_any = 0
    for b, g in enumerate(genes):
        model = reference.model_of(g, task)
        n = model.dof
        assert int(placed.counts[b, 0]) == n and not q[b, :, n:].any()
        q_ref, reached_ref, within_ref, why_ref = reference.solve_goals(model, task)
        np.testing.assert_array_equal(reached[b], reached_ref)
        np.testing.assert_array_equal(within[b], within_ref)
        np.testing.assert_array_equal(within[b], model.within_limits(q[b, :, :n], tol=1e-9))
        # goals reached: the same solution; a goal missed ends on its best attempt, which rounding
        # noise of the two trees may change after hundreds of steps
        np.testing.assert_allclose(q[b, reached[b], :n], q_ref[reached[b]], atol=1e-8)
        # and a reached goal is reached: the model's tool point within the goal's tolerance
        T = forward_kinematics(model, q[b, :, :n])[:, 0]
        for k, goal in enumerate(task.goals):
            if reached[b, k]:
                assert np.linalg.norm(T[k, :3, 3] - goal.position) <= goal.tol_position
        if not reached[b].all():
            assert why_missed(task, reached[b], err[b]).split(":")[0] == why_ref.split(":")[0]
        reached_any += int(reached[b].any())
    assert reached_any > 0


def test_posed_checks_agree_with_statics_and_the_numpy_reference(task: Any) -> None:
    genes = random_genes(task, 120, seed=4)
    placed = place(genes, task)
    rng = np.random.default_rng(5)
    lo = np.array([b.lower for b in task.keep_out])
    hi = np.array([b.upper for b in task.keep_out])
    rows, count = rows_of(tuple(g.kind for g in task.goals))
    inside = 0
    for i, g in enumerate(genes):
        sk, chain = placed.skeleton(i), placed.chain(i)
        model = build_model(codes_of(g), catalog=task.catalog, T_world_base=task.T_world_base)
        q = rng.uniform(model.lower, model.upper, (len(task.goals), model.dof))
        tau, ratios = loads(sk, chain, q, task.payload_kg)
        np.testing.assert_allclose(tau, gravity_torques(model, q, payload_kg=task.payload_kg), atol=1e-9)
        check = check_loads(model, q, payload_kg=task.payload_kg)
        ref = check.connector_ratios()
        np.testing.assert_allclose(np.asarray(check.rated_torque), sk.rated)
        for k, name in enumerate(("force", "bending", "torsion")):
            np.testing.assert_allclose(ratios[:, :, k], ref[name], atol=1e-11, err_msg=name)
        m = manipulability(chain, q, rows, count)
        _, J = reference.fk_and_jacobian(model, q, frame="body")
        expect = [reference.yoshikawa(J[k, 0, list(ROWS[goal.kind])]) for k, goal in enumerate(task.goals)]
        np.testing.assert_allclose(m, expect, rtol=1e-9, atol=0.0)
        value, box, goal, cap = keep_out(sk, chain, q, lo, hi)
        ref_value, ref_where = keep_out_clearance(sk, q, task.keep_out)
        if math.isfinite(ref_value):
            assert value == pytest.approx(ref_value, abs=1e-9)
            # the contact it names is a closest one (several can tie, e.g. at -radius when the
            # capsule's axis crosses the box at several goals)
            T = body_poses(sk, q[goal : goal + 1])[0, sk.cap_seg[cap]]
            a, z = (T[:3, :3] @ p + T[:3, 3] for p in (sk.cap_a[cap], sk.cap_b[cap]))
            d = segment_box_distance(a, z, lo[box], hi[box]) - sk.cap_r[cap]
            assert float(d) == pytest.approx(ref_value, abs=1e-9), ref_where
            inside += value < 0
        else:
            assert value == math.inf
    if task.name == "builtin":
        assert inside > 10  # the boxes are entered often enough for the comparison to mean something


def test_manipulability_is_zero_with_fewer_joints_than_constrained_rows() -> None:
    rng = np.random.default_rng(6)
    A = rng.normal(size=(5, 4))  # an axis goal (5 rows) for a 4-DOF arm
    assert reference.yoshikawa(A) == 0.0
    B = rng.normal(size=(3, 5))
    assert reference.yoshikawa(B) == pytest.approx(math.sqrt(np.linalg.det(B @ B.T)), rel=1e-12)


def summary(e: Any) -> tuple[Any, ...]:
    # an IK miss names the goal, its residual is that of the best attempt (see above); a keep-out
    # contact names the box (which of several tied contacts is reported may differ)
    reason = e.reason
    if e.failed == "ik":
        reason = reason.split(":")[0]
    elif e.failed == "keep_out":
        reason = reason.split(" at goal")[0]
    return (e.codes, e.feasible, e.failed, reason, e.dof, e.modules)


SHORT = {"builtin": "00010-21111-23111-00101", "test": "90010-90111-90531-90701"}


def points_task(task: Any) -> Any:
    """The task with two position goals that a short arm reaches and a 4 kg payload: many
    assemblies get past the IK, so every later filter rejects some."""
    model = build_model(SHORT[task.name], catalog=task.catalog, T_world_base=BASE)
    rng = np.random.default_rng(11)
    T = forward_kinematics(model, rng.uniform(0.5 * model.lower, 0.5 * model.upper, (2, model.dof)))[:, 0]
    data = dict(task.data)
    data["goals"] = [{"name": f"p{k}", "xyz": T[k, :3, 3].tolist(), "tol_position": 2e-3} for k in range(2)]
    data["payload_kg"] = 4.0
    return task_from_dict(data, catalog_path=task.catalog_path)


@pytest.mark.parametrize("points", [False, True], ids=["goals", "points"])
def test_batch_evaluation_agrees_with_the_reference_evaluation(task: Any, points: bool) -> None:
    task = points_task(task) if points else task
    cands = [Candidate(g) for g in random_genes(task, 250, seed=7)]
    fast = evaluate_many(cands, task)
    ref = [reference.reference_evaluate(c, task) for c in cands]
    assert [summary(e) for e in fast] == [summary(e) for e in ref]
    for f, r in zip(fast, ref, strict=True):
        assert f.mass == pytest.approx(r.mass, rel=1e-12)
        for name in ("min_manipulability", "torque_margin", "connector_margin"):
            a, b = getattr(f, name), getattr(r, name)
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-9, abs=1e-12), name
        np.testing.assert_allclose(np.array(f.q), np.array(r.q), atol=1e-8)
    failed = {e.failed for e in fast}
    assert {"reach", "ik"} <= failed, failed
    if points:  # feasible ones and rejections after the IK: the comparison covers those too
        assert None in failed and len(failed) >= 4, failed


def test_batch_evaluation_on_the_example_tasks() -> None:
    from modman.design import load_task

    for name in ("10_design_pick_and_place.yaml", "11_design_shelf_and_bin.yaml"):
        task = load_task(EXAMPLES / name)
        cands = [Candidate(g) for g in random_genes(task, 120, seed=8)]
        fast = evaluate_many(cands, task)
        ref = [reference.reference_evaluate(c, task) for c in cands]
        assert [summary(e) for e in fast] == [summary(e) for e in ref]
