"""Export a model to URDF and check it in pinocchio (if installed)."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import modman
from modman.export import write_urdf

model = modman.build_model(modman.PAPER_6DOF)
path = write_urdf(model, Path(tempfile.gettempdir()) / "modman_right_arm.urdf")
print("wrote", path)

try:
    import pinocchio as pin
except ImportError:
    sys.exit(0)
pm = pin.buildModelFromUrdf(str(path))
pd = pm.createData()
q = np.random.default_rng(1).uniform(model.lower, model.upper)
pin.framesForwardKinematics(pm, pd, q)  # a serial arm: pinocchio's joint order is modman's
error = np.abs(pd.oMf[pm.getFrameId("ee0")].homogeneous - modman.forward_kinematics(model, q)[0]).max()
print(f"pinocchio vs modman FK: max difference {error:.1e}")
