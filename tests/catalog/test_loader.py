"""The catalog format: the built-in ModMan family, and clear errors for bad catalog files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from modman.catalog import Catalog, catalog_from_dict, load_catalog
from modman.errors import CatalogError, UnknownModuleError

PAPER_IDS = {"000", "001", "002", "003", "004", "005", "111", "211", "212", "221", "222", "231", "232"}


def test_builtin_catalog_holds_the_paper_family(builtin: Catalog) -> None:
    assert set(builtin) == PAPER_IDS
    kinds = {mid: spec.kind for mid, spec in builtin.items()}
    assert kinds["000"] == "base" and kinds["003"] == "link"
    assert kinds["001"] == kinds["004"] == "end_effector"
    assert len(builtin["003"].ports) == 3  # torso: base, right arm, left arm
    assert [p.name for p in builtin["003"].ports] == ["base", "right", "left"]
    assert builtin["111"].dof == 1
    assert all(builtin[f"2{s}{t}"].dof == 2 for s in "123" for t in "12")


def test_table2_values(builtin: Catalog) -> None:
    # Table 2 of the paper: weight, rated torque, speed (rpm at the link side), 19-bit encoders.
    table2 = {
        "1": ("large", "TBMS-7615A", 5.36, 93.9, 157.0, 42.26),
        "2": ("medium", "TBMS-6013A", 4.45, 41.5, 82.0, 54.2),
        "3": ("small", "RBE-01211A", 3.7, 22.3, 54.0, 103.47),
    }
    for s, (size, motor, mass, rated, peak, rpm) in table2.items():
        for t in "12":
            spec = builtin[f"2{s}{t}"]
            assert spec.mass == mass
            act = spec.actuator
            assert act is not None and spec.pid is not None
            assert (act.size, act.motor) == (size, motor)
            assert (act.rated_torque, act.peak_torque, act.rated_speed_rpm) == (rated, peak, rpm)
            assert act.gear_ratio == 100 and act.encoder_bits == 19 and act.resolution_deg == 0.002
            assert act.rated_speed == pytest.approx(rpm * 2 * math.pi / 60, rel=1e-12)
            assert not spec.extra and not act.motor_constants
            for joint in spec.joints:
                assert joint.limits.effort == rated
                assert joint.limits.velocity == pytest.approx(rpm * 2 * math.pi / 60, abs=1e-4)
    assert builtin["002"].mass == 3.88 and builtin["005"].mass == 3.4
    # the 1-DOF module's joint unit is the large one (section II-B); links carry no drive
    assert builtin["111"].actuator == builtin["211"].actuator
    assert all(builtin[m].actuator is None and builtin[m].pid is None for m in ("000", "001", "002", "005"))


def test_type_a_and_type_b_differ(builtin: Catalog) -> None:
    for size in "123":
        a, b = builtin[f"2{size}1"], builtin[f"2{size}2"]
        axes_a = [j.axis for j in a.joints]
        axes_b = [j.axis for j in b.joints]
        assert axes_a != axes_b
        for axes in (axes_a, axes_b):  # two orthogonal axes in both types
            assert abs(np.dot(*axes)) < 1e-12


def test_end_effector_tcp_points_away_from_the_arm(builtin: Catalog) -> None:
    for mid in ("001", "004"):
        spec = builtin[mid]
        assert spec.tcp is not None
        port_z = spec.ports[0].T[:3, 2]
        tcp_z = spec.tcp.T[:3, 2]
        assert port_z @ tcp_z < -0.99  # the port normal faces the arm, the tool axis away from it


def test_unknown_module_lists_valid_ids(builtin: Catalog) -> None:
    with pytest.raises(UnknownModuleError, match=r"unknown module ID '999'.*000, 001"):
        builtin["999"]


def test_revolute_without_limits_gets_pi() -> None:
    cat = catalog_from_dict(
        {
            "schema": "modman-catalog/1",
            "modules": {
                "500": {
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
                        }
                    ],
                    "ports": [
                        {"name": "p0", "link": "a", "xyz": [0, 0, 0], "rpy": [0, 0, 0]},
                        {"name": "p1", "link": "b", "xyz": [0, 0, 1], "rpy": [0, 0, 0]},
                    ],
                }
            },
        }
    )
    lim = cat["500"].joints[0].limits
    assert (lim.lower, lim.upper) == (-math.pi, math.pi)


GOOD = """\
schema: modman-catalog/1
modules:
  "500":
    name: j
    kind: joint
    links: [a, b]
    joints:
      - {name: q, type: revolute, parent: a, child: b, axis: [0, 0, 1], point: [0, 0, 0]}
    ports:
      - {name: p0, link: a, xyz: [0, 0, 0], rpy: [0, 0, 0]}
      - {name: p1, link: b, xyz: [0, 0, 1], rpy: [0, 0, 0]}
"""


def test_good_fixture_loads(tmp_path: Path) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(GOOD)
    assert load_catalog(path)["500"].dof == 1


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('"500":', "500:", r"module ID 500 must be a quoted three-digit string"),
        ('"500":', "002:", r"module ID 2 must be a quoted three-digit string"),
        ('"500":', '"50":', r"module ID '50' must be exactly three digits"),
        (
            "parent: a, child: b",
            "parent: a, child: c",
            r"module '500', joint 'q': unknown link 'c' in 'child'",
        ),
        ("parent: a, child: b", "parent: b, child: a", r"module '500', joint 'q'.*root link"),
        ("axis: [0, 0, 1]", "axis: [0, 0, 2]", r"module '500', joint 'q': 'axis' must be unit length"),
        ("type: revolute", "type: prismatic", r"module '500', joint 'q': a prismatic joint takes no 'point'"),
        ("type: revolute", "type: spherical", r"joint 'q': 'type' 'spherical' is not one of"),
        ("    kind: joint\n", "", r"module '500': missing key 'kind'"),
        (
            "{name: p0, link: a, xyz: [0, 0, 0], rpy: [0, 0, 0]}",
            "{name: p0, link: a, xyz: [0, 0, 0]}",
            r"module '500', port 0: missing key 'rpy'",
        ),
        ("{name: p0, link: a,", "{name: p0, link: z,", r"module '500', frame 'p0': unknown link 'z'"),
        ("kind: joint", "kind: end_effector", r"module '500': an end effector has exactly one port"),
        ("kind: joint", "kind: gadget", r"module '500': 'kind' 'gadget' is not one of"),
        ("xyz: [0, 0, 1]", "xyz: [0, 0]", r"module '500', port 1: 'xyz' must be a list of 3 numbers"),
        ("xyz: [0, 0, 1]", "xyz: [0, 0, x]", r"module '500', port 1: 'xyz' must be a finite number"),
        ("schema: modman-catalog/1", "schema: other/2", r"unsupported 'schema' 'other/2'"),
        ("point: [0, 0, 0]}", "point: [0, 0, 0], lmits: {}}", r"joint 'q': unknown key 'lmits'"),
        ("links: [a, b]", "links: [a, b, b]", r"module '500': 'links' names 'b' more than once"),
        ("links: [a, b]", "links: [a, b, c]", r"module '500': link 'c' is the child of no joint"),
        ("modules:", "modules: [", r"not valid YAML"),
        ("xyz: [0, 0, 1]", "xyz: [0, 0, 1" + "0" * 400 + "]", r"port 1: 'xyz' must be a finite number"),
        ("modules:", "deep: " + "[" * 20000 + "]" * 20000 + "\nmodules:", r"not valid YAML"),
    ],
)
def test_bad_catalog_is_named(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert old in GOOD
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(CatalogError, match=message) as info:
        load_catalog(path)
    assert "\n" not in str(info.value)
    assert str(info.value).startswith("bad.yaml")


def test_duplicate_module_id(tmp_path: Path) -> None:
    body = GOOD.split("modules:\n", 1)[1]
    path = tmp_path / "dup.yaml"
    path.write_text(GOOD + body)
    with pytest.raises(CatalogError, match=r"duplicate key '500'"):
        load_catalog(path)


def test_joint_graph_must_be_a_tree(tmp_path: Path) -> None:
    text = GOOD.replace("links: [a, b]", "links: [a, b, c]").replace(
        "      - {name: q, type: revolute, parent: a, child: b, axis: [0, 0, 1], point: [0, 0, 0]}\n",
        "      - {name: q, type: revolute, parent: a, child: b, axis: [0, 0, 1], point: [0, 0, 0]}\n"
        "      - {name: r, type: revolute, parent: c, child: b, axis: [0, 0, 1], point: [0, 0, 0]}\n",
    )
    path = tmp_path / "graph.yaml"
    path.write_text(text)
    with pytest.raises(CatalogError, match=r"link 'b' is the child of two joints"):
        load_catalog(path)


def test_cycle_is_rejected(tmp_path: Path) -> None:
    text = GOOD.replace("links: [a, b]", "links: [a, b, c]").replace(
        "      - {name: q, type: revolute, parent: a, child: b, axis: [0, 0, 1], point: [0, 0, 0]}\n",
        "      - {name: q, type: revolute, parent: c, child: b, axis: [0, 0, 1], point: [0, 0, 0]}\n"
        "      - {name: r, type: revolute, parent: b, child: c, axis: [0, 0, 1], point: [0, 0, 0]}\n",
    )
    path = tmp_path / "cycle.yaml"
    path.write_text(text)
    with pytest.raises(CatalogError, match=r"cycle"):
        load_catalog(path)


def test_port_count_limits(tmp_path: Path) -> None:
    port = "      - {name: pX, link: a, xyz: [0, 0, 0], rpy: [0, 0, 0]}\n"
    extra = "".join(port.replace("pX", f"p{k}") for k in range(2, 4))
    path = tmp_path / "ports.yaml"
    path.write_text(GOOD + extra)
    with pytest.raises(CatalogError, match=r"at most 3 ports"):
        load_catalog(path)


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(CatalogError, match=r"catalog .*missing.yaml. does not exist"):
        load_catalog(tmp_path / "missing.yaml")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CatalogError):
        load_catalog(binary)
