"""Waypoint files read by the library: the pose rules of modman.validate, the options' precedence,
and relative waypoints checked by pinocchio's kinematics of the planned path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from modman import PAPER_7DOF, build_model, forward_kinematics
from modman.errors import ConfigurationError
from modman.export import to_urdf
from modman.planning import CartesianOptions, load_waypoints
from modman.planning.waypoints import read_waypoints

MODEL = build_model(PAPER_7DOF)
Q0 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])


def test_quaternions_are_w_first_normalised_and_quat_is_an_alias(tmp_path: Path) -> None:
    R = Rotation.from_rotvec([0.1, -0.2, 0.3])
    x, y, z, w = R.as_quat()
    doc = {
        "orientation": "slerp",
        "waypoints": [
            {"xyz": [0.1, 0.0, 0.0], "quat_wxyz": [1.0005 * w, 1.0005 * x, 1.0005 * y, 1.0005 * z]},
            {"xyz": [0.2, 0.0, 0.0], "quat": [w, x, y, z]},
            {"xyz": [0.3, 0.0, 0.0], "rpy": [0.1, 0.2, 0.3]},
        ],
    }
    path = tmp_path / "wp.json"
    path.write_text(json.dumps(doc))
    spec = load_waypoints(path)
    assert spec.rotations is not None and spec.orientation == "slerp"
    np.testing.assert_allclose(spec.rotations[0], R.as_matrix(), atol=1e-12)  # normalised
    np.testing.assert_allclose(spec.rotations[1], R.as_matrix(), atol=1e-12)
    # rpy is URDF's (fixed axes x, y, z: Rz Ry Rx)
    np.testing.assert_allclose(
        spec.rotations[2], Rotation.from_euler("xyz", [0.1, 0.2, 0.3]).as_matrix(), atol=1e-12
    )
    np.testing.assert_array_equal(spec.xyz[:, 0], [0.1, 0.2, 0.3])
    # beyond the tolerance of 1e-3: refused, naming the waypoint
    doc["waypoints"][0]["quat_wxyz"] = [1.002 * w, x, y, z]
    with pytest.raises(ConfigurationError, match=r"waypoints, waypoint 1, 'quat_wxyz': .* within 0\.001"):
        read_waypoints(doc)


def test_options_precedence() -> None:
    spec = read_waypoints({"speed": 0.05, "end_effector": 0, "waypoints": [{"xyz": [0, 0, 0.1]}]})
    assert spec.options().speed == 0.05 and spec.options().acceleration == CartesianOptions().acceleration
    base = CartesianOptions(acceleration=0.2, check_collisions=False)
    merged = spec.options(base)
    assert (merged.speed, merged.acceleration, merged.check_collisions, merged.ee) == (0.05, 0.2, False, 0)
    bare = read_waypoints({"waypoints": [{"xyz": [0, 0, 0.1]}]})
    assert bare.options(base) is not base and bare.options(base).speed == base.speed


def test_relative_waypoints_follow_the_start_pose() -> None:
    """xyz offsets from the start position; orientations rotate the start orientation (world axes)."""
    turn = Rotation.from_rotvec([0.0, 0.0, 0.2]).as_matrix()
    x, y, z, w = Rotation.from_matrix(turn).as_quat()
    spec = read_waypoints(
        {
            "start": Q0.tolist(),
            "relative": True,
            "orientation": "slerp",
            "waypoints": [{"xyz": [0.0, 0.05, -0.05], "quat_wxyz": [w, x, y, z]}],
        }
    )
    plan = spec.plan(MODEL, options=CartesianOptions(check_collisions=False))
    pm = pin.buildModelFromXML(to_urdf(MODEL))
    pd = pm.createData()
    qp = np.zeros(pm.nq)
    qp[[pm.joints[pm.getJointId(n)].idx_q for n in MODEL.joint_names]] = plan.q[-1]
    pin.framesForwardKinematics(pm, pd, qp)
    end = pd.oMf[pm.getFrameId("ee0")]
    T0 = forward_kinematics(MODEL, Q0)[0]
    np.testing.assert_allclose(end.translation, T0[:3, 3] + [0.0, 0.05, -0.05], atol=1e-8)
    np.testing.assert_allclose(end.rotation, turn @ T0[:3, :3], atol=1e-8)


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ([], "must be a mapping with a 'waypoints' list"),
        ({"waypoints": {"xyz": [0, 0, 0]}}, "'waypoints' must be a non-empty list"),
        ({"waypoints": [[0, 0, 0]]}, "waypoint 1: must be a mapping"),
        ({"waypoints": [{"rpy": [0, 0, 0]}]}, "waypoint 1: missing key 'xyz'"),
        ({"waypoints": [{"xyz": [0, 0, float("nan")]}]}, "'xyz' must be finite"),
        ({"waypoints": [{"xyz": [0, 0, 0], "rpy": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]}]}, "not both"),
        ({"start": "home", "waypoints": [{"xyz": [0, 0, 0]}]}, "'start' must be real numbers"),
        (
            {"end_effector": 1.5, "waypoints": [{"xyz": [0, 0, 0]}]},
            "'end_effector' must be a name or an index",
        ),
        (
            {"acceleration": True, "waypoints": [{"xyz": [0, 0, 0]}]},
            "'acceleration' must be a positive number",
        ),
    ],
)
def test_bad_documents(doc: object, message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        read_waypoints(doc, "wp.yaml")


def test_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match=r"waypoint file .* does not exist"):
        load_waypoints(tmp_path / "none.yaml")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ConfigurationError, match="is not valid JSON"):
        load_waypoints(bad)
    spec = read_waypoints({"start": [0.0, 0.1], "waypoints": [{"xyz": [0, 0, 0.1]}]}, "wp.yaml")
    with pytest.raises(ConfigurationError, match=r"wp\.yaml, 'start' must have 7 joint values"):
        spec.plan(MODEL)
    with pytest.raises(ConfigurationError, match=r"wp\.yaml has no 'start' configuration"):
        read_waypoints({"waypoints": [{"xyz": [0, 0, 0.1]}]}, "wp.yaml").plan(MODEL)
