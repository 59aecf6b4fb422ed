"""The pick-and-place world in a viser scene and the camera image in its panel."""

from __future__ import annotations

import numpy as np

import modman.perception  # noqa: F401  (MUJOCO_GL before mujoco)
from modman.perception import RGBDImage
from modman.pickplace.world import DEFAULT_SCENE, ObjectSpec, Workcell
from modman.viz.pickplace import PickPlaceView, annotated


def test_annotated_outlines_each_detection_in_green() -> None:
    from modman.perception.segment import Plane, Scan

    rgb = np.full((480, 640, 3), 100, dtype=np.uint8)
    labels = np.zeros((480, 640), dtype=np.int32)
    labels[100:150, 200:260] = 1
    plane = Plane(normal=np.array([0.0, 0.0, -1.0]), offset=0.5, inliers=1)
    scan = Scan(plane_cam=plane, plane_world=plane, detections=(), labels=labels, T_world_cam=np.eye(4))
    out = annotated(RGBDImage(rgb=rgb, depth=np.zeros((480, 640))), scan)
    green = np.all(out == (0, 255, 0), axis=2)
    # the outline: the component's first row and column (where the label changes), nothing else
    assert green[100, 200:260].all() and green[100:150, 200].all()
    assert not green[125, 230] and not green[:100].any() and green.sum() == 60 + 50 - 1


def test_the_world_and_the_image_in_a_viser_server() -> None:
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = PickPlaceView(server)
        objs = (
            ObjectSpec(
                name="object0",
                kind="box",
                size=(0.06, 0.03, 0.05),
                xy=(0.6, 0.05),
                yaw=0.4,
                rgba=(1, 0, 0, 1),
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
        view.show_world(Workcell.of(DEFAULT_SCENE), objs)
        T = np.eye(4)
        T[:3, 3] = (0.65, -0.45, 0.04)
        view.set_object_poses({"object0": T})
        handles = view.object_handles
        assert set(handles) == {"object0", "object1"}
        assert np.allclose(handles["object0"].position, (0.65, -0.45, 0.04))
        assert np.allclose(handles["object1"].position, (0.7, -0.05, 0.03))
        img = RGBDImage(rgb=np.zeros((480, 640, 3), dtype=np.uint8), depth=np.zeros((480, 640)))
        view.show_image(img, caption="trial 1")
        assert view.image_handle.image.shape == (480, 640, 3)
    finally:
        server.stop()


def test_a_trial_shown_live_in_a_standalone_viewer() -> None:
    from modman import build_model
    from modman.pickplace import run_trial
    from modman.pickplace.task import DEFAULT_CODES
    from modman.viz import Viewer
    from modman.viz.pickplace import LiveTrial

    objs = (
        ObjectSpec(
            name="object0", kind="box", size=(0.05, 0.03, 0.04), xy=(0.64, 0.03), yaw=0.2, rgba=(1, 0, 0, 1)
        ),
    )
    with Viewer(DEFAULT_CODES, port=0, workspace_samples=1000) as viewer:
        live = LiveTrial(viewer, realtime=False)
        r = run_trial(
            build_model(DEFAULT_CODES),
            workcell=Workcell.of(DEFAULT_SCENE),
            seed=2,
            objects=objs,
            observer=live,
        )
        assert r.success, r.failure
        # every run of the arm was drawn; the object ends where the simulation put it, in the tray
        assert live.frames > 5 * 30
        assert Workcell.of(DEFAULT_SCENE).in_tray(live.view.object_handles["object0"].position)
        assert live.view.image_handle.image.shape == (480, 640, 3)
