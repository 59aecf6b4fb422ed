"""The single-configuration fast path and ``out=``: same numbers as the numpy reference, every
input the general path takes, the general path's errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import modman.kinematics as kin
from modman import PAPER_7DOF, build_model, fk_and_jacobian, forward_kinematics
from modman.catalog import builtin_catalog
from modman.errors import ConfigurationError
from modman.kinematics import reference, single
from tests.strategies import assemblies

MODEL = build_model(PAPER_7DOF)


@given(data=st.data())
@settings(max_examples=40)
def test_single_calls_match_the_numpy_reference(data: st.DataObject) -> None:
    model = build_model(data.draw(assemblies(builtin_catalog(), max_modules=8)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    q = rng.uniform(model.lower, model.upper)
    T_ref = reference.ee_poses(model, q[None])[0]
    np.testing.assert_allclose(forward_kinematics(model, q), T_ref, atol=1e-12)
    for frame in ("space", "body"):
        T_ref, J_ref = reference.jacobians(model, q[None], frame)
        T, J = fk_and_jacobian(model, q, frame=frame)  # type: ignore[arg-type]
        np.testing.assert_allclose(T, T_ref[0], atol=1e-12)
        np.testing.assert_allclose(J, J_ref[0], atol=1e-12)


def test_the_tree_fits_the_eagerly_compiled_types() -> None:
    # A TypeError here means every single call silently takes the slow general path.
    t = MODEL.tree
    T, J = np.empty((1, 4, 4)), np.empty((1, 6, 7))
    q = np.full(7, 0.1)
    assert single.fk_one(q, t.idx, t.Cs, T) == 0
    assert single.fk_jac_one(q, t.idx, t.Cs, 2, T, J) == 0
    assert single.NON_FINITE == kin._NON_FINITE
    assert single.fk_one(np.full(7, np.nan), t.idx, t.Cs, T) == single.NON_FINITE
    assert single.fk_one(np.zeros(6), t.idx, t.Cs, T) == single.BAD_SIZE


@pytest.mark.parametrize(
    "q",
    [
        [0.1] * 7,
        np.full(7, 0.1, dtype=np.float32),
        np.arange(7),  # integers
        np.linspace(-1.0, 1.0, 14)[::2],  # not contiguous (distinct values: a stride error shows)
        np.linspace(-1.0, 1.0, 14)[::-2],  # negative stride
        np.linspace(-1.0, 1.0, 7).astype(">f8"),  # float64, but not the native byte order
        np.full((1, 7), 0.1)[0],
    ],
    ids=["list", "float32", "int", "strided", "reversed", "big-endian", "row"],
)
def test_every_input_of_the_general_path_gives_the_same_answer(q: object) -> None:
    q64 = np.array(q, dtype=np.float64)
    ro = q64.copy()
    ro.flags.writeable = False
    T_ref, J_ref = reference.jacobians(MODEL, q64[None], "body")
    for arg in (q, ro):
        np.testing.assert_allclose(forward_kinematics(MODEL, arg), T_ref[0], atol=1e-12)
        T, J = fk_and_jacobian(MODEL, arg, frame="body")
        np.testing.assert_allclose(T, T_ref[0], atol=1e-12)
        np.testing.assert_allclose(J, J_ref[0], atol=1e-12)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("lead", [(), (3,), (2, 2)])
def test_out_is_written_in_place_and_returned(backend: str, lead: tuple[int, ...]) -> None:
    q = np.random.default_rng(1).uniform(MODEL.lower, MODEL.upper, size=(*lead, 7))
    T_ref, J_ref = reference.jacobians(MODEL, q.reshape(-1, 7), "space")
    T_out = np.full((*lead, 1, 4, 4), np.nan)
    assert forward_kinematics(MODEL, q, out=T_out, backend=backend) is T_out  # type: ignore[arg-type]
    np.testing.assert_allclose(T_out.reshape(T_ref.shape), T_ref, atol=1e-12)
    T_out[...] = np.nan
    J_out = np.full((*lead, 1, 6, 7), np.nan)
    T, J = fk_and_jacobian(MODEL, q, out=(T_out, J_out), backend=backend)  # type: ignore[arg-type]
    assert T is T_out and J is J_out
    np.testing.assert_allclose(T_out.reshape(T_ref.shape), T_ref, atol=1e-12)
    np.testing.assert_allclose(J_out.reshape(J_ref.shape), J_ref, atol=1e-12)


@pytest.mark.parametrize(
    ("out", "message"),
    [
        (np.zeros((2, 4, 4)), r"shape \(1, 4, 4\), got a float64 array of shape \(2, 4, 4\)"),
        (np.zeros((1, 4, 4), dtype=np.float32), "got a float32 array"),
        (np.zeros((4, 4, 1)).T, "not C-contiguous"),
        ("T", "got str"),
    ],
)
def test_a_wrong_out_is_named(out: object, message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        forward_kinematics(MODEL, np.zeros(7), out=out)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=message):
        fk_and_jacobian(MODEL, np.zeros(7), out=(out, np.zeros((1, 6, 7))))  # type: ignore[arg-type]


def test_read_only_out_and_bad_pairs_are_refused() -> None:
    T = np.zeros((1, 4, 4))
    T.flags.writeable = False
    with pytest.raises(ConfigurationError, match="read-only"):
        forward_kinematics(MODEL, np.zeros(7), out=T)
    with pytest.raises(ConfigurationError, match=r"tuple \(T, J\) of two arrays, got a tuple of 1"):
        fk_and_jacobian(MODEL, np.zeros(7), out=(np.zeros((1, 4, 4)),))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="got ndarray"):
        fk_and_jacobian(MODEL, np.zeros(7), out=np.zeros((1, 4, 4)))  # type: ignore[arg-type]


def test_an_out_of_the_kernels_layout_but_a_wrong_shape_is_named_and_left_as_it_was() -> None:
    # float64, 3-D, C-contiguous and writeable: the direct entry point takes it and the kernel
    # refuses its shape before writing anything
    T, J = np.full((1, 4, 4), 7.0), np.full((1, 6, 6), 7.0)
    with pytest.raises(ConfigurationError, match=r"out\[1\] \(Jacobians\) must be .* shape \(1, 6, 7\)"):
        fk_and_jacobian(MODEL, np.zeros(7), out=(T, J))
    with pytest.raises(ConfigurationError, match=r"shape \(1, 4, 4\), got a float64 array of shape \(4, 4\)"):
        forward_kinematics(MODEL, np.zeros(7), out=np.zeros((4, 4)))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="finite"):
        forward_kinematics(MODEL, np.array([0.0] * 6 + [np.nan]), out=T)
    with pytest.raises(ConfigurationError, match="finite"):
        fk_and_jacobian(MODEL, np.array([np.inf] + [0.0] * 6), out=(T, np.full((1, 6, 7), 7.0)))
    assert (T == 7.0).all() and (J == 7.0).all()


@pytest.mark.parametrize(
    ("q", "message"),
    [
        (np.zeros(6), "expected 7 joint values"),
        (np.array([0.0] * 6 + [np.nan]), "finite"),
        (np.array([0.0] * 6 + [np.inf]), "finite"),
        ("abc", "real numbers"),
    ],
)
def test_bad_single_configurations_fail_as_on_the_general_path(q: object, message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        forward_kinematics(MODEL, q)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=message):
        fk_and_jacobian(MODEL, q)  # type: ignore[arg-type]
