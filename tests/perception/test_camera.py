"""The camera against closed forms: intrinsics, depth of a plane, noise, quantisation, range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman.perception import SR300, Camera, CameraIntrinsics, DepthNoise, PerceptionError, RGBDImage

from .scenes import TABLE_TOP, look_down, scene


def test_sr300_intrinsics_match_the_datasheet_fields_of_view() -> None:
    # librealsense's camera_specs: depth FoV 68 x 54 deg, 640 x 480; square pixels give 68.4 deg
    assert SR300.width == 640 and SR300.height == 480
    assert SR300.f == pytest.approx(240.0 / math.tan(math.radians(27.0)))
    assert SR300.fovx_deg == pytest.approx(68.0, abs=0.5)
    assert (SR300.z_min, SR300.z_max, SR300.depth_unit) == (0.2, 1.5, 0.000125)


def test_depth_of_a_plane_is_its_distance_along_the_axis_with_the_stated_noise() -> None:
    T = look_down((0.6, 0.0, TABLE_TOP), 0.5)
    m, d = scene([], T)
    with Camera(m, "cam", seed=1) as cam:
        img = cam.capture(d)
    z = img.depth[img.valid]
    assert img.valid.mean() > 0.99
    # a plane perpendicular to the axis at 0.5 m: every pixel's depth is 0.5 m (not the ray length)
    assert np.median(z) == pytest.approx(0.5, abs=2e-4)
    assert np.std(z) == pytest.approx(0.004 * 0.5**2, rel=0.1)
    # quantised to 0.125 mm
    steps = z / SR300.depth_unit
    assert np.allclose(steps, np.round(steps), atol=1e-6)


def test_back_projection_recovers_the_plane_points() -> None:
    T = look_down((0.6, 0.0, TABLE_TOP), 0.45, tilt=0.4)
    m, d = scene([], T)
    with Camera(m, "cam", noise=DepthNoise(k=0.0)) as cam:
        img = cam.capture(d)
    pts, _, _ = img.points()
    world = pts @ T[:3, :3].T + T[:3, 3]
    # every point lies on the table top (the quantisation is 0.125 mm along the view)
    assert np.abs(world[:, 2] - TABLE_TOP).max() < 3e-4


def test_out_of_range_reads_zero() -> None:
    near = look_down((0.6, 0.0, TABLE_TOP), 0.15)
    m, d = scene([], near)
    with Camera(m, "cam") as cam:
        assert not cam.capture(d).valid.any()
    m, d = scene([], look_down((0.6, 0.0, TABLE_TOP), 0.5), table=False)
    with Camera(m, "cam") as cam:
        assert not cam.capture(d).valid.any()  # the background: no data


def test_bad_camera_inputs_are_one_line_errors() -> None:
    m, _ = scene([], look_down((0.6, 0.0, TABLE_TOP), 0.5))
    with pytest.raises(PerceptionError, match=r"no camera 'wrist'.*one of: cam"):
        Camera(m, "wrist")
    with pytest.raises(PerceptionError, match="fovy"):
        Camera(m, "cam", intrinsics=CameraIntrinsics(fovy_deg=40.0))
    with pytest.raises(PerceptionError, match="camera width"):
        CameraIntrinsics(width=0)
    with pytest.raises(PerceptionError, match="z_max"):
        CameraIntrinsics(z_min=1.0, z_max=0.5)
    with pytest.raises(PerceptionError, match="depth image must have shape"):
        RGBDImage(rgb=np.zeros((480, 640, 3), np.uint8), depth=np.zeros((10, 10)))
