"""SE(3): homogeneous transforms and twists, batch-first.

Transforms are ``(..., 4, 4)`` arrays (eq. 1); twists and screws are ``(..., 6)`` arrays ordered
``(w, v)``, angular first, as in the paper (eqs. 2-3) and Modern Robotics.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from modman import so3
from modman.typing import Array

__all__ = [
    "adjoint",
    "connection",
    "exp",
    "from_rotation_translation",
    "from_xyz_rpy",
    "identity",
    "inverse",
    "log",
    "to_xyz_rpy",
]


def identity(shape: tuple[int, ...] = ()) -> Array:
    """Identity transforms of shape ``(*shape, 4, 4)``."""
    return np.broadcast_to(np.eye(4), (*shape, 4, 4)).copy()


def from_rotation_translation(R: ArrayLike, p: ArrayLike) -> Array:
    """Transform from rotations ``(..., 3, 3)`` and translations ``(..., 3)``."""
    R = np.asarray(R, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = identity(shape)
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    return T


def from_xyz_rpy(xyz: ArrayLike, rpy: ArrayLike) -> Array:
    """Transform of a URDF-style origin: translation ``xyz`` and ``Rz(y) Ry(p) Rx(r)``."""
    return from_rotation_translation(so3.from_rpy(rpy), xyz)


def to_xyz_rpy(T: ArrayLike) -> tuple[Array, Array]:
    """Inverse of :func:`from_xyz_rpy`: ``(xyz (..., 3), rpy (..., 3))``."""
    T = np.asarray(T, dtype=np.float64)
    return T[..., :3, 3].copy(), so3.to_rpy(T[..., :3, :3])


def inverse(T: ArrayLike) -> Array:
    """Inverse transform, using ``R^T`` rather than a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = identity(T.shape[:-2])
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    return out


def adjoint(T: ArrayLike) -> Array:
    """Adjoint ``(..., 6, 6)`` mapping ``(w, v)`` twists: ``Ad_T = [[R, 0], [[p] R, R]]``."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    out = np.zeros((*T.shape[:-2], 6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., 3:, :3] = so3.hat(T[..., :3, 3]) @ R
    return out


def exp(screw: ArrayLike, theta: ArrayLike) -> Array:
    """Closed-form ``exp([S] theta)`` (eq. 2) for screws ``(..., 6)`` and angles ``(...)``.

    A screw with a nonzero angular part is normalised so that ``|w| = 1`` (a revolute joint);
    one with ``w = 0`` is a pure translation (a prismatic joint). Shapes broadcast.
    """
    S = np.asarray(screw, dtype=np.float64)
    theta = np.asarray(theta, dtype=np.float64)
    w, v = S[..., :3], S[..., 3:]
    norm = np.linalg.norm(w, axis=-1)
    revolute = norm > 1e-12
    safe = np.where(revolute, norm, 1.0)
    w = w / safe[..., None]
    v = v / safe[..., None]
    th = theta * np.where(revolute, norm, 1.0)
    shape = np.broadcast_shapes(S.shape[:-1], theta.shape)
    c, s = np.cos(th), np.sin(th)
    K = so3.hat(w)
    KK = K @ K
    eye = np.eye(3)
    R = eye + s[..., None, None] * K + (1.0 - c)[..., None, None] * KK
    G = th[..., None, None] * eye + (1.0 - c)[..., None, None] * K + (th - s)[..., None, None] * KK
    p_rev = np.einsum("...ij,...j->...i", G, v)
    p_pri = v * th[..., None]
    rev = np.broadcast_to(revolute, shape)
    R = np.where(rev[..., None, None], R, np.broadcast_to(eye, (*shape, 3, 3)))
    p = np.where(rev[..., None], p_rev, p_pri)
    return from_rotation_translation(R, p)


def log(T: ArrayLike) -> Array:
    """Twist ``(..., 6)`` with ``exp(log(T), 1) == T``; rotation angle in [0, pi]."""
    T = np.asarray(T, dtype=np.float64)
    omega = so3.log(T[..., :3, :3])
    theta = np.linalg.norm(omega, axis=-1)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    K = so3.hat(omega)
    # G^-1 = I - K/2 + (1/theta^2)(1 - (theta/2) cot(theta/2)) K^2
    half = safe / 2.0
    coef = np.where(small, 1.0 / 12.0, (1.0 - half / np.tan(half)) / safe**2)
    Ginv = np.eye(3) - 0.5 * K + coef[..., None, None] * (K @ K)
    v = np.einsum("...ij,...j->...i", Ginv, T[..., :3, 3])
    return np.concatenate([omega, v], axis=-1)


def connection(phi: ArrayLike) -> Array:
    """Eq. (8): transform from a child port frame to the parent port frame mounted on it.

    ``phi`` is the offset angle ``(...)`` in radians; z flips (the faces meet) and x turns by phi.
    """
    phi = np.asarray(phi, dtype=np.float64)
    c, s = np.cos(phi), np.sin(phi)
    T = identity(phi.shape)
    T[..., 0, 0] = c
    T[..., 0, 1] = s
    T[..., 1, 0] = s
    T[..., 1, 1] = -c
    T[..., 2, 2] = -1.0
    return T
