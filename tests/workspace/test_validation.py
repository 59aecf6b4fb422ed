"""Bad input to the workspace analysis is a one-line ModmanError; degenerate workspaces are results."""

from __future__ import annotations

import json

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model
from modman.assembly import assemble
from modman.errors import CodeError, ConfigurationError, UnknownNameError
from modman.workspace import analyze, compare, condition_number, manipulability, plot, singular_values
from modman.workspace.compare import mass_kg
from modman.workspace.grid import VoxelAccumulator
from modman.workspace.metrics import sample_metrics
from tests.cli.helpers import run

ON_AXIS = "00010-11111"  # one joint, the tool on its axis: every position is one point


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return build_model(PAPER_6DOF)


@pytest.mark.parametrize(("codes", "samples"), [(PAPER_6DOF, 1), (ON_AXIS, 2000)])
def test_a_workspace_that_is_one_point_has_one_voxel_and_no_volume(codes: str, samples: int) -> None:
    ws = analyze(build_model(codes), samples=samples)
    assert ws.dimension == 0
    assert ws.volume_m3 == ws.area_m2 == ws.measure == ws.grid.measure == 0.0
    assert len(ws.grid) == 1 and int(ws.grid.count[0]) == samples  # the point is occupied
    assert ws.max_reach_m == pytest.approx(ws.min_reach_m, abs=1e-9)
    np.testing.assert_allclose(ws.grid.centers()[0], ws.bbox[0], atol=1e-9)  # at the point itself
    assert all(measure == 0.0 for _, measure in ws.convergence)
    doc = ws.to_dict()
    assert doc["voxels"] == 1 and doc["volume_change_last_doubling"] is None
    json.dumps(doc)


def test_the_cli_reports_a_point_workspace(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, "workspace", ON_AXIS, "--samples", "2000", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["dimension"] == 0 and doc["volume_m3"] == 0.0 and doc["voxels"] == 1


def test_a_voxel_too_small_for_the_workspace_is_a_configuration_error(model) -> None:  # type: ignore[no-untyped-def]
    # refused before any sample is drawn (the grid's own 2^20-band check guards huge custom arms)
    with pytest.raises(
        ConfigurationError, match=r"voxel \(m\) must be a number in \[0\.0001, 100\], got 1e-09"
    ):
        analyze(model, samples=1000, voxel=1e-9)
    with pytest.raises(ConfigurationError, match=r"got 1e-30"):
        analyze(build_model(ON_AXIS), samples=10, voxel=1e-30)


def test_the_accumulator_range_check_does_not_wrap_the_integer_cast() -> None:
    acc = VoxelAccumulator(1e-300, np.zeros(3), np.eye(3))
    one = np.ones(1)
    with pytest.raises(ConfigurationError, match="voxels from the grid origin"):
        acc.add(np.array([[1.0, 0.0, 0.0]]), one, one, np.array([[0.0, 0.0, 1.0]]))


def test_numpy_scalars_are_accepted_and_give_the_python_numbers_result(model) -> None:  # type: ignore[no-untyped-def]
    plain = analyze(model, samples=3000, voxel=0.1, seed=3, chunk=1000)
    ws = analyze(model, samples=np.int64(3000), voxel=np.float32(0.1), seed=np.int32(3), chunk=np.int16(1000))
    assert ws.voxel_m == float(np.float32(0.1)) and type(ws.samples) is int and type(ws.seed) is int
    assert len(ws.grid) == pytest.approx(len(plain.grid), rel=0.05)
    json.dumps(ws.to_dict())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"voxel": True}, r"voxel \(m\) must be a number in \[0\.0001, 100\]"),
        ({"voxel": "0.1"}, r"voxel \(m\) must be a number in \[0\.0001, 100\]"),
        ({"voxel": np.float64("inf")}, r"voxel \(m\) must be a number in \[0\.0001, 100\]"),
        ({"samples": True}, r"samples must be an integer in \[1, 100000000\]"),
        ({"samples": 10.0}, r"samples must be an integer in \[1, 100000000\]"),
        ({"seed": -1}, "seed must be a non-negative integer"),
    ],
)
def test_bad_numbers(model, kwargs: dict, message: str) -> None:  # type: ignore[no-untyped-def,type-arg]
    with pytest.raises(ConfigurationError, match=message):
        analyze(model, **{"samples": 100, **kwargs})


def test_unhashable_axes_and_backends_are_unknown_names(model) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(UnknownNameError, match="unknown Jacobian axes"):
        analyze(model, samples=100, axes=["all"])  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match="unknown backend"):
        analyze(model, samples=100, backend=["numpy"])  # type: ignore[arg-type]


@pytest.mark.parametrize("fn", [manipulability, condition_number, singular_values])
@pytest.mark.parametrize(
    ("J", "message"),
    [
        (np.full((6, 6), np.nan), "Jacobians must be finite"),
        (np.full((6, 6), np.inf), "Jacobians must be finite"),
        (np.zeros(6), r"shape \(\.\.\., 6, n\), got shape \(6,\)"),
        (1.0, r"got shape \(\)"),
        (np.zeros((3, 6)), r"got shape \(3, 6\)"),
        ("abc", "Jacobians must be numeric, got 'abc'"),
        ([[1.0, 2.0], [3.0]], "Jacobians must be numeric"),
    ],
)
def test_dexterity_of_bad_jacobians(fn, J: object, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigurationError, match=message):
        fn(J)


def test_dexterity_still_takes_batches_and_joint_free_jacobians() -> None:
    J = np.tile(np.eye(6), (4, 1, 1))
    np.testing.assert_allclose(manipulability(J), np.ones(4))
    np.testing.assert_allclose(condition_number(J.tolist()), np.ones(4))
    assert manipulability(np.zeros((6, 0))) == 0.0 and condition_number(np.zeros((6, 0))) == np.inf


def test_sample_metrics_checks_what_the_kernels_index(model) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigurationError, match="expected 6 joint values"):
        sample_metrics(model, np.zeros((10, 5)))
    with pytest.raises(ConfigurationError, match=r"shape \(N, 6\)"):
        sample_metrics(model, np.zeros(6))
    with pytest.raises(ConfigurationError, match="finite"):
        sample_metrics(model, np.full((2, 6), np.nan))
    with pytest.raises(ConfigurationError, match=r"end-effector index must be an integer in \[0, 1\)"):
        sample_metrics(model, np.zeros((2, 6)), ee=1)


def test_compare_builds_codes_and_assemblies(model) -> None:  # type: ignore[no-untyped-def]
    rows = compare([PAPER_6DOF, assemble(PAPER_6DOF), model], samples=2000)
    assert [r["codes"] for r in rows] == [model.codes] * 3
    assert rows[0]["volume_m3"] == rows[1]["volume_m3"] == rows[2]["volume_m3"] > 0
    assert mass_kg(PAPER_6DOF) == mass_kg(model)
    assert analyze(PAPER_6DOF, samples=2000).volume_m3 == rows[2]["volume_m3"]


@pytest.mark.parametrize(
    ("models", "error", "message"),
    [
        (
            PAPER_6DOF,
            ConfigurationError,
            "models must be a sequence of Models, Assemblies or connection codes",
        ),
        (42, ConfigurationError, "models must be a sequence"),
        ([PAPER_6DOF, 42], ConfigurationError, "expected a Model, an Assembly or connection codes, got int"),
        (["00010-99999"], CodeError, "unknown module ID '999'"),
    ],
)
def test_compare_rejects_what_is_no_robot(models: object, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        compare(models, samples=100)  # type: ignore[arg-type]


def test_analyze_rejects_what_is_no_robot() -> None:
    with pytest.raises(
        ConfigurationError, match="expected a Model, an Assembly or connection codes, got NoneType"
    ):
        analyze(None, samples=100)  # type: ignore[arg-type]


def test_sections_and_plots_check_their_arguments(tmp_path, model) -> None:  # type: ignore[no-untyped-def]
    ws = analyze(model, samples=2000)
    values = ws.grid.manipulability_max
    with pytest.raises(ConfigurationError, match="section axis must be 0, 1 or 2, got 3"):
        ws.grid.section(3, 0.0, values)
    with pytest.raises(ConfigurationError, match="section coordinate must be a finite number"):
        ws.grid.section(0, float("nan"), values)
    with pytest.raises(ConfigurationError, match=r"section values must have shape"):
        ws.grid.section(0, 0.0, values[:-1])
    point = analyze(build_model(ON_AXIS), samples=100)
    with pytest.raises(ConfigurationError, match="sections are defined for 3-D grids, this one is 0-D"):
        point.grid.section(0, 0.0, point.grid.manipulability_max)
    with pytest.raises(ConfigurationError, match="expected a Workspace"):
        plot(ws.to_dict(), tmp_path / "x.png")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="dpi must be a positive integer"):
        plot(ws, tmp_path / "x.png", dpi=0)
    with pytest.raises(ConfigurationError, match="path must be a file name"):
        plot(ws, None)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"samples": 10**12}, r"samples must be an integer in \[1, 100000000\], got 1000000000000"),
        ({"voxel": 1e300}, r"voxel \(m\) must be a number in \[0\.0001, 100\], got 1e\+300"),
        ({"voxel": 1e-9}, r"voxel \(m\) must be a number in \[0\.0001, 100\]"),
        ({"chunk": 1 << 30}, r"chunk must be an integer in \[1, 1048576\]"),
    ],
)
def test_work_beyond_the_documented_bounds_is_refused_at_once(model, kwargs: dict, message: str) -> None:  # type: ignore[no-untyped-def,type-arg]
    with pytest.raises(ConfigurationError, match=message):
        analyze(model, **kwargs)
