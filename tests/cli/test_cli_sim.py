"""The simulation commands: mjcf, simulate, repeatability."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from tests.cli.helpers import run

mujoco = pytest.importorskip("mujoco")


def test_mjcf_writes_a_model_mujoco_loads(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "arm.xml"
    code, out, err = run(capsys, "mjcf", PAPER_6DOF, "-o", str(path), "--timestep", "0.0005")
    assert code == 0 and out == "" and "6 joints" in err
    mj = mujoco.MjModel.from_xml_path(str(path))
    assert mj.opt.timestep == 0.0005
    data = mujoco.MjData(mj)
    q = np.array([0.3, -0.4, 0.5, 0.2, -0.1, 0.7])
    data.qpos[:] = q
    mujoco.mj_kinematics(mj, data)
    np.testing.assert_allclose(
        data.site("ee0").xpos, forward_kinematics(build_model(PAPER_6DOF), q)[0, :3, 3]
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["mjcf", "00010-21134-00101", "-o", "x.xml"], "branch digit 3"),
        (["mjcf", PAPER_6DOF, "-o", "x.xml", "--timestep", "0"], "timestep"),
        (["mjcf", PAPER_6DOF, "-o", "/nonexistent/dir/x.xml"], "cannot write"),
    ],
)
def test_bad_input_is_one_error_line(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code, out, err = run(capsys, *args)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1


def test_simulate_json_reports_per_joint_figures(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    plot = tmp_path / "run.png"
    code, out, err = run(
        capsys,
        "simulate",
        PAPER_6DOF,
        "--to",
        "0.2,0.4,0,0.6,0,0.3",
        "--json",
        "--plot",
        str(plot),
        "--seed",
        "3",
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["codes"] == PAPER_6DOF and len(doc["joints"]) == 6
    assert doc["duration_s"] == pytest.approx(doc["trajectory_s"] + 0.5, abs=1e-3)
    for joint in doc["joints"]:
        assert 0 < joint["max_error_rad"] < 0.05 and joint["final_error_rad"] < 1e-3
        assert 0 < joint["max_torque_nm"] <= joint["peak_torque_nm"]
        assert joint["saturation_s"] >= 0
    assert doc["end_effectors"][0]["final_error_mm"] < 0.5
    assert plot.stat().st_size > 10_000


def test_simulate_follows_a_plan_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    model = build_model(PAPER_6DOF)
    t = np.linspace(0.0, 0.4, 41)
    q = np.outer(np.sin(np.pi * t / 0.8) ** 2, [0.2, 0.3, 0.0, 0.4, 0.1, 0.2])
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"t": t.tolist(), "q": q.tolist(), "joints": list(model.joint_names)}))
    code, out, err = run(capsys, "simulate", PAPER_6DOF, "--plan", str(plan), "--duration", "0.6", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["duration_s"] == pytest.approx(0.6) and doc["trajectory_s"] == pytest.approx(0.4)
    npz = tmp_path / "plan.npz"
    np.savez(npz, t=t, q=q)
    code, out, _ = run(capsys, "simulate", PAPER_6DOF, "--plan", str(npz), "--duration", "0.1")
    assert code == 0 and "m5_j2" in out and "real time" in out


def test_repeatability_json(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    plot = tmp_path / "rep.png"
    code, out, err = run(
        capsys,
        "repeatability",
        "--trials",
        "2",
        "--dwell",
        "0.3",
        "--seed",
        "1",
        "--json",
        "--plot",
        str(plot),
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["codes"] == "00010-21214-00212-22114-00512-23212-00101"
    assert [t["trial"] for t in doc["trials"]] == [1, 2]
    x = np.array([t["displacement_mm"] for t in doc["trials"]])
    d = np.abs(x - x.mean())
    assert doc["simulated"]["rp_mm"] == pytest.approx(d.mean() + 3 * d.std(ddof=1))
    assert doc["paper_table3"]["stated_std_mm"] == 0.0169 and doc["ur5_repeatability_mm"] == 0.1
    assert plot.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", PAPER_6DOF, "--to", "1,2"], "--to: expected 6 joint values"),
        (["simulate", PAPER_6DOF, "--to", "9,0,0,0,0,0"], "outside its limits"),
        (["simulate", PAPER_6DOF, "--plan", "/nonexistent.json"], "does not exist"),
        (["simulate", PAPER_6DOF, "--duration", "-1"], "--duration"),
        (["simulate", PAPER_6DOF, "--noise", "-1"], "--noise"),
        (["simulate", "00010-2113"], "five digits"),
        (["repeatability", "--trials", "1"], "trials"),
        (["repeatability", PAPER_7DOF], "expected 7 joint values"),
    ],
)
def test_simulation_commands_reject_bad_input(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code, out, err = run(capsys, *args)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err and len(err.strip().splitlines()) == 1
