"""Cubic Hermite joint trajectories: knots reproduced, derivatives consistent, rest outside."""

from __future__ import annotations

import numpy as np
import pytest

from modman.errors import ConfigurationError
from modman.planning import MAX_SAMPLES, HermiteTrajectory


def test_knots_and_derivatives() -> None:
    t = np.array([0.0, 0.4, 1.0])
    q = np.array([[0.0, 1.0], [0.3, 0.5], [1.0, 0.0]])
    qd = np.array([[0.0, 0.0], [1.2, -1.0], [0.0, 0.0]])
    traj = HermiteTrajectory(t=t, q=q, qd=qd)
    qs, qds, _ = traj.sample(t)
    np.testing.assert_allclose(qs, q, atol=1e-15)
    np.testing.assert_allclose(qds, qd, atol=1e-12)
    # finite differences of the positions give the velocities, of those the accelerations
    tt = np.linspace(0.013, 0.987, 97)  # away from the knots, where the acceleration jumps
    h = 1e-6
    qp, qdp, _ = traj.sample(tt + h)
    qm, qdm, _ = traj.sample(tt - h)
    _, qd_mid, qdd_mid = traj.sample(tt)
    np.testing.assert_allclose((qp - qm) / (2 * h), qd_mid, atol=1e-6)
    np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd_mid, atol=1e-4)
    # outside [0, T]: at rest at the end points
    qo, qdo, qddo = traj.sample(np.array([-1.0, 2.0]))
    np.testing.assert_array_equal(qo, [q[0], q[-1]])
    assert not qdo.any() and not qddo.any()
    ts, qg, _, _ = traj.sampled(100.0)
    assert ts[-1] >= traj.duration and np.array_equal(qg[-1], q[-1])


def test_errors() -> None:
    with pytest.raises(ConfigurationError, match="increase strictly"):
        HermiteTrajectory(t=np.array([0.0, 0.0]), q=np.zeros((2, 1)), qd=np.zeros((2, 1)))
    with pytest.raises(ConfigurationError, match="K >= 2"):
        HermiteTrajectory(t=np.array([0.0]), q=np.zeros((1, 1)), qd=np.zeros((1, 1)))
    with pytest.raises(ConfigurationError, match=r"got shapes \(2,\), \(\), \(\)"):
        HermiteTrajectory(t=np.array([0.0, 1.0]), q=np.zeros(()), qd=np.zeros(()))  # was IndexError
    with pytest.raises(ConfigurationError, match="knot positions q must be real numbers"):
        HermiteTrajectory(t=np.array([0.0, 1.0]), q=[["a"], ["b"]], qd=np.zeros((2, 1)))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="knots must be finite"):
        HermiteTrajectory(t=np.array([0.0, 1.0]), q=np.array([[0.0], [np.nan]]), qd=np.zeros((2, 1)))


def test_sampling_errors() -> None:
    traj = HermiteTrajectory(t=np.array([0.0, 2.0]), q=np.array([[0.0], [1.0]]), qd=np.zeros((2, 1)))
    for bad in ("x", [0.0, "x"], 1j, None):
        with pytest.raises(ConfigurationError, match="sample times must be real numbers"):
            traj.sample(bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="sample times must be finite"):
        traj.sample(np.nan)
    with pytest.raises(ConfigurationError, match=f"more than the limit {MAX_SAMPLES}"):
        traj.sampled(1e12)  # 2e12 samples: used to be a MemoryError
    assert len(traj.times(MAX_SAMPLES / 2 - 1)) <= MAX_SAMPLES
    t, q, _, _ = traj.sampled(np.int64(2))
    assert t.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0] and q[-1, 0] == 1.0


def test_sampling_matches_scipy_cubic_hermite_spline() -> None:
    """The compiled sampler against scipy's CubicHermiteSpline (an independent implementation)."""
    from scipy.interpolate import CubicHermiteSpline

    rng = np.random.default_rng(3)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.5, 12))])
    q = rng.normal(size=(13, 3))
    qd = rng.normal(size=(13, 3))
    traj = HermiteTrajectory(t=t, q=q, qd=qd)
    ref = CubicHermiteSpline(t, q, qd, axis=0)
    tt = np.concatenate([rng.uniform(0.0, t[-1], 500), t])  # unsorted, and the knots themselves
    qs, qds, qdds = traj.sample(tt)
    np.testing.assert_allclose(qs, ref(tt), rtol=0, atol=1e-12)
    np.testing.assert_allclose(qds, ref(tt, 1), rtol=0, atol=1e-11)
    # at a knot the second derivative jumps: compare strictly inside the intervals
    inside = np.abs(tt[:, None] - t[None, :]).min(axis=1) > 1e-9
    np.testing.assert_allclose(qdds[inside], ref(tt[inside], 2), rtol=0, atol=1e-9)
