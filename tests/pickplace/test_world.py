"""The pick-and-place world: fixtures checked, objects drawn as stated, compiled into MuJoCo."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import modman.perception  # noqa: F401  (MUJOCO_GL before mujoco)
from modman import forward_kinematics
from modman.errors import ConfigurationError
from modman.pickplace.task import DEFAULT_CODES, check_workcell
from modman.pickplace.trial import PickPlaceOptions
from modman.pickplace.world import (
    CAMERA_MOUNT,
    CAMERA_NAME,
    DEFAULT_SCENE,
    ObjectSpec,
    Workcell,
    add_objects,
    random_objects,
)
from modman.scene import Box, Scene, Sphere


def test_workcell_needs_a_table_and_a_tray_box() -> None:
    table = Box("table", np.array([0.3, -0.5, -0.05]), np.array([1.0, 0.5, 0.0]))
    with pytest.raises(ConfigurationError, match="needs a box named 'tray'"):
        Workcell.of(Scene((table,), source="s.yaml"))
    ball = Sphere("tray", np.array([0.5, -0.4, 0.05]), 0.05)
    with pytest.raises(ConfigurationError, match="'tray' must be a box, is a Sphere"):
        Workcell.of(Scene((table, ball), source="s.yaml"))
    cell = Workcell.of(DEFAULT_SCENE)
    assert cell.table_height == 0.0 and cell.tray_floor == pytest.approx(0.01)
    assert cell.in_tray(cell.tray_center) and not cell.in_tray((0.65, 0.0))


def test_a_pick_area_off_the_table_moves_to_the_table_centre() -> None:
    far = Scene(
        (
            Box("table", np.array([2.3, -0.3, -0.05]), np.array([2.8, 0.3, 0.0])),
            Box("tray", np.array([2.3, -0.3, 0.0]), np.array([2.4, -0.2, 0.01])),
        )
    )
    _, opts = check_workcell(far, PickPlaceOptions())
    assert opts.pick_center == pytest.approx((2.55, 0.0))
    assert opts.pick_half == pytest.approx((0.09, 0.14))
    _, same = check_workcell(DEFAULT_SCENE, PickPlaceOptions())
    assert same.pick_center == (0.65, 0.0)


def test_random_objects_are_separated_sized_and_reproducible() -> None:
    for seed in range(5):
        objs = random_objects(np.random.default_rng(seed), center=(0.65, 0.0), half=(0.09, 0.14), count=3)
        again = random_objects(np.random.default_rng(seed), center=(0.65, 0.0), half=(0.09, 0.14), count=3)
        assert [o.xy.tolist() for o in objs] == [o.xy.tolist() for o in again]
        for i, a in enumerate(objs):
            assert np.all(np.abs(a.xy - (0.65, 0.0)) <= (0.09, 0.14))
            assert 0.03 <= a.size[2] <= 0.07 and a.size[1] <= 0.044 and a.size[0] >= a.size[1]
            assert not a.soft or a.kind == "box"
            for b in objs[i + 1 :]:
                ra, rb = (0.5 * math.hypot(*o.size[:2]) for o in (a, b))
                assert np.linalg.norm(a.xy - b.xy) >= ra + rb + 0.05 - 1e-12
    with pytest.raises(ConfigurationError, match="could not place 3 objects"):
        random_objects(np.random.default_rng(0), center=(0.65, 0.0), half=(0.01, 0.01), count=3)


def test_objects_and_the_wrist_camera_in_mujoco() -> None:
    from modman.sim import SimConfig, SimulatedHardware

    objs = (
        ObjectSpec(
            name="object0",
            kind="box",
            size=(0.06, 0.03, 0.05),
            xy=(0.6, 0.05),
            yaw=0.4,
            rgba=(1, 0, 0, 1),
            mass=0.045,
        ),
        ObjectSpec(
            name="object1",
            kind="cylinder",
            size=(0.04, 0.04, 0.06),
            xy=(0.7, -0.05),
            yaw=0.0,
            rgba=(0, 0, 1, 1),
        ),
    )
    cell = Workcell.of(DEFAULT_SCENE)
    q = np.array([0.3, 0.2, 1.2, 0.1, 0.2, -1.0])
    hw = SimulatedHardware(
        DEFAULT_CODES,
        config=SimConfig(contacts=True),
        q0=q,
        seed=0,
        edit_spec=lambda spec: add_objects(spec, cell, objs),
    )
    m, d = hw.physics.mj_model, hw.physics.mj_data
    mujoco.mj_forward(m, d)
    box = m.geom("object0_geom")
    assert np.allclose(box.size, (0.03, 0.015, 0.025)) and m.body("object0").mass[0] == pytest.approx(0.045)
    assert np.allclose(d.body("object0").xpos, (0.6, 0.05, 0.025))
    R = d.body("object0").xmat.reshape(3, 3)
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(0.4)
    assert np.allclose(m.geom("object1_geom").size[:2], (0.02, 0.03))
    # the rendered camera sits where FK of the joints and the mount put it (MuJoCo's camera
    # looks along its -z with y up: the optical frame is its frame times diag(1, -1, -1))
    T = forward_kinematics(hw.model, hw.q_true)[0] @ CAMERA_MOUNT
    cam = d.cam(CAMERA_NAME)
    assert np.allclose(cam.xpos, T[:3, 3], atol=1e-9)
    assert np.allclose(cam.xmat.reshape(3, 3) @ np.diag([1.0, -1.0, -1.0]), T[:3, :3], atol=1e-9)
    assert m.cam_fovy[m.camera(CAMERA_NAME).id] == pytest.approx(54.0)
