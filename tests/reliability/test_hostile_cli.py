"""Hostile command-line input, as a fuzzing probe sent it: every one is refused with one `error:`
line and exit status 2 in bounded time, with nothing printed before it and no traceback."""

from __future__ import annotations

import io
import subprocess
import sys
import time
from pathlib import Path

import yaml
from numpy.lib import format as npy_format

from modman import PAPER_6DOF

TASK = Path(__file__).resolve().parents[2] / "examples" / "10_design_pick_and_place.yaml"

MODMAN = [sys.executable, "-c", "from modman.cli import main; main()"]
BOUND_S = 10.0  # the probe's limit is 2 s of work; the rest is interpreter start-up on a busy machine


def _claims(path: Path, shape: tuple[int, ...]) -> str:
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    path.write_bytes(buf.getvalue())
    return str(path)


def _task(tmp: Path, **search: int) -> str:
    data = yaml.safe_load(TASK.read_text())
    data.setdefault("search", {}).update(search)
    path = tmp / "task.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def _cases(tmp: Path) -> list[tuple[list[str], str]]:
    return [
        (["design", _task(tmp, population=10**9)], "'population' must be at most 10000"),
        (["fk", PAPER_6DOF, "--q-file", _claims(tmp / "q.npy", (10**11, 6)), "--out", str(tmp / "T.npy")],
         "claims 600,000,000,000 values"),
        (["workspace", PAPER_6DOF, "--voxel", "1e300"], "voxel (m) must be a number in"),
        (["workspace", PAPER_6DOF, "--samples", "1000000000000"], "samples must be an integer in"),
        (["catalog", "--catalog", "/dev/zero"], "not a regular file"),
        (["catalog", "--catalog", "/dev/urandom"], "not a regular file"),
        (["model", "00010-" + "-".join(["00211"] * 20_000) + "-00101"], "more than the 1,024"),
        (["loads", PAPER_6DOF, "--payload", "1e308", "--json"], "--payload must be a number in [0, 1000]"),
        (["fk", PAPER_6DOF, "--q-file", _claims(tmp / "q6.npy", (0, 6)), "--out", str(tmp / "T.bin")],
         "must end in .npy"),
        (["stream-check", "--connect", "127.0.0.1:9", "--duration", "1"], "cannot connect to 127.0.0.1:9"),
        (["repeatability", "--trials", "1000000000"], "trials must be an integer in [2, 1000]"),
    ]  # fmt: skip


def test_hostile_inputs_get_one_error_line_in_bounded_time(tmp_path: Path) -> None:
    for args, message in _cases(tmp_path):
        start = time.monotonic()
        out = subprocess.run([*MODMAN, *args], capture_output=True, text=True, timeout=60)
        took = time.monotonic() - start
        where = f"modman {' '.join(a[:40] for a in args)}"
        assert out.returncode == 2, (where, out.returncode, out.stderr[-500:])
        assert out.stdout == "" and out.stderr.startswith("error: "), (
            where,
            out.stdout[:200],
            out.stderr[:200],
        )
        assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr, where
        assert message in out.stderr, (where, out.stderr)
        assert took < BOUND_S, (where, took)


def test_nothing_is_written_for_a_refused_input(tmp_path: Path) -> None:
    truncated = _claims(tmp_path / "q.npy", (2, 6))  # a header and no data
    out = subprocess.run(
        [*MODMAN, "fk", PAPER_6DOF, "--q-file", truncated, "--out", str(tmp_path / "T.npy")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "truncated" in out.stderr
    assert not (tmp_path / "T.npy").exists()
