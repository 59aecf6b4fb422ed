"""Output and input contracts of the command line: bounded .npy reads, exact --out files, strict JSON."""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.lib import format as npy_format

from modman import PAPER_6DOF
from modman.cli._common import MAX_NPY_VALUES, strict_json
from tests.cli.helpers import run


def _header_only(path: Path, shape: tuple[int, ...], descr: str = "<f8") -> None:
    buf = io.BytesIO()
    npy_format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": shape})
    path.write_bytes(buf.getvalue())


def _error(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    code, out, err = run(capsys, *args)
    assert code == 2 and out == "" and err.startswith("error: ") and len(err.splitlines()) == 1, err
    return err


def test_an_npy_header_that_claims_too_much_is_refused_before_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    huge = tmp_path / "huge.npy"
    _header_only(huge, (10**11, 6))  # ~130 bytes that claim 6e11 values
    assert huge.stat().st_size < 200
    err = _error(capsys, "fk", PAPER_6DOF, "--q-file", str(huge), "--out", str(tmp_path / "T.npy"))
    assert "claims 600,000,000,000 values" in err and f"{MAX_NPY_VALUES:,}" in err


def test_truncated_and_non_numeric_npy_files_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    short = tmp_path / "short.npy"
    _header_only(short, (3, 6))
    err = _error(capsys, "fk", PAPER_6DOF, "--q-file", str(short), "--out", str(tmp_path / "T.npy"))
    assert "is truncated: its header claims 18 values of float64" in err
    text = tmp_path / "text.npy"
    np.save(text, np.array([["a"] * 6]))
    err = _error(capsys, "fk", PAPER_6DOF, "--q-file", str(text), "--out", str(tmp_path / "T.npy"))
    assert "values, expected real numbers" in err


def test_fortran_ordered_files_read_as_numpy_reads_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    q = np.asfortranarray(np.linspace(-0.5, 0.5, 18).reshape(3, 6))
    np.save(tmp_path / "q.npy", q)
    code, _, err = run(
        capsys, "fk", PAPER_6DOF, "--q-file", str(tmp_path / "q.npy"), "--out", str(tmp_path / "T.npy")
    )
    assert code == 0, err
    from modman import build_model, forward_kinematics

    np.testing.assert_array_equal(np.load(tmp_path / "T.npy"), forward_kinematics(build_model(PAPER_6DOF), q))


def test_out_writes_exactly_the_named_file_or_refuses(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    np.save(tmp_path / "q.npy", np.zeros((2, 6)))
    err = _error(
        capsys, "fk", PAPER_6DOF, "--q-file", str(tmp_path / "q.npy"), "--out", str(tmp_path / "T.bin")
    )
    assert "must end in .npy" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.npy"]  # nothing written
    code, _, _ = run(
        capsys, "fk", PAPER_6DOF, "--q-file", str(tmp_path / "q.npy"), "--out", str(tmp_path / "T.NPY")
    )
    assert code == 0 and (tmp_path / "T.NPY").is_file() and not (tmp_path / "T.NPY.npy").exists()


def test_strict_json_nulls_non_finite_numbers_and_says_where() -> None:
    doc = strict_json({"a": [1.0, math.nan], "b": {"c": math.inf}, "d": "x"})
    assert doc == {"a": [1.0, None], "b": {"c": None}, "d": "x", "non_finite": ["$.a[1]", "$.b.c"]}
    assert strict_json({"a": 1.0}) == {"a": 1.0}  # nothing added when all is finite


def test_a_payload_beyond_the_bound_is_refused_not_printed_as_infinity(
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = _error(capsys, "loads", PAPER_6DOF, "--payload", "1e308", "--json")
    assert "--payload must be a number in [0, 1000]" in err
    code, out, _ = run(capsys, "loads", PAPER_6DOF, "--payload", "1000", "--q", "0,0,0,0,0,0", "--json")
    assert code == 0
    json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict JSON token {c}"))
