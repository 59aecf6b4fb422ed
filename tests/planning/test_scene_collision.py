"""Collision checks against a scene: GJK of every obstacle kind against coal and a convex program,
the robot's distances against MuJoCo's on the exported MJCF, the lever bound, continuous motions."""

from __future__ import annotations

import coal
import numpy as np
import pytest
from scipy.optimize import minimize

from modman import PAPER_6DOF, build_model, link_poses
from modman.errors import ConfigurationError
from modman.planning._gjk import BOX, CAPSULE, CYLINDER, TRIANGLE, shape_distance3
from modman.planning.errors import CollisionError
from modman.planning.scene_collision import SceneCollision
from modman.scene import Box, Capsule, Mesh, Scene, Sphere

from .mujoco_reference import MujocoScene

CELL = Scene(
    (
        Box("table", np.array([0.30, -0.60, -0.05]), np.array([0.90, 0.60, 0.10])),
        Box("shelf", np.array([-0.30, 0.40, 0.45]), np.array([0.30, 0.70, 0.47])),
        Capsule("post", np.array([-0.35, -0.35, 0.0]), np.array([-0.35, -0.35, 0.9]), 0.04),
        Sphere("ball", np.array([0.0, -0.5, 1.0]), 0.08),
    )
)


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return build_model(PAPER_6DOF)


@pytest.fixture(scope="module")
def checker(model):  # type: ignore[no-untyped-def]
    return SceneCollision.for_model(model, CELL, padding=0.0)


def _coal_shape(kind: int, a: np.ndarray, b: np.ndarray, r: float):  # type: ignore[no-untyped-def]
    """A coal shape and its placement for one of our shapes (segment shapes along a - b)."""
    T = coal.Transform3s()
    if kind == BOX:
        T.setTranslation((a + b) / 2)
        return coal.Box(*(b - a)), T
    axis = b - a
    L = float(np.linalg.norm(axis))
    z = axis / L
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    T.setRotation(np.column_stack([x, np.cross(z, x), z]))
    T.setTranslation((a + b) / 2)
    return (coal.Capsule(r, L) if kind == CAPSULE else coal.Cylinder(r, L)), T


@pytest.mark.parametrize(
    ("k1", "k2"), [(CAPSULE, BOX), (CYLINDER, BOX), (CAPSULE, CAPSULE), (CYLINDER, CAPSULE)]
)
def test_gjk_kinds_against_coal(k1: int, k2: int) -> None:
    rng = np.random.default_rng(k1 * 10 + k2)
    for _ in range(40):
        a1 = rng.normal(0, 0.3, 3)
        b1 = a1 + rng.normal(0, 0.3, 3)
        r1 = rng.uniform(0.01, 0.1)
        if k2 == BOX:
            a2 = rng.normal(0, 0.3, 3)
            b2 = a2 + rng.uniform(0.01, 0.4, 3)
            r2 = 0.0
        else:
            a2 = rng.normal(0, 0.3, 3)
            b2 = a2 + rng.normal(0, 0.3, 3)
            r2 = rng.uniform(0.01, 0.1)
        s1, T1 = _coal_shape(k1, a1, b1, r1)
        s2, T2 = _coal_shape(k2, a2, b2, r2)
        res = coal.DistanceResult()
        ref = coal.distance(s1, T1, s2, T2, coal.DistanceRequest(), res)
        ours = shape_distance3(a1, b1, a1, r1, k1, a2, b2, a2, r2, k2)
        assert ours == pytest.approx(max(ref, 0.0), abs=2e-5), (a1, b1, r1, a2, b2)


def _segment_triangle(a: np.ndarray, b: np.ndarray, tri: np.ndarray) -> float:
    """Distance between a segment and a triangle as a convex program (SLSQP)."""

    def gap(z: np.ndarray) -> float:
        s, u, v = z
        p = a + s * (b - a)
        x = tri[0] + u * (tri[1] - tri[0]) + v * (tri[2] - tri[0])
        return float(np.sum((p - x) ** 2))

    best = np.inf
    for z0 in ([0.5, 0.3, 0.3], [0.0, 0.0, 0.0], [1.0, 0.5, 0.5]):
        res = minimize(
            gap,
            np.array(z0),
            bounds=[(0, 1), (0, 1), (0, 1)],
            constraints=[{"type": "ineq", "fun": lambda z: 1.0 - z[1] - z[2]}],
            method="SLSQP",
            options={"ftol": 1e-16, "maxiter": 500},
        )
        best = min(best, float(np.sqrt(max(res.fun, 0.0))))
    return best


def test_gjk_capsule_against_triangle_matches_a_convex_program() -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        a, tri = rng.normal(0, 0.3, 3), rng.normal(0, 0.3, (3, 3))
        b = a + rng.normal(0, 0.3, 3)
        r = rng.uniform(0.01, 0.05)
        ours = shape_distance3(a, b, a, r, CAPSULE, tri[0], tri[1], tri[2], 0.0, TRIANGLE)
        assert ours == pytest.approx(max(_segment_triangle(a, b, tri) - r, 0.0), abs=2e-5)


def test_box_closed_form() -> None:
    lo, hi = np.zeros(3), np.ones(3)
    ball = np.array([2.0, 2.0, 0.5])  # 1 m off two faces: sqrt(2) from the edge, minus the radius
    assert shape_distance3(ball, ball, ball, 0.1, CAPSULE, lo, hi, lo, 0.0, BOX) == pytest.approx(
        np.sqrt(2) - 0.1, abs=1e-6
    )
    inside = np.array([0.5, 0.5, 0.5])
    assert shape_distance3(inside, inside, inside, 0.1, CAPSULE, lo, hi, lo, 0.0, BOX) == 0.0


def test_clearance_equals_mujoco_on_the_exported_mjcf(model, checker) -> None:  # type: ignore[no-untyped-def]
    mj = MujocoScene(model, CELL)
    rng = np.random.default_rng(0)
    q = rng.uniform(model.lower, model.upper, (60, model.dof))
    ours = checker.clearance(q)
    ref = mj.clearance(q, distmax=10.0)
    apart = ref > 1e-4
    assert apart.sum() > 20 and (~apart).sum() > 3  # both cases are exercised
    assert ours[apart] == pytest.approx(ref[apart], abs=5e-5)
    assert np.all(ours[~apart] <= 1e-4)  # touching or overlapping in MuJoCo: 0 here
    # MuJoCo's contact pipeline agrees on which configurations hit an obstacle
    hits = checker.first_collision(q)
    obstacle_hit = hits >= checker.n_self
    for b in range(len(q)):
        if obstacle_hit[b]:
            assert mj.contacts(q[b]) > 0 or ref[b] <= 1e-9


def test_distances_and_names(model, checker) -> None:  # type: ignore[no-untyped-def]
    q = model.zero()
    d = checker.distances(q)
    assert d.shape == (len(checker.pairs),)
    dmin, at = checker.min_distance(q)
    assert dmin == pytest.approx(d.min()) and d[at] == dmin
    names = checker.pair_names
    assert {b for _, b in names[checker.n_self :]} == set(CELL.names)
    # the self pairs are exactly CollisionModel's
    from modman.planning.collision import collision_model

    cm = collision_model(model)
    assert names[: checker.n_self] == cm.link_pairs
    assert checker.distances(np.stack([q, q])).shape == (2, len(checker.pairs))
    with pytest.raises(ConfigurationError):
        checker.distances(np.zeros(3))


def test_check_configuration_names_the_obstacle(model) -> None:  # type: ignore[no-untyped-def]
    wall = Scene((Box("wall", np.array([-1.0, -1.0, 1.0]), np.array([1.0, 1.0, 1.1])),))
    checker = SceneCollision.for_model(model, wall)
    with pytest.raises(
        CollisionError, match=r"the start is in collision: m\d+_\w+ and obstacle 'wall' touch"
    ):
        checker.check_configuration(model.zero(), "the start")  # the arm stands 1.4 m tall


def test_lever_bound_holds_along_random_motions(model, checker) -> None:  # type: ignore[no-untyped-def]
    """No point of a shape moves by more than lam_p against an obstacle, and no pair's distance
    changes faster than lam_p along the motion."""
    rng = np.random.default_rng(1)
    K = len(checker.node)
    for _ in range(10):
        qa, qb = rng.uniform(model.lower, model.upper, (2, model.dof))
        t = np.linspace(0, 1, 200)
        T = link_poses(model, qa + t[:, None] * (qb - qa))[:, checker.node]  # (S, K, 4, 4)
        pts = np.concatenate(
            [
                np.einsum("skij,kj->ski", T[..., :3, :3], e) + T[..., :3, 3]
                for e in (checker.start, checker.end)
            ],
            axis=1,
        )  # (S, 2K, 3): both ends of every shape
        lam = np.abs(qb - qa) @ checker.lever.T
        for p in range(checker.n_self, len(checker.pairs)):  # against the world: absolute motion
            k = checker.pairs[p, 0] - K
            moved = max(
                np.linalg.norm(pts[:, k] - pts[0, k], axis=1).max(),
                np.linalg.norm(pts[:, K + k] - pts[0, K + k], axis=1).max(),
            )
            assert moved <= lam[p] + 1e-9
        # every pair's distance is lam_p-Lipschitz in t (self pairs: both shapes move)
        d = checker.distances(qa + t[:, None] * (qb - qa))
        slope = np.abs(np.diff(d, axis=0)) / (t[1] - t[0])
        assert np.all(slope <= lam + 1e-6)
        assert np.all(np.abs(d - d[0]) <= lam * t[:, None] + 1e-6)


def test_motion_through_a_thin_plate_is_caught(model) -> None:  # type: ignore[no-untyped-def]
    """Both end configurations are free, the plate (2 mm) lies between them."""
    # the bent arm points along -y at q1 = 0 (its tip 0.87 m out): a plate in the plane x = 0
    plate = Scene((Box("plate", np.array([-0.001, -1.2, 0.3]), np.array([0.001, -0.5, 1.5])),))
    checker = SceneCollision.for_model(model, plate, padding=0.0)
    qa = np.array([-1.2, 0.9, 0.0, 0.0, 0.0, 0.0])
    qb = np.array([1.2, 0.9, 0.0, 0.0, 0.0, 0.0])  # swing it about z through the plate
    assert not checker.in_collision(np.stack([qa, qb])).any()
    sweep = qa + np.linspace(0, 1, 400)[:, None] * (qb - qa)
    assert checker.in_collision(sweep).any()  # it does pass through
    hit, where = checker.motion_collision(qa, qb)
    assert hit >= 0 and 0 < where < 1
    assert checker.in_collision(qa + where * (qb - qa))


def test_certified_motions_keep_the_padding_everywhere(model) -> None:  # type: ignore[no-untyped-def]
    checker = SceneCollision.for_model(model, CELL, padding=0.01)
    mj = MujocoScene(model, CELL)
    rng = np.random.default_rng(2)
    q = rng.uniform(model.lower, model.upper, (400, model.dof))
    q = q[~checker.in_collision(q)]
    qa, qb = q[:-1:2][:40], q[1::2][:40]
    qb = qa + 0.3 * (qb - qa)  # shorter motions: about half are free
    free = checker.motion_free(qa, qb)
    assert 5 < free.sum() < len(free)
    t = np.linspace(0, 1, 101)
    for a, b in zip(qa[free], qb[free], strict=True):
        dense = a + t[:, None] * (b - a)
        # between the evaluated configurations half the padding is certified
        assert checker.min_distance(dense)[0].min() >= checker.keep - 1e-6
        assert mj.clearance(dense).min() >= checker.keep - 1e-4  # MuJoCo: the capsules stay clear


def test_mesh_obstacles_are_triangles(model) -> None:  # type: ignore[no-untyped-def]
    import trimesh

    box = trimesh.creation.box(extents=[0.6, 1.2, 0.15])
    box.apply_translation([0.6, 0.0, 0.025])
    as_mesh = Scene(
        (
            Mesh(
                "table",
                "table.stl",
                np.asarray(box.vertices, dtype=float),
                np.asarray(box.faces, dtype=np.int64),
            ),
        )
    )
    as_box = Scene((Box("table", np.array([0.30, -0.60, -0.05]), np.array([0.90, 0.60, 0.10])),))
    a = SceneCollision.for_model(model, as_mesh, padding=0.0)
    b = SceneCollision.for_model(model, as_box, padding=0.0)
    rng = np.random.default_rng(4)
    q = rng.uniform(model.lower, model.upper, (50, model.dof))
    da, db = a.clearance(q), b.clearance(q)
    outside = db > 0
    assert da[outside] == pytest.approx(db[outside], abs=2e-5)  # the box's surface, as triangles
