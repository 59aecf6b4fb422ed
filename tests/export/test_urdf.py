"""URDF export checked with independent libraries: pinocchio, yourdfpy, MuJoCo."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from modman.catalog import builtin_catalog, load_catalog
from modman.export import to_urdf
from modman.model import Model
from tests.strategies import assemblies
from tests.test_assembly import DUAL

pin = pytest.importorskip("pinocchio")
yourdfpy = pytest.importorskip("yourdfpy")
mujoco = pytest.importorskip("mujoco")

DATA = Path(__file__).parent.parent / "data"
TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")


def check_against_pinocchio_and_yourdfpy(model: Model, path: Path, samples: int = 5, seed: int = 0) -> None:
    path.write_text(to_urdf(model))
    pm = pin.buildModelFromUrdf(str(path))
    pdata = pm.createData()
    robot = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    jaws = [g.joint_name(i) for g in model.grippers for i in range(len(g.spec.jaws))]  # not model joints
    movable = [pm.names[i] for i in range(1, pm.njoints) if pm.names[i] not in jaws]
    assert sorted([pm.names[i] for i in range(1, pm.njoints)]) == sorted([*model.joint_names, *jaws])
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        q = rng.uniform(model.lower, model.upper)
        T = forward_kinematics(model, q)
        q_pin = np.zeros(pm.nq)
        for name in movable:
            q_pin[pm.joints[pm.getJointId(name)].idx_q] = q[model.joint_names.index(name)]
        pin.framesForwardKinematics(pm, pdata, q_pin)
        robot.update_cfg({name: q[k] for k, name in enumerate(model.joint_names)})
        for e, ee in enumerate(model.end_effectors):
            np.testing.assert_allclose(pdata.oMf[pm.getFrameId(ee)].homogeneous, T[e], atol=1e-9)
            np.testing.assert_allclose(robot.get_transform(ee), T[e], atol=1e-9)


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF, DUAL])
def test_builtin_arms(codes: str, tmp_path: Path) -> None:
    model = build_model(codes)
    check_against_pinocchio_and_yourdfpy(model, tmp_path / "robot.urdf", samples=20)


@given(data=st.data())
@settings(max_examples=25)
def test_random_assemblies(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    catalog = data.draw(st.sampled_from([TEST_CATALOG, builtin_catalog()]))
    model = build_model(data.draw(assemblies(catalog, max_modules=7)))
    check_against_pinocchio_and_yourdfpy(model, tmp_path_factory.mktemp("urdf") / "r.urdf", samples=3)


def test_joint_names_order_types_and_limits() -> None:
    model = build_model("90020-90511-90801", catalog=TEST_CATALOG)  # j2 is off-branch
    root = ET.fromstring(to_urdf(model))
    joints = root.findall("joint")
    movable = [j for j in joints if j.get("type") != "fixed"]
    assert [j.get("name") for j in movable] == list(model.joint_names)
    assert {j.get("type") for j in movable} == {"revolute"}
    assert "continuous" not in {j.get("type") for j in joints}
    fixed_names = {j.get("name") for j in joints if j.get("type") == "fixed"}
    assert "m1_j2" in fixed_names and "ee0_fixed" in fixed_names
    for j, info in zip(movable, model.joints, strict=True):
        limit = j.find("limit")
        assert limit is not None
        assert float(limit.get("lower", "nan")) == info.limits.lower
        assert float(limit.get("upper", "nan")) == info.limits.upper
    links = {link.get("name") for link in root.findall("link")}
    assert {"ee0"} <= links
    for link in root.findall("link"):
        if link.get("name", "").startswith("m"):
            mass = link.find("inertial/mass")
            assert mass is not None and float(mass.get("value", "0")) > 0


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF, DUAL])
def test_compiles_in_mujoco(codes: str, tmp_path: Path) -> None:
    model = build_model(codes)
    path = tmp_path / "robot.urdf"
    path.write_text(to_urdf(model))
    mj = mujoco.MjModel.from_xml_path(str(path))
    assert mj.nq == model.dof
    data = mujoco.MjData(mj)
    mujoco.mj_step(mj, data)
