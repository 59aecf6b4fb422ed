"""SE(3) helpers: exponential, adjoint, inverse, the offset transform of eq. (8)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from modman import se3

shapes = array_shapes(min_dims=0, max_dims=3, max_side=4)


def random_transforms(shape: tuple[int, ...], seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = int(np.prod(shape)) if shape else 1
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = rng.normal(size=(n, 3))
    return T.reshape(*shape, 4, 4)


def bracket(S: np.ndarray) -> np.ndarray:
    """[S] of eq. (3), written out independently of modman."""
    w, v = S[:3], S[3:]
    return np.array(
        [[0, -w[2], w[1], v[0]], [w[2], 0, -w[0], v[1]], [-w[1], w[0], 0, v[2]], [0, 0, 0, 0]], dtype=float
    )


@given(st.integers(0, 2**31), st.booleans())
def test_exp_matches_matrix_exponential(seed: int, prismatic: bool) -> None:
    rng = np.random.default_rng(seed)
    w = np.zeros(3) if prismatic else rng.normal(size=3)
    if not prismatic:
        w /= np.linalg.norm(w)
    v = rng.normal(size=3)
    if prismatic:
        v /= np.linalg.norm(v)
    S = np.concatenate([w, v])
    theta = rng.uniform(-4, 4)
    np.testing.assert_allclose(se3.exp(S, theta), expm(bracket(S) * theta), atol=1e-12)


@given(shapes, st.integers(0, 2**31))
def test_exp_log_inverse(shape: tuple[int, ...], seed: int) -> None:
    T = random_transforms(shape, seed)
    np.testing.assert_allclose(se3.exp(se3.log(T), 1.0), T, atol=1e-10)


@given(shapes, st.integers(0, 2**31))
def test_inverse_and_adjoint_identities(shape: tuple[int, ...], seed: int) -> None:
    A = random_transforms(shape, seed)
    B = random_transforms(shape, seed + 1)
    eye = np.broadcast_to(np.eye(4), A.shape)
    np.testing.assert_allclose(A @ se3.inverse(A), eye, atol=1e-12)
    np.testing.assert_allclose(se3.adjoint(A @ B), se3.adjoint(A) @ se3.adjoint(B), atol=1e-11)
    np.testing.assert_allclose(se3.adjoint(se3.inverse(A)), np.linalg.inv(se3.adjoint(A)), atol=1e-10)


def test_adjoint_maps_twists() -> None:
    # [Ad_T S] = T [S] T^-1
    rng = np.random.default_rng(2)
    T = random_transforms((), 5)
    S = rng.normal(size=6)
    lhs = bracket(se3.adjoint(T) @ S)
    rhs = T @ bracket(S) @ np.linalg.inv(T)
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_connection_is_eq8_and_an_involution(d: int) -> None:
    phi = (d - 1) * np.pi / 2
    c, s = np.cos(phi), np.sin(phi)
    expected = np.array([[c, s, 0, 0], [s, -c, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]])
    T = se3.connection(phi)
    np.testing.assert_allclose(T, expected, atol=0)
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    # genderless: seen from the other side, the same offset gives the same transform
    np.testing.assert_allclose(T @ T, np.eye(4), atol=1e-15)


def test_xyz_rpy_round_trip() -> None:
    T = random_transforms((7,), 9)
    xyz, rpy = se3.to_xyz_rpy(T)
    np.testing.assert_allclose(se3.from_xyz_rpy(xyz, rpy), T, atol=1e-14)
