"""Forward kinematics and Jacobians, for one configuration and for a batch."""

from __future__ import annotations

import numpy as np

import modman

model = modman.build_model(modman.PAPER_7DOF)
q = np.array([0.1, -0.4, 0.3, 0.8, -0.2, 0.5, 0.0])

T_base_ee = modman.forward_kinematics(model, q)[0]  # (4, 4) for end effector ee0
J_body = modman.jacobian(model, q, frame="body")[0]  # (6, 7), rows (wx, wy, wz, vx, vy, vz)
print("end-effector position:", np.round(T_base_ee[:3, 3], 4))
print("body Jacobian rank:", np.linalg.matrix_rank(J_body))

# Batch-first: any leading shape; here 10,000 random configurations in one call.
rng = np.random.default_rng(0)
qs = rng.uniform(model.lower, model.upper, size=(10_000, model.dof))
T, J = modman.fk_and_jacobian(model, qs, frame="space")
print("batch shapes:", T.shape, J.shape)
print(
    "Yoshikawa manipulability, median:",
    np.median(np.sqrt(np.linalg.det(J[:, 0] @ J[:, 0].transpose(0, 2, 1)))),
)
