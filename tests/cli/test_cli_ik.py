"""`modman ik`, `modman workspace` and `modman compare`: outputs, exit codes, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics, so3
from tests.cli.helpers import run
from tests.ik.checks import pose_errors
from tests.ik.test_solve import DUAL

DATA = Path(__file__).parent.parent / "data"


def pose_text(T: np.ndarray) -> str:
    return ",".join(repr(float(v)) for v in [*T[:3, 3], *so3.to_quaternion(T[:3, :3])])


def test_ik_single_target_json(capsys: pytest.CaptureFixture[str]) -> None:
    model = build_model(PAPER_6DOF)
    T = forward_kinematics(model, np.array([0.3, -0.5, 0.8, 0.2, -0.4, 0.6]))[0]
    code, out, err = run(capsys, "ik", PAPER_6DOF, "--target", pose_text(T), "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert set(doc) >= {"success", "q", "position_error", "orientation_error", "iterations"}
    assert doc["success"] is True and len(doc["q"]) == 6
    dp, dw = pose_errors(forward_kinematics(model, np.array(doc["q"]), backend="numpy")[0], T)
    assert dp <= 1e-6 and dw <= 1e-6
    assert doc["position_error"] == pytest.approx(dp, abs=1e-9)


def test_ik_table_output_and_method_nr(capsys: pytest.CaptureFixture[str]) -> None:
    model = build_model(PAPER_7DOF)
    q = np.array([0.3, -0.5, 0.8, 0.2, -0.4, 0.6, 0.1])
    T = forward_kinematics(model, q)[0]
    code, out, _ = run(
        capsys,
        "ik",
        PAPER_7DOF,
        "--target",
        pose_text(T),
        "--method",
        "nr",
        "--q0",
        "0.3,-0.5,0.8,0.2,-0.4,0.6,0.2",
    )
    assert code == 0 and "solved for ee0 (nr)" in out and "m6_j2" in out


def test_ik_tree_targets_pair_with_ee(capsys: pytest.CaptureFixture[str]) -> None:
    model = build_model(DUAL)
    T = forward_kinematics(model, np.random.default_rng(0).uniform(model.lower, model.upper))
    args = [
        "ik",
        DUAL,
        "--target",
        pose_text(T[1]),
        "--ee",
        "ee1",
        "--target",
        pose_text(T[0]),
        "--ee",
        "ee0",
    ]
    code, out, _ = run(capsys, *args, "--json")
    assert code == 0
    q = np.array(json.loads(out)["q"])
    reached = forward_kinematics(model, q, backend="numpy")
    for e in (0, 1):
        dp, dw = pose_errors(reached[e], T[e])
        assert dp <= 1e-6 and dw <= 1e-6


def test_ik_batches_from_csv_and_npy(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    model = build_model(PAPER_6DOF)
    T = forward_kinematics(model, np.random.default_rng(1).uniform(model.lower, model.upper, (6, 6)))[:, 0]
    rows = np.array([[*t[:3, 3], *so3.to_quaternion(t[:3, :3])] for t in T])
    csv = tmp_path / "poses.csv"
    csv.write_text("\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    np.save(tmp_path / "poses7.npy", rows)
    np.save(tmp_path / "poses44.npy", T)
    for name in ("poses.csv", "poses7.npy", "poses44.npy"):
        code, out, _ = run(
            capsys,
            "ik",
            PAPER_6DOF,
            "--targets",
            str(tmp_path / name),
            "--json",
            "--out",
            str(tmp_path / "q.npy"),
        )
        assert code == 0
        docs = json.loads(out)
        assert isinstance(docs, list) and len(docs) == 6 and all(d["success"] for d in docs)
        q = np.load(tmp_path / "q.npy")
        np.testing.assert_array_equal(q, [d["q"] for d in docs])
        dp, dw = pose_errors(forward_kinematics(model, q, backend="numpy")[:, 0], T)
        assert dp.max() <= 1e-6 and dw.max() <= 1e-6
    code, out, _ = run(capsys, "ik", PAPER_6DOF, "--targets", str(csv))
    assert code == 0 and "6/6 targets solved" in out


def test_ik_unreachable_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "ik", PAPER_6DOF, "--target", "3,0,0,1,0,0,0", "--restarts", "3", "--json")
    assert code == 1 and err == ""
    doc = json.loads(out)
    assert doc["success"] is False and doc["position_error"] > 1.0


def test_ik_position_mask_accepts_a_point(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "ik", PAPER_6DOF, "--target", "0.4,0.2,0.9", "--mask", "position", "--json")
    assert code == 0
    q = np.array(json.loads(out)["q"])
    p = forward_kinematics(build_model(PAPER_6DOF), q, backend="numpy")[0, :3, 3]
    assert np.linalg.norm(p - [0.4, 0.2, 0.9]) <= 1e-6


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--target", "0.4,0.2,0.9,1,1,0,0"],
            "--target: the quaternion (qw, qx, qy, qz) must be unit length",
        ),
        (["--target", "0.4,0.2,0.9,1,0,0"], "--target: expected 7 numbers"),
        (["--target", "0.4,x,0.9,1,0,0,0"], "--target: value 2 ('x') is not a number"),
        (["--target", "0.4,0.2,0.9,1,0,0,0", "--ee", "ee7"], "unknown end effector 'ee7'"),
        (["--target", "0.4,0.2,0.9,1,0,0,0", "--q0", "1,2"], "--q0: expected 6 joint values"),
        (
            ["--target", "0.4,0.2,0.9,1,0,0,0", "--tol-position", "0"],
            "--tol-position must be a positive number",
        ),
        (["--target", "0.4,0.2,0.9,1,0,0,0", "--method", "lm"], "Invalid value for '--method'"),
        (["--target", "0.4,0.2,0.9,1,0,0,0", "--out", "q.npy"], "--out is for batches"),
        ([], "give a target pose with --target"),
        (["--targets", "/nonexistent/poses.csv"], "does not exist"),
    ],
)
def test_ik_bad_input_exits_2(capsys: pytest.CaptureFixture[str], args: list[str], message: str) -> None:
    code, out, err = run(capsys, "ik", PAPER_6DOF, *args)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err and err.count("\n") == 1


def test_ik_bad_files_and_trees_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    (tmp_path / "bad.csv").write_text("1,2,3,1,0,0,0\n1,2,3,2,0,0,0\n")
    (tmp_path / "short.csv").write_text("1,2,3\n")
    np.save(tmp_path / "bad.npy", np.zeros((3, 5)))
    cases = [
        (PAPER_6DOF, ["--targets", str(tmp_path / "bad.csv")], "row 2: the quaternion"),
        (PAPER_6DOF, ["--targets", str(tmp_path / "short.csv")], "line 1: expected 7 numbers"),
        (
            PAPER_6DOF,
            ["--targets", str(tmp_path / "bad.npy")],
            "must hold an array of shape (B, 7) or (B, 4, 4)",
        ),
        (DUAL, ["--target", "0.4,0.2,0.9,1,0,0,0"], "the model has 2 end effectors"),
        (
            DUAL,
            ["--target", "0.4,0.2,0.9,1,0,0,0", "--ee", "ee0", "--ee", "ee1"],
            "give one --ee per --target",
        ),
        (
            DUAL,
            ["--target", "0,0,1,1,0,0,0", "--ee", "ee0", "--target", "0,0,1,1,0,0,0", "--ee", "ee0"],
            "given twice",
        ),
        ("00010-99911-00101", ["--target", "0,0,1,1,0,0,0"], "999"),
    ]
    for codes, args, message in cases:
        code, out, err = run(capsys, "ik", codes, *args)
        assert code == 2 and out == "" and message in err, (args, err)
        assert err.startswith("error: ") and "Traceback" not in err


def test_workspace_json_and_plot(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    png = tmp_path / "ws.png"
    code, out, err = run(capsys, "workspace", PAPER_6DOF, "--samples", "20000", "--plot", str(png), "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert {"volume_m3", "max_reach_m", "bbox", "samples", "convergence"} <= set(doc)
    assert doc["samples"] == 20000 and doc["volume_m3"] > 0 and 1.3 < doc["max_reach_m"] < 1.41
    assert np.array(doc["bbox"]).shape == (2, 3)
    assert doc["convergence"][-1] == {"samples": 20000, "measure": doc["volume_m3"]}
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_workspace_planar_arm_on_the_test_catalog(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["workspace", "91010-91111-90801", "--catalog", str(DATA / "test_catalog.yaml")]
    code, out, _ = run(capsys, *args, "--samples", "30000", "--voxel", "0.02", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["dimension"] == 2 and doc["volume_m3"] == 0.0
    assert doc["area_m2"] == pytest.approx(np.pi * (0.7**2 - 0.1**2), rel=0.05)
    code, out, _ = run(capsys, *args, "--samples", "30000")
    assert code == 0 and "m^2 (planar)" in out


def test_compare_table_and_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "compare", PAPER_6DOF, PAPER_7DOF, "--samples", "10000", "--json")
    assert code == 0
    doc = json.loads(out)
    rows = doc["candidates"]
    assert [r["dof"] for r in rows] == [6, 7] and all(r["volume_m3"] > 0 for r in rows)
    assert {"mass_kg", "max_reach_m", "volume_m3", "manipulability_median"} <= set(rows[0])
    code, out, _ = run(capsys, "compare", PAPER_6DOF, PAPER_7DOF, "--samples", "10000")
    assert code == 0 and "max reach" in out and "manipulability" in out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["workspace", PAPER_6DOF, "--voxel", "0"], "voxel (m) must be a number in [0.0001, 100], got 0.0"),
        (["workspace", PAPER_6DOF, "--samples", "0"], "--samples"),
        (["workspace", PAPER_6DOF, "--ee", "ee3"], "unknown end effector 'ee3'"),
        (
            ["workspace", PAPER_6DOF, "--samples", "100", "--plot", "/nonexistent/dir/x.png"],
            "directory '/nonexistent/dir' does not exist",
        ),
        (["compare"], "Missing argument"),
        (["compare", PAPER_6DOF, "00010-21134"], "branch digit 3 is out of range"),
    ],
)
def test_workspace_bad_input_exits_2(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code, out, err = run(capsys, *args)
    assert code == 2 and out == "" and message in err and err.startswith("error: ")


@pytest.mark.parametrize("command", ["ik", "workspace", "compare"])
def test_help(capsys: pytest.CaptureFixture[str], command: str) -> None:
    code, out, _ = run(capsys, command, "--help")
    assert code == 0 and "--catalog" in out and "--json" in out


def test_ik_tree_batch_csv(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    model = build_model(DUAL)
    T = forward_kinematics(model, np.random.default_rng(3).uniform(model.lower, model.upper, (4, 12)))
    rows = [
        [v for e in (1, 0) for v in (*T[b, e, :3, 3], *so3.to_quaternion(T[b, e, :3, :3]))] for b in range(4)
    ]
    csv = tmp_path / "tree.csv"
    csv.write_text("\n".join(",".join(repr(float(v)) for v in r) for r in rows))
    code, out, _ = run(capsys, "ik", DUAL, "--targets", str(csv), "--ee", "ee1", "--ee", "ee0", "--json")
    assert code == 0
    q = np.array([d["q"] for d in json.loads(out)])
    reached = forward_kinematics(model, q, backend="numpy")
    for e in (0, 1):
        dp, dw = pose_errors(reached[:, e], T[:, e])
        assert dp.max() <= 1e-6 and dw.max() <= 1e-6
