"""Encoder quantisation at Table 2's figures, and reproducible noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model
from modman.catalog import load_catalog
from modman.control import Encoder
from modman.errors import ConfigurationError, UnknownNameError
from tests.conftest import DATA


def test_stated_resolution_quantises_to_0_002_deg() -> None:
    enc = Encoder.for_model(build_model(PAPER_6DOF))
    step = math.radians(0.002)
    np.testing.assert_allclose(enc.resolution, step)
    q = np.random.default_rng(0).uniform(-3, 3, (1000, 6))
    meas = enc.read(q)
    assert np.all(np.abs(meas - q) <= step / 2 + 1e-15)
    # readings are whole counts
    counts = meas / step
    np.testing.assert_allclose(counts, np.rint(counts), atol=1e-6)
    assert np.array_equal(enc.counts(q), np.rint(q / step).astype(np.int64))


def test_19_bit_resolution() -> None:
    enc = Encoder.for_model(build_model(PAPER_6DOF), resolution="bits")
    np.testing.assert_allclose(enc.resolution, 2 * math.pi / 2**19)
    assert 360 / 2**19 < 0.002  # the 19-bit count is finer than the stated figure


def test_noise_is_seeded_and_has_the_given_spread() -> None:
    model = build_model(PAPER_6DOF)
    q = np.zeros((20000, 6))
    a = Encoder.for_model(model, rng=np.random.default_rng(7), noise_std=1e-4).read(q)
    b = Encoder.for_model(model, rng=np.random.default_rng(7), noise_std=1e-4).read(q)
    assert np.array_equal(a, b)
    assert np.std(a) == pytest.approx(np.sqrt(1e-4**2 + math.radians(0.002) ** 2 / 12), rel=0.05)
    assert not Encoder.for_model(model).read(q).any()  # noiseless by default


def test_prismatic_joints_read_in_micrometres() -> None:
    model = build_model("90010-90211-90801", catalog=load_catalog(DATA / "test_catalog.yaml"))
    enc = Encoder.for_model(model)
    kinds = [j.type for j in model.joints]
    assert enc.resolution[kinds.index("prismatic")] == 1e-6
    assert enc.resolution[kinds.index("revolute")] == pytest.approx(math.radians(0.002))


def test_errors() -> None:
    model = build_model(PAPER_6DOF)
    with pytest.raises(UnknownNameError, match="stated, bits"):
        Encoder.for_model(model, resolution="fine")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=r"shape \(\.\.\., 6\)"):
        Encoder.for_model(model).read(np.zeros(5))
    with pytest.raises(ConfigurationError, match="noise_std"):
        Encoder(resolution=np.ones(2), noise_std=np.array([-1.0, 0.0]))


def test_bad_construction() -> None:
    model = build_model(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match="noise_std"):
        Encoder(resolution=np.ones(6) * 1e-5, noise_std=np.array([1.0, 2.0]))
    for noise in ([1.0, 2.0], "x", np.nan):
        with pytest.raises(ConfigurationError, match="noise_std"):
            Encoder.for_model(model, noise_std=noise)
    with pytest.raises(ConfigurationError, match="resolution"):
        Encoder(resolution="a", noise_std=np.zeros(1))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="rng"):
        Encoder(resolution=np.ones(1), noise_std=np.ones(1), rng=5)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="rng"):
        Encoder.for_model(model, rng=5)  # type: ignore[arg-type]
    # a scalar or one per joint
    assert Encoder.for_model(model, noise_std=np.arange(6.0)).noise_std.tolist() == list(range(6))


def test_bad_readings() -> None:
    enc = Encoder.for_model(build_model(PAPER_6DOF))
    for text in ("abc", ["1"] * 6):
        with pytest.raises(ConfigurationError, match="encoder input"):
            enc.read(text)
    for bad in (np.full(6, np.nan), np.full(6, np.inf), np.full(6, 1e30)):  # would be INT64_MIN
        with pytest.raises(ConfigurationError, match="encoder input must be finite"):
            enc.counts(bad)
    assert enc.counts(np.full(6, -1.0)).dtype == np.int64
