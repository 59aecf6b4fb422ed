"""Build the kinematic model of the paper's 6-DOF right arm from its connection codes."""

from __future__ import annotations

import modman

model = modman.build_model(modman.PAPER_6DOF)
print(f"{model.codes}: {model.dof} DOF, end effectors {model.end_effectors}")
for joint in model.joints:
    lim = joint.limits
    print(f"  {joint.name:8s} {joint.type:9s} [{lim.lower:+.3f}, {lim.upper:+.3f}] rad")

# A dual-arm tree through the torso: two chains from the same base, ';' between them.
dual = modman.build_model(
    "00010-00311-21114-00212-22214-00512-23112-00101;00010-00321-21214-00212-22114-00512-23212-00101"
)
print(f"dual arm: {dual.dof} DOF, end effectors {dual.end_effectors}")
