"""Readable numpy reference of the kinematics: product of exponentials over the node tree.

This is the paper's eqs. (5)-(8) written out, vectorised over the batch (the Python loop runs over
link nodes, never over configurations). The compiled kernels in :mod:`modman.kinematics.compiled`
compute the same quantities faster and are tested against this module.
"""

from __future__ import annotations

import numpy as np

from modman import se3
from modman.model import Model
from modman.typing import Array

__all__ = ["ee_poses", "jacobians", "link_poses"]


def link_poses(model: Model, q: Array) -> Array:
    """World pose of every link element (eq. 6): ``q (B, n) -> (B, n_links, 4, 4)``."""
    B = q.shape[0]
    N = len(model.node_parent)
    T = np.empty((B, N, 4, 4))
    for k in range(N):
        p = model.node_parent[k]
        before = model.node_X[k] if p < 0 else T[:, p] @ model.node_X[k]
        j = model.node_joint[k]
        T[:, k] = before if j < 0 else before @ se3.exp(model.node_screw[k], q[:, j])
    return T


def ee_poses(model: Model, q: Array, links: Array | None = None) -> Array:
    """End-effector poses (eqs. 5, 7, 8): ``q (B, n) -> (B, n_ee, 4, 4)``."""
    T = link_poses(model, q) if links is None else links
    return T[:, model.ee_node] @ model.ee_X


def jacobians(model: Model, q: Array, frame: str = "space") -> tuple[Array, Array]:
    """End-effector poses and Jacobians.

    The space Jacobian's column ``j`` is the joint's screw in the world frame,
    ``Ad(T_world_node) S`` (Modern Robotics' J_s); the body Jacobian is ``Ad(T_ee^-1) J_s``.

    Returns:
        ``(T (B, n_ee, 4, 4), J (B, n_ee, 6, n))``, rows ``(w, v)``; columns of joints off an end
        effector's chain are zero.
    """
    links = link_poses(model, q)
    T_ee = ee_poses(model, q, links)
    B, n = q.shape
    cols = np.zeros((B, 6, n))
    for k in range(len(model.node_parent)):
        j = model.node_joint[k]
        if j >= 0:
            cols[:, :, j] = np.einsum("bij,j->bi", se3.adjoint(links[:, k]), model.node_screw[k])
    J = cols[:, None, :, :] * model.ee_mask[None, :, None, :]
    if frame == "body":
        J = se3.adjoint(se3.inverse(T_ee)) @ J
    return T_ee, J
