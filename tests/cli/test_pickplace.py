"""``modman pick-and-place``: its JSON keys, images, exit statuses and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.cli.helpers import run

KEYS = {"success", "detected", "detection_error_mm", "grasped", "grip_force_n", "place_error_mm", "failure"}


def test_one_trial_json_images_and_plot(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, _ = run(
        capsys,
        "pick-and-place",
        "--trials",
        "1",
        "--seed",
        "3",
        "--json",
        "--images",
        str(tmp_path),
        "--plot",
    )
    doc = json.loads(out)
    assert set(doc) == {"trials", "success_rate"}
    assert len(doc["trials"]) == 1 and set(doc["trials"][0]) == KEYS
    assert code == 0 and doc["trials"][0]["success"] is True and doc["success_rate"] == 1.0
    assert doc["trials"][0]["failure"] is None and doc["trials"][0]["detection_error_mm"] < 2.0
    depth = np.load(tmp_path / "trial_001_depth.npy")
    assert depth.shape == (480, 640) and depth[depth > 0].min() >= 0.2 and depth.max() <= 1.5
    assert (tmp_path / "trial_001_rgb.png").stat().st_size > 0
    assert (tmp_path / "trial_001_plot.png").stat().st_size > 0


def test_a_table_out_of_reach_fails_the_trials(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    scene = tmp_path / "far.yaml"
    scene.write_text(
        "schema: modman-scene/1\nobstacles:\n"
        "  - {name: table, type: box, min: [2.3, -0.6, -0.05], max: [3.0, 0.6, 0.0]}\n"
        "  - {name: tray, type: box, min: [2.3, -0.6, 0.0], max: [2.5, -0.4, 0.01]}\n"
    )
    code, out, _ = run(capsys, "pick-and-place", "--scene", str(scene), "--json")
    assert code == 1
    trial = json.loads(out)["trials"][0]
    assert trial["failure"].startswith("out of reach: no IK solution for the viewing pose")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["00010-21114-00212-22214-00512-23112-00101"], "needs a gripper (module 004)"),
        (["--plot"], "needs a directory for the images (--images DIR)"),
        (["--trials", "0"], "trials must be an integer in [1, 1000]"),
        (["--images", "/nonexistent/dir"], "does not exist"),
    ],
)
def test_bad_input_is_one_line_and_status_2(
    capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    code, out, err = run(capsys, "pick-and-place", *args)
    assert code == 2 and out == ""
    assert err.startswith("error: ") and message in err and err.count("\n") == 1


def test_a_scene_file_with_errors(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "schema: modman-scene/1\nobstacles:\n  - {name: table, type: box, min: [0, 0, 0], max: [1, 1]}\n"
    )
    code, _, err = run(capsys, "pick-and-place", "--scene", str(bad))
    assert code == 2 and err.startswith("error: bad.yaml, obstacle 'table'") and err.count("\n") == 1
    no_tray = tmp_path / "no_tray.yaml"
    no_tray.write_text(
        "schema: modman-scene/1\nobstacles:\n  - {name: table, type: box, min: [0, 0, 0], max: [1, 1, 0.1]}\n"
    )
    code, _, err = run(capsys, "pick-and-place", "--scene", str(no_tray))
    assert code == 2 and "needs a box named 'tray'" in err
