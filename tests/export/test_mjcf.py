"""MJCF export checked with MuJoCo itself and against pinocchio on the exported URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from modman.catalog import builtin_catalog, load_catalog
from modman.errors import ConfigurationError, UnknownNameError
from modman.export import to_urdf
from modman.export.mjcf import compile_mjcf, joint_addresses, to_mjcf, write_mjcf
from modman.model import Model
from tests.strategies import assemblies
from tests.test_assembly import DUAL

mujoco = pytest.importorskip("mujoco")
pin = pytest.importorskip("pinocchio")

DATA = Path(__file__).parent.parent / "data"
TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")


def mujoco_site_poses(model: Model, mj: Any, q: np.ndarray) -> np.ndarray:
    data = mujoco.MjData(mj)
    qpos_adr, _ = joint_addresses(model, mj)
    data.qpos[qpos_adr] = q
    mujoco.mj_kinematics(mj, data)
    T = np.tile(np.eye(4), (len(model.end_effectors), 1, 1))
    for e, ee in enumerate(model.end_effectors):
        T[e, :3, :3] = data.site(ee).xmat.reshape(3, 3)
        T[e, :3, 3] = data.site(ee).xpos
    return T


def check_fk(model: Model, samples: int, seed: int) -> None:
    mj = compile_mjcf(model)
    grip_q = sum(len(g.spec.jaws) + 1 for g in model.grippers)  # jaws and drive: not model joints
    assert mj.nq == model.dof + grip_q and mj.nu == model.dof + len(model.grippers)
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        q = rng.uniform(model.lower, model.upper)
        np.testing.assert_allclose(mujoco_site_poses(model, mj, q), forward_kinematics(model, q), atol=1e-9)


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF, DUAL])
def test_site_poses_match_forward_kinematics(codes: str) -> None:
    check_fk(build_model(codes), samples=20, seed=1)


@given(data=st.data())
@settings(max_examples=30)
def test_random_assemblies_fk(data: st.DataObject) -> None:
    catalog = data.draw(st.sampled_from([TEST_CATALOG, builtin_catalog()]))
    model = build_model(data.draw(assemblies(catalog, max_modules=7)))
    check_fk(model, samples=3, seed=data.draw(st.integers(0, 1000)))


def test_base_pose_and_tool_offsets() -> None:
    T_base = np.eye(4)
    T_base[:3, :3] = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    T_base[:3, 3] = [0.3, -0.2, 0.7]
    tool = np.eye(4)
    tool[:3, 3] = [0.0, 0.02, 0.1]
    check_fk(build_model(PAPER_6DOF, T_world_base=T_base, T_ee_tool=tool), samples=5, seed=2)


def pinocchio_of(model: Model, tmp_path: Path) -> tuple[Any, Any, np.ndarray]:
    """Pinocchio model of the exported URDF, and each model joint's index in its q."""
    path = tmp_path / "robot.urdf"
    path.write_text(to_urdf(model))
    pm = pin.buildModelFromUrdf(str(path))
    idx = np.array([pm.joints[pm.getJointId(name)].idx_q for name in model.joint_names])
    return pm, pm.createData(), idx


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF, DUAL])
def test_gravity_bias_at_rest_matches_pinocchio(codes: str, tmp_path: Path) -> None:
    model = build_model(codes)
    mj = compile_mjcf(model)
    data = mujoco.MjData(mj)
    qpos_adr, dof_adr = joint_addresses(model, mj)
    pm, pd, idx = pinocchio_of(model, tmp_path)
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(model.lower, model.upper)
        data.qpos[qpos_adr] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(mj, data)
        q_pin = np.zeros(pm.nq)
        q_pin[idx] = q
        g_pin = pin.computeGeneralizedGravity(pm, pd, q_pin)[idx]
        assert np.abs(g_pin).max() > 1.0  # a loaded arm, not a vacuous comparison
        np.testing.assert_allclose(data.qfrc_bias[dof_adr], g_pin, atol=1e-9, rtol=1e-9)


@pytest.mark.parametrize("codes", [PAPER_7DOF, DUAL])
def test_inverse_dynamics_matches_pinocchio_rnea(codes: str, tmp_path: Path) -> None:
    model = build_model(codes)
    mj = compile_mjcf(model)
    data = mujoco.MjData(mj)
    qpos_adr, dof_adr = joint_addresses(model, mj)
    pm, pd, idx = pinocchio_of(model, tmp_path)
    rng = np.random.default_rng(4)
    for _ in range(10):
        # stay clear of the limits: a limit constraint would add its force to qfrc_inverse
        q = rng.uniform(0.8 * model.lower, 0.8 * model.upper)
        v, a = rng.normal(size=(2, model.dof))
        data.qpos[qpos_adr], data.qvel[dof_adr], data.qacc[dof_adr] = q, v, a
        mujoco.mj_inverse(mj, data)
        x = np.zeros((3, pm.nq))
        x[:, idx] = q, v, a
        tau_pin = pin.rnea(pm, pd, x[0], x[1], x[2])[idx]
        np.testing.assert_allclose(data.qfrc_inverse[dof_adr], tau_pin, atol=1e-8, rtol=1e-9)


def test_masses_inertias_names_limits_and_actuators() -> None:
    model = build_model(PAPER_7DOF)
    mj = compile_mjcf(model, armature=0.5, damping=np.arange(7.0), frictionloss=2.0)
    module_masses = sum(model.assembly.module(i).mass or 0.0 for i in range(len(model.assembly.instances)))
    assert mj.body_mass[1:].sum() == pytest.approx(module_masses, rel=1e-12)
    assert mj.nbody - 1 == len(model.links)
    names = [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, k) for k in range(mj.njnt)]
    assert names == list(model.joint_names)  # a serial arm: MuJoCo's order is the model's
    np.testing.assert_array_equal(mj.jnt_range, np.stack([model.lower, model.upper], axis=1))
    assert mj.jnt_limited.all()
    np.testing.assert_allclose(mj.dof_armature, 0.5)
    np.testing.assert_allclose(mj.dof_damping, np.arange(7.0))
    np.testing.assert_allclose(mj.dof_frictionloss, 2.0)
    # large joints (Table 2 peak 157 Nm) first, then medium (82) and small (54)
    np.testing.assert_allclose(mj.actuator_ctrlrange[:, 1], [157, 157, 157, 82, 82, 54, 54])
    assert [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_ACTUATOR, k) for k in range(mj.nu)] == list(
        model.joint_names
    )
    assert mj.opt.timestep == 1e-3 and tuple(mj.opt.gravity) == (0.0, 0.0, -9.81)
    # no two robot geoms can touch (conaffinity 0 everywhere: self-collision is the planners'
    # check); the collision capsules collide with what a user adds to the world, the meshes do not
    assert (mj.geom_conaffinity == 0).all()
    mesh = mj.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    assert (mj.geom_contype[mesh] == 0).all() and (mj.geom_contype[~mesh] == 1).all()
    assert mj.ngeom > len(model.links)  # capsules from the catalog cylinders


def test_tree_joint_order_is_mapped() -> None:
    # chain 1 crosses the skew joint before chain 2 reaches the base's own joint, while MuJoCo
    # numbers the base joint (higher in the body tree) first
    model = build_model("90020-90112;90010", catalog=TEST_CATALOG)
    mj = compile_mjcf(model)
    qpos_adr, _ = joint_addresses(model, mj)
    assert sorted(qpos_adr) == list(range(model.dof))
    assert list(qpos_adr) != list(range(model.dof))
    check_fk(model, samples=5, seed=5)


def test_prismatic_joints_are_slides() -> None:
    model = build_model("90010-90211-90801", catalog=TEST_CATALOG)
    mj = compile_mjcf(model)
    kinds = {model.joints[k].type: int(mj.jnt_type[k]) for k in range(model.dof)}
    assert kinds.get("prismatic") == int(mujoco.mjtJoint.mjJNT_SLIDE)
    check_fk(model, samples=10, seed=6)


def test_write_and_reload(tmp_path: Path) -> None:
    model = build_model(PAPER_6DOF)
    path = write_mjcf(model, tmp_path / "robot.xml", timestep=5e-4, integrator="RK4")
    mj = mujoco.MjModel.from_xml_path(str(path))
    assert mj.opt.timestep == 5e-4 and mj.opt.integrator == int(mujoco.mjtIntegrator.mjINT_RK4)
    root = ET.parse(path).getroot()
    assert [s.get("name") for s in root.iter("site") if s.get("name")] == ["ee0"]


def test_bad_options_are_modman_errors() -> None:
    model = build_model(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match="timestep"):
        to_mjcf(model, timestep=0.0)
    with pytest.raises(ConfigurationError, match="armature"):
        to_mjcf(model, armature=[1.0, 2.0])
    with pytest.raises(ConfigurationError, match="damping"):
        to_mjcf(model, damping=-1.0)
    with pytest.raises(UnknownNameError, match="integrator"):
        to_mjcf(model, integrator="verlet")
    with pytest.raises(ConfigurationError, match="gravity"):
        to_mjcf(model, gravity=(0.0, 9.81))
    for bad in ({"gravity": "abc"}, {"timestep": "x"}, {"name": ""}, {"name": None}):
        with pytest.raises(ConfigurationError, match=next(iter(bad))):
            to_mjcf(model, **bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="name"):
        to_urdf(model, name=None)  # type: ignore[arg-type]


def test_write_mjcf_names_the_file_it_cannot_write(tmp_path: Path) -> None:
    from modman.errors import ModmanError

    model = build_model(PAPER_6DOF)
    with pytest.raises(ModmanError, match="does not exist"):
        write_mjcf(model, tmp_path / "missing" / "robot.xml")
    with pytest.raises(ModmanError, match=r"cannot write .*: Is a directory"):
        write_mjcf(model, tmp_path)
