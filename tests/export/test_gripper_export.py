"""The gripper in the exports: URDF jaws with <mimic> (yourdfpy as the reference), MJCF jaws coupled
by an equality, driven through series springs by one actuator (MuJoCo as the reference)."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model
from modman.export import to_mjcf, to_urdf
from modman.export.mjcf import compile_mjcf

yourdfpy = pytest.importorskip("yourdfpy")
mujoco = pytest.importorskip("mujoco")

ARM = "00010-21114-00212-22214-00512-23112-00401"
HAND = "00010-00401"  # the gripper alone on the base, pointing up


def test_urdf_jaws_follow_the_driven_jaw_through_mimic() -> None:
    model = build_model(ARM)
    text = to_urdf(model)
    joints = {j.get("name"): j for j in ET.fromstring(text).findall("joint")}
    mimic = joints["m6_jaw_right"].find("mimic")
    assert mimic is not None and mimic.get("joint") == "m6_jaw_left"
    assert float(mimic.get("multiplier", "nan")) == 1.0 and float(mimic.get("offset", "nan")) == 0.0
    assert joints["m6_jaw_left"].find("mimic") is None
    robot = yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)
    # the jaw is no joint of the arm's model, but the one actuated joint of the gripper in URDF
    assert robot.actuated_joint_names == [*model.joint_names, "m6_jaw_left"]
    g = model.grippers[0].spec
    for q in (0.0, 0.013, 0.04):
        robot.update_cfg({"m6_jaw_left": q})
        T_left = robot.get_transform("m6_jaw_left", "m6_palm")
        T_right = robot.get_transform("m6_jaw_right", "m6_palm")
        np.testing.assert_allclose(T_left[:3, 3], q * np.array(g.jaws[0].axis), atol=1e-12)
        np.testing.assert_allclose(T_right[:3, 3], q * np.array(g.jaws[1].axis), atol=1e-12)
        np.testing.assert_allclose(T_left[:3, 3] + T_right[:3, 3], 0.0, atol=1e-12)  # symmetric
    # and the arm's FK through yourdfpy is unchanged by the jaws
    T_ee = robot.get_transform("ee0", "m0_plate")
    from modman.kinematics import forward_kinematics

    np.testing.assert_allclose(T_ee, forward_kinematics(model, np.zeros(6))[0], atol=1e-9)


def test_mjcf_names_and_counts() -> None:
    model = build_model(ARM)
    mj = compile_mjcf(model)
    for kind, names in (
        (mujoco.mjtObj.mjOBJ_JOINT, ["m6_jaw_left", "m6_jaw_right", "m6_gripper_drive"]),
        (mujoco.mjtObj.mjOBJ_TENDON, ["m6_jaw_left_spring", "m6_jaw_right_spring"]),
        (mujoco.mjtObj.mjOBJ_EQUALITY, ["m6_jaw_right_mimic"]),
        (mujoco.mjtObj.mjOBJ_GEOM, ["m6_jaw_left_pad", "m6_jaw_right_pad0", "m6_jaw_left_finger"]),
        (mujoco.mjtObj.mjOBJ_SITE, ["ee0"]),
    ):
        for name in names:
            assert mujoco.mj_name2id(mj, kind, name) >= 0, name
    assert mj.nu == 7 and mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, 6) == "m6_gripper"
    assert mj.tendon_stiffness[0] == 4000.0
    # an arm without a gripper: no gripper elements, MuJoCo's default contact options
    plain = to_mjcf(build_model(PAPER_6DOF))
    assert "jaw" not in plain and "elliptic" not in plain and "<tendon>" not in plain


def _hand_with_box(width: float) -> tuple[object, object]:
    """The hand pointing up, gravity off, a 0.2 kg box of the given width between the jaws."""
    spec = mujoco.MjSpec.from_string(to_mjcf(build_model(HAND), timestep=5e-4, gravity=(0.0, 0.0, 0.0)))
    body = spec.worldbody.add_body(name="box", pos=[0.0, 0.0, 0.26])
    body.add_freejoint()
    body.add_geom(
        name="box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.015, width / 2, 0.02],
    )
    body.mass, body.inertia, body.explicitinertial = 0.2, [1e-4, 1e-4, 1e-4], True
    m = spec.compile()
    return m, mujoco.MjData(m)


def test_mjcf_jaws_move_symmetrically_and_the_spring_force_is_the_contact_force() -> None:
    m, d = _hand_with_box(0.05)
    q = {n: m.joint(f"m1_{n}").qposadr[0] for n in ("jaw_left", "jaw_right", "gripper_drive")}
    for n in q:
        d.qpos[q[n]] = 0.04
    act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "m1_gripper")
    target, worst = 0.04, 0.0
    for _ in range(3000):  # close at 50 mm/s to 5 mm past the box's face
        target = max(target - 0.05 * m.opt.timestep, 0.025 - 0.005)
        d.ctrl[act] = target
        mujoco.mj_step(m, d)
        worst = max(worst, abs(d.qpos[q["jaw_left"]] - d.qpos[q["jaw_right"]]))
    assert worst < 1e-6  # the coupling holds the jaws symmetric, moving and under load
    jaw, drive = d.qpos[q["jaw_left"]], d.qpos[q["gripper_drive"]]
    assert jaw == pytest.approx(0.025, abs=5e-6)  # stopped at the box's face
    # the spring: tendon length = jaw - drive, force = k * deflection ...
    assert d.ten_length[0] == pytest.approx(jaw - drive, abs=1e-12)
    spring_force = 4000.0 * (jaw - drive)
    # ... equals the normal force MuJoCo's contacts put on the left pad (at rest)
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "box")
    left = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"m1_jaw_left_pad{i}") for i in range(6)}
    f6, normal = np.zeros(6), 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        if {c.geom1, c.geom2} & left and box in (c.geom1, c.geom2):
            mujoco.mj_contactForce(m, d, i, f6)
            normal += f6[0]
    assert spring_force > 10.0
    assert normal == pytest.approx(spring_force, rel=2e-3)


def test_a_general_coupling_rule_in_both_exports() -> None:
    """A gripper whose second jaw follows at half the travel plus 2 mm: URDF and MJCF agree."""
    import copy

    from modman.catalog import builtin_catalog, catalog_from_dict
    from tests.catalog.test_gripper_catalog import builtin_gripper_entry

    entry = copy.deepcopy(builtin_gripper_entry())
    follower = entry["gripper"]["jaws"][1]
    follower["limits"] = {"lower": 0.0, "upper": 0.03}
    follower["mimic"] = {"joint": "jaw_left", "multiplier": 0.5, "offset": 0.002}
    base = {"name": "base_link", "kind": "base", "links": ["plate"],
            "ports": [{"name": "top", "link": "plate", "xyz": [0, 0, 0.1], "rpy": [0, 0, 0]}]}  # fmt: skip
    catalog = catalog_from_dict({"schema": "modman-catalog/1", "modules": {"000": base, "004": entry}})
    model = build_model("00010-00401", catalog=catalog)
    robot = yourdfpy.URDF.load(io.StringIO(to_urdf(model)), build_scene_graph=True, load_meshes=False)
    robot.update_cfg({"m1_jaw_left": 0.02})
    assert robot.get_transform("m1_jaw_right", "m1_palm")[1, 3] == pytest.approx(-(0.5 * 0.02 + 0.002))
    m = mujoco.MjModel.from_xml_string(to_mjcf(model, timestep=5e-4))
    d = mujoco.MjData(m)
    act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "m1_gripper")
    left, right = m.joint("m1_jaw_left").qposadr[0], m.joint("m1_jaw_right").qposadr[0]
    d.qpos[right] = 0.002  # consistent with the rule at q = 0
    for target in (0.03, 0.01):
        d.ctrl[act] = target
        for _ in range(1500):
            mujoco.mj_step(m, d)
            assert abs(d.qpos[right] - (0.5 * d.qpos[left] + 0.002)) < 1e-6
        assert d.qpos[left] == pytest.approx(target, abs=1e-4)
    assert builtin_catalog()["004"].gripper is not None


def test_the_gripper_weighs_its_catalog_mass_in_both_exports() -> None:
    # the jaws (and the MJCF's drive) are bodies of their own; the palm keeps the rest
    model = build_model(HAND)
    catalog_mass = model.assembly.module(1).mass
    urdf = ET.fromstring(to_urdf(model, visuals=False))
    masses = {
        link.get("name"): float(link.find("inertial/mass").get("value"))  # type: ignore[union-attr]
        for link in urdf.iter("link")
        if link.find("inertial") is not None
    }
    base = model.links[0].name
    assert sum(m for name, m in masses.items() if name != base) == pytest.approx(catalog_mass, rel=1e-12)
    m = compile_mjcf(model)
    palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, model.links[1].name)
    assert m.body_subtreemass[palm] == pytest.approx(catalog_mass, rel=1e-12)
