"""Measurement CSV and calibration YAML files, and a calibration applied by build_model: FK,
Jacobians and the URDF / MJCF exports (checked in pinocchio, yourdfpy and MuJoCo)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import modman
from modman.calibration import (
    CalibrationError,
    identify,
    load_calibration,
    read_measurements,
    save_calibration,
    write_measurements,
)
from modman.calibration.poses import random_configurations
from modman.calibration.synthetic import synthetic_robot

CODES = modman.PAPER_6DOF


@pytest.fixture(scope="module")
def fitted() -> tuple:  # type: ignore[type-arg]
    nominal = modman.build_model(CODES)
    real = synthetic_robot(CODES, noise=1e-5, seed=11)
    q = random_configurations(nominal, 50, seed=1)
    m = real.measure(q)
    return nominal, real, m, identify(nominal, m)


def test_measurement_csv_round_trip(tmp_path: Path, fitted) -> None:  # type: ignore[no-untyped-def]
    _, _, m, _ = fitted
    path = tmp_path / "m.csv"
    write_measurements(path, m, header="simulated")
    back = read_measurements(path, 6)
    np.testing.assert_array_equal(back.q, m.q)
    np.testing.assert_array_equal(back.p, m.p)
    assert back.R is None and back.line_of(0) == 3  # two comment lines first


def test_full_pose_csv_round_trip(tmp_path: Path) -> None:
    real = synthetic_robot(CODES, full_pose=True, seed=2)
    m = real.measure(np.zeros((4, 6)) + 0.1)
    write_measurements(tmp_path / "m.csv", m)
    back = read_measurements(tmp_path / "m.csv", 6)
    assert back.R is not None
    np.testing.assert_allclose(back.R, m.R, atol=1e-15)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "# c\n" + ",".join(["0"] * 9) + "\n" + ",".join(["0"] * 8) + "\n",
            r"m\.csv, line 3: 8 columns, the rows before have 9",
        ),
        (",".join(["0"] * 8) + "\n", r"m\.csv, line 1: 8 columns, expected 9 .* or 13"),
        ("0,0,0,0,0,0,nan,0,0\n", r"m\.csv, line 1, column 7: 'nan' is not a finite number"),
        ("0,0,0,0,0,0,x,0,0\n", r"m\.csv, line 1, column 7: 'x' is not a number"),
        ("# only comments\n\n", r"m\.csv: no measurement rows"),
        (",".join(["0"] * 9) + ",1,0,0,0.5\n", r"m\.csv, line 1: the quaternion .* unit length"),
    ],
)
def test_bad_measurement_files_name_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "m.csv").write_text(text)
    with pytest.raises(CalibrationError, match=message):
        read_measurements(tmp_path / "m.csv", 6)


def test_missing_file_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="does not exist"):
        read_measurements(tmp_path / "none.csv", 6)


def test_calibration_file_round_trip_and_build_model(tmp_path: Path, fitted) -> None:  # type: ignore[no-untyped-def]
    _, real, _, res = fitted
    path = tmp_path / "cal.yaml"
    save_calibration(path, res.calibration)
    assert path.read_text().count("modman-calibration/1") == 1
    cal = load_calibration(path)
    assert cal.codes == CODES and cal.fixed == res.calibration.fixed
    q = np.random.default_rng(0).uniform(-1, 1, size=(20, 6))
    from_file = modman.build_model(CODES, calibration=path)
    T_file = modman.forward_kinematics(from_file, q)
    np.testing.assert_allclose(T_file, modman.forward_kinematics(res.model, q), atol=1e-12)
    # the calibrated model predicts the real robot, in the tracker's frame
    p_true = real.true_poses(q)[:, :3, 3]
    assert np.abs(T_file[:, 0, :3, 3] - p_true).max() < 1e-4
    # numpy reference and numba kernels agree on the calibrated geometry, Jacobians included
    for backend in ("numpy", "numba"):
        T, _ = modman.fk_and_jacobian(from_file, q, backend=backend)
        np.testing.assert_allclose(T, T_file, atol=1e-12)
    J_ref = modman.jacobian(from_file, q, backend="numpy")
    np.testing.assert_allclose(modman.jacobian(from_file, q, backend="numba"), J_ref, atol=1e-10)
    assert cal.report["identified"] == 4 * 6 + 3 and cal.report["used"] == 50


def test_calibration_of_other_codes_is_refused(fitted) -> None:  # type: ignore[no-untyped-def]
    *_, res = fitted
    with pytest.raises(CalibrationError, match=r"the calibration is for 00010-21114.*not for 00010-21214"):
        modman.build_model("00010-21214-00212-22114-00512-23212-00101", calibration=res.calibration)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s.replace("modman-calibration/1", "modman-calibration/9"), "schema"),
        (lambda s: s.replace("tool_offset:", "tool_offsets:"), "tool_offset"),
        (lambda s: s + "\nextra: 1\n", "extra"),
    ],
)
def test_bad_calibration_files(tmp_path: Path, fitted, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    *_, res = fitted
    path = tmp_path / "cal.yaml"
    save_calibration(path, res.calibration)
    path.write_text(edit(path.read_text()))
    with pytest.raises(CalibrationError, match=message):
        load_calibration(path)


def test_calibrated_urdf_in_pinocchio_and_yourdfpy(tmp_path: Path, fitted) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("pinocchio")
    pytest.importorskip("yourdfpy")
    from tests.export.test_urdf import check_against_pinocchio_and_yourdfpy

    *_, res = fitted
    check_against_pinocchio_and_yourdfpy(res.model, tmp_path / "cal.urdf", samples=10)


def test_calibrated_mjcf_in_mujoco(fitted) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("mujoco")
    from tests.export.test_mjcf import check_fk

    *_, res = fitted
    check_fk(res.model, samples=10, seed=0)
