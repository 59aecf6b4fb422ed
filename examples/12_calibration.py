"""Calibration: which poses to measure, identify the real geometry, apply it everywhere.

A "real" 7-DOF arm is simulated here by perturbing the catalog (ports 0.3 mm / 0.1 deg, axes
0.1 deg, joint zeros 0.2 deg) with a laser tracker in an unknown frame; with a real robot the
measurement CSV comes from the tracker. The whole loop with MuJoCo physics, PID and ISO 9283 AP:
``modman calibrate CODES --simulate -o cal.yaml``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

import modman
from modman.calibration import read_measurements, save_calibration, write_measurements
from modman.calibration.identify import calibrate
from modman.calibration.poses import propose_poses
from modman.calibration.synthetic import synthetic_robot
from modman.export import to_urdf

codes = modman.PAPER_7DOF
nominal = modman.build_model(codes)

# 1. which configurations to measure: 80 poses maximising the observability index O1
plan = propose_poses(nominal, 80, seed=0)
print(f"{plan.identifiable} identifiable parameters; O1 {plan.o1:.4f} (random poses {plan.o1_random:.4f})")

# 2. "measure" them: the hidden real robot, a tracker with 0.01 mm noise
real = synthetic_robot(codes, noise=1e-5, seed=7)
with tempfile.TemporaryDirectory() as tmp:
    csv = Path(tmp) / "measurements.csv"
    write_measurements(csv, real.measure(plan.q), header="simulated laser tracker, 0.01 mm")
    measurements = read_measurements(csv, nominal.dof)

    # 3. identify on 75% of them, score on the held-out 25%
    run = calibrate(nominal, measurements, holdout=0.25, seed=0)
    r = run.result
    print(f"training RMS {r.before_train.rms * 1e3:.3f} mm -> {r.after_train.rms * 1e3:.4f} mm")
    assert run.before_holdout is not None and run.after_holdout is not None
    print(f"held-out RMS {run.before_holdout.rms * 1e3:.3f} mm -> {run.after_holdout.rms * 1e3:.4f} mm")
    fixed = ", ".join(r.fixed[:3])
    print(f"{len(r.parameters)} identified, {len(r.fixed)} fixed (e.g. {fixed}), condition {r.condition:.1f}")

    # 4. apply it: FK, IK, exports now use the identified geometry, in the tracker's frame
    cal_file = Path(tmp) / "cal.yaml"
    save_calibration(cal_file, run.calibration)
    model = modman.build_model(codes, calibration=cal_file)
    q = np.array([0.3, -0.5, 0.4, 0.2, 0.9, -0.3, 0.5])
    predicted = modman.forward_kinematics(model, q)[0, :3, 3]
    truth = real.true_poses(q[None])[0, :3, 3]
    print(
        f"at q: predicted tracker reading is {np.linalg.norm(predicted - truth) * 1e3:.4f} mm from the truth"
    )
    urdf = to_urdf(model)
    print(f"calibrated URDF: {len(urdf)} characters")
