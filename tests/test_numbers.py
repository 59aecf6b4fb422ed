"""The shared number checks every reader and argument check uses."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model
from modman._numbers import is_finite_real, positive_number, real_array, shown
from modman.control import JointController
from modman.errors import ConfigurationError

HUGE = 10**5000  # repr() refuses integers past 4300 digits


def test_is_finite_real() -> None:
    for yes in (0, 1.5, -3, np.float32(0.1), np.int64(7), Fraction(1, 3), 10**300):
        assert is_finite_real(yes), yes
    for no in (True, np.bool_(False), math.nan, math.inf, "1", None, 1j, HUGE, [1.0]):
        assert not is_finite_real(no), no


def test_shown_never_raises_and_stays_short() -> None:
    assert shown(HUGE) == f"an integer of {HUGE.bit_length()} bits"
    assert shown("x" * 500) == repr("x" * 500)[:60]
    assert shown(np.zeros(1000), 20) == repr(np.zeros(1000))[:20]


def test_positive_number() -> None:
    assert positive_number(np.float32(0.5), "v") == 0.5 and positive_number(0, "c", allow_zero=True) == 0.0
    for bad in (0, -1.0, math.nan, True, "1", HUGE):
        with pytest.raises(ConfigurationError, match="v must be a positive number"):
            positive_number(bad, "v")


def test_real_array() -> None:
    assert real_array([1, 2], "x").dtype == np.float64
    assert real_array([Fraction(1, 2)], "x").tolist() == [0.5]
    for bad in (["1.5"], [True, False], [1j], [[1.0], [1.0, 2.0]], None, {"a": 1}):
        with pytest.raises(ConfigurationError, match="x must be real numbers"):
            real_array(bad, "x")  # type: ignore[arg-type]


def test_a_huge_integer_argument_is_named_not_a_crash() -> None:
    with pytest.raises(ConfigurationError, match="an integer of 16610 bits"):
        JointController.for_model(build_model(PAPER_6DOF), watchdog_timeout=HUGE)
