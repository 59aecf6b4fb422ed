"""Bad input shared by many commands: seeds, --plot paths, empty batch files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF
from modman.cli._options import PLOT_FORMATS
from tests.cli.helpers import run

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _is_one_error_line(code: int, err: str) -> bool:
    return code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args",
    [
        ["loads", PAPER_6DOF, "--samples", "10"],
        ["simulate", PAPER_6DOF, "--duration", "0.1"],
        ["repeatability", "--trials", "2"],
        ["demo", "--no-viewer", "--duration", "1"],
        ["ik", PAPER_6DOF, "--target", "0.3,0,0.5,1,0,0,0"],
        ["workspace", PAPER_6DOF, "--samples", "10"],
    ],
)
def test_a_negative_seed_is_refused(capsys: pytest.CaptureFixture[str], args: list[str]) -> None:
    code, _, err = run(capsys, *args, "--seed", "-1")
    assert _is_one_error_line(code, err) and "--seed" in err, err


PLOTTING = [
    ["workspace", PAPER_6DOF, "--samples", "10"],
    ["plan", "joint", PAPER_6DOF, "--to", "0.1,0,0,0,0,0"],
    ["simulate", PAPER_6DOF, "--duration", "0.1"],
    ["repeatability", "--trials", "2"],
    ["design", str(EXAMPLES / "10_design_pick_and_place.yaml"), "--top", "1"],
]


@pytest.mark.parametrize("args", PLOTTING)
def test_a_plot_path_that_cannot_be_written_is_refused_first(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, args: list[str]
) -> None:
    code, _, err = run(capsys, *args, "--plot", str(tmp_path / "figure.txt"))
    assert _is_one_error_line(code, err) and "cannot write a .txt figure" in err, err
    code, _, err = run(capsys, *args, "--plot", str(tmp_path / "missing" / "figure.png"))
    assert _is_one_error_line(code, err) and "does not exist" in err, err
    assert not list(tmp_path.iterdir())


def test_plot_formats_are_ones_matplotlib_writes() -> None:
    import matplotlib.pyplot as plt

    fig = plt.figure()
    try:
        assert set(PLOT_FORMATS) <= set(fig.canvas.get_supported_filetypes())
    finally:
        plt.close(fig)


def test_empty_batch_files_are_refused(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    cases = [
        (["ik", PAPER_6DOF, "--targets"], np.zeros((0, 7)), "holds no targets"),
        (["ik", PAPER_7DOF, "--targets"], np.zeros((0, 4, 4)), "holds no targets"),
        (["loads", PAPER_6DOF, "--q-file"], np.zeros((0, 6)), "holds no configurations"),
    ]
    for k, (args, arr, message) in enumerate(cases):
        path = tmp_path / f"empty{k}.npy"
        np.save(path, arr)
        code, _, err = run(capsys, *args, str(path))
        assert _is_one_error_line(code, err) and message in err, err
    csv = tmp_path / "empty.csv"
    csv.write_text("")
    code, _, err = run(capsys, "ik", PAPER_6DOF, "--targets", str(csv))
    assert _is_one_error_line(code, err), err


def test_codes_to_file_needs_an_assembly_file_extension(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run(capsys, "codes", PAPER_6DOF, "--to-file", str(tmp_path / "robot.txt"))
    assert _is_one_error_line(code, err) and ".json, .yaml, .yml" in err, err
    assert not list(tmp_path.iterdir())
    code, _, _ = run(capsys, "codes", PAPER_6DOF, "--to-file", str(tmp_path / "robot.yml"))
    assert code == 0
    assert run(capsys, "codes", str(tmp_path / "robot.yml"))[1].strip() == PAPER_6DOF
