"""Identification against a synthetic truth built without the error model: a perturbed catalog
(ports 0.3 mm / 0.1 deg, axes 0.1 deg / 0.3 mm), zero offsets of 0.2 deg, a tracker in a random
frame, 60 training and 200 held-out poses (the issue's protocol and targets)."""

from __future__ import annotations

import numpy as np
import pytest

import modman
from modman.calibration import CalibrationError, CalibrationOptions, Measurements, identify, stats_of
from modman.calibration.poses import propose_poses, random_configurations
from modman.calibration.synthetic import synthetic_robot


def _truth_rms(real, model, q):  # type: ignore[no-untyped-def]
    """RMS distance (m) between the real (noise-free) and the predicted measured points."""
    T_true = real.true_poses(q)
    T = modman.forward_kinematics(model, q)[:, 0]
    return float(np.sqrt(np.mean(np.sum((T_true[:, :3, 3] - T[:, :3, 3]) ** 2, axis=1))))


@pytest.fixture(scope="module")
def arm7() -> tuple[modman.Model, np.ndarray]:
    nominal = modman.build_model(modman.PAPER_7DOF)
    return nominal, random_configurations(nominal, 260, seed=5)


@pytest.mark.parametrize(("noise", "target"), [(1e-5, 2e-5), (1e-4, 6e-5)])
def test_synthetic_truth_meets_the_targets(arm7, noise: float, target: float) -> None:  # type: ignore[no-untyped-def]
    nominal, q = arm7
    real = synthetic_robot(modman.PAPER_7DOF, noise=noise, seed=3)
    train, held_q = real.measure(q[:60]), q[60:]
    res = identify(nominal, train)
    before, after = _truth_rms(real, res.before, held_q), _truth_rms(real, res.model, held_q)
    assert before > 2e-3  # several millimetres before
    assert after <= target
    if noise == 1e-5:
        assert before / after >= 100
        # also against the noisy held-out measurements themselves
        assert stats_of(res.model, real.measure(held_q)).rms <= 2e-5
    assert res.outliers == ()
    assert len(res.parameters) == 4 * 7 + 3


def test_full_pose_measurements_identify_the_tool_frame(arm7) -> None:  # type: ignore[no-untyped-def]
    nominal, q = arm7
    real = synthetic_robot(modman.PAPER_7DOF, noise=1e-5, full_pose=True, seed=4)
    res = identify(nominal, real.measure(q[:40]))
    assert len(res.parameters) == 4 * 7 + 6
    T_true = real.true_poses(q[60:])
    T = modman.forward_kinematics(res.model, q[60:])[:, 0]
    assert _truth_rms(real, res.model, q[60:]) < 2e-5
    cos = (np.einsum("bij,bij->b", T_true[:, :3, :3], T[:, :3, :3]) - 1.0) / 2.0
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.01


def test_outliers_are_reported_and_dropped(arm7) -> None:  # type: ignore[no-untyped-def]
    nominal, q = arm7
    real = synthetic_robot(modman.PAPER_7DOF, noise=1e-5, seed=6)
    m = real.measure(q[:60])
    p = m.p.copy()
    p[[4, 17, 33]] += [0.004, -0.003, 0.002]  # three gross errors (a beam break, say)
    res = identify(nominal, Measurements(m.q, p, None, "test", None))
    assert res.outliers == (4, 17, 33)
    assert _truth_rms(real, res.model, q[60:]) < 2e-5


def test_too_few_measurements_is_an_error(arm7) -> None:  # type: ignore[no-untyped-def]
    nominal, q = arm7
    real = synthetic_robot(modman.PAPER_7DOF, seed=3)
    with pytest.raises(CalibrationError, match="fewer than the 31 identifiable parameters"):
        identify(nominal, real.measure(q[:10]))


def test_wrong_joint_count_is_an_error() -> None:
    nominal = modman.build_model(modman.PAPER_6DOF)
    with pytest.raises(CalibrationError, match=r"7 joint readings per row, .* has 6 joints"):
        identify(nominal, Measurements(np.zeros((30, 7)), np.zeros((30, 3)), None, "m.csv"))


def test_options_are_validated() -> None:
    with pytest.raises(modman.ModmanError, match="position_sigma"):
        CalibrationOptions(position_sigma=-1.0)


def test_proposed_poses_are_valid_and_more_observable() -> None:
    nominal = modman.build_model(modman.PAPER_6DOF)
    prop = propose_poses(nominal, 30, candidates=300, seed=2)
    assert prop.q.shape == (30, 6)
    assert nominal.within_limits(prop.q).all()
    from modman.planning import collision_model

    assert not collision_model(nominal).in_collision(prop.q).any()
    assert prop.o1 > prop.o1_random
    assert prop.identifiable == 4 * 6 + 3
