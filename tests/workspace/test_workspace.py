"""Workspace analysis against closed forms (the planar 2R arm) and invariants of the estimator."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model, fk_and_jacobian
from modman.catalog import load_catalog
from modman.errors import ConfigurationError, ModmanError, UnknownNameError
from modman.inertia import DEFAULT_MODULE_MASS
from modman.workspace import analyze, compare, condition_number, manipulability, plot
from modman.workspace.compare import mass_kg
from modman.workspace.grid import N_DIRECTIONS, VoxelAccumulator, approach_cell
from modman.workspace.metrics import sample_metrics
from tests.conftest import DATA
from tests.strategies import assemblies

TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")
PLANAR = "91010-91111-90801"  # links 0.4 m and 0.3 m, both joints over the full turn
L1, L2 = 0.4, 0.3
R_IN, R_OUT = L1 - L2, L1 + L2


@pytest.fixture(scope="module")
def planar() -> object:
    return analyze(build_model(PLANAR, catalog=TEST_CATALOG), samples=1 << 18, voxel=0.01)


def test_planar_arm_area_matches_the_annulus(planar) -> None:  # type: ignore[no-untyped-def]
    ws = planar
    assert ws.dimension == 2 and ws.volume_m3 == 0.0
    area = np.pi * (R_OUT**2 - R_IN**2)
    perimeter = 2 * np.pi * (R_OUT + R_IN)
    # occupancy counts every pixel that the annulus touches: on average 2h/pi beyond its edges
    expected = area + perimeter * ws.voxel_m * 2 / np.pi
    assert ws.area_m2 == pytest.approx(expected, rel=0.01)
    assert area < ws.area_m2 < area + perimeter * ws.voxel_m
    assert ws.volume_change < 0.01  # converged


def test_planar_arm_boundary_and_reach_match_the_circles(planar) -> None:  # type: ignore[no-untyped-def]
    ws = planar
    grid = ws.grid
    boundary = grid.boundary()
    r = np.linalg.norm(grid.centers(), axis=1)  # the base sits at the world origin
    half_diagonal = ws.voxel_m / np.sqrt(2)
    near_circle = (np.abs(r - R_IN) <= half_diagonal + 1e-9) | (np.abs(r - R_OUT) <= half_diagonal + 1e-9)
    assert near_circle[boundary].mean() > 0.99  # the boundary is the two circles
    assert near_circle[~boundary].mean() < 0.05
    # both circles are covered by boundary pixels all around
    angle = np.arctan2(grid.centers()[boundary, 1], grid.centers()[boundary, 0])
    for radius in (R_IN, R_OUT):
        on = np.abs(r[boundary] - radius) <= half_diagonal
        assert len(np.unique(np.floor((angle[on] + np.pi) / (2 * np.pi) * 36))) == 36
    assert ws.max_reach_m == pytest.approx(R_OUT, abs=1e-6) and ws.max_reach_m <= R_OUT + 1e-12
    assert ws.min_reach_m == pytest.approx(R_IN, abs=1e-4) and ws.min_reach_m >= R_IN - 1e-12
    np.testing.assert_allclose(ws.bbox, [[-R_OUT, -R_OUT, 0.0], [R_OUT, R_OUT, 0.0]], atol=1e-4)
    # the profile is one height band at z = 0 from r_in to r_out
    assert len(ws.profile.height) == 1
    assert ws.profile.r_min[0] == pytest.approx(R_IN, abs=1e-4)
    assert ws.profile.r_max[0] == pytest.approx(R_OUT, abs=1e-6)


def test_planar_arm_dexterity_closed_forms(planar) -> None:  # type: ignore[no-untyped-def]
    model = build_model(PLANAR, catalog=TEST_CATALOG)
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (2000, 2))
    _, J = fk_and_jacobian(model, q, frame="body")
    # translational manipulability of a planar 2R arm: l1 l2 |sin q2|
    np.testing.assert_allclose(
        manipulability(J[:, 0], "translation"), L1 * L2 * np.abs(np.sin(q[:, 1])), atol=1e-12
    )
    # its condition number from the analytic planar Jacobian
    s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
    s12, c12 = np.sin(q.sum(1)), np.cos(q.sum(1))
    Jp = np.stack(
        [np.stack([-L1 * s1 - L2 * s12, -L2 * s12], 1), np.stack([L1 * c1 + L2 * c12, L2 * c12], 1)], 1
    )
    sv = np.linalg.svd(Jp, compute_uv=False)
    ok = sv[:, 1] > 1e-6
    # (from the Gram matrix: the small singular value carries a relative error ~ eps * cond^2)
    np.testing.assert_allclose(condition_number(J[ok, 0], "translation"), sv[ok, 0] / sv[ok, 1], rtol=1e-6)
    # the tool axis never turns: one approach-direction cell per pixel
    np.testing.assert_allclose(planar.grid.orientation_share(), 1 / N_DIRECTIONS)
    # the best translational manipulability anywhere is l1 l2 (elbow at a right angle)
    ws = analyze(model, samples=20_000, voxel=0.02, axes="translation")
    assert L1 * L2 * 0.999 < ws.grid.manipulability_max.max() <= L1 * L2 + 1e-12


def test_six_dof_arm_envelope() -> None:
    model = build_model(PAPER_6DOF)
    ws = analyze(model, samples=1 << 16)
    # fully stretched along the base axis the arm is 1.405 m tall: no point is farther
    assert ws.dimension == 3 and 1.35 < ws.max_reach_m <= 1.405 + 1e-9
    assert 0.0 < ws.min_reach_m < ws.max_reach_m
    assert np.all(ws.bbox[0] < ws.bbox[1])
    centers = ws.grid.centers()
    h = ws.voxel_m
    assert np.all(centers >= ws.bbox[0] - h) and np.all(centers <= ws.bbox[1] + h)
    assert ws.volume_m3 == pytest.approx(len(ws.grid) * h**3)
    assert ws.volume_m3 < 4 / 3 * np.pi * (1.405 + h * np.sqrt(3)) ** 3
    share = ws.grid.orientation_share()
    assert np.all((share > 0) & (share <= 1)) and share.max() > 0.3
    assert ws.grid.boundary().sum() < len(ws.grid)


def test_convergence_is_recorded_after_every_doubling() -> None:
    model = build_model(PAPER_7DOF)
    ws = analyze(model, samples=40_000, voxel=0.1, chunk=7000)
    counts = [n for n, _ in ws.convergence]
    assert counts[-1] == 40_000 and counts[0] >= 1000
    assert all(b == 2 * a for a, b in itertools.pairwise(counts))
    volumes = [v for _, v in ws.convergence]
    assert volumes == sorted(volumes) and volumes[-1] == ws.volume_m3
    assert ws.volume_change == pytest.approx((volumes[-1] - volumes[-2]) / volumes[-1])


def test_chunking_and_backends_do_not_change_the_answer() -> None:
    model = build_model(PAPER_6DOF)
    a = analyze(model, samples=20_000, chunk=65_536)
    b = analyze(model, samples=20_000, chunk=999)
    c = analyze(model, samples=20_000, chunk=4096, backend="numpy")
    for other in (b, c):
        np.testing.assert_array_equal(other.grid.index, a.grid.index)
        np.testing.assert_array_equal(other.grid.count, a.grid.count)
        np.testing.assert_array_equal(other.grid.directions, a.grid.directions)
        np.testing.assert_allclose(
            other.grid.manipulability_max, a.grid.manipulability_max, rtol=1e-7, atol=1e-10
        )
        np.testing.assert_allclose(
            other.grid.manipulability_mean, a.grid.manipulability_mean, rtol=1e-7, atol=1e-10
        )
        assert other.max_reach_m == a.max_reach_m and other.convergence == a.convergence
    assert analyze(model, samples=20_000, seed=1).convergence != a.convergence


def test_accumulator_memory_is_bounded_by_the_voxels() -> None:
    acc = VoxelAccumulator(0.1, np.zeros(3), np.eye(3))
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = rng.uniform(-0.5, 0.5, (5000, 3))  # a 10 x 10 x 10 block of voxels
        acc.add(p, np.ones(5000), np.ones(5000), np.tile([0.0, 0.0, 1.0], (5000, 1)))
        stored = sum(len(c[0]) for c in acc._pending) + (0 if acc._grid is None else len(acc._grid[0]))
        assert stored <= 3 * 1000
    grid = acc.grid()
    assert len(grid) == 1000 and grid.count.sum() == 200 * 5000
    assert grid.measure == pytest.approx(1.0)
    assert grid.boundary().sum() == 1000 - 8**3


def test_memory_does_not_grow_with_the_samples() -> None:
    import tracemalloc

    model = build_model(PAPER_7DOF)
    peaks = []
    for samples in (1 << 17, 1 << 19):
        analyze(model, samples=1000)
        tracemalloc.start()
        analyze(model, samples=samples, chunk=8192)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    # four times the samples, about the same peak: chunks, voxels and a bounded median buffer
    assert peaks[1] < 1.3 * peaks[0], peaks
    assert peaks[1] < 40e6


def test_progress_bar_runs(capsys: pytest.CaptureFixture[str]) -> None:
    ws = analyze(build_model(PAPER_6DOF), samples=5000, progress=True)
    assert ws.samples == 5000
    assert capsys.readouterr().out == ""  # the bar is drawn on stderr


@settings(max_examples=20)
@given(data=st.data())
def test_compiled_metrics_match_the_numpy_reference(data: st.DataObject) -> None:
    model = build_model(data.draw(assemblies(TEST_CATALOG, max_modules=7)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    axes = data.draw(st.sampled_from(["all", "translation", "rotation"]))
    q = rng.uniform(model.lower, model.upper, (data.draw(st.sampled_from([5, 5000])), model.dof))
    e = data.draw(st.integers(0, len(model.end_effectors) - 1))
    fast = sample_metrics(model, q, ee=e, axes=axes)
    slow = sample_metrics(model, q, ee=e, axes=axes, backend="numpy")
    np.testing.assert_allclose(fast[:, :6], slow[:, :6], atol=1e-12)
    np.testing.assert_allclose(fast[:, 6], slow[:, 6], rtol=1e-7, atol=1e-10)
    # from the Gram matrix the condition number carries a relative error ~ eps * cond^2
    conditioned = slow[:, 7] < 1e4
    np.testing.assert_allclose(fast[conditioned, 7], slow[conditioned, 7], rtol=1e-6)


def test_manipulability_is_yoshikawas_and_invariant_to_the_frame() -> None:
    model = build_model(PAPER_7DOF)
    q = np.random.default_rng(1).uniform(model.lower, model.upper, (50, 7))
    _, Jb = fk_and_jacobian(model, q, frame="body")
    T, _Js = fk_and_jacobian(model, q, frame="space")
    yoshikawa = np.sqrt(np.linalg.det(Jb[:, 0] @ np.swapaxes(Jb[:, 0], 1, 2)))
    np.testing.assert_allclose(manipulability(Jb[:, 0]), yoshikawa, rtol=1e-9)
    # the same Jacobian expressed at the end effector in world axes: rows rotated by R
    R = T[:, 0, :3, :3]
    Jw = np.concatenate([R @ Jb[:, 0, :3], R @ Jb[:, 0, 3:]], axis=1)
    np.testing.assert_allclose(manipulability(Jw), manipulability(Jb[:, 0]), rtol=1e-9)
    np.testing.assert_allclose(condition_number(Jw), condition_number(Jb[:, 0]), rtol=1e-7)
    assert np.all(condition_number(Jb[:, 0]) >= 1.0)


def test_approach_cells_have_equal_area() -> None:
    rng = np.random.default_rng(2)
    a = rng.normal(size=(640_000, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    counts = np.bincount(approach_cell(a), minlength=N_DIRECTIONS)
    assert len(counts) == N_DIRECTIONS
    np.testing.assert_allclose(counts / len(a), 1 / N_DIRECTIONS, rtol=0.03)


def test_plot_writes_a_png(tmp_path, planar) -> None:  # type: ignore[no-untyped-def]
    import matplotlib.image

    ws = analyze(build_model(PAPER_6DOF), samples=20_000)
    for result, name in ((ws, "ws.png"), (planar, "planar.png")):
        path = plot(result, tmp_path / name)
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 500 and image.shape[1] > 500
        assert image[..., :3].std() > 0.05  # something is drawn
    with pytest.raises(ModmanError, match="cannot write the plot"):
        plot(ws, tmp_path / "missing" / "dir" / "x.png")


def test_compare_tabulates_candidates() -> None:
    models = [build_model(PAPER_6DOF), build_model(PAPER_7DOF)]
    rows = compare(models, samples=20_000)
    assert [r["dof"] for r in rows] == [6, 7]
    catalog = models[0].assembly.catalog
    for row, code in zip(rows, (PAPER_6DOF, PAPER_7DOF), strict=True):
        masses = [catalog[c[:3]].mass for c in code.split("-")]
        expected = sum(DEFAULT_MODULE_MASS if m is None else m for m in masses)
        assert row["mass_kg"] == pytest.approx(expected)
        assert row["mass_known"] == all(m is not None for m in masses)
        assert row["volume_m3"] == row["workspace"].volume_m3 > 0
        assert row["max_reach_m"] > 1.0 and row["manipulability_median"] > 0
    assert mass_kg(models[1])[0] > mass_kg(models[0])[0]


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"samples": 0}, ConfigurationError, r"samples must be an integer in \[1, 100000000\]"),
        ({"voxel": -0.1}, ConfigurationError, r"voxel \(m\) must be a number in \[0\.0001, 100\]"),
        ({"voxel": float("nan")}, ConfigurationError, r"voxel \(m\) must be"),
        ({"ee": "ee4"}, UnknownNameError, "unknown end effector 'ee4'"),
        ({"axes": "linear"}, UnknownNameError, "unknown Jacobian axes 'linear', one of: all"),
        ({"chunk": 0}, ConfigurationError, "chunk must be"),
        ({"backend": "gpu"}, UnknownNameError, "unknown backend"),
    ],
)
def test_bad_arguments(kwargs: dict, error: type, message: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(error, match=message):
        analyze(build_model(PAPER_6DOF), samples=kwargs.pop("samples", 100), **kwargs)


def test_a_moved_base_moves_the_workspace_and_keeps_its_measures() -> None:
    from modman import se3

    plain = analyze(build_model(PAPER_6DOF), samples=50_000)
    T_world_base = se3.from_xyz_rpy([0.3, -0.2, 0.5], [0.0, 0.0, np.pi / 2])
    moved = analyze(build_model(PAPER_6DOF, T_world_base=T_world_base), samples=50_000)
    # the grid sits on the base origin and a quarter turn maps voxels onto voxels
    assert moved.volume_m3 == pytest.approx(plain.volume_m3, rel=0.005)
    assert moved.max_reach_m == pytest.approx(plain.max_reach_m, abs=1e-9)
    assert moved.min_reach_m == pytest.approx(plain.min_reach_m, abs=1e-9)
    Rz = T_world_base[:3, :3]
    corners = np.array(
        [[x, y, z] for x in plain.bbox[:, 0] for y in plain.bbox[:, 1] for z in plain.bbox[:, 2]]
    )
    moved_corners = corners @ Rz.T + T_world_base[:3, 3]
    np.testing.assert_allclose(moved.bbox, [moved_corners.min(0), moved_corners.max(0)], atol=1e-9)
    np.testing.assert_allclose(moved.profile.r_max, plain.profile.r_max, atol=1e-9)


def test_results_are_immutable(planar) -> None:  # type: ignore[no-untyped-def]
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        planar.volume_m3 = 1.0
    for a in (planar.bbox, planar.grid.index, planar.grid.count, planar.profile.r_max):
        with pytest.raises(ValueError, match="read-only"):
            a[...] = 0
