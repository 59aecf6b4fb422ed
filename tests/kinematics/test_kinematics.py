"""Kinematics against independent references: finite differences, closed forms, batches, and the
numpy reference against the compiled kernels, over random assemblies (hypothesis)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes

from modman import PAPER_7DOF, build_model, fk_and_jacobian, forward_kinematics, link_poses, se3
from modman.catalog import Catalog, builtin_catalog, load_catalog
from modman.model import Model
from tests.strategies import assemblies

DATA = Path(__file__).parent.parent / "data"
TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")
CONFORMANCE = load_catalog(DATA / "conformance" / "catalog.yaml")


def random_q(model: Model, rng: np.random.Generator, shape: tuple[int, ...] = ()) -> np.ndarray:
    return rng.uniform(model.lower, model.upper, size=(*shape, model.dof))


def vee(Xi: np.ndarray) -> np.ndarray:
    """(w, v) of a 4x4 twist matrix, written out independently of modman."""
    return np.array([Xi[2, 1], Xi[0, 2], Xi[1, 0], Xi[0, 3], Xi[1, 3], Xi[2, 3]])


def finite_difference_jacobians(
    model: Model, q: np.ndarray, h: float = 1e-6
) -> tuple[np.ndarray, np.ndarray]:
    n, m = model.dof, len(model.end_effectors)
    Js, Jb = np.zeros((m, 6, n)), np.zeros((m, 6, n))
    T = forward_kinematics(model, q, backend="numpy")
    for j in range(n):
        dq = np.zeros(n)
        dq[j] = h
        dT = (
            forward_kinematics(model, q + dq, backend="numpy")
            - forward_kinematics(model, q - dq, backend="numpy")
        ) / (2 * h)
        for e in range(m):
            Js[e, :, j] = vee(dT[e] @ np.linalg.inv(T[e]))
            Jb[e, :, j] = vee(np.linalg.inv(T[e]) @ dT[e])
    return Js, Jb


@pytest.mark.parametrize(
    "catalog", [TEST_CATALOG, CONFORMANCE, builtin_catalog()], ids=["test", "conformance", "builtin"]
)
@given(data=st.data())
@settings(max_examples=40)
def test_jacobians_match_central_differences(catalog: Catalog, data: st.DataObject) -> None:
    asm = data.draw(assemblies(catalog, max_modules=7))
    model = build_model(asm)
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    q = random_q(model, rng)
    Js_fd, Jb_fd = finite_difference_jacobians(model, q)
    for backend in ("numpy", "numba"):
        _, Js = fk_and_jacobian(model, q, frame="space", backend=backend)  # type: ignore[arg-type]
        _, Jb = fk_and_jacobian(model, q, frame="body", backend=backend)  # type: ignore[arg-type]
        np.testing.assert_allclose(Js, Js_fd, atol=2e-8)
        np.testing.assert_allclose(Jb, Jb_fd, atol=2e-8)
        # columns of joints off an end effector's chain are exactly zero
        assert np.all(Js[~np.broadcast_to(model.ee_mask[:, None, :], Js.shape)] == 0.0)


@given(data=st.data(), shape=array_shapes(min_dims=0, max_dims=3, max_side=3))
def test_batches_equal_the_loop_over_single_calls(data: st.DataObject, shape: tuple[int, ...]) -> None:
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    q = random_q(model, rng, shape)
    T, J = fk_and_jacobian(model, q, frame="body")
    L = link_poses(model, q)
    assert T.shape == (*shape, len(model.end_effectors), 4, 4)
    assert J.shape == (*shape, len(model.end_effectors), 6, model.dof)
    assert L.shape == (*shape, len(model.links), 4, 4)
    for idx in np.ndindex(*shape):
        T1, J1 = fk_and_jacobian(model, q[idx], frame="body")
        np.testing.assert_array_equal(T[idx], T1)
        np.testing.assert_array_equal(J[idx], J1)
        np.testing.assert_array_equal(L[idx], link_poses(model, q[idx]))


def test_b1_b2_batch_of_the_7dof_arm() -> None:
    model = build_model(PAPER_7DOF)
    q = random_q(model, np.random.default_rng(0), (4, 5))
    T = forward_kinematics(model, q)
    for i in range(4):
        for k in range(5):
            np.testing.assert_array_equal(T[i, k], forward_kinematics(model, q[i, k]))


@given(data=st.data())
def test_compiled_kernels_match_the_numpy_reference(data: st.DataObject) -> None:
    catalog = data.draw(st.sampled_from([TEST_CATALOG, CONFORMANCE, builtin_catalog()]))
    model = build_model(data.draw(assemblies(catalog, max_modules=8)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    q = random_q(model, rng, (data.draw(st.sampled_from([1, 7, 5000])),))  # 5000 runs the parallel kernel
    for frame in ("space", "body"):
        Tn, Jn = fk_and_jacobian(model, q, frame=frame, backend="numpy")  # type: ignore[arg-type]
        Tc, Jc = fk_and_jacobian(model, q, frame=frame, backend="numba")  # type: ignore[arg-type]
        np.testing.assert_allclose(Tc, Tn, atol=1e-12)
        np.testing.assert_allclose(Jc, Jn, atol=1e-12)
    np.testing.assert_allclose(
        link_poses(model, q, backend="numba"), link_poses(model, q, backend="numpy"), atol=1e-12
    )


def test_planar_two_link_closed_form() -> None:
    model = build_model("91010-91111-90801", catalog=TEST_CATALOG)
    rng = np.random.default_rng(5)
    q = rng.uniform(-np.pi, np.pi, size=(100, 2))
    T = forward_kinematics(model, q)[:, 0]
    # planar 2R with links 0.4 and 0.3 (TCP of the stub tool at its port); z flips at the port
    x = 0.4 * np.cos(q[:, 0]) + 0.3 * np.cos(q[:, 0] + q[:, 1])
    y = 0.4 * np.sin(q[:, 0]) + 0.3 * np.sin(q[:, 0] + q[:, 1])
    np.testing.assert_allclose(T[:, 0, 3], x, atol=1e-12)
    np.testing.assert_allclose(T[:, 1, 3], y, atol=1e-12)
    np.testing.assert_allclose(T[:, 2, 3], 0.0, atol=1e-12)
    heading = np.arctan2(T[:, 1, 0], T[:, 0, 0])
    np.testing.assert_allclose(np.cos(heading - (q[:, 0] + q[:, 1])), 1.0, atol=1e-12)


def test_link_poses_follow_eq6(builtin: Catalog) -> None:
    # eq. (6): link l of module i is T_world_i @ exp(A_1 q_1) ... exp(A_l q_l)
    model = build_model("00010-21111-00101", catalog=builtin)
    q = np.array([0.3, -0.8])
    L = link_poses(model, q)
    names = [link.name for link in model.links]
    spec = builtin["211"]
    T_i = L[names.index("m1_l0")]
    A1, A2 = spec.joints[0].screw, spec.joints[1].screw
    np.testing.assert_allclose(L[names.index("m1_l1")], T_i @ se3.exp(A1, q[0]), atol=1e-14)
    np.testing.assert_allclose(
        L[names.index("m1_l2")], T_i @ se3.exp(A1, q[0]) @ se3.exp(A2, q[1]), atol=1e-14
    )
    # the module frame sits on the base port, flipped by eq. (8) and M_pa^-1
    T_expected = builtin["000"].ports[0].T @ se3.connection(0.0) @ se3.inverse(spec.ports[0].T)
    np.testing.assert_allclose(T_i, T_expected, atol=1e-14)
