"""Perception against closed forms: a box and a cylinder of known size at known poses, the plane."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman.perception import Camera, PerceptionError, detect

from .scenes import TABLE_TOP, look_down, scene


def _angle(a: float, b: float) -> float:
    return abs(math.remainder(a - b, math.pi))


def test_a_box_and_a_cylinder_are_measured_within_the_noise() -> None:
    objs = [
        {"kind": "box", "size": (0.06, 0.04, 0.05), "xy": (0.64, 0.05), "yaw": 0.3},
        {"kind": "cylinder", "size": (0.05, 0.05, 0.08), "xy": (0.52, -0.08), "yaw": 0.0},
    ]
    T = look_down((0.58, 0.0, TABLE_TOP), 0.5)
    m, d = scene(objs, T)
    with Camera(m, "cam", seed=3) as cam:
        s = detect(cam.capture(d), T)
    assert len(s.detections) == 2
    by_kind = {det.kind: det for det in s.detections}
    box, cyl = by_kind["box"], by_kind["cylinder"]
    assert np.linalg.norm(box.center_world - [0.64, 0.05, TABLE_TOP + 0.025]) < 1.5e-3
    assert np.allclose(box.size, (0.06, 0.04, 0.05), atol=2e-3)
    assert _angle(box.yaw, 0.3) < math.radians(1.5)
    assert np.linalg.norm(cyl.center_world - [0.52, -0.08, TABLE_TOP + 0.04]) < 1.5e-3
    assert np.allclose(cyl.size, (0.05, 0.05, 0.08), atol=2e-3)
    assert box.color[0] > 0.5 > box.color[2] and cyl.color[2] > 0.5 > cyl.color[0]
    assert not box.truncated and not cyl.truncated
    # the camera-frame centre maps to the world one through the given pose
    assert np.allclose(T[:3, :3] @ box.center_cam + T[:3, 3], box.center_world, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_boxes_seen_from_a_tilted_camera(seed: int) -> None:
    rng = np.random.default_rng(seed)
    size = (rng.uniform(0.04, 0.07), rng.uniform(0.025, 0.035), rng.uniform(0.03, 0.07))
    xy = (0.6 + rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05))
    yaw = rng.uniform(-math.pi / 2, math.pi / 2)
    T = look_down((0.6, 0.0, TABLE_TOP), 0.45, tilt=rng.uniform(-0.3, 0.3), roll=rng.uniform(-1, 1))
    m, d = scene([{"kind": "box", "size": size, "xy": xy, "yaw": yaw}], T)
    with Camera(m, "cam", seed=seed) as cam:
        s = detect(cam.capture(d), T)
    assert len(s.detections) == 1
    det = s.detections[0]
    assert det.kind == "box"
    assert np.linalg.norm(det.center_world - [xy[0], xy[1], TABLE_TOP + size[2] / 2]) < 2e-3
    assert np.allclose(det.size, size, atol=2.5e-3)
    assert _angle(det.yaw, yaw) < math.radians(2.0)


def test_the_table_plane_in_camera_and_world_frames() -> None:
    T = look_down((0.6, 0.0, TABLE_TOP), 0.5, tilt=0.5)
    m, d = scene([], T)
    with Camera(m, "cam", seed=0) as cam:
        s = detect(cam.capture(d), T)
    # closed form: the plane z = TABLE_TOP, normal +z, in the world; in the camera frame the
    # same plane transformed by the inverse pose
    assert np.allclose(s.plane_world.normal, [0, 0, 1], atol=1e-3)
    assert s.plane_world.offset == pytest.approx(-TABLE_TOP, abs=5e-4)
    n_cam = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert np.allclose(s.plane_cam.normal, n_cam, atol=1e-3)
    assert s.plane_cam.offset == pytest.approx(
        -(n_cam @ (T[:3, :3].T @ (np.array([0, 0, TABLE_TOP]) - T[:3, 3]))), abs=5e-4
    )
    assert s.detections == ()


def test_a_camera_that_sees_nothing_is_a_perception_error() -> None:
    T = look_down((0.6, 0.0, TABLE_TOP), 0.5)
    m, d = scene([], T, table=False)
    with Camera(m, "cam") as cam:
        img = cam.capture(d)
    with pytest.raises(PerceptionError, match="the camera sees nothing: 0 valid depth pixels"):
        detect(img, T)
    with pytest.raises(PerceptionError, match="rigid transform"):
        detect(img, 2 * np.eye(4))
