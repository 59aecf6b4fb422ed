"""SO(3) helpers: group identities and conversions, over random batch shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes
from scipy.spatial.transform import Rotation

from modman import so3

shapes = array_shapes(min_dims=0, max_dims=3, max_side=4)


def random_rotations(shape: tuple[int, ...], seed: int) -> np.ndarray:
    n = int(np.prod(shape)) if shape else 1
    R = Rotation.random(n, random_state=seed).as_matrix()
    return R.reshape(*shape, 3, 3)


@given(shapes, st.integers(0, 2**31))
def test_rpy_round_trip_and_scipy(shape: tuple[int, ...], seed: int) -> None:
    rng = np.random.default_rng(seed)
    rpy = rng.uniform(-np.pi, np.pi, size=(*shape, 3))
    R = so3.from_rpy(rpy)
    # URDF rpy is extrinsic x-y-z: Rz(yaw) Ry(pitch) Rx(roll)
    expected = Rotation.from_euler("xyz", rpy.reshape(-1, 3)).as_matrix().reshape(*shape, 3, 3)
    np.testing.assert_allclose(R, expected, atol=1e-14)
    np.testing.assert_allclose(so3.from_rpy(so3.to_rpy(R)), R, atol=1e-14)


@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, -np.pi / 2 + 1e-7])
def test_rpy_round_trip_at_gimbal_lock(pitch: float) -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        R = so3.from_rpy([rng.uniform(-3, 3), pitch, rng.uniform(-3, 3)])
        np.testing.assert_allclose(so3.from_rpy(so3.to_rpy(R)), R, atol=1e-14)


@given(shapes, st.integers(0, 2**31))
def test_exp_log_inverse(shape: tuple[int, ...], seed: int) -> None:
    R = random_rotations(shape, seed)
    w = so3.log(R)
    assert np.all(np.linalg.norm(w, axis=-1) <= np.pi + 1e-12)
    np.testing.assert_allclose(so3.exp(w), R, atol=1e-12)
    np.testing.assert_allclose(
        w, Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(w.shape), atol=1e-9
    )


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-7, 1.0, np.pi - 1e-7, np.pi - 1e-12, np.pi])
def test_log_near_zero_and_pi(angle: float) -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        R = Rotation.from_rotvec(axis * angle).as_matrix()
        np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=1e-12)
        assert abs(np.linalg.norm(so3.log(R)) - angle) < 1e-9


@given(shapes, st.integers(0, 2**31))
def test_quaternion_round_trip(shape: tuple[int, ...], seed: int) -> None:
    R = random_rotations(shape, seed)
    quat = so3.to_quaternion(R)
    assert np.all(quat[..., 0] >= 0)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(so3.from_quaternion(quat), R, atol=1e-12)


def test_hat_is_cross_product() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 5, 3))
    np.testing.assert_allclose(np.einsum("...ij,...j->...i", so3.hat(a), b), np.cross(a, b), atol=1e-14)


@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_complete_z_is_a_rotation_with_that_z_and_the_compiled_rule_agrees(v: list[float]) -> None:
    from modman.placement import axis_frames

    z = np.array(v) / np.linalg.norm(v)
    R = so3.complete_z(z)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_array_equal(R[:, 2], z)
    # the compiled joint-frame kernel completes a prismatic screw (0, z) by the same rule
    np.testing.assert_allclose(axis_frames(np.concatenate([np.zeros(3), z])[None])[0, :3, :3], R, atol=1e-15)
