"""`modman plan joint`, `modman plan cartesian` and `modman loads`: outputs, files, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from modman.export import to_urdf
from modman.planning import plan_joint_move
from tests.cli.helpers import run

Q0 = "0,0.5,0,1.2,0,0.8,0"


def test_plan_joint_json_and_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out, plot = tmp_path / "move.npz", tmp_path / "move.png"
    code, stdout, err = run(
        capsys, "plan", "joint", PAPER_7DOF, "--to", "0.5,0.3,0,0.8,0,0.4,0", "--out", str(out),
        "--plot", str(plot), "--json",
    )  # fmt: skip
    assert code == 0 and err == ""
    doc = json.loads(stdout)
    model = build_model(PAPER_7DOF)
    ref = plan_joint_move(model.zero(), [0.5, 0.3, 0, 0.8, 0, 0.4, 0], model=model)
    assert doc["duration"] == pytest.approx(ref.duration) and doc["straight"] is True
    assert doc["joints"] == list(model.joint_names) and doc["out"] == str(out)
    with np.load(out) as data:
        assert list(data["joints"]) == list(model.joint_names)
        t, q = data["t"], data["q"]
        assert len(t) == doc["samples"] and np.allclose(np.diff(t), 1e-3)
        np.testing.assert_array_equal(q[-1], [0.5, 0.3, 0, 0.8, 0, 0.4, 0])
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_joint_table_degrees_and_limits(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(
        capsys, "plan", "joint", PAPER_6DOF, "--from", "0,0,0,0,0,0", "--to", "30,0,0,0,0,0", "--deg"
    )
    assert code == 0 and "Joint profiles" in out and "m1_j1" in out
    _, out, _ = run(
        capsys, "plan", "joint", PAPER_6DOF, "--to", "1,0,0,0,0,0", "--v-max", "0.5", "--a-max", "1", "--json"
    )
    assert json.loads(out)["duration"] == pytest.approx(1.0 / 0.5 + 0.5 / 1.0)


def test_plan_json_file_is_a_simulate_plan(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "move.json"
    code, _, _ = run(
        capsys, "plan", "joint", PAPER_6DOF, "--to", "0.2,0.2,0,0,0,0", "--out", str(out), "--rate", "200"
    )
    assert code == 0
    doc = json.loads(out.read_text())
    assert set(doc) == {"t", "q", "qd", "joints"} and np.allclose(np.diff(doc["t"]), 5e-3)


WAYPOINTS = """\
start: [0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0]
orientation: constant
relative: true
speed: 0.1
waypoints:
  - {xyz: [0.1, 0.0, 0.0]}
  - {xyz: [0.1, 0.1, 0.0]}
"""


def test_plan_cartesian_from_a_waypoint_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "wp.yaml"
    path.write_text(WAYPOINTS)
    out = tmp_path / "path.npz"
    code, stdout, err = run(
        capsys, "plan", "cartesian", PAPER_7DOF, "--waypoints", str(path), "--out", str(out), "--json"
    )
    assert code == 0 and err == ""
    doc = json.loads(stdout)
    assert doc["max_deviation_mm"] < 0.1 and doc["max_orientation_error_rad"] < 1e-3
    model = build_model(PAPER_7DOF)
    q0 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])
    p0 = forward_kinematics(model, q0)[0, :3, 3]
    # the last sample reaches the second waypoint, checked with pinocchio on the URDF
    pm = pin.buildModelFromXML(to_urdf(model))
    pd = pm.createData()
    with np.load(out) as data:
        q_end = data["q"][-1]
    qp = np.zeros(pm.nq)
    qp[[pm.joints[pm.getJointId(n)].idx_q for n in model.joint_names]] = q_end
    pin.framesForwardKinematics(pm, pd, qp)
    np.testing.assert_allclose(
        pd.oMf[pm.getFrameId("ee0")].translation, p0 + np.array([0.1, 0.1, 0.0]), atol=1e-7
    )
    # text output and a JSON waypoint file with --from
    jpath = tmp_path / "wp.json"
    jpath.write_text(json.dumps({"relative": True, "waypoints": [{"xyz": [0.0, 0.0, -0.05]}]}))
    code, stdout, _ = run(capsys, "plan", "cartesian", PAPER_7DOF, "--waypoints", str(jpath), "--from", Q0)
    assert code == 0 and "path deviation max" in stdout


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("waypoints: []\n", "'waypoints' must be a non-empty list"),
        ("wp: [1]\n", "must be a mapping with a 'waypoints' list"),
        ("waypoints: [{xyz: [1, 2]}]\n", r"waypoint 1, 'xyz' must have shape (3,), got (2,)"),
        ("orientation: slerp\nwaypoints: [{xyz: [0.1, 0, 0]}]\n", "slerp needs 'rpy' or 'quat_wxyz'"),
        ("waypoints: [{xyz: [0.1, 0, 0], rpy: [0, 0, 1]}]\n", "constant takes no 'rpy'"),
        ("orientation: spline\nwaypoints: [{xyz: [0.1, 0, 0]}]\n", "one of: constant, slerp"),
        ("relative: 1\nwaypoints: [{xyz: [0.1, 0, 0]}]\n", "'relative' must be true or false"),
        ("speed: fast\nwaypoints: [{xyz: [0.1, 0, 0]}]\n", "'speed' must be a positive number, got 'fast'"),
        ("speed: 0\nwaypoints: [{xyz: [0.1, 0, 0]}]\n", "'speed' must be a positive number, got 0"),
        ("start: [0, 0]\nwaypoints: [{xyz: [0.1, 0, 0]}]\n", "'start' must have 7 joint values"),
        ("schema: modman-waypoints/2\nwaypoints: [{xyz: [0.1, 0, 0]}]\n", "schema must be"),
        ("waypoints: [{xyz: [0.1, 0, 0]}]\nextra: 1\n", "unknown key 'extra'"),
        ("waypoints: [{xyz: [0.1, 0, 0], rot: 1}]\n", "unknown key 'rot'"),
        (
            "orientation: slerp\nwaypoints:\n"
            "  - {xyz: [0.1, 0, 0], quat_wxyz: [1, 0, 0, 0], quat: [1, 0, 0, 0]}\n",
            "give 'quat_wxyz' or its alias 'quat', not both",
        ),
        (
            "orientation: slerp\nwaypoints: [{xyz: [0.1, 0, 0], quat: [1, 0.1, 0, 0]}]\n",
            "waypoint 1 ('quat' read as 'quat_wxyz'), 'quat_wxyz': the quaternion (qw, qx, qy, qz) must be "
            "unit length within 0.001",
        ),
        ("waypoints: [{xyz: [9.0, 0, 0]}]\n", "Cartesian path infeasible at"),
        ("waypoints: [[\n", "not valid YAML"),
    ],
)
def test_plan_cartesian_errors(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "wp.yaml"
    path.write_text(text)
    code, out, err = run(capsys, "plan", "cartesian", PAPER_7DOF, "--waypoints", str(path), "--from", Q0)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1


def test_quaternions_in_waypoint_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """``quat_wxyz`` (w first, normalised within 1e-3) and its alias ``quat`` give the same plan,
    and the last sample reaches the waypoint's orientation (checked with pinocchio)."""
    from scipy.spatial.transform import Rotation

    model = build_model(PAPER_7DOF)
    q0 = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])
    T0 = forward_kinematics(model, q0)[0]
    R_goal = Rotation.from_rotvec([0.0, 0.0, 0.3]).as_matrix() @ T0[:3, :3]
    x, y, z, w = Rotation.from_matrix(R_goal).as_quat()
    quat = [round(v, 4) for v in (w, x, y, z)]  # four digits: within the 1e-3 tolerance, normalised
    goal = (T0[:3, 3] + [0.05, 0.0, 0.0]).tolist()
    ends = []
    for key in ("quat_wxyz", "quat"):
        path = tmp_path / f"{key}.json"
        path.write_text(json.dumps({"orientation": "slerp", "waypoints": [{"xyz": goal, key: quat}]}))
        out = tmp_path / f"{key}.npz"
        args = ("--waypoints", str(path), "--from", Q0, "--out", str(out), "--json")
        code, stdout, err = run(capsys, "plan", "cartesian", PAPER_7DOF, *args)
        assert code == 0, err
        assert json.loads(stdout)["orientation"] == "slerp"
        with np.load(out) as data:
            ends.append(data["q"][-1])
    np.testing.assert_array_equal(ends[0], ends[1])
    pm = pin.buildModelFromXML(to_urdf(model))
    pd = pm.createData()
    qp = np.zeros(pm.nq)
    qp[[pm.joints[pm.getJointId(n)].idx_q for n in model.joint_names]] = ends[0]
    pin.framesForwardKinematics(pm, pd, qp)
    pose = pd.oMf[pm.getFrameId("ee0")]
    np.testing.assert_allclose(pose.translation, goal, atol=1e-7)
    q_unit = np.array(quat) / np.linalg.norm(quat)
    R_file = Rotation.from_quat([*q_unit[1:], q_unit[0]]).as_matrix()
    angle = Rotation.from_matrix(R_file.T @ pose.rotation).magnitude()
    assert angle < 1e-6


def test_options_from_file_and_command_line(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """The file's speed replaces the default, --speed replaces the file's: the durations of a
    straight line at constant orientation follow (longer than length / speed, and ordered)."""
    path = tmp_path / "wp.yaml"
    durations = []
    for file_speed, cli in ((None, ()), (0.05, ()), (0.05, ("--speed", "0.2"))):
        head = "" if file_speed is None else f"speed: {file_speed}\n"
        path.write_text(head + "relative: true\nwaypoints: [{xyz: [0.0, 0.1, 0.0]}]\n")
        code, stdout, err = run(
            capsys, "plan", "cartesian", PAPER_7DOF, "--waypoints", str(path), "--from", Q0, "--json", *cli
        )
        assert code == 0, err
        doc = json.loads(stdout)
        assert doc["length_m"] == pytest.approx(0.1, abs=1e-9)
        durations.append(doc["duration"])
    default, slow, fast = durations
    assert slow > 0.1 / 0.05 and default > 0.1 / 0.1 and fast > 0.1 / 0.2
    assert slow > default > fast


def test_plan_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    cases = [
        (("plan", "joint", PAPER_6DOF, "--to", "1,2"), "--to: expected 6 joint values"),
        (("plan", "joint", PAPER_6DOF, "--to", "0,3,0,0,0,0"), "goal configuration: joint m1_j2 = 3"),
        (("plan", "joint", PAPER_6DOF, "--to", "0,0,2,2,0,0"), "joint move collides at sample"),
        (
            ("plan", "joint", PAPER_6DOF, "--to", "0.1,0,0,0,0,0", "--v-max", "1,2"),
            "--v-max: give one value or 6",
        ),
        (
            ("plan", "joint", PAPER_6DOF, "--to", "0.1,0,0,0,0,0", "--out", str(tmp_path / "x.txt")),
            "must end in .npz",
        ),
        (("plan", "cartesian", PAPER_6DOF, "--waypoints", str(tmp_path / "none.yaml")), "does not exist"),
        (("plan", "joint", "00010-99911", "--to", "0"), "unknown module ID '999'"),
    ]
    for args, message in cases:
        code, out, err = run(capsys, *args)
        assert code == 2 and out == "", args
        assert err.startswith("error: ") and message in err, (args, err)
    # the collision check can be switched off
    assert (
        run(capsys, "plan", "joint", PAPER_6DOF, "--to", "0,0,2,2,0,0", "--no-collision-check", "--json")[0]
        == 0
    )


def pin_gravity(codes: str, q: np.ndarray, payload: float) -> np.ndarray:
    model = build_model(codes)
    urdf = to_urdf(model).replace(
        '<link name="ee0"/>',
        f'<link name="ee0"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="{payload}"/>'
        '<inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial></link>',
    )
    pm = pin.buildModelFromXML(urdf)
    qp = np.zeros(pm.nq)
    order = [pm.joints[pm.getJointId(n)].idx_q for n in model.joint_names]
    qp[order] = q
    return pin.computeGeneralizedGravity(pm, pm.createData(), qp)[order]  # type: ignore[no-any-return]


def test_loads_at_a_given_pose(capsys: pytest.CaptureFixture[str]) -> None:
    q = np.array([0.0, 1.5707963, 0.0, 0.0, 0.0, 0.0])  # the shoulder pitched: the arm horizontal
    code, out, _ = run(capsys, "loads", PAPER_6DOF, "--q", ",".join(map(str, q)), "--payload", "8", "--json")
    assert code == 0
    doc = json.loads(out)
    tau = np.array([r["max_torque"] for r in doc["joints"]])
    np.testing.assert_allclose(tau, np.abs(pin_gravity(PAPER_6DOF, q, 8.0)), atol=1e-9)
    shoulder = doc["joints"][1]
    assert shoulder["verdict"] == "fails" and doc["holds"] is False and doc["holds_at_peak"] is False
    assert len(doc["connectors"]) == 6 and doc["connectors"][0]["modules"] == "000->211"
    # the same pose unloaded only exceeds the rated torque
    _, out, _ = run(capsys, "loads", PAPER_6DOF, "--q", ",".join(map(str, q)), "--json")
    assert json.loads(out)["joints"][1]["verdict"] == "peak only"
    code, out, _ = run(capsys, "loads", PAPER_6DOF, "--q", ",".join(map(str, q)), "--payload", "8")
    assert code == 0 and "m1_j2" in out and "beyond its peak torque" in out and "cannot hold" in out


def test_loads_over_a_workspace_sample(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    args = ("loads", PAPER_6DOF, "--samples", "300", "--seed", "4", "--json")
    _, out_a, _ = run(capsys, *args)
    _, out_b, _ = run(capsys, *args)
    a = json.loads(out_a)
    assert a == json.loads(out_b)  # reproducible with a seed
    assert 0 < a["configurations"] <= 300 and "self-colliding left out" in a["source"]
    assert 0.0 < a["within_rated_fraction"] <= 1.0
    # the worst pose reported for the shoulder is really the worst of the sample: rerun it alone
    worst = a["joints"][1]["worst_q"]
    _, out, _ = run(capsys, "loads", PAPER_6DOF, "--q", ",".join(map(repr, worst)), "--json")
    assert json.loads(out)["joints"][1]["max_torque"] == pytest.approx(a["joints"][1]["max_torque"])
    np.save(tmp_path / "q.npy", np.zeros((3, 6)))
    code, out, _ = run(capsys, "loads", PAPER_6DOF, "--q-file", str(tmp_path / "q.npy"), "--json")
    assert code == 0 and json.loads(out)["holds"] is True


def test_loads_errors(capsys: pytest.CaptureFixture[str]) -> None:
    for args, message in [
        (("loads", PAPER_6DOF, "--payload", "-1"), "--payload must be a number in [0, 1000]"),
        (("loads", PAPER_6DOF, "--q", "1,2"), "--q: expected 6 joint values"),
        (("loads", PAPER_6DOF, "--samples", "0"), "--samples must be at least 1"),
    ]:
        code, out, err = run(capsys, *args)
        assert code == 2 and out == "" and err.startswith("error: ") and message in err


def _yaml_example(text: str, first_line: str) -> str:
    """The indented example block of a docstring (or a fenced block) starting at ``first_line``."""
    lines = text.splitlines()
    start = next(k for k, line in enumerate(lines) if line.strip().startswith(first_line))
    indent = len(lines[start]) - len(lines[start].lstrip())
    block = []
    for line in lines[start:]:
        if line.strip() in ("", "```") or len(line) - len(line.lstrip()) < indent:
            break
        block.append(line[indent:])
    return "\n".join(block) + "\n"


def test_the_documented_waypoint_files_are_valid(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    import modman.cli.plan as plan_cli
    import modman.planning.waypoints as waypoints

    docs = Path(__file__).resolve().parents[2] / "docs" / "planning-control.md"
    examples = [
        _yaml_example(waypoints.__doc__ or "", "schema: modman-waypoints/1"),
        _yaml_example(plan_cli.plan_cartesian_cmd.help or "", "start:"),
        _yaml_example(docs.read_text(), "start: [0.0, 0.5"),
    ]
    for k, text in enumerate(examples):
        assert "waypoints:" in text and "xyz" in text, text
        path = tmp_path / f"example{k}.yaml"
        path.write_text(text)
        code, out, err = run(capsys, "plan", "cartesian", PAPER_7DOF, "--waypoints", str(path), "--json")
        assert code == 0, (text, err)
        assert json.loads(out)["max_deviation_mm"] < 0.1
