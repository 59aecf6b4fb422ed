"""Grasp choice: the jaws close across the object, FK of the answer is the grasp, bad cases refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman import build_model, forward_kinematics
from modman.grasp import GraspError, GraspOptions, grasp_candidates, tool_down
from modman.perception import Detection
from modman.pickplace.task import DEFAULT_CODES

MODEL = build_model(DEFAULT_CODES)
Q_VIEW = np.array([1.57, 0.1, 1.36, 0.0, 0.0, -1.68])


def _det(kind: str, size: tuple[float, float, float], xy: tuple[float, float], yaw: float) -> Detection:
    return Detection(
        kind=kind,
        center_cam=np.zeros(3),
        center_world=np.array([*xy, size[2] / 2]),  # type: ignore[arg-type]
        size=np.array(size),
        yaw=yaw,
        pixels=1000,
        color=np.zeros(3),
        truncated=False,
    )


def test_tool_down_is_a_rotation_pointing_down_with_the_jaws_across_the_yaw() -> None:
    for yaw in np.linspace(-3, 3, 7):
        T = tool_down((0.1, 0.2, 0.3), float(yaw))
        R = T[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
        assert np.allclose(R[:, 2], (0, 0, -1))
        assert R[:, 1] @ (math.cos(yaw), math.sin(yaw), 0.0) == pytest.approx(0.0, abs=1e-12)


def test_a_box_is_grasped_across_its_short_side_at_the_stated_height() -> None:
    det = _det("box", (0.06, 0.03, 0.05), (0.62, 0.05), 0.3)
    grasps = grasp_candidates(MODEL, det, q0=Q_VIEW, table_height=0.0)
    g = grasps[0]
    assert [x.cost for x in grasps] == sorted(x.cost for x in grasps)
    assert g.width == pytest.approx(0.03) and g.opening == pytest.approx(0.03 + 2 * 0.012)
    # the jaw axis (tool y) is perpendicular to the box's long side
    assert abs(g.T_grasp[:3, 1] @ (math.cos(0.3), math.sin(0.3), 0.0)) < 1e-9
    assert np.allclose(g.T_grasp[:3, 3], (0.62, 0.05, max(0.025, 0.029)))
    assert np.allclose(g.T_pregrasp[:3, 3], g.T_grasp[:3, 3] + (0, 0, 0.10))
    for q, T in ((g.q_grasp, g.T_grasp), (g.q_pregrasp, g.T_pregrasp)):
        assert np.allclose(forward_kinematics(MODEL, q)[0], T, atol=1e-6)
        assert np.all(q >= MODEL.lower) and np.all(q <= MODEL.upper)


def test_a_tall_object_is_grasped_with_its_top_clear_of_the_palm_and_a_cylinder_at_any_yaw() -> None:
    g = grasp_candidates(
        MODEL, _det("cylinder", (0.04, 0.04, 0.07), (0.66, -0.05), 0.0), q0=Q_VIEW, table_height=0.0
    )
    # 70 mm tall: not at half height (35 mm), which would put its top 5 mm into the palm's
    # capsule, but 25 mm below the TCP: 45 mm
    assert g[0].T_grasp[2, 3] == pytest.approx(0.045)
    assert len({round(x.yaw, 6) for x in g}) == len(g) >= 2


def test_too_wide_and_out_of_reach_are_grasp_errors() -> None:
    with pytest.raises(GraspError, match="60 mm wide: the gripper takes at most 56 mm"):
        grasp_candidates(
            MODEL, _det("box", (0.07, 0.06, 0.05), (0.62, 0.0), 0.0), q0=Q_VIEW, table_height=0.0
        )
    with pytest.raises(GraspError, match=r"out of reach: .* at \(2.500, 0.000\) m"):
        grasp_candidates(MODEL, _det("box", (0.06, 0.03, 0.05), (2.5, 0.0), 0.0), q0=Q_VIEW, table_height=0.0)
    with pytest.raises(GraspError, match="clearance"):
        GraspOptions(clearance=-1.0)


def test_grasp_configurations_keep_the_stated_self_clearance() -> None:
    from modman.planning import CollisionModel

    det = _det("box", (0.05, 0.03, 0.04), (0.66, -0.04), 1.2)
    grasps = grasp_candidates(MODEL, det, q0=Q_VIEW, table_height=0.0)
    padded = CollisionModel.for_model(MODEL, clearance=0.01)
    for g in grasps:
        assert not padded.in_collision(np.stack([g.q_pregrasp, g.q_grasp])).any()
        assert np.max(np.abs(g.q_grasp - g.q_pregrasp)) <= 1.0  # one branch for the descent
