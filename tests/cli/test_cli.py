"""The command line: JSON outputs, batches, and `error:` + exit 2 for every bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model, fk_and_jacobian, forward_kinematics
from tests.cli.helpers import run
from tests.test_assembly import DUAL

DATA = Path(__file__).parent.parent / "data"


def test_fk_json_matches_the_library(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "fk", PAPER_6DOF, "--q=-0.5,0.2,0.3,0.1,0.2,0.3", "--json")
    assert code == 0 and err == ""
    doc = json.loads(out)
    assert doc["dof"] == 6 and len(doc["joints"]) == 6
    T = forward_kinematics(build_model(PAPER_6DOF), np.array([-0.5, 0.2, 0.3, 0.1, 0.2, 0.3]))
    np.testing.assert_allclose(np.array(doc["end_effectors"][0]["T"]), T[0], atol=1e-15)
    assert doc["end_effectors"][0]["name"] == "ee0"


def test_fk_degrees(capsys: pytest.CaptureFixture[str]) -> None:
    _, out_rad, _ = run(capsys, "fk", PAPER_6DOF, "--q", "0.5,0,0,0,0,0", "--json")
    _, out_deg, _ = run(capsys, "fk", PAPER_6DOF, "--q", f"{np.rad2deg(0.5)},0,0,0,0,0", "--deg", "--json")
    np.testing.assert_allclose(
        json.loads(out_rad)["end_effectors"][0]["T"], json.loads(out_deg)["end_effectors"][0]["T"], atol=1e-14
    )


def test_jacobian_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "jacobian", DUAL, "--q", ",".join(["0.1"] * 12), "--frame", "body", "--json")
    assert code == 0
    doc = json.loads(out)
    assert doc["frame"] == "body" and [e["name"] for e in doc["end_effectors"]] == ["ee0", "ee1"]
    _, J = fk_and_jacobian(build_model(DUAL), np.full(12, 0.1), frame="body")
    np.testing.assert_allclose(np.array(doc["end_effectors"][1]["J"]), J[1], atol=1e-15)


def test_batches_through_npy(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    model = build_model(PAPER_6DOF)
    q = np.random.default_rng(0).uniform(-1, 1, (50, 6))
    np.save(tmp_path / "q.npy", q)
    assert (
        run(capsys, "fk", PAPER_6DOF, "--q-file", str(tmp_path / "q.npy"), "--out", str(tmp_path / "T.npy"))[
            0
        ]
        == 0
    )
    T = np.load(tmp_path / "T.npy")
    assert T.shape == (50, 1, 4, 4)
    np.testing.assert_allclose(T, forward_kinematics(model, q), atol=1e-15)
    assert (
        run(
            capsys,
            "jacobian",
            PAPER_6DOF,
            "--q-file",
            str(tmp_path / "q.npy"),
            "--out",
            str(tmp_path / "J.npy"),
            "--frame",
            "body",
        )[0]
        == 0
    )
    J = np.load(tmp_path / "J.npy")
    assert J.shape == (50, 1, 6, 6)
    np.testing.assert_allclose(J, fk_and_jacobian(model, q, frame="body")[1], atol=1e-15)


def test_model_and_catalog_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "model", DUAL, "--json")
    doc = json.loads(out)
    assert code == 0 and doc["dof"] == 12 and doc["end_effectors"] == ["ee0", "ee1"]
    assert doc["joints"][0] == "m2_j1"
    code, out, _ = run(capsys, "catalog", "--json")
    ids = [m["id"] for m in json.loads(out)["modules"]]
    assert code == 0 and "211" in ids and len(ids) == 13
    code, out, _ = run(capsys, "catalog", "--json", "--catalog", str(DATA / "test_catalog.yaml"))
    assert "905" in [m["id"] for m in json.loads(out)["modules"]]


def test_urdf_command(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_file = tmp_path / "robot.urdf"
    code, _, err = run(capsys, "urdf", PAPER_6DOF, "-o", str(out_file))
    assert code == 0 and out_file.read_text().startswith("<?xml") and "wrote" in err


def test_codes_and_assembly_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "dual.yaml"
    assert run(capsys, "codes", DUAL, "--to-file", str(path))[0] == 0
    code, out, _ = run(capsys, "codes", str(path))
    assert code == 0 and out.strip() == DUAL
    code, out, _ = run(capsys, "fk", str(path), "--q", ",".join(["0"] * 12), "--json")
    assert code == 0 and len(json.loads(out)["end_effectors"]) == 2


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["fk", "0001-21114", "--q=1"], "module code is five digits"),
        (["fk", "00010-2111a", "--q=1"], "characters other than digits 0-9"),
        (["fk", "00010-99914", "--q=1"], "unknown module ID '999'"),
        (["fk", "00010-21134-00101", "--q=1,2"], "branch digit 3 is out of range"),
        (["fk", "00010-21110-00101", "--q=1,2"], "offset digit must be 1..4"),
        (["fk", "00010-21115-00101", "--q=1,2"], "offset digit must be 1..4"),
        (["fk", "21114-00010", "--q=1"], "starts with a base"),
        (["fk", "00010-00101-21114", "--q=1"], "after an end effector"),
        (["fk", "00010-00311-00101;00010-00311-00212", "--q="], "already taken"),
        (["fk", PAPER_6DOF, "--q=1,2,3"], "expected 6 joint values"),
        (["fk", PAPER_6DOF, "--q=1,2,x,4,5,6"], "value 3 ('x') is not a number"),
        (["fk", PAPER_6DOF], "give --q"),
        (["fk", PAPER_6DOF, "--q-file", "missing.npy", "--out", "x.npy"], "does not exist"),
        (["jacobian", PAPER_6DOF, "--q=0,0,0,0,0,0", "--frame", "world"], "Invalid value for '--frame'"),
        (["model", "no-such-file.json"], "does not exist"),
        (["catalog", "--catalog", "no-such-catalog.yaml"], "catalog 'no-such-catalog.yaml' does not exist"),
        (["fk", "--bogus"], "No such option"),
        (["nosuchcommand"], "No such command"),
    ],
)
def test_bad_input_gives_error_and_status_2(
    capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    code, out, err = run(capsys, *args)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert needle in lines[0]


def test_corrupt_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad_npy = tmp_path / "q.npy"
    bad_npy.write_bytes(b"\x93NUMPY garbage")
    code, _, err = run(capsys, "fk", PAPER_6DOF, "--q-file", str(bad_npy), "--out", str(tmp_path / "t.npy"))
    assert code == 2 and err.startswith("error: --q-file")
    np.save(tmp_path / "wrong.npy", np.zeros((4, 5)))
    code, _, err = run(
        capsys, "fk", PAPER_6DOF, "--q-file", str(tmp_path / "wrong.npy"), "--out", str(tmp_path / "t.npy")
    )
    assert code == 2 and "shape (B, 6)" in err
    bad_catalog = tmp_path / "c.yaml"
    bad_catalog.write_text("schema: modman-catalog/1\nmodules: {211: {}}\n")
    code, _, err = run(capsys, "catalog", "--catalog", str(bad_catalog))
    assert code == 2 and "quoted three-digit" in err


def test_console_script_runs_in_a_fresh_process() -> None:
    exe = Path(sys.executable).parent / "modman"
    proc = subprocess.run(
        [str(exe), "fk", PAPER_6DOF, "--q=-0.5,0.2,0,0,0,0", "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["dof"] == 6
    proc = subprocess.run(
        [str(exe), "fk", "00010-21114", "--q=1"], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 2 and proc.stderr.startswith("error:") and "Traceback" not in proc.stderr


def test_help_everywhere(capsys: pytest.CaptureFixture[str]) -> None:
    from modman.cli import COMMANDS

    for name in [None, *COMMANDS]:
        code, out, _ = run(capsys, *([name] if name else []), "--help")
        assert code == 0 and "Usage:" in out
