"""The gripper module 004 in the catalog: coupled jaws (mimic), spring, sensor; bad gripper entries."""

from __future__ import annotations

import copy
from importlib import resources
from typing import Any

import numpy as np
import pytest
import yaml

from modman import build_model
from modman.catalog import Catalog, catalog_from_dict
from modman.errors import CatalogError
from modman.ik import solve
from modman.kinematics import forward_kinematics

ARM_WITH_GRIPPER = "00010-21114-00212-22214-00512-23112-00401"


def builtin_gripper_entry() -> dict[str, Any]:
    text = resources.files("modman.catalog").joinpath("modman.yaml").read_text(encoding="utf-8")
    entry: dict[str, Any] = yaml.safe_load(text)["modules"]["004"]
    return entry


def catalog_with(entry: dict[str, Any]) -> Catalog:
    return catalog_from_dict({"schema": "modman-catalog/1", "modules": {"004": entry}}, source="g.yaml")


def test_gripper_has_two_coupled_jaws(builtin: Catalog) -> None:
    spec = builtin["004"]
    g = spec.gripper
    assert g is not None and spec.dof == 0  # the jaws are not joints of the arm's model
    assert [j.name for j in g.jaws] == ["jaw_left", "jaw_right"]
    assert g.driven.name == "jaw_left" and g.driven.mimic is None
    mimic = g.jaws[1].mimic
    assert mimic is not None and (mimic.joint, mimic.multiplier, mimic.offset) == ("jaw_left", 1.0, 0.0)
    assert g.jaws[0].axis == (0.0, 1.0, 0.0) and g.jaws[1].axis == (0.0, -1.0, 0.0)
    # opening = the two travels: 2 q for a symmetric pair; 0 .. 80 mm (our estimate)
    assert g.width(0.0125) == pytest.approx(0.025, abs=1e-15)
    assert g.width(g.driven.limits.upper) == pytest.approx(0.08)
    assert g.speed == 0.05 and g.max_force == 40.0 and g.stiffness == 4000.0
    assert g.width_range == (0.0, pytest.approx(0.08))
    assert g.travel_for(0.05) == pytest.approx(0.025, abs=1e-15)  # half the opening per jaw
    # the grasp centre is the TCP
    assert spec.tcp is not None and g.center == spec.tcp.xyz


def test_jaw_boxes_put_the_pad_faces_at_the_centre(builtin: Catalog) -> None:
    g = builtin["004"].gripper
    assert g is not None
    c = np.array(g.center)
    for jaw in range(2):
        a = np.array(g.jaws[jaw].axis)
        (_, T_pad, half_pad), (_, T_finger, half_finger) = g.jaw_boxes(jaw)
        assert np.isclose(np.linalg.det(T_pad[:3, :3]), 1.0)
        # the pad box's local y is the opening axis: its inner face (-y side) lies at the centre
        np.testing.assert_allclose(T_pad[:3, 1], a, atol=1e-15)
        np.testing.assert_allclose(T_pad[:3, 3] - half_pad[1] * T_pad[:3, 1], c, atol=1e-15)
        # the finger is behind the pad and reaches down to the palm's face
        assert (T_finger[:3, 3] - c) @ a == pytest.approx(2 * half_pad[1] + half_finger[1])
        assert T_finger[2, 3] - half_finger[2] == pytest.approx(g.finger_base)
        # the contact spheres touch the pad face plane from behind it
        for p in g.pad_contacts(jaw):
            assert (p - c) @ a == pytest.approx(g.pad_half_size[1])


def test_the_arm_keeps_its_dof_and_ik(builtin: Catalog) -> None:
    model = build_model(ARM_WITH_GRIPPER)
    assert model.dof == 6 and not any("jaw" in n for n in model.joint_names)
    (grip,) = model.grippers
    assert (grip.instance, grip.prefix, grip.ee) == (6, "m6", 0)
    assert model.links[grip.node].name == "m6_palm"
    assert grip.joint_name(1) == "m6_jaw_right" and grip.actuator_name == "m6_gripper"
    q = np.array([0.3, 0.5, -0.2, 0.9, 0.1, 0.4])
    res = solve(model, forward_kinematics(model, q)[0])
    assert res.success
    assert build_model("00010-21114-00212-22214-00512-23112-00101").grippers == ()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda g: g["jaws"][1]["mimic"].update(joint="jaw_x"),
            r"jaw 'jaw_right', mimic: 'joint' 'jaw_x' must be",
        ),
        (lambda g: g["jaws"][1].update(mimic=None, limits=g["jaws"][0]["limits"]), r"exactly one .* found 2"),
        (lambda g: g["jaws"][1]["mimic"].update(multiplier=0.0), r"'multiplier' must not be 0"),
        (lambda g: g["jaws"][1]["mimic"].update(offset=0.01), r"outside its limits \[0, 0.04\]"),
        (lambda g: g["jaws"][0].update(axis=[0.0, 2.0, 0.0]), r"'axis' must be unit length"),
        (lambda g: g["jaws"][0].update(axis=[0.0, 0.0, 1.0]), r"perpendicular to the module's z"),
        (lambda g: g["jaws"][0]["limits"].pop("effort"), r"driven jaw .* needs 'velocity' and 'effort'"),
        (lambda g: g.update(link="hand"), r"gripper: unknown link 'hand'"),
        (lambda g: g.update(colour="red"), r"colour"),
        (lambda g: g["spring"].update(stiffness=-1.0), r"stiffness"),
        (lambda g: g["pad"].update(condim=2), r"'condim' must be 1, 3, 4 or 6"),
        (lambda g: g.update(jaws=g["jaws"][:1]), r"at least two jaws"),
    ],
)
def test_bad_gripper_entries_name_file_module_and_key(edit: Any, message: str) -> None:
    entry = copy.deepcopy(builtin_gripper_entry())
    edit(entry["gripper"])
    with pytest.raises(CatalogError, match=message) as info:
        catalog_with(entry)
    assert str(info.value).startswith("g.yaml") and "'004'" in str(info.value)
    assert "\n" not in str(info.value)


def test_the_builtin_entry_alone_loads() -> None:
    spec = catalog_with(copy.deepcopy(builtin_gripper_entry()))["004"]
    assert spec.gripper is not None and spec.gripper.contact.condim == 4
