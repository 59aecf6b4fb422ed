"""The repeatability experiment: ISO 9283 statistics, the dial gauge, reproducible trials."""

from __future__ import annotations

import numpy as np
import pytest

from modman import build_model, forward_kinematics
from modman.errors import ConfigurationError
from modman.sim.repeatability import (
    LEFT_ARM,
    PAPER_MAX_DIFF_MM,
    PAPER_READINGS_MM,
    PAPER_STD_MM,
    POSTURE_A,
    DialGauge,
    RepeatabilityStats,
    run_repeatability,
)

pytest.importorskip("mujoco")
NEAR_A = np.array(POSTURE_A) + np.array([0.02, 0.02, -0.02, 0.02, 0.02, 0.02])  # a short move


def test_iso_9283_statistics_by_hand() -> None:
    s = RepeatabilityStats.of([1.0, 2.0, 3.0, 4.0])
    # barycentre 2.5, distances 1.5 0.5 0.5 1.5: mean 1, sample std sqrt(1/3)
    assert (s.n, s.mean, s.max_diff, s.l_mean) == (4, 2.5, 3.0, 1.0)
    assert s.s_l == pytest.approx(np.sqrt(1.0 / 3.0))
    assert s.rp == pytest.approx(1.0 + 3.0 * np.sqrt(1.0 / 3.0))
    assert s.std == pytest.approx(np.sqrt(1.25)) and s.std_sample == pytest.approx(np.sqrt(5.0 / 3.0))
    with pytest.raises(ConfigurationError):
        RepeatabilityStats.of([1.0])


def test_the_paper_table_gives_the_paper_figures() -> None:
    p = RepeatabilityStats.of(PAPER_READINGS_MM)
    assert len(PAPER_READINGS_MM) == 20
    assert round(p.std, 4) == PAPER_STD_MM  # the paper's std is the population one
    assert p.max_diff == pytest.approx(PAPER_MAX_DIFF_MM)
    assert p.rp == pytest.approx(0.0443, abs=1e-4)


def test_dial_gauge_reads_along_its_axis() -> None:
    gauge = DialGauge(point=(0.5, 0.0, 0.3), axis=(0.0, 0.6, 0.8))
    assert gauge.read([0.5, 0.0, 0.3]) == pytest.approx(0.2)
    assert gauge.read([0.5, 0.6e-4, 0.3 + 0.8e-4]) == pytest.approx(0.3)  # 0.1 mm along the axis
    assert gauge.read([0.6, 0.8e-4, 0.3 - 0.6e-4]) == pytest.approx(0.2)  # sideways: no reading
    assert gauge.read([0.5, 0.0, 0.3 - 1.234567e-4]) == pytest.approx(0.101)  # 0.001 mm steps


def test_twenty_trials_reproducible_with_a_seed() -> None:
    """The mechanics, on a short move read early (the arm has not settled: no physics asserted)."""
    kw = {"q_b": NEAR_A, "dwell": 0.05, "rest": 0.02}
    result = run_repeatability(trials=20, seed=7, **kw)  # type: ignore[arg-type]
    assert result.codes == LEFT_ARM and len(result.readings_mm) == 20
    assert result.stats == RepeatabilityStats.of(result.readings_mm)
    assert result.stats.rp == pytest.approx(result.stats.l_mean + 3 * result.stats.s_l)
    # the gauge sits where posture B puts the tool, along the approach
    p_b = forward_kinematics(build_model(LEFT_ARM), result.q_b)[0, :3, 3]
    np.testing.assert_allclose(result.gauge.point, p_b)
    assert np.linalg.norm(result.gauge.axis) == pytest.approx(1.0)
    # numpy's integers and floats are numbers: the same experiment
    again = run_repeatability(
        trials=np.int64(3), seed=np.int32(7), q_b=NEAR_A, dwell=np.float64(0.05), rest=0.02
    )
    np.testing.assert_array_equal(again.readings_mm, result.readings_mm[:3])
    other = run_repeatability(trials=3, seed=8, **kw)  # type: ignore[arg-type]
    assert not np.array_equal(other.readings_mm, again.readings_mm)


def test_the_default_experiment_comes_back_within_hundredths_of_a_millimetre() -> None:
    """Three trials of the default experiment: each reading within 0.1 mm of the preload."""
    result = run_repeatability(trials=3, seed=0)
    assert result.move_duration == pytest.approx(0.6, abs=0.05)
    assert np.all(np.abs(result.readings_mm - 0.2) < 0.1)
    assert result.stats.max_diff < 0.03
    assert np.abs(result.final_errors).max() < 2e-4  # rad: a few encoder steps


def test_bad_arguments() -> None:
    with pytest.raises(ConfigurationError, match="trials"):
        run_repeatability(trials=1)
    with pytest.raises(ConfigurationError, match="dwell"):
        run_repeatability(trials=2, dwell=0.0)
    for bad in (True, 2.0, "3"):
        with pytest.raises(ConfigurationError, match="trials must be an integer"):
            run_repeatability(trials=bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="seed must be a non-negative integer"):
        run_repeatability(trials=2, seed=True)
    with pytest.raises(ConfigurationError, match="rest must be a positive number"):
        run_repeatability(trials=2, rest="1")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="expected 6 joint values"):
        run_repeatability(trials=2, q_b=[0.1, 0.2])


def test_bad_readings_and_gauge_positions() -> None:
    for bad in ("abc", ["0.1", "0.2"], [0.1], [[0.1, 0.2]], [0.1, np.nan]):
        with pytest.raises(ConfigurationError, match="two finite readings"):
            RepeatabilityStats.of(bad)
    gauge = DialGauge((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    for p in (np.array([np.nan, 0.0, 0.0]), [0.0, 0.0], "abc", [np.inf, 0.0, 0.0]):
        with pytest.raises(ConfigurationError, match="tool position"):
            gauge.read(p)
