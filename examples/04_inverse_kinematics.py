"""Inverse kinematics: one pose, a batch, a tree, and task masks."""

from __future__ import annotations

import numpy as np

import modman
from modman.ik import SolverOptions, TaskMask, solve

model = modman.build_model(modman.PAPER_6DOF)
rng = np.random.default_rng(0)

# One target: a pose the arm can reach (FK of a configuration within the limits).
q_true = rng.uniform(model.lower, model.upper)
T_world_target = modman.forward_kinematics(model, q_true)[0]
res = solve(model, T_world_target)
print(res)
print(
    "q:",
    np.round(res.q, 4),
    "success:",
    bool(res.success),
    f"position error {float(res.position_error):.1e} m",
)

# A batch of 1000 targets in one call: compiled kernels on all cores, one flag and residual each.
T_batch = modman.forward_kinematics(model, rng.uniform(model.lower, model.upper, (1000, model.dof)))[:, 0]
batch = solve(model, T_batch)
print(f"batch: {batch.success_rate:.1%} solved, mean {batch.iterations.mean():.1f} iterations per target")

# The paper's Newton-Raphson (Moore-Penrose pseudo-inverse of the body Jacobian) from a nearby guess.
nr = solve(model, T_world_target, q0=q_true + 0.05, options=SolverOptions(method="nr", restarts=0))
print("nr:", bool(nr.success), int(nr.iterations), "iterations")

# Position only, and position + approach axis (free to roll about the tool z axis).
for mask in ("position", TaskMask.approach()):
    r = solve(model, T_batch[:100], mask=mask)
    print(f"mask {getattr(mask, 'kind', mask)}: {r.success_rate:.0%} solved")

# A 7-DOF arm with a rest posture: the redundancy moves toward it in the task's null space.
arm7 = modman.build_model(modman.PAPER_7DOF)
T7 = modman.forward_kinematics(arm7, rng.uniform(arm7.lower, arm7.upper))[0]
r7 = solve(arm7, T7, rest=np.zeros(7))
print("7-DOF with rest posture:", bool(r7.success), np.round(r7.q, 3))

# A tree: both arms of the dual-arm torso solved at once.
dual = modman.build_model(
    "00010-00311-21114-00212-22214-00512-23112-00101;00010-00321-21214-00212-22114-00512-23212-00101"
)
T_both = modman.forward_kinematics(dual, rng.uniform(dual.lower, dual.upper))
both = solve(dual, {"ee0": T_both[0], "ee1": T_both[1]})
print(
    "dual arm:",
    bool(both.success),
    f"errors {float(both.position_error):.1e} m, {float(both.orientation_error):.1e} rad",
)
