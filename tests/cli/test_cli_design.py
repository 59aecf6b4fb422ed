"""`modman design`: one JSON document, and `error:` with exit 2 on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from tests.cli.helpers import run

GOOD = {
    "name": "cli",
    "inventory": {"000": 1, "211": 1, "231": 1, "001": 1},
    "goals": [{"name": "a", "xyz": [0.1, 0.1, 0.45]}],
    "search": {"max_modules": 4, "method": "exhaustive"},
}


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
    # the point is farther than a base and an end effector alone reach: it needs joints
    assert doc["dof_needed_by_reach"]["dof"] >= 1 and doc["dof_needed_by_reach"]["goal"] == "a"
    assert (tmp_path / "f.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("changes", "args", "message"),
    [
        ({"inventory": {"000": 1, "777": 1, "001": 1}}, (), "unknown module ID '777'"),
        ({"inventory": {"000": 1, "211": 0, "001": 1}}, (), "must be positive"),
        ({"goals": [{"xyz": [0, 0, 1], "quat_wxyz": [2, 0, 0, 0]}]}, (), "must be unit length within 0.001"),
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


def test_view_opens_the_best_assembly_with_the_same_catalog(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import subprocess

    from modman.cli import design as design_cli

    calls: list[tuple[list[str], dict]] = []

    def fake_run(cmd: list[str], **kwargs: object) -> subprocess.CompletedProcess[bytes]:
        calls.append((cmd, kwargs))
        return subprocess.CompletedProcess(cmd, 0)

    monkeypatch.setattr(design_cli.subprocess, "run", fake_run)
    catalog = str(Path(__file__).parent.parent.parent / "src" / "modman" / "catalog" / "modman.yaml")
    args = ("--json", "--workers", "1", "--view", "--view-port", "8123", "--catalog", catalog)
    code, out, err = run(capsys, "design", write(tmp_path, GOOD), *args)
    assert code == 0
    best = json.loads(out)["best"][0]["code"]
    assert f"opening {best} in the viewer" in err
    ((cmd, kwargs),) = calls
    assert cmd == design_cli.view_command(best, catalog_path=catalog, port=8123, duration=None)
    assert cmd[-6:] == ["view", best, "--port", "8123", "--catalog", catalog]
    assert isinstance(kwargs["stdout"], int)  # with --json the viewer's banner goes to stderr
    # without --json the viewer prints to this terminal; --view-duration is passed on
    calls.clear()
    code, out, _ = run(
        capsys, "design", write(tmp_path, GOOD), "--workers", "1", "--view", "--view-duration", "2"
    )
    assert code == 0 and best in out
    ((cmd, kwargs),) = calls
    assert cmd[-6:] == ["view", best, "--port", "8080", "--duration", "2"]
    assert kwargs["stdout"] is None


def test_view_without_a_feasible_assembly_is_an_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    far = {**GOOD, "goals": [{"name": "far", "xyz": [5.0, 0.0, 0.0]}]}
    code, _, err = run(capsys, "design", write(tmp_path, far), "--workers", "1", "--view")
    assert code == 2 and "error: --view: no feasible assembly to show" in err


def test_view_serves_the_best_assembly(tmp_path: Path) -> None:
    """The real thing: the search, then the viewer on a free port, fetched while it serves."""
    import re
    import selectors
    import subprocess
    import sys
    import time
    import urllib.request

    cmd = [sys.executable, "-c", "from modman.cli import main; main()", "design", write(tmp_path, GOOD)]
    cmd += ["--json", "--workers", "1", "--view", "--view-port", "0", "--view-duration", "3"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        sel = selectors.DefaultSelector()
        assert proc.stderr is not None
        sel.register(proc.stderr, selectors.EVENT_READ)
        deadline, line, seen = time.monotonic() + 60, "", []
        while "modman view:" not in line and time.monotonic() < deadline and proc.poll() is None:
            if sel.select(timeout=1):
                line = proc.stderr.readline()
                seen.append(line)
        match = re.search(r"modman view: (\S+) at (http://127\.0\.0\.1:\d+)", line)
        assert match, "".join(seen)
        with urllib.request.urlopen(match.group(2), timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert json.loads(out)["best"][0]["code"] == match.group(1)  # stdout is still one JSON document


def test_a_search_that_finds_nothing_exits_1_like_an_unsolved_ik(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    far = {**GOOD, "goals": [{"name": "far", "xyz": [5.0, 0.0, 0.0]}]}
    code, out, err = run(capsys, "design", write(tmp_path, far), "--workers", "1", "--json")
    doc = json.loads(out)
    assert code == 1 and doc["feasible"] == 0 and "error" not in err
