"""The stream's world in the follow-mode viewer: table, tray and objects at the sent poses, the
camera's picture in the panel, all removed when the world becomes empty."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from modman import PAPER_6DOF, so3
from modman.perception import RGBDImage
from modman.stream import ManualSource, StreamServer
from modman.stream.wire import MAX_IMAGE_BYTES, Shape
from tests.waiting import wait_until

pytest.importorskip("viser")
from modman.viz import Viewer
from modman.viz.pickplace import picture

TABLE = Shape(
    "table", "box", (0.75, 1.2, 0.05), (0.6, -0.15, -0.025, 1.0, 0.0, 0.0, 0.0), (0.6, 0.5, 0.4, 1.0)
)
BOX = Shape(
    "object0", "box", (0.05, 0.03, 0.04), (0.62, 0.05, 0.02, 1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 1.0)
)
CAN = Shape(
    "object1", "cylinder", (0.04, 0.04, 0.06), (0.7, -0.05, 0.03, 1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 1.0)
)


def _uniform(rgb: tuple[int, int, int]) -> RGBDImage:
    return RGBDImage(rgb=np.full((480, 640, 3), rgb, dtype=np.uint8), depth=np.zeros((480, 640)))


def test_the_picture_is_a_jpeg_at_half_size_that_always_fits_a_frame() -> None:
    from PIL import Image

    data, w, h = picture(_uniform((30, 160, 220)), None)
    with Image.open(io.BytesIO(data)) as pic:
        assert pic.format == "JPEG" and pic.size == (w, h) == (320, 240)
        assert np.abs(np.asarray(pic, dtype=np.int16) - (30, 160, 220)).max() <= 3  # JPEG of a flat colour
    noise = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)  # JPEG's worst case
    data, w, h = picture(RGBDImage(rgb=noise, depth=np.zeros((480, 640))), None)
    assert len(data) <= MAX_IMAGE_BYTES and (w, h) == (320, 240)  # at a lower quality


def test_the_viewer_draws_the_streamed_world_at_the_sent_poses_and_removes_it() -> None:
    from PIL import Image

    source = ManualSource(PAPER_6DOF)
    with StreamServer(source, port=0) as server, Viewer(connect=server.address, port=0, fps=50) as viewer:
        assert wait_until(lambda: viewer.model is not None)
        assert viewer.world_view is None
        source.world.set_world([TABLE], [BOX, CAN])
        assert wait_until(lambda: viewer.world_view is not None)
        view = viewer.world_view
        assert len(view.fixture_handles) == 1 and set(view.object_handles) == {"object0", "object1"}
        np.testing.assert_allclose(view.fixture_handles[0].position, TABLE.pose[:3], atol=1e-6)
        np.testing.assert_allclose(view.object_handles["object1"].position, CAN.pose[:3], atol=1e-6)
        # the held box carried above the tray, turned about x by 90 degrees
        T = np.eye(4)
        T[:3, :3] = so3.exp(np.array([np.pi / 2, 0.0, 0.0]))
        T[:3, 3] = (0.65, -0.45, 0.07)
        source.world.set_poses({"object0": T})
        half = np.sqrt(0.5)
        held = view.object_handles["object0"]
        assert wait_until(  # the redraw thread sets the position, then the orientation
            lambda: (
                np.allclose(held.position, (0.65, -0.45, 0.07), atol=1e-9)
                and np.allclose(held.wxyz, (half, half, 0.0, 0.0), atol=1e-9)
            )
        )
        np.testing.assert_allclose(view.object_handles["object1"].position, CAN.pose[:3], atol=1e-6)
        # the camera's picture in the panel, decoded
        data, w, h = picture(_uniform((200, 40, 10)), None)
        source.world.set_image(data, width=w, height=h, caption="Trial 1: 2 object(s) detected")
        assert wait_until(lambda: view.caption == "Trial 1: 2 object(s) detected")
        shown = np.asarray(view.image_handle.image, dtype=np.int16)
        assert shown.shape == (240, 320, 3) and np.abs(shown - (200, 40, 10)).max() <= 3
        # a picture that is not of its stated size is dropped; the last good one stays
        buf = io.BytesIO()
        Image.fromarray(np.zeros((10, 10, 3), dtype=np.uint8)).save(buf, format="JPEG")
        source.world.set_image(buf.getvalue(), width=20, height=10, caption="liar")
        time.sleep(0.3)
        assert view.caption == "Trial 1: 2 object(s) detected"
        # the world emptied: shapes and the camera's folder gone
        source.world.clear()
        assert wait_until(lambda: viewer.world_view is None)
        for handle in (*view.fixture_handles, *view.object_handles.values()):
            with pytest.raises(RuntimeError, match="removed"):  # viser refuses to move what is gone
                handle.position = (0.0, 0.0, 0.0)
        source.world.set_world([], [CAN])  # a new world after it: drawn afresh
        assert wait_until(lambda: viewer.world_view is not None and viewer.world_view is not view)
        assert set(viewer.world_view.object_handles) == {"object1"} and not viewer.world_view.fixture_handles


def test_a_thick_outline_is_a_band_inside_each_detection() -> None:
    from modman.perception.segment import Plane, Scan
    from modman.viz.pickplace import annotated

    labels = np.zeros((480, 640), dtype=np.int32)
    labels[100:150, 200:260] = 1
    plane = Plane(normal=np.array([0.0, 0.0, -1.0]), offset=0.5, inliers=1)
    scan = Scan(plane_cam=plane, plane_world=plane, detections=(), labels=labels, T_world_cam=np.eye(4))
    out = annotated(_uniform((100, 100, 100)), scan, thickness=2)
    green = np.all(out == (0, 255, 0), axis=2)
    band = np.zeros_like(green)
    band[100:150, 200:260] = True
    band[102:149, 202:259] = False  # two pixels at the top and left, one at the bottom and right
    assert np.array_equal(green, band)
