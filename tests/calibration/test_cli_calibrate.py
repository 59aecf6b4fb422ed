"""``modman calibrate`` and ``--calibration FILE`` on the commands that take CODES."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import modman
from modman.calibration import read_poses, write_measurements
from modman.calibration.poses import random_configurations
from modman.calibration.synthetic import synthetic_robot
from tests.cli.helpers import run

CODES = modman.PAPER_6DOF


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, object]:
    d = tmp_path_factory.mktemp("cal")
    nominal = modman.build_model(CODES)
    real = synthetic_robot(CODES, noise=1e-5, seed=21)
    write_measurements(d / "m.csv", real.measure(random_configurations(nominal, 80, seed=4)))
    return d, d / "m.csv", real


def test_calibrate_json_holdout_plot_and_apply(capsys: pytest.CaptureFixture[str], files) -> None:  # type: ignore[no-untyped-def]
    d, csv, real = files
    cal, png = d / "cal.yaml", d / "err.png"
    code, out, err = run(
        capsys, "calibrate", CODES, "--measurements", str(csv), "-o", str(cal), "--holdout", "0.25",
        "--plot", str(png), "--json",
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["train"]["after"]["count"] == 60 and doc["holdout"]["after"]["count"] == 20
    assert doc["holdout"]["before"]["rms_mm"] > 1.0 and doc["holdout"]["after"]["rms_mm"] < 0.02
    assert doc["identified"] == 27 and len(doc["fixed"]) == 6 * 6 + 6 + 3 - 27
    assert doc["condition"] > 1 and png.stat().st_size > 1000
    # fk with the calibration predicts what the tracker measures (noise-free truth here)
    q = np.random.default_rng(2).uniform(-1, 1, size=(6, 6))
    np.save(d / "q.npy", q)
    code, _, err = run(
        capsys,
        "fk",
        CODES,
        "--calibration",
        str(cal),
        "--q-file",
        str(d / "q.npy"),
        "--out",
        str(d / "T.npy"),
    )
    assert code == 0, err
    T = np.load(d / "T.npy")[:, 0]
    assert np.abs(T[:, :3, 3] - real.true_poses(q)[:, :3, 3]).max() < 1e-4  # type: ignore[attr-defined]
    code, out, _ = run(
        capsys, "fk", CODES, "--calibration", str(cal), "--q", ",".join(map(str, q[0])), "--json"
    )
    assert code == 0
    np.testing.assert_allclose(json.loads(out)["end_effectors"][0]["T"], T[0], atol=1e-12)
    # the human-readable form prints the same numbers
    code, out, _ = run(capsys, "calibrate", CODES, "--measurements", str(csv), "-o", str(d / "c2.yaml"))
    assert code == 0 and "identified 27 parameters" in out and "condition number" in out


def test_calibration_option_on_the_commands(capsys: pytest.CaptureFixture[str], files) -> None:  # type: ignore[no-untyped-def]
    d, csv, _ = files
    cal = d / "cal3.yaml"
    assert run(capsys, "calibrate", CODES, "--measurements", str(csv), "-o", str(cal), "--json")[0] == 0
    model = modman.build_model(CODES, calibration=cal)
    q = np.array([0.1, 0.4, -0.2, 0.8, 0.3, 0.5])
    T = modman.forward_kinematics(model, q)[0]
    target = ",".join(f"{v:.12f}" for v in [*T[:3, 3], *modman.so3.to_quaternion(T[:3, :3])])
    code, out, err = run(
        capsys,
        "ik",
        CODES,
        "--calibration",
        str(cal),
        "--target",
        target,
        "--q0",
        "0.1,0.4,-0.2,0.8,0.3,0.4",
        "--json",
    )
    assert code == 0, err
    q_ik = (
        np.array(json.loads(out)["q"])
        if "q" in json.loads(out)
        else np.array(json.loads(out)["results"][0]["q"])
    )
    np.testing.assert_allclose(modman.forward_kinematics(model, q_ik)[0][:3, 3], T[:3, 3], atol=1e-6)
    for args in (
        ["jacobian", CODES, "--q", "0,0,0,0,0,0", "--json"],
        ["model", CODES, "--json"],
        ["urdf", CODES, "-o", str(d / "r.urdf"), "--no-meshes"],
        ["mjcf", CODES, "-o", str(d / "r.xml")],
        ["workspace", CODES, "--samples", "2000", "--json"],
        ["plan", "joint", CODES, "--to", "0.1,0.1,0.1,0.1,0.1,0.1", "--json"],
        ["loads", CODES, "--q", "0,0,0,0,0,0", "--json"],
    ):
        code, _, err = run(capsys, *args, "--calibration", str(cal))
        assert code == 0, (args, err)
    code, _, err = run(
        capsys,
        "fk",
        "00010-21214-00212-22114-00512-23212-00101",
        "--q",
        "0,0,0,0,0,0",
        "--calibration",
        str(cal),
    )
    assert code == 2 and err.startswith("error: the calibration is for 00010-21114")


def test_propose_poses(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_csv = tmp_path / "poses.csv"
    code, out, err = run(capsys, "calibrate", CODES, "--propose-poses", "30", "-o", str(out_csv), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["index"] == "O1" and doc["o1"] > doc["o1_random"] and doc["identifiable"] == 27
    q = read_poses(out_csv, 6)
    assert q.shape == (30, 6) and modman.build_model(CODES).within_limits(q).all()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--propose-poses", "5"], "5 poses give 15 equations, fewer than the 27"),
        (["--measurements", "m.csv", "--holdout", "0.9"], "fewer than the 27 identifiable"),
        ([], "--measurements FILE is required"),
        (["--measurements", "none.csv"], "does not exist"),
        (["--measurements", "bad.csv"], r"bad.csv, line 2: 8 columns"),
    ],
)
def test_bad_input_is_error_exit_2(
    capsys: pytest.CaptureFixture[str], files, args: list[str], message: str
) -> None:  # type: ignore[no-untyped-def]
    d, _, _ = files
    (d / "bad.csv").write_text("# comment\n" + ",".join(["0"] * 8) + "\n")
    args = [str(d / a) if a.endswith(".csv") else a for a in args]
    code, _, err = run(capsys, "calibrate", CODES, *args, "-o", str(d / "x.yaml"))
    assert code == 2
    assert err.startswith("error: ") and message in err, err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["calibrate", CODES, "--measurements", "/dev/zero", "-o", "{d}/x.yaml"], "not a regular file"),
        (["fk", CODES, "--q", "0,0,0,0,0,0", "--calibration", "/dev/zero"], "not a regular file"),
        (["fk", CODES, "--q", "0,0,0,0,0,0", "--calibration", "{d}/m.csv"], "m.csv"),
        (["calibrate", CODES, "--propose-poses", "1001", "-o", "{d}/p.csv"], "1<=x<=1000"),
        (["calibrate", CODES, "--simulate", "--measurements", "{d}/m.csv", "-o", "{d}/x.yaml"], "--simulate"),
    ],
)
def test_hostile_inputs(capsys: pytest.CaptureFixture[str], files, args: list[str], message: str) -> None:  # type: ignore[no-untyped-def]
    d, _, _ = files
    code, out, err = run(capsys, *[a.format(d=d) for a in args])
    assert code == 2 and out == "" and err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert message in err, err
