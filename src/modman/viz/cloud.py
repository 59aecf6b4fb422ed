"""The workspace point cloud: end-effector positions of random configurations within the limits.

A stand-in until :mod:`modman.workspace` lands (it is being written in parallel); then the viewer
should draw that module's cloud instead. Sampling is uniform in joint space, so the cloud shows
where the tool can be, denser where the arm spends more of its joint space, not a boundary.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from modman.kinematics import forward_kinematics
from modman.model import Model

__all__ = ["workspace_points"]


def workspace_points(model: Model, samples: int = 4000, *, seed: int = 0) -> NDArray[np.float64]:
    """``(samples * n_ee, 3)`` tool positions of ``samples`` random configurations.

    Joints without finite limits are sampled in ``[-pi, pi]``. A model without joints gives its
    fixed end-effector positions.
    """
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lower, -math.pi)
    hi = np.minimum(model.upper, math.pi)
    q = rng.uniform(lo, hi, size=(samples if model.dof else 1, model.dof))
    T = forward_kinematics(model, q, backend="numpy")
    return np.ascontiguousarray(T[..., :3, 3].reshape(-1, 3))
