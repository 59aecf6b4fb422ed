"""The simulation commands: mjcf, simulate, repeatability."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model, forward_kinematics
from modman.cli import main

mujoco = pytest.importorskip("mujoco")


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(list(args))
    out, err = capsys.readouterr()
    code = info.value.code
    return (code if isinstance(code, int) else 0), out, err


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
