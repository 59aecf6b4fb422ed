"""`modman design`: one JSON document, and `error:` with exit 2 on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from modman.cli import main

GOOD = {
    "name": "cli",
    "inventory": {"000": 1, "211": 1, "231": 1, "001": 1},
    "goals": [{"name": "a", "xyz": [0.1, 0.1, 0.45]}],
    "search": {"max_modules": 4, "method": "exhaustive"},
}


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(list(args))
    out, err = capsys.readouterr()
    code = info.value.code
    return (code if isinstance(code, int) else 0), out, err


def write(tmp_path: Path, data: dict) -> str:
    p = tmp_path / "task.yaml"
    p.write_text(yaml.safe_dump(data))
    return str(p)


def test_json_document(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, _ = run(
        capsys,
        "design",
        write(tmp_path, GOOD),
        "--json",
        "--workers",
        "1",
        "--top",
        "3",
        "--plot",
        str(tmp_path / "f.png"),
    )
    assert code == 0
    doc = json.loads(out)
    assert doc["evaluated"] == doc["assemblies_after_pruning"] > 0
    assert doc["feasible"] >= len(doc["best"]) > 0 and len(doc["best"]) <= 3
    for row in doc["best"]:
        assert set(row) >= {"code", "mass", "dof", "min_manipulability", "torque_margin"}
    assert (tmp_path / "f.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("changes", "args", "message"),
    [
        ({"inventory": {"000": 1, "777": 1, "001": 1}}, (), "unknown module ID '777'"),
        ({"inventory": {"000": 1, "211": 0, "001": 1}}, (), "must be positive"),
        ({"goals": [{"xyz": [0, 0, 1], "quat_wxyz": [2, 0, 0, 0]}]}, (), "unit quaternion"),
        ({"goals": [{"xyz": [0, 0, 1], "tol_position": 0.0}]}, (), "impossible tolerance"),
        ({}, ("--scheduler", "tcp://127.0.0.1:9", "--timeout", "1"), "cannot reach the Dask scheduler"),
        ({}, ("--scheduler", "nowhere"), "not of the form tcp://HOST:PORT"),
        ({}, ("--top", "0"), "--top must be positive"),
        ({}, ("--max-modules", "1"), "--max-modules must be at least 2"),
        ({}, ("--dask-local", "2", "--scheduler", "tcp://127.0.0.1:9"), "not both"),
    ],
)
def test_bad_input_is_error_and_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, changes: dict, args: tuple[str, ...], message: str
) -> None:
    code, out, err = run(capsys, "design", write(tmp_path, {**GOOD, **changes}), "--json", *args)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err and "Traceback" not in err


def test_missing_file_and_help(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(capsys, "design", str(tmp_path / "nope.yaml"))
    assert code == 2 and "does not exist" in err
    code, out, _ = run(capsys, "design", "--help")
    assert code == 0 and "--dask-local" in out and "--catalog" in out
