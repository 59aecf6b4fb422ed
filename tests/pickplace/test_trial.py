"""One pick-and-place trial end to end, scored against the simulator's ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from modman import build_model
from modman.errors import ConfigurationError
from modman.perception import CameraIntrinsics
from modman.pickplace import DEFAULT_SCENE, ObjectSpec, PickPlaceOptions, Workcell, run_trial
from modman.pickplace.task import DEFAULT_CODES, trial_seed

MODEL = build_model(DEFAULT_CODES)
CELL = Workcell.of(DEFAULT_SCENE)


def test_a_soft_box_is_picked_seen_within_2_mm_and_placed_within_5_mm() -> None:
    objs = (
        ObjectSpec(
            name="object0",
            kind="box",
            size=(0.055, 0.032, 0.045),
            xy=(0.64, 0.02),
            yaw=0.5,
            rgba=(0.9, 0.2, 0.2, 1.0),
            soft=True,
            mass=0.04,
        ),
        ObjectSpec(
            name="object1",
            kind="cylinder",
            size=(0.035, 0.035, 0.06),
            xy=(0.68, -0.11),
            yaw=0.0,
            rgba=(0.2, 0.3, 0.9, 1.0),
            mass=0.03,
        ),
    )
    r = run_trial(MODEL, workcell=CELL, seed=0, objects=objs)
    assert r.failure is None and r.success and r.grasped and r.detected
    assert r.scan is not None and len(r.scan.detections) == 2
    # the nearest object to the view's centre was picked: the box, measured against its truth
    det = min(r.scan.detections, key=lambda d: np.linalg.norm(d.center_world[:2] - (0.65, 0.0)))
    assert det.kind == "box"
    assert np.allclose(det.size, objs[0].size, atol=2.5e-3)
    assert r.detection_error_mm is not None and r.detection_error_mm < 2.0
    assert r.place_error_mm is not None and r.place_error_mm < 5.0
    assert r.grip_force_n == pytest.approx(5.0, abs=0.25)  # the force controller's target
    assert r.slip_mm is not None and r.slip_mm < 1.0
    assert not r.crushed
    assert set(r.to_json()) == {
        "success",
        "detected",
        "detection_error_mm",
        "grasped",
        "grip_force_n",
        "place_error_mm",
        "failure",
    }


def test_a_camera_that_sees_nothing_is_a_trial_failure() -> None:
    blind = PickPlaceOptions(intrinsics=CameraIntrinsics(z_max=0.3))  # the table is 0.45 m away
    r = run_trial(MODEL, workcell=CELL, seed=1, options=blind)
    assert not r.success and not r.grasped
    assert r.failure is not None and r.failure.startswith("the camera sees nothing: 0 valid depth pixels")


def test_an_arm_without_a_gripper_is_refused() -> None:
    with pytest.raises(ConfigurationError, match="needs a gripper"):
        run_trial(build_model("00010-21114-00212-22214-00512-23112-00101"), workcell=CELL, seed=0)


def test_the_carry_takes_the_shortest_move_and_the_held_box_does_not_slip() -> None:
    # trial 39 of the seed-0 benchmark: a rigid 52 x 42 x 59 mm box, gripped 25 mm below its top.
    # Of the tray poses with IK, the first found (another wrist branch: 3.6 rad of joint travel, the
    # tool turned 173 deg from pointing down) slid the box 2.7 mm along the pads; the shortest
    # move (0.5 rad, tool within 1 deg of down) 0.13 mm.
    r = run_trial(MODEL, workcell=CELL, seed=trial_seed(0, 39))
    assert r.failure is None and r.success
    # the box picked, across its 41.7 mm side with 12 mm of clearance each side
    assert r.grasp is not None and r.grasp.opening == pytest.approx(0.0417 + 0.024, abs=2e-3)
    assert r.slip_mm is not None and r.slip_mm < 0.5
