"""Shared helpers of the IK tests: an independent check of a solution."""

from __future__ import annotations

import numpy as np

from modman import forward_kinematics, so3
from modman.model import Model


def reached(model: Model, q: np.ndarray, ee: int) -> np.ndarray:
    """End-effector poses ``(..., 4, 4)`` of ``q`` by the numpy reference FK (not the IK kernels)."""
    return forward_kinematics(model, q, backend="numpy")[..., ee, :, :]


def pose_errors(T: np.ndarray, T_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and orientation (rad) errors between poses, independently of modman.ik."""
    dp = np.linalg.norm(T[..., :3, 3] - T_target[..., :3, 3], axis=-1)
    R_err = np.swapaxes(T[..., :3, :3], -1, -2) @ T_target[..., :3, :3]
    angle = np.arccos(np.clip((np.trace(R_err, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0))
    # arccos loses precision near 0; the rotation-vector norm is accurate there
    small = angle < 1e-3
    angle = np.where(small, np.linalg.norm(so3.log(R_err), axis=-1), angle)
    return dp, angle


def axis_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors ``(..., 3)``, accurate near 0."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))
