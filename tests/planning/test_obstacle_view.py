"""The viewer's obstacles: the scene drawn, a plan to a tool pose, played on the robot."""

from __future__ import annotations

import numpy as np

from modman import PAPER_6DOF, forward_kinematics
from modman.planning.path import PathOptions
from modman.scene import Box, Capsule, Scene, Sphere
from modman.viz import Viewer
from modman.viz.obstacles import ObstacleView

CELL = Scene(
    (
        Box("table", np.array([0.30, -0.60, -0.05]), np.array([0.90, 0.60, 0.10])),
        Capsule("post", np.array([-0.35, -0.35, 0.0]), np.array([-0.35, -0.35, 0.9]), 0.04),
        Sphere("ball", np.array([0.0, -0.5, 1.0]), 0.08),
    )
)


def test_plan_to_a_pose_and_play() -> None:
    with Viewer(PAPER_6DOF, port=0) as viewer:
        viewer.set_q(np.array([-1.2, 0.9, 0.0, 0.0, 0.0, 0.0]))
        view = ObstacleView(viewer, CELL, options=PathOptions(seed=0))
        model = viewer.model
        # the gizmo starts at the tool
        T0 = forward_kinematics(model, viewer.q)[0]
        assert np.allclose(view.gizmo.position, T0[:3, 3], atol=1e-6)
        assert "3 obstacles: table, post, ball" in view.status.content
        goal = forward_kinematics(model, np.array([-0.4, 0.6, 0.3, 0.0, 0.2, 0.0]))[0]
        motion = view.plan_to(goal)
        assert np.array_equal(motion.q[0], viewer.q)
        assert np.abs(forward_kinematics(model, motion.q[-1])[0] - goal).max() < 1e-5
        assert motion.min_clearance_m >= view.checker().padding - 1e-9
        view.play(motion, speed=8.0)
        assert np.allclose(viewer.q, motion.q[-1])
        assert np.allclose(view.gizmo.position, goal[:3, 3], atol=1e-5)  # the gizmo follows the tool


def test_view_command_refuses_a_bad_scene_before_serving(capsys, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tests.cli.helpers import run

    code, out, err = run(capsys, "view", PAPER_6DOF, "--scene", str(tmp_path / "none.yaml"), "--port", "0")
    assert code == 2 and out == "" and err.startswith("error: scene file") and "does not exist" in err
    code, out, err = run(capsys, "view", "--connect", "127.0.0.1:9", "--scene", str(tmp_path / "none.yaml"))
    assert code == 2 and out == "" and "--scene applies to a standalone viewer" in err
