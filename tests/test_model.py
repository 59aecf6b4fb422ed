"""Model building: joint order, DOF, closed-form poses, the genderless flip."""

from __future__ import annotations

import math

import numpy as np
import pytest

import modman
from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics, link_poses
from modman.catalog import Catalog
from modman.errors import ConfigurationError, UnknownNameError
from tests.test_assembly import DUAL


def Rz(phi: float) -> np.ndarray:
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_paper_arm_dof_and_zero_pose(builtin: Catalog) -> None:
    model = build_model(PAPER_6DOF, catalog=builtin)
    assert model.dof == 6 and len(model.assembly.instances) == 7
    assert model.joint_names == ("m1_j1", "m1_j2", "m3_j1", "m3_j2", "m5_j1", "m5_j2")
    # Closed form: every built-in module is straight along its z at zero, and with port 0 at
    # rpy (pi, 0, 0) and distal ports at rpy 0, each connection (eq. 8 then M_pa^-1) is Rz(phi)
    # plus the module length. Lengths from modman.yaml: base 0.1, 211 0.23, 002 0.35, 222 0.225,
    # 005 0.3, 231 0.16, dummy TCP 0.04; offsets 270+90+270+90+90+0 = 810 deg = 90 deg.
    T = forward_kinematics(model, np.zeros(6))[0]
    np.testing.assert_allclose(
        T[:3, 3], [0.0, 0.0, 0.1 + 0.23 + 0.35 + 0.225 + 0.3 + 0.16 + 0.04], atol=1e-12
    )
    np.testing.assert_allclose(T[:3, :3], Rz(np.deg2rad(810)), atol=1e-12)


def test_seven_dof_variant(builtin: Catalog) -> None:
    model = build_model(PAPER_7DOF, catalog=builtin)
    assert model.dof == 7
    assert model.joint_names[2] == "m2_j1"  # the 1-DOF module right after the large 2-DOF one
    T = forward_kinematics(model, np.zeros(7))[0]
    assert T[2, 3] == pytest.approx(1.405 + 0.14, abs=1e-12)


def test_dual_arm(builtin: Catalog) -> None:
    model = build_model(DUAL, catalog=builtin)
    assert model.end_effectors == ("ee0", "ee1")
    assert model.dof == 12
    assert model.ee_mask.sum(axis=1).tolist() == [6, 6]
    assert not (model.ee_mask[0] & model.ee_mask[1]).any()
    # the arms leave the torso sideways: right arm toward -y, left toward +y
    T = forward_kinematics(model, np.zeros(12))
    assert T[0, 1, 3] < -1.0 and T[1, 1, 3] > 1.0


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF, "00010-21214-00212-22114-00512-23212-00101"])
def test_arms_have_full_rank_jacobians(builtin: Catalog, codes: str) -> None:
    model = build_model(codes, catalog=builtin)
    rng = np.random.default_rng(0)
    q = rng.uniform(model.lower, model.upper, size=(500, model.dof))
    J = modman.jacobian(model, q)[:, 0]
    smallest = np.linalg.svd(J, compute_uv=False)[:, -1]
    assert np.mean(smallest > 1e-4) > 0.99


def test_shared_joints_are_listed_once_and_chain_order_is_kept(test_catalog: Catalog) -> None:
    # forked_joint (905): j0 on the shared part, j1 toward port 1, j2 toward port 2
    model = build_model("90020-90511-90801;90020-90521-90801", catalog=test_catalog)
    assert model.joint_names == ("m1_j0", "m1_j1", "m1_j2")
    swapped = build_model("90020-90521-90801;90020-90511-90801", catalog=test_catalog)
    assert swapped.joint_names == ("m1_j0", "m1_j2", "m1_j1")
    only_one = build_model("90020-90511-90801", catalog=test_catalog)
    assert only_one.joint_names == ("m1_j0", "m1_j1")  # j2 is on no branch in use


def test_joints_off_every_branch_are_drawn_at_zero(test_catalog: Catalog) -> None:
    model = build_model("90020-90511-90801", catalog=test_catalog)
    names = [link.name for link in model.links]
    arm2 = names.index("m1_arm2")
    T = link_poses(model, np.array([0.4, -0.3]))
    # arm2 hangs from mid through the unused prismatic j2 (at zero): it moves rigidly with mid
    np.testing.assert_allclose(T[arm2], T[names.index("m1_mid")], atol=1e-15)


@pytest.mark.parametrize(
    ("module", "base"),
    [
        ("211", "00010"),
        ("212", "00010"),
        ("111", "00010"),
        ("901", "90020"),
        ("902", "90020"),
        ("903", "90020"),
        ("905", "90020"),
    ],
)
def test_genderless_flip_inverts_the_relative_transform(
    builtin: Catalog, test_catalog: Catalog, module: str, base: str
) -> None:
    """Mounting a module the other way round (s=2 against s=1, and every pair of a 3-port
    module) gives the inverse parent-port -> child-port transform at the same joint readings."""
    catalog = builtin if base == "00010" else test_catalog
    spec = catalog[module]
    rng = np.random.default_rng(4)
    for s in range(1, len(spec.branches) + 1):
        b = spec.branch(s)
        flip = spec.branch_for(b.child_port, b.parent_port)
        m1 = build_model(f"{base}-{module}{s}1", catalog=catalog)
        m2 = build_model(f"{base}-{module}{flip.index}1", catalog=catalog)
        # the parent-port frame of the mounted module, identical in both: base port + eq. (8)
        base_spec = catalog[base[:3]]
        T_pa = base_spec.ports[int(base[3]) - 1].T @ modman.se3.connection(0.0)
        for _ in range(5):
            theta = {}
            for j in b.joints:
                lim = spec.joints[j].limits
                theta[j] = rng.uniform(lim.lower, lim.upper)
            q1 = np.array([theta[m1.joints[k].module_joint] for k in range(m1.dof)])
            q2 = np.array([theta[m2.joints[k].module_joint] for k in range(m2.dof)])
            rel1 = np.linalg.inv(T_pa) @ forward_kinematics(m1, q1)[0]
            rel2 = np.linalg.inv(T_pa) @ forward_kinematics(m2, q2)[0]
            np.testing.assert_allclose(rel2, np.linalg.inv(rel1), atol=1e-12)


def test_base_pose_and_tool_offsets(builtin: Catalog) -> None:
    base = np.eye(4)
    base[:3, :3] = Rz(0.7)
    base[:3, 3] = [1.0, -2.0, 0.5]
    tool = np.eye(4)
    tool[2, 3] = 0.1
    plain = build_model(PAPER_6DOF, catalog=builtin)
    moved = build_model(PAPER_6DOF, catalog=builtin, T_world_base=base, T_ee_tool=tool)
    q = np.random.default_rng(1).uniform(-1, 1, 6)
    np.testing.assert_allclose(
        forward_kinematics(moved, q), base @ forward_kinematics(plain, q) @ tool, atol=1e-12
    )
    with pytest.raises(ConfigurationError, match="not a rigid transform"):
        build_model(PAPER_6DOF, catalog=builtin, T_world_base=2 * np.eye(4))


def test_wrong_arguments_to_build_model_are_named(builtin: Catalog) -> None:
    for bad in (None, 123, b"00010", ["00010"]):
        with pytest.raises(ConfigurationError, match=r"connection codes .* or an Assembly"):
            build_model(bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="catalog must be a Catalog"):
        build_model(PAPER_6DOF, catalog="modman.yaml")  # type: ignore[arg-type]
    for key, value in (
        ("T_world_base", "x"),
        ("T_ee_tool", [[1, 0], [0]]),
        ("T_world_base", np.full((4, 4), np.nan)),
    ):
        with pytest.raises(ConfigurationError, match=key):
            build_model(PAPER_6DOF, catalog=builtin, **{key: value})


def test_wrong_joint_values_are_rejected(builtin: Catalog) -> None:
    model = build_model(PAPER_6DOF, catalog=builtin)
    with pytest.raises(ConfigurationError, match=r"expected 6 joint values .* got 5"):
        forward_kinematics(model, np.zeros(5))
    with pytest.raises(ConfigurationError, match=r"expected 6 joint values"):
        forward_kinematics(model, np.zeros((3, 7)))
    for not_real in (["a"] * 6, np.zeros(6) + 1j, [[0.0] * 6, [0.0] * 5], [True] * 6, np.ones(6, dtype=bool)):
        with pytest.raises(ConfigurationError, match="real numbers"):
            forward_kinematics(model, not_real)  # type: ignore[arg-type]
        with pytest.raises(ConfigurationError, match="real numbers"):
            model.check_q(not_real)  # type: ignore[arg-type]
    # numpy integers and floats are numbers
    for q in ([np.int64(0)] * 6, np.zeros(6, dtype=np.int32), np.zeros(6, dtype=np.float32)):
        np.testing.assert_array_equal(model.check_q(q), np.zeros(6))
    assert model.ee_index(np.int64(0)) == 0 and model.ee_index(0) == 0
    with pytest.raises(UnknownNameError):
        model.ee_index(True)  # type: ignore[arg-type]
    for tol in ("x", -1.0, math.nan):
        with pytest.raises(ConfigurationError, match="tol"):
            model.within_limits(np.zeros(6), tol=tol)  # type: ignore[arg-type]
    for backend in ("numpy", "numba"):
        for q in (np.full(6, np.nan), np.full((2, 6), np.inf)):
            with pytest.raises(ConfigurationError, match="finite"):
                forward_kinematics(model, q, backend=backend)  # type: ignore[arg-type]
            with pytest.raises(ConfigurationError, match="finite"):
                modman.fk_and_jacobian(model, q, backend=backend)  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match="one of: ee0"):
        model.ee_index("ee3")
    with pytest.raises(UnknownNameError, match="frame"):
        modman.jacobian(model, np.zeros(6), frame="world")  # type: ignore[arg-type]


def test_the_one_placement_routine() -> None:
    """The offset table is eqs. 7-8's T_off(phi) at (d - 1) * 90 degrees, and a mount is the product
    attach @ T_off @ M_pa^-1 (row 0, a root: the attach frame itself)."""
    from modman import placement

    np.testing.assert_array_equal(placement.CONNECTIONS[0], np.eye(4))
    rng = np.random.default_rng(3)
    for d in (1, 2, 3, 4):
        phi = (d - 1) * np.pi / 2
        c, s = math.cos(phi), math.sin(phi)
        # z flips, x turns by phi (the faces meet): written out, not computed by se3
        expect = np.array([[c, s, 0, 0], [s, -c, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]])
        np.testing.assert_allclose(placement.CONNECTIONS[d], expect, atol=1e-15)
        A = modman.se3.exp(rng.normal(size=6), 1.0)
        X = modman.se3.exp(rng.normal(size=6), 1.0)
        np.testing.assert_allclose(placement.module_frame(A, d, X), A @ expect @ X, atol=1e-14)
    np.testing.assert_array_equal(placement.module_frame(A, 0, X), A)


def test_axis_frames_turn_a_screw_into_a_z_motion() -> None:
    rng = np.random.default_rng(4)
    w = rng.normal(size=(20, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    w[5] = [1.0, 0.0, 0.0]  # the x axis: the frame's x is then taken from y
    p = rng.normal(size=(20, 3))
    S = np.concatenate([w, np.cross(p, w)], axis=1)  # revolute about the line through p along w
    S[:3, :3], S[:3, 3:] = 0.0, w[:3]  # three prismatic joints along w
    G = modman.model.axis_frames(S)
    for k in range(len(S)):
        R = G[k, :3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        t = 0.7
        Z = np.eye(4)
        if k < 3:
            Z[2, 3] = t
        else:
            Z[:2, :2] = [[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]]
        np.testing.assert_allclose(G[k] @ Z @ np.linalg.inv(G[k]), modman.se3.exp(S[k], t), atol=1e-12)


def test_link_bodies_are_the_catalog_masses_and_shapes(builtin: Catalog) -> None:
    from modman.inertia import DEFAULT_MODULE_MASS
    from modman.planning.collision import CollisionModel

    model = build_model(DUAL, catalog=builtin)
    bodies = model.bodies
    assert bodies is model.bodies  # computed once
    for i, inst in enumerate(model.assembly.instances):
        spec = builtin[inst.module_id]
        on = [k for k, link in enumerate(model.links) if link.instance == i]
        expect = DEFAULT_MODULE_MASS if spec.mass is None else spec.mass
        assert bodies.mass[on].sum() == pytest.approx(expect)
    # the capsules the self-collision check reads from the catalog on its own, in the same order
    col = CollisionModel.for_model(model)
    np.testing.assert_array_equal(bodies.cap_link, col.node)
    np.testing.assert_array_equal(bodies.cap_a, col.start)
    np.testing.assert_array_equal(bodies.cap_b, col.end)
    np.testing.assert_array_equal(bodies.cap_r, col.radius)
    np.testing.assert_array_equal(bodies.cap_sphere, col.kind == 1)
