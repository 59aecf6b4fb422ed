"""SO(3): rotation matrices, batch-first.

All functions take arrays with any leading batch shape ``...`` and return arrays with the same
leading shape. Angles are in radians. Roll-pitch-yaw follows URDF: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
Quaternions are scalar-first ``(w, x, y, z)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from modman.typing import Array

__all__ = [
    "complete_z",
    "exp",
    "from_quaternion",
    "from_rpy",
    "hat",
    "log",
    "to_quaternion",
    "to_rpy",
]


def complete_z(z: ArrayLike) -> Array:
    """``(3, 3)`` rotation whose z column is the unit vector ``z``: the one rule modman completes an
    axis to a frame by (joint frames, cylinder frames, axis goals).

    x is the world x axis (or y, when ``z`` is within about 26 degrees of x) made orthogonal to
    ``z``, and y = z x x. :func:`modman.placement.axis_frame` is the compiled form of the same rule.
    """
    zv = np.asarray(z, dtype=np.float64)
    helper = np.array([1.0, 0.0, 0.0]) if abs(zv[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - (helper @ zv) * zv
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(zv, x), zv])


def hat(w: ArrayLike) -> Array:
    """Skew-symmetric matrix ``[w]`` of eq. (4), shape ``(..., 3) -> (..., 3, 3)``."""
    w = np.asarray(w, dtype=np.float64)
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def exp(omega: ArrayLike) -> Array:
    """Rotation matrix of a rotation vector (Rodrigues), shape ``(..., 3) -> (..., 3, 3)``."""
    omega = np.asarray(omega, dtype=np.float64)
    theta = np.linalg.norm(omega, axis=-1)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    # Taylor terms near zero keep the map smooth and exact to machine precision.
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    k = hat(omega)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + a[..., None, None] * k + b[..., None, None] * (k @ k)


def log(R: ArrayLike) -> Array:
    """Rotation vector of a rotation matrix, shape ``(..., 3, 3) -> (..., 3)``, angle in [0, pi].

    Accurate near 0 and near pi (uses the symmetric part there), so it is safe for IK residuals.
    """
    R = np.asarray(R, dtype=np.float64)
    tr = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    cos = np.clip((tr - 1.0) / 2.0, -1.0, 1.0)
    vee = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    sin = 0.5 * np.linalg.norm(vee, axis=-1)
    theta = np.arctan2(sin, cos)
    small = theta < 1e-6
    near_pi = cos < -0.99
    scale = np.where(small, 0.5 + theta**2 / 12.0, theta / (2.0 * np.where(small, 1.0, sin)))
    out = scale[..., None] * vee
    if np.any(near_pi):
        # Near pi, sin -> 0 loses the axis; take it from the symmetric part (R + R^T)/2 - cos I.
        S = 0.5 * (R + np.swapaxes(R, -1, -2)) - cos[..., None, None] * np.eye(3)
        diag = np.stack([S[..., 0, 0], S[..., 1, 1], S[..., 2, 2]], axis=-1)
        i = np.argmax(diag, axis=-1)
        col = np.take_along_axis(S, i[..., None, None].repeat(3, axis=-1), axis=-2)[..., 0, :]
        axis = col / np.linalg.norm(col, axis=-1, keepdims=True)
        # Pick the sign that agrees with the skew part.
        sign = np.where(np.sum(axis * vee, axis=-1) < 0.0, -1.0, 1.0)
        out = np.where(near_pi[..., None], (sign * theta)[..., None] * axis, out)
    return out


def from_rpy(rpy: ArrayLike) -> Array:
    """Rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` from ``(..., 3)`` roll, pitch, yaw."""
    rpy = np.asarray(rpy, dtype=np.float64)
    cr, sr = np.cos(rpy[..., 0]), np.sin(rpy[..., 0])
    cp, sp = np.cos(rpy[..., 1]), np.sin(rpy[..., 1])
    cy, sy = np.cos(rpy[..., 2]), np.sin(rpy[..., 2])
    R = np.empty((*rpy.shape[:-1], 3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def to_rpy(R: ArrayLike) -> Array:
    """Roll, pitch, yaw ``(..., 3)`` with ``from_rpy(to_rpy(R)) == R`` to machine precision.

    Yaw is read first; pitch and roll are then read from ``N = Rz(-yaw) R = Ry(pitch) Rx(roll)``,
    whose entries stay O(1) near gimbal lock, so the recomposition is exact there too (any yaw is
    consistent at the lock itself).
    """
    R = np.asarray(R, dtype=np.float64)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    cy, sy = np.cos(yaw), np.sin(yaw)
    n00 = cy * R[..., 0, 0] + sy * R[..., 1, 0]
    n11 = -sy * R[..., 0, 1] + cy * R[..., 1, 1]
    n12 = -sy * R[..., 0, 2] + cy * R[..., 1, 2]
    pitch = np.arctan2(-R[..., 2, 0], n00)
    roll = np.arctan2(-n12, n11)
    return np.stack([roll, pitch, yaw], axis=-1)


def from_quaternion(quat: ArrayLike) -> Array:
    """Rotation matrix of a unit quaternion ``(..., 4)`` in ``(w, x, y, z)`` order."""
    q = np.asarray(quat, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def to_quaternion(R: ArrayLike) -> Array:
    """Unit quaternion ``(..., 4)``, ``(w, x, y, z)`` with ``w >= 0``, of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=np.float64)
    flat = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    flat = np.where(flat[:, :1] < 0.0, -flat, flat)
    return flat.reshape(*R.shape[:-2], 4)
