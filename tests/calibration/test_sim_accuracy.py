"""The whole loop in the simulator: a hidden real robot, a simulated tracker, calibration, and
ISO 9283 AP before and after (small sizes: the full experiment is `modman calibrate --simulate`)."""

from __future__ import annotations

import numpy as np
import pytest

import modman
from modman.sim.accuracy import AccuracyOptions, OffsetEncoder, iso9283, run_accuracy
from modman.sim.simulated import SimConfig


def test_iso9283_closed_form() -> None:
    # attained points on a circle of radius r around (1, 0, 0), commanded at the origin
    r = 0.002
    a = np.array([[1 + r, 0, 0], [1 - r, 0, 0], [1, r, 0], [1, -r, 0]])
    ap, rp = iso9283(a, [0.0, 0.0, 0.0])
    assert ap == pytest.approx(1.0)
    assert rp == pytest.approx(r)  # every distance is r: S_l = 0


def test_offset_encoder_reads_the_offset() -> None:
    enc = OffsetEncoder(resolution=np.full(2, 1e-9), noise_std=np.zeros(2), offset=np.array([0.01, -0.02]))
    np.testing.assert_allclose(enc.read(np.array([0.5, 0.5])), [0.49, 0.52], atol=1e-9)


def test_calibration_removes_most_of_the_pose_inaccuracy() -> None:
    # rigid transmissions settle faster: the test stays short (the default has compliance and backlash)
    rigid = SimConfig(compliance=False, backlash=False)
    opts = AccuracyOptions(poses=14, test_poses=2, cycles=2, dwell=0.5, calibration_dwell=0.5, config=rigid)
    res = run_accuracy(modman.PAPER_6DOF, options=opts, seed=1)
    assert res.result.before_train.rms > 1e-3  # millimetres before
    assert res.result.after_train.rms < 5e-5  # encoder steps and tracker noise after
    assert res.before.ap.min() > 1.0  # mm
    assert res.after.ap.max() < 0.2 * res.before.ap.min()
    assert res.after.rp.max() < 0.1  # the repeatability is the servo's, calibrated or not
