"""Self-collision: the GJK distances against MuJoCo and a convex solver, the pair rules, paths."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize

from modman import PAPER_6DOF, PAPER_7DOF, build_model, link_poses
from modman.errors import ConfigurationError
from modman.export import to_urdf
from modman.planning import CollisionError, plan_joint_move
from modman.planning._gjk import shape_distance
from modman.planning.collision import CollisionModel, check_configurations, collision_model


def solid_cylinder_distance(
    a1: np.ndarray, b1: np.ndarray, r1: float, a2: np.ndarray, b2: np.ndarray, r2: float
) -> float:
    """Distance between two solid cylinders as a convex program (SLSQP): an independent reference."""

    def inside(a: np.ndarray, b: np.ndarray, r: float, off: int) -> list[dict[str, object]]:
        u = (b - a) / np.linalg.norm(b - a)
        L = np.linalg.norm(b - a)

        def radial(z: np.ndarray) -> float:
            x = z[off : off + 3] - a
            return float(r * r - np.sum((x - (x @ u) * u) ** 2))

        return [
            {"type": "ineq", "fun": lambda z: (z[off : off + 3] - a) @ u},
            {"type": "ineq", "fun": lambda z: L - (z[off : off + 3] - a) @ u},
            {"type": "ineq", "fun": radial},
        ]

    z0 = np.concatenate([(a1 + b1) / 2, (a2 + b2) / 2])
    res = minimize(
        lambda z: np.sum((z[:3] - z[3:]) ** 2),
        z0,
        constraints=inside(a1, b1, r1, 0) + inside(a2, b2, r2, 3),
        method="SLSQP",
        options={"ftol": 1e-15, "maxiter": 500},
    )
    return float(np.sqrt(max(res.fun, 0.0)))


def test_gjk_matches_a_convex_solver_on_random_cylinders() -> None:
    rng = np.random.default_rng(0)
    for _ in range(25):
        a1, a2 = rng.normal(0, 0.2, 3), rng.normal(0, 0.2, 3)
        b1, b2 = a1 + rng.normal(0, 0.2, 3), a2 + rng.normal(0, 0.2, 3)
        r1, r2 = rng.uniform(0.01, 0.08, 2)
        ours = shape_distance(a1, b1, r1, 0, a2, b2, r2, 0)
        assert ours == pytest.approx(solid_cylinder_distance(a1, b1, r1, a2, b2, r2), abs=1e-6)


def test_gjk_closed_forms() -> None:
    z = np.array([0.0, 0.0, 1.0])
    o = np.zeros(3)
    x = np.array([1.0, 0.0, 0.0])
    # side by side, parallel: centre distance minus the radii
    assert shape_distance(o, z, 0.1, 0, 0.5 * x, 0.5 * x + z, 0.2, 0) == pytest.approx(0.2)
    # end to end on one axis: the gap between the flat faces (capsules would close it by 0.3)
    assert shape_distance(o, z, 0.1, 0, 1.3 * z, 2 * z, 0.2, 0) == pytest.approx(0.3)
    # a flat end facing the side of a crossing cylinder
    assert shape_distance(o, z, 0.1, 0, 1.5 * z - x, 1.5 * z + x, 0.2, 0) == pytest.approx(0.3)
    # rim to rim: two coaxial-offset discs corner to corner
    d = shape_distance(o, 0.1 * z, 0.1, 0, 0.3 * x + 0.2 * z, 0.3 * x + 0.3 * z, 0.1, 0)
    assert d == pytest.approx(np.hypot(0.1, 0.1))
    # spheres and overlaps
    assert shape_distance(o, o, 0.1, 1, x, x, 0.2, 1) == pytest.approx(0.7)
    assert shape_distance(o, z, 0.1, 0, 0.05 * x, 0.05 * x + z, 0.1, 0) == 0.0
    assert shape_distance(o, z, 0.3, 0, 0.5 * z, 0.5 * z, 0.1, 1) == 0.0


def mujoco_distances(model: object, cm: CollisionModel, q: np.ndarray) -> np.ndarray:
    """mj_geomDistance for every checked pair, on the URDF compiled by MuJoCo."""
    mm = mujoco.MjModel.from_xml_string(to_urdf(model))  # type: ignore[arg-type]
    md = mujoco.MjData(mm)
    for k, name in enumerate(model.joint_names):  # type: ignore[attr-defined]
        md.qpos[mm.jnt_qposadr[mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q[k]
    mujoco.mj_forward(mm, md)
    # match our shapes to MuJoCo's geoms by their world centres
    T = link_poses(model, q)[cm.node]  # type: ignore[arg-type]
    centres = np.einsum("kij,kj->ki", T[:, :3, :3], (cm.start + cm.end) / 2) + T[:, :3, 3]
    geom = [int(np.argmin(np.linalg.norm(md.geom_xpos - c, axis=1))) for c in centres]
    assert len(set(geom)) == len(geom)
    ft = np.zeros(6)
    return np.array([mujoco.mj_geomDistance(mm, md, geom[i], geom[j], 10.0, ft) for i, j in cm.pairs])


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF])
def test_distances_match_mujoco(codes: str) -> None:
    model = build_model(codes)
    cm = collision_model(model)
    rng = np.random.default_rng(5)
    for q in rng.uniform(model.lower, model.upper, (20, model.dof)):
        ours = cm.distances(q)
        ref = mujoco_distances(model, cm, q)
        apart = ref > 1e-6
        np.testing.assert_allclose(ours[apart], ref[apart], atol=1e-5)
        # MuJoCo reports penetration as a negative distance; ours is 0 there
        assert np.all(ours[~apart] <= 1e-6)


def test_pair_rules() -> None:
    model = build_model(PAPER_7DOF)
    cm = collision_model(model)
    names = {frozenset(p) for p in cm.link_pairs}
    instance = {link.name: link.instance for link in model.links}
    assert all(instance[a] != instance[b] for a, b in cm.link_pairs)
    # one joint apart: the base plate and the shoulder's first moving link are never checked
    assert frozenset(("m0_plate", "m1_l1")) not in names
    # two joints apart, free at zero: checked
    assert frozenset(("m1_l0", "m2_housing")) in names
    assert not cm.in_collision(model.zero())


def test_a_folded_arm_collides_and_says_where() -> None:
    model = build_model(PAPER_6DOF)
    q = np.zeros(6)
    q[2], q[3] = 2.0, 2.0  # the medium type-B module folds link B back onto itself
    cm = collision_model(model)
    assert cm.in_collision(q)
    hits = cm.colliding(q)
    assert hits and {hits[0][0], hits[0][1]} == {"m3_l0", "m4_tube"}
    with pytest.raises(
        CollisionError, match=r"configuration collides at the configuration: m3_l0 and m4_tube"
    ):
        check_configurations(model, q, what="configuration")
    # batch shapes
    qs = np.stack([np.zeros(6), q, np.zeros(6)])
    assert cm.in_collision(qs).tolist() == [False, True, False]
    assert cm.distances(qs.reshape(3, 1, 6)).shape == (3, 1, len(cm.pairs))
    # a clearance makes near misses count
    assert not CollisionModel.for_model(model, clearance=0.0).in_collision(np.zeros(6))
    near = CollisionModel.for_model(model, clearance=0.5)
    assert near.in_collision(np.zeros(6))


def test_joint_planner_rejects_a_colliding_path() -> None:
    model = build_model(PAPER_6DOF)
    start, goal = np.zeros(6), np.zeros(6)
    goal[2], goal[3] = 2.0, -2.0  # folds through the zero configuration: fine at both ends
    goal[3] = 2.0
    with pytest.raises(CollisionError, match="joint move collides at sample"):
        plan_joint_move(start, goal, model=model)
    # the same move planned without the check, and a free move, plan fine
    assert plan_joint_move(start, goal, model=model, check_collisions=False).duration > 0
    assert plan_joint_move(start, np.full(6, 0.3), model=model).duration > 0


def test_errors() -> None:
    model = build_model(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match="clearance"):
        CollisionModel.for_model(model, clearance=-1.0)
    with pytest.raises(ConfigurationError, match="clearance must be a non-negative number, got True"):
        CollisionModel.for_model(model, clearance=True)
    # a numpy scalar is a number (it used to be rejected as "not a non-negative number")
    assert CollisionModel.for_model(model, clearance=np.float32(0.5)).clearance == 0.5
    with pytest.raises(ConfigurationError, match="one configuration"):
        collision_model(model).colliding(np.zeros((2, 6)))
