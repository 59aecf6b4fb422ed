"""`modman plan path`: the JSON document, the exit statuses, the errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model, forward_kinematics
from modman.scene import read_scene
from tests.cli.helpers import run

from .mujoco_reference import MujocoScene

CELL = """\
schema: modman-scene/1
obstacles:
  - {name: table, type: box, min: [0.30, -0.60, -0.05], max: [0.90, 0.60, 0.10]}
  - {name: shelf, type: box, min: [-0.30, 0.40, 0.45], max: [0.30, 0.70, 0.47]}
  - {name: post, type: capsule, from: [-0.35, -0.35, 0.0], to: [-0.35, -0.35, 0.9], radius: 0.04}
"""
START = "-1.2,0.9,0,0,0,0"
GOAL = "1.2,0.9,0,0,0,0"


@pytest.fixture()
def scene(tmp_path: Path) -> Path:
    path = tmp_path / "cell.yaml"
    path.write_text(CELL)
    return path


def test_json_document(capsys: pytest.CaptureFixture[str], scene: Path, tmp_path: Path) -> None:
    plot = tmp_path / "path.png"
    code, out, err = run(
        capsys, "plan", "path", PAPER_6DOF, "--from", START, "--to", GOAL, "--scene", str(scene),
        "--json", "--plot", str(plot), "--rate", "50",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) == {
        "waypoints",
        "trajectory",
        "duration_s",
        "min_clearance_m",
        "planner",
        "planning_time_s",
    }
    assert doc["planner"] == "RRTConnect" and doc["planning_time_s"] > 0
    q = np.array(doc["trajectory"]["q"])
    assert doc["trajectory"]["dt"] == pytest.approx(0.02)
    assert q[0].tolist() == [-1.2, 0.9, 0, 0, 0, 0] and q[-1].tolist() == [1.2, 0.9, 0, 0, 0, 0]
    assert (len(q) - 1) * 0.02 >= doc["duration_s"] > (len(q) - 2) * 0.02
    assert np.abs(np.diff(q, axis=0)).max() <= np.radians(2.0)
    assert doc["waypoints"][0] == q[0].tolist() and doc["waypoints"][-1] == q[-1].tolist()
    model = build_model(PAPER_6DOF)
    clearance = MujocoScene(model, read_scene(scene)).clearance(q)
    assert clearance.min() > 0.0
    assert doc["min_clearance_m"] == pytest.approx(clearance.min(), abs=1e-4)
    assert plot.stat().st_size > 1000


def test_pose_goal_and_text(capsys: pytest.CaptureFixture[str], scene: Path) -> None:
    model = build_model(PAPER_6DOF)
    T = forward_kinematics(model, np.array([1.2, 0.9, 0, 0, 0, 0]))[0]
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    pose = ",".join(f"{v:.9f}" for v in [*T[:3, 3], w, x, y, z])
    code, out, err = run(
        capsys,
        "plan",
        "path",
        PAPER_6DOF,
        "--from",
        START,
        "--to-pose",
        pose,
        "--scene",
        str(scene),
        "--json",
    )
    assert code == 0, err
    last = np.array(json.loads(out)["trajectory"]["q"][-1])
    assert np.abs(forward_kinematics(model, last)[0] - T).max() < 1e-5
    code, out, err = run(
        capsys, "plan", "path", PAPER_6DOF, "--from", START, "--to", GOAL, "--scene", str(scene)
    )
    assert code == 0 and "RRTConnect found a path" in out and "least clearance" in out


def test_start_in_collision_is_an_error_naming_the_obstacle(
    capsys: pytest.CaptureFixture[str], scene: Path
) -> None:
    # bent down over the table
    code, out, err = run(
        capsys,
        "plan",
        "path",
        PAPER_6DOF,
        "--from",
        "1.5708,1.8,0,0,0,0",
        "--to",
        GOAL,
        "--scene",
        str(scene),
    )
    assert code == 2 and out == ""
    assert err.startswith("error: the start is in collision: ") and "obstacle 'table'" in err
    assert err.count("\n") == 1


def test_no_path_exits_1_with_the_reason(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    wall = tmp_path / "wall.yaml"
    wall.write_text(
        "schema: modman-scene/1\nobstacles:\n"
        "  - {name: wall, type: box, min: [-0.01, -3, 0.36], max: [0.01, 3, 3]}\n"
        "  - {name: left, type: box, min: [-0.01, 0.15, -1], max: [0.01, 3, 0.4]}\n"
        "  - {name: right, type: box, min: [-0.01, -3, -1], max: [0.01, -0.15, 0.4]}\n"
    )
    code, out, err = run(
        capsys, "plan", "path", PAPER_6DOF, "--from", START, "--to", GOAL, "--scene", str(wall),
        "--padding", "0.001", "--time-limit", "0.2", "--json",
    )  # fmt: skip
    assert code == 1 and out == ""
    assert err.startswith("no path: RRTConnect found no collision-free path within 0.2 s")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--to", GOAL, "--planner", "RRTSharp"], "unknown planner 'RRTSharp', one of: AORRTC, BFMT"),
        (["--to", GOAL, "--to-pose", "0,0,1,1,0,0,0"], "exactly one of --to and --to-pose"),
        ([], "exactly one of --to and --to-pose"),
        (["--to", "1,2"], "--to: expected 6 joint values"),
        (["--to-pose", "0,0,1,2,0,0,0"], "--to-pose"),
        (["--to", GOAL, "--rate", "0"], "--rate must be a positive number"),
        (["--to", GOAL, "--scene", "missing.yaml"], "scene file 'missing.yaml' does not exist"),
    ],
)
def test_bad_input(capsys: pytest.CaptureFixture[str], scene: Path, args: list[str], message: str) -> None:
    argv = ["plan", "path", PAPER_6DOF, "--from", START, "--scene", str(scene), *args]
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err, err
    if "SORRTstar" not in err and "planner" in message:
        pytest.fail("all 14 planners are listed")


def test_the_plan_file_runs_in_simulate_with_the_scene(
    capsys: pytest.CaptureFixture[str], scene: Path, tmp_path: Path
) -> None:
    plan = tmp_path / "plan.json"
    code, _, err = run(
        capsys,
        "plan",
        "path",
        PAPER_6DOF,
        "--from",
        START,
        "--to",
        GOAL,
        "--scene",
        str(scene),
        "--out",
        str(plan),
    )
    assert code == 0, err
    doc = json.loads(plan.read_text())
    assert doc["q"][0] == [-1.2, 0.9, 0, 0, 0, 0] and doc["q"][-1] == [1.2, 0.9, 0, 0, 0, 0]
    code, out, err = run(
        capsys, "simulate", PAPER_6DOF, "--plan", str(plan), "--scene", str(scene), "--rigid", "--json"
    )
    assert code == 0, err
    sim = json.loads(out)
    assert sim["trajectory_s"] == pytest.approx(doc["t"][-1], abs=0.011)
    assert sim["end_effectors"][0]["final_error_mm"] < 1.0  # it arrives: nothing in the way
    # a joint move down into the table: the table stops the arm (it is a body), without it the arm arrives
    into = tmp_path / "into.json"
    args = [
        "--from",
        "1.5708,1.0,0,0,0,0",
        "--to",
        "1.5708,1.9,0,0,0,0",
        "--no-collision-check",
        "--out",
        str(into),
    ]
    assert run(capsys, "plan", "joint", PAPER_6DOF, *args)[0] == 0
    final = {}
    for with_scene in (False, True):
        extra = ["--scene", str(scene)] if with_scene else []
        code, out, err = run(capsys, "simulate", PAPER_6DOF, "--plan", str(into), *extra, "--rigid", "--json")
        assert code == 0, err
        final[with_scene] = json.loads(out)["end_effectors"][0]["final_error_mm"]
    assert final[False] < 2.0 and final[True] > 100.0
    code, _, err = run(
        capsys, "simulate", PAPER_6DOF, "--plan", str(plan), "--scene", str(tmp_path / "none.yaml")
    )
    assert code == 2 and "scene file" in err
