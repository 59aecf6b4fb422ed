"""Typed module data (actuator, PID) checked when the catalog loads, and the one fallback rule."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modman import build_model
from modman.catalog import (
    FALLBACK_PEAK_RATIO,
    ActuatorSpec,
    Catalog,
    PIDSpec,
    catalog_from_dict,
    joint_rating,
    load_catalog,
)
from modman.control import ActuatorModel, Encoder, PIDGains, design_gains
from modman.errors import CatalogError
from modman.export.mjcf import to_mjcf
from modman.statics import torque_ratings
from tests.conftest import DATA


def module(**extra: Any) -> dict[str, Any]:
    """A one-joint module (effort 10 Nm, velocity 2 rad/s) with ``extra`` module keys."""
    return {
        "name": "j",
        "kind": "joint",
        "links": ["a", "b"],
        "joints": [
            {
                "name": "q",
                "type": "revolute",
                "parent": "a",
                "child": "b",
                "axis": [0, 0, 1],
                "point": [0, 0, 0],
                "limits": {"lower": -1, "upper": 1, "velocity": 2.0, "effort": 10.0},
            }
        ],
        "ports": [
            {"name": "p0", "link": "a", "xyz": [0, 0, 0], "rpy": [math.pi, 0, 0]},
            {"name": "p1", "link": "b", "xyz": [0, 0, 0.1], "rpy": [0, 0, 0]},
        ],
        **extra,
    }


BASE = {
    "name": "b",
    "kind": "base",
    "links": ["p"],
    "ports": [{"name": "t", "link": "p", "xyz": [0, 0, 0.1], "rpy": [0, 0, 0]}],
}
TIP = {
    "name": "e",
    "kind": "end_effector",
    "links": ["t"],
    "ports": [{"name": "m", "link": "t", "xyz": [0, 0, 0], "rpy": [math.pi, 0, 0]}],
}


def catalog(**extra: Any) -> Catalog:
    return catalog_from_dict(
        {"schema": "modman-catalog/1", "modules": {"000": BASE, "001": TIP, "500": module(**extra)}},
        source="c.yaml",
    )


def test_actuator_defaults_and_overrides() -> None:
    spec = catalog(actuator={"rated_torque": 12, "rated_speed_rpm": 60, "rotor_inertia": 0})["500"]
    act = spec.actuator
    assert act == ActuatorSpec(
        size="generic",
        rated_torque=12.0,
        peak_torque=12.0,
        rated_speed_rpm=60.0,
        motor_constants={"rotor_inertia": 0.0},
    )
    assert act.rated_speed == pytest.approx(2 * math.pi)  # 60 rpm is one turn per second
    assert spec.pid is None and not spec.extra


def test_pid_and_free_form_extra_are_kept() -> None:
    spec = catalog(
        pid={"kp": 1, "ki": 2.5, "kd": 0, "i_limit": 1, "d_cutoff_hz": 30},
        extra={"colour": "red", "part": [1, 2]},
    )["500"]
    assert spec.pid == PIDSpec(kp=1.0, ki=2.5, kd=0.0, i_limit=1.0, d_cutoff_hz=30.0)
    assert dict(spec.extra) == {"colour": "red", "part": [1, 2]}
    model = build_model(
        "00010-50011-00101",
        catalog=catalog(pid={"kp": 1, "ki": 2.5, "kd": 0, "i_limit": 1, "d_cutoff_hz": 30}),
    )
    g = PIDGains.for_model(model)
    assert (g.kp.tolist(), g.ki.tolist(), g.kd.tolist(), g.i_limit.tolist(), g.d_cutoff_hz.tolist()) == (
        [1.0],
        [2.5],
        [0.0],
        [1.0],
        [30.0],
    )


@pytest.mark.parametrize(
    ("key", "entry", "message"),
    [
        ("pid", {"kp": 1.0, "ki": 1.0}, r"module '500', pid: missing key 'kd'"),
        (
            "pid",
            {"kp": 1, "ki": 1, "kd": 1, "i_limit": 2, "d_cutoff_hz": 5},
            r"pid: 'i_limit' must be a number in \[0, 1\], got 2",
        ),
        (
            "pid",
            {"kp": -1, "ki": 1, "kd": 1, "i_limit": 0, "d_cutoff_hz": 5},
            r"pid: 'kp' must be a non-negative number, got -1",
        ),
        (
            "pid",
            {"kp": 1, "ki": 1, "kd": 1, "i_limit": 0, "d_cutoff_hz": 0},
            r"pid: 'd_cutoff_hz' must be a positive number",
        ),
        (
            "pid",
            {"kp": True, "ki": 1, "kd": 1, "i_limit": 0, "d_cutoff_hz": 1},
            r"pid: 'kp' must be .*, got True",
        ),
        (
            "pid",
            {"kp": "1", "ki": 1, "kd": 1, "i_limit": 0, "d_cutoff_hz": 1},
            r"pid: 'kp' must be .*, got '1'",
        ),
        (
            "pid",
            {"kp": 1, "ki": 1, "kd": 1, "i_limit": 0, "d_cutoff_hz": 1, "kf": 1},
            r"pid: unknown key 'kf', one of: kp",
        ),
        ("pid", [1, 2], r"module '500': 'pid' must be a mapping with keys kp, ki, kd, i_limit, d_cutoff_hz"),
        ("actuator", {"rated_torque": 10}, r"module '500', actuator: missing key 'rated_speed_rpm'"),
        (
            "actuator",
            {"rated_torque": 10, "rated_speed_rpm": 1, "peak_torque": 5},
            r"'peak_torque' 5 is below 'rated_torque' 10",
        ),
        (
            "actuator",
            {"rated_torque": math.nan, "rated_speed_rpm": 1},
            r"actuator: 'rated_torque' must be a positive number, got nan",
        ),
        (
            "actuator",
            {"rated_torque": 10**400, "rated_speed_rpm": 1},
            r"'rated_torque' must be a positive number, got an integer of",
        ),
        (
            "actuator",
            {"rated_torque": 1, "rated_speed_rpm": 1, "encoder_bits": 19.0},
            r"'encoder_bits' must be an integer in \[1, 64\], got 19.0",
        ),
        (
            "actuator",
            {"rated_torque": 1, "rated_speed_rpm": 1, "resistance": 0},
            r"'resistance' must be a positive number, got 0",
        ),
        ("actuater", {}, r"module '500': unknown key 'actuater', one of: .*actuator"),
    ],
)
def test_bad_module_data_fails_at_load_naming_module_and_key(key: str, entry: object, message: str) -> None:
    with pytest.raises(CatalogError, match=message) as info:
        catalog(**{key: entry})
    assert str(info.value).startswith("c.yaml, module '500'")
    assert "\n" not in str(info.value)


NUMPY_NUMBERS = st.one_of(
    st.floats(-10, 10).map(np.float64),
    st.floats(-10, 10, width=32).map(np.float32),
    st.integers(-10, 10).map(np.int64),
    st.integers(-10, 10).map(np.int32),
    st.integers(-10, 10),
    st.floats(-10, 10),
)


@given(x=NUMPY_NUMBERS, y=NUMPY_NUMBERS)
def test_numpy_numbers_are_numbers(x: Any, y: Any) -> None:
    spec = catalog_from_dict(
        {
            "schema": "modman-catalog/1",
            "modules": {
                "500": {
                    **module(),
                    "ports": [
                        {"name": "p0", "link": "a", "xyz": [x, y, 0], "rpy": [0, 0, 0]},
                        {"name": "p1", "link": "b", "xyz": [0, 0, 0], "rpy": [0, 0, 0]},
                    ],
                }
            },
        }
    )["500"]
    assert spec.ports[0].xyz == (float(x), float(y), 0.0)
    assert spec.ports[0].T[0, 3] == float(x)


@given(
    bad=st.one_of(
        st.booleans(),
        st.just(np.bool_(True)),
        st.text(max_size=3),
        st.just(math.inf),
        st.just(-math.nan),
        st.none(),
        st.just(1j),
    )
)
def test_bools_text_and_non_finite_values_are_not_numbers(bad: Any) -> None:
    ports = [
        {"name": "p0", "link": "a", "xyz": [0, bad, 0], "rpy": [0, 0, 0]},
        {"name": "p1", "link": "b", "xyz": [0, 0, 0], "rpy": [0, 0, 0]},
    ]
    with pytest.raises(
        CatalogError, match=r"^x.yaml, module '500', port 0: 'xyz' must be a finite number, got "
    ) as info:
        catalog_from_dict(
            {"schema": "modman-catalog/1", "modules": {"500": {**module(), "ports": ports}}}, source="x.yaml"
        )
    assert "\n" not in str(info.value)


# --- the one fallback rule ---------------------------------------------------------------------


def test_rating_from_the_actuator_data(builtin: Catalog) -> None:
    spec = builtin["222"]  # Table 2, medium: 41.5 Nm rated, 82 Nm peak, 54.2 rpm
    for j in range(2):
        r = joint_rating(spec, j)
        assert (r.rated_torque, r.peak_torque) == (41.5, 82.0)
        assert r.rated_speed == pytest.approx(54.2 * 2 * math.pi / 60, rel=1e-12)
        assert r.actuator is spec.actuator


def test_rating_without_actuator_data() -> None:
    spec = catalog()["500"]  # effort 10, velocity 2
    assert FALLBACK_PEAK_RATIO == 2.0
    r = joint_rating(spec, 0)
    assert (r.rated_torque, r.peak_torque, r.rated_speed, r.actuator) == (10.0, 20.0, 2.0, None)
    bare = module()
    bare["joints"][0]["limits"] = {"lower": -1, "upper": 1}
    cat = catalog_from_dict({"schema": "modman-catalog/1", "modules": {"500": bare}})
    r = joint_rating(cat["500"], 0)
    assert (r.rated_torque, r.peak_torque, r.rated_speed) == (math.inf, math.inf, None)


def _ctrlrange(xml: str) -> list[float]:
    motors = ET.fromstring(xml).iter("motor")
    return [float(m.get("ctrlrange", "nan").split()[1]) for m in motors]


def test_every_consumer_reads_the_same_peak_without_actuator_data() -> None:
    """Statics, the actuator model and the MJCF export agree: peak = 2 x effort (the YAML's)."""
    test_catalog = load_catalog(DATA / "test_catalog.yaml")
    model = build_model("91010-91112", catalog=test_catalog)
    text = (DATA / "test_catalog.yaml").read_text()
    efforts = [
        float(e)
        for e in re.findall(r"name: planar_2r.*?effort: ([0-9.]+).*?effort: ([0-9.]+)", text, re.S)[0]
    ]
    expected = [2.0 * e for e in efforts]
    rated, peak = torque_ratings(model)
    np.testing.assert_array_equal(rated, efforts)
    np.testing.assert_array_equal(peak, expected)
    np.testing.assert_allclose(ActuatorModel.for_model(model).peak_torque, expected, rtol=1e-12)
    assert _ctrlrange(to_mjcf(model)) == pytest.approx(expected, rel=1e-12)


def test_every_consumer_reads_table2(builtin: Catalog) -> None:
    model = build_model("00010-22214-00101", catalog=builtin)  # one medium type-B module
    rated, peak = torque_ratings(model)
    assert rated.tolist() == [41.5, 41.5] and peak.tolist() == [82.0, 82.0]
    assert _ctrlrange(to_mjcf(model)) == [82.0, 82.0]
    act = ActuatorModel.for_model(model)
    assert [p.size for p in act.params] == ["medium", "medium"]
    np.testing.assert_allclose(act.rated_speed, 54.2 * 2 * math.pi / 60, rtol=1e-12)
    enc = Encoder.for_model(model, resolution="bits")
    np.testing.assert_allclose(enc.resolution, 2 * math.pi / 2**19, rtol=1e-15)
    np.testing.assert_allclose(Encoder.for_model(model).resolution, math.radians(0.002), rtol=1e-15)
    g = PIDGains.for_model(model)
    assert g.kp.tolist() == [17.0, 17.0] and g.d_cutoff_hz.tolist() == [50.0, 50.0]


def test_modules_without_pid_get_designed_gains() -> None:
    model = build_model("00010-50011-00101", catalog=catalog())
    g = PIDGains.for_model(model)
    want = design_gains(ActuatorModel.for_model(model).params[0])
    assert g.kp.tolist() == [want["kp"]] and g.ki.tolist() == [want["ki"]]


LEAVES = st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4)
TREES = st.recursive(
    LEAVES,
    lambda c: (
        st.lists(c, max_size=3)
        | st.dictionaries(st.sampled_from(["name", "kind", "xyz", 1, "pid"]), c, max_size=3)
    ),
    max_leaves=10,
)


@given(
    entry=st.fixed_dictionaries(
        {},
        optional={
            k: TREES
            for k in ("name", "kind", "links", "joints", "ports", "tcp", "geometry", "actuator", "pid", 7)
        },
    )
)
def test_any_module_entry_loads_or_raises_one_line_catalog_errors(entry: dict[Any, Any]) -> None:
    try:
        catalog_from_dict({"schema": "modman-catalog/1", "modules": {"500": entry}}, source="f.yaml")
    except CatalogError as exc:
        assert str(exc).startswith("f.yaml, module '500'") and "\n" not in str(exc)
