"""Compiling ahead of use: progress lines, failures reported not fatal, the cache rules."""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import modman
from modman import PAPER_7DOF, build_model, forward_kinematics, precompile
from modman.errors import ModmanError


def test_every_step_prints_a_line_and_a_failure_does_not_stop_the_others(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    ran: list[str] = []

    def fails(tmp: Path) -> None:
        raise ValueError("broken\\nkernel")

    steps = (
        precompile.Step("first", lambda tmp: ran.append("first")),
        precompile.Step("second", fails),
        precompile.Step("third", lambda tmp: ran.append(str(tmp.is_dir()))),
    )
    monkeypatch.setattr(precompile, "STEPS", steps)
    lines: list[str] = []
    assert precompile.run(echo=lines.append) == ["second"]
    assert ran == ["first", "True"]
    assert lines[0].startswith("modman: compiling the numba kernels ahead of use, 3 steps")
    assert lines[1].startswith("  [1/3] first: done, ")
    assert lines[2].startswith("  [2/3] second: FAILED (ValueError: broken\\nkernel), ")
    assert lines[3].startswith("  [3/3] third: done, ")
    assert lines[-1].startswith("modman: kernels compiled and cached in ")


def test_a_command_step_that_fails_on_its_input_is_a_failure() -> None:
    with pytest.raises(ModmanError, match="expected 6 joint values"):
        precompile._command("fk", "{6dof}", "--q", "1,2")(Path("."))
    with pytest.raises(RuntimeError, match="exited with status 2"):
        precompile._command("fk", "{6dof}", "--no-such-option")(Path("."))
    precompile._command("fk", "{6dof}", "--q", "0,0,0,0,0,0", "--json")(Path("."))  # fine


def test_a_kernel_never_compiled_is_named_and_a_compiled_one_is_not(tmp_path: Path) -> None:
    forward_kinematics(build_model(PAPER_7DOF), np.zeros((2, 7)))
    source = tmp_path / "fake_kernels.py"
    source.write_text("from numba import njit\n\n@njit(cache=True)\ndef never_called(x):\n    return x\n")
    name = "modman._precompile_test_fake"
    spec = importlib.util.spec_from_file_location(name, source)
    assert spec is not None and spec.loader is not None
    fake = importlib.util.module_from_spec(spec)
    sys.modules[name] = fake
    try:
        spec.loader.exec_module(fake)
        missing = precompile.uncompiled_kernels()
    finally:
        del sys.modules[name]
    assert f"{name}.never_called" in missing
    assert "modman.kinematics.compiled.fk_jac" not in missing
    assert "modman.kinematics.single.fk_one" not in missing


def test_clear_cache_removes_modmans_kernels_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    folder = (Path(modman.__file__).parent / "kinematics").resolve()
    ours = tmp_path / f"kinematics_{hashlib.sha1(str(folder).encode()).hexdigest()}"
    theirs = tmp_path / f"kinematics_{hashlib.sha1(b'/elsewhere/kinematics').hexdigest()}"
    for d in (ours, theirs):
        d.mkdir()
        (d / "compiled.fk_jac-1.py311.nbi").write_text("index")
        (d / "compiled.fk_jac-1.py311.1.nbc").write_text("code")
        (d / "notes.txt").write_text("kept")
    assert precompile.clear_cache() >= 2
    assert sorted(p.name for p in ours.iterdir()) == ["notes.txt"]
    assert len(list(theirs.iterdir())) == 3
