"""The shared number checks every reader and argument check uses."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model
from modman.control import JointController
from modman.errors import ConfigurationError
from modman.validate import is_finite_real, positive_number, real_array, shown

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


# --- the typed validators -------------------------------------------------------------------

from fractions import Fraction as _Fraction  # noqa: E402

from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from modman.errors import CatalogError, UnknownNameError  # noqa: E402
from modman.validate import (  # noqa: E402
    QUAT_TOL,
    array,
    boolean,
    choice,
    integer,
    mapping,
    number,
    pose_from_mapping,
    pose_from_xyz_quat,
    unit_quaternion,
)


@pytest.mark.parametrize("value", [0, 2.5, np.float32(0.25), np.int16(3), np.float64(1e300), _Fraction(1, 2)])
def test_number_accepts_every_real_type(value: object) -> None:
    assert number(value, "x") == float(value)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "value",
    [True, np.bool_(True), "1", None, 1j, math.nan, -math.inf, HUGE, [1.0]],
    ids=lambda v: type(v).__name__,
)
def test_number_refuses_bools_text_and_non_finite(value: object) -> None:
    with pytest.raises(ConfigurationError, match=r"^x must be a finite number, got"):
        number(value, "x")


def test_number_ranges_name_the_bound() -> None:
    assert number(0.0, "v", low=0.0) == 0.0
    with pytest.raises(ConfigurationError, match=r"v must be a positive number, got 0\.0"):
        number(0.0, "v", low=0.0, low_open=True)
    with pytest.raises(ConfigurationError, match=r"v must be a number in \[1, 2\], got 3"):
        number(3, "v", low=1, high=2)
    with pytest.raises(CatalogError, match="v must be a number <= 2"):
        number(3, "v", high=2, error=CatalogError)


def test_integer_accepts_numpy_integers_and_refuses_bools_and_floats() -> None:
    assert integer(np.int64(4), "n", low=1) == 4
    assert type(integer(np.uint8(4), "n")) is int
    for bad in (True, 3.0, np.float64(3), "3", None):
        with pytest.raises(ConfigurationError, match="n must be an integer"):
            integer(bad, "n")
    with pytest.raises(ConfigurationError, match=r"n must be an integer in \[1, 10\], got 11"):
        integer(11, "n", low=1, high=10)
    with pytest.raises(ConfigurationError, match=r"got an integer of \d+ bits"):
        integer(HUGE, "n", high=10)


def test_boolean_and_choice() -> None:
    assert boolean(np.bool_(True), "b") is True
    for bad in (0, 1, "no", None):
        with pytest.raises(ConfigurationError, match="b must be true or false"):
            boolean(bad, "b")
    assert choice("dls", "method", ("dls", "newton")) == "dls"
    with pytest.raises(UnknownNameError, match="unknown method 'lm', one of: dls, newton"):
        choice("lm", "method", ("dls", "newton"))


@given(batch=st.lists(st.integers(0, 3), max_size=3), n=st.integers(1, 5))
def test_array_shapes_with_batch_axes(batch: list[int], n: int) -> None:
    x = np.zeros((*batch, n))
    assert array(x, "q", (..., n)).shape == x.shape
    with pytest.raises(ConfigurationError, match=rf"q must have shape \(\.\.\., {n + 1}\), got"):
        array(x, "q", (..., n + 1))


def test_array_refuses_text_bools_nan_and_wrong_shapes() -> None:
    assert array([1, 2, 3], "v", (3,)).dtype == np.float64
    assert array(np.zeros((2, 3), np.float32), "v", (None, 3)).shape == (2, 3)
    with pytest.raises(ConfigurationError, match=r"v must have shape \(N, 3\), got \(2, 4\)"):
        array(np.zeros((2, 4)), "v", (None, 3))
    for bad in (["1", "2", "3"], [True, False, True], [1j, 0, 0], [[1], [1, 2]]):
        with pytest.raises(ConfigurationError, match="v must be real numbers"):
            array(bad, "v", (3,))
    with pytest.raises(ConfigurationError, match="v must be finite"):
        array([0.0, math.nan, 0.0], "v", (3,))
    assert math.isnan(array([math.nan], "v", finite=False)[0])


@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_pose_from_xyz_quat_matches_scipy(quat: list[float]) -> None:
    q = np.array(quat) / np.linalg.norm(quat)
    T = pose_from_xyz_quat([0.1, -0.2, 0.3, *q], "target")
    R = Rotation.from_quat(q[[1, 2, 3, 0]]).as_matrix()  # scipy is scalar-last
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0.1, -0.2, 0.3])
    np.testing.assert_allclose(T[3], [0, 0, 0, 1])


def test_quaternions_within_the_tolerance_are_normalised_others_refused() -> None:
    typed = [0.7071, 0.0, 0.7071, 0.0]  # four digits: length 0.99999
    assert np.linalg.norm(unit_quaternion(typed, "quat")) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ConfigurationError, match=r"quat, row 2: .* unit length within 0\.001, has length 2"):
        unit_quaternion([[1, 0, 0, 0], [2, 0, 0, 0]], "quat")
    assert QUAT_TOL == 1e-3
    with pytest.raises(ConfigurationError, match=r"must have shape \(\.\.\., 7\)"):
        pose_from_xyz_quat([1, 2, 3], "target")


def test_pose_from_mapping() -> None:
    T, oriented = pose_from_mapping({"xyz": [1, 2, 3], "quat_wxyz": [0, 1, 0, 0]}, "goal")
    assert oriented
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    T, oriented = pose_from_mapping({"xyz": [1, 2, 3], "rpy": [0, 0, math.pi / 2]}, "goal")
    np.testing.assert_allclose(T[:3, :3], Rotation.from_euler("z", 90, degrees=True).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])
    T, oriented = pose_from_mapping({"xyz": [1, 2, 3], "tol": 1}, "goal", extra_keys=("tol",))
    assert not oriented and np.array_equal(T[:3, :3], np.eye(3))
    for entry, message in [
        ({"xyz": [1, 2, 3], "quat": [1, 0, 0, 0]}, "goal: unknown key 'quat', one of: xyz, quat_wxyz, rpy"),
        ({"rpy": [0, 0, 0]}, "goal: missing key 'xyz'"),
        ({"xyz": [1, 2, 3], "rpy": [0, 0, 0], "quat_wxyz": [1, 0, 0, 0]}, "not both"),
        ({"xyz": [1, 2]}, r"goal, 'xyz' must have shape \(3,\)"),
        ([1, 2, 3], "goal: must be a mapping"),
    ]:
        with pytest.raises(CatalogError, match=message):
            pose_from_mapping(entry, "goal", error=CatalogError)
    with pytest.raises(ConfigurationError, match="needs an orientation"):
        pose_from_mapping({"xyz": [0, 0, 0]}, "goal", require_orientation=True)


def test_mapping() -> None:
    assert mapping({"a": 1}, "entry", ("a", "b"), required=("a",)) == {"a": 1}
    with pytest.raises(ConfigurationError, match="entry: unknown key 'c', one of: a, b"):
        mapping({"c": 1}, "entry", ("a", "b"))
    with pytest.raises(ConfigurationError, match="entry: missing key 'b'"):
        mapping({"a": 1}, "entry", ("a", "b"), required=("b",))


def test_a_bool_among_numbers_is_refused_however_nested() -> None:
    for bad in ([1, True, 2], [[0.5, 1.0], [False, 2.0]], (1, np.bool_(True))):
        with pytest.raises(ConfigurationError, match="must be real numbers"):
            array(bad, "v")
    assert array([[1, 2], [3, 4]], "v").tolist() == [[1.0, 2.0], [3.0, 4.0]]


def test_frozen_is_a_read_only_contiguous_copy() -> None:
    from modman.validate import frozen

    source = np.arange(12.0).reshape(3, 4)[:, ::2]  # not contiguous
    out = frozen(source)
    assert out.flags.c_contiguous and not out.flags.writeable and out.dtype == np.float64
    np.testing.assert_array_equal(out, source)
    source[0, 0] = -1.0  # the record does not see later changes of what it was built from
    assert out[0, 0] == 0.0 and source.flags.writeable
    ints = frozen([1, 2, 3], np.int64)
    assert ints.dtype == np.int64 and not ints.flags.writeable


from dataclasses import dataclass as _dataclass  # noqa: E402

from modman.validate import check_fields, integer_field, number_field  # noqa: E402


@_dataclass(frozen=True, slots=True, kw_only=True)
class _Options:
    step: float = number_field(1.0, low=0.0, low_open=True, high=10.0)
    count: int = integer_field(3, low=1, high=5, label="the count")
    free: object = "not declared"

    def __post_init__(self) -> None:
        check_fields(self, error=CatalogError)


def test_declared_fields_are_checked_once_and_stored_as_plain_values() -> None:
    o = _Options(step=np.float32(0.5), count=np.int16(4))
    assert type(o.step) is float and o.step == 0.5
    assert type(o.count) is int and o.count == 4
    assert _Options().step == 1.0 and _Options(free=True).free is True  # undeclared: untouched
    with pytest.raises(CatalogError, match=r"step must be a number in \(0, 10\], got 0"):
        _Options(step=0)
    with pytest.raises(CatalogError, match=r"the count must be an integer in \[1, 5\], got True"):
        _Options(count=True)
    with pytest.raises(CatalogError, match="the count must be"):
        _Options(count=2.0)
    with pytest.raises(CatalogError, match="step must be"):
        _Options(step="1")
