"""MuJoCo physics with drivetrains: closed forms for the transmission, statics against MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.errors import ConfigurationError
from modman.sim.drivetrain import SIZE_DEFAULTS, Drivetrain
from modman.sim.physics import Physics
from tests.test_assembly import DUAL

mujoco = pytest.importorskip("mujoco")
LEFT_ARM = "00010-21214-00212-22114-00512-23212-00101"


@pytest.mark.parametrize("codes", [PAPER_6DOF, LEFT_ARM, PAPER_7DOF, DUAL])
def test_static_torques_match_mujoco_inverse_dynamics(codes: str) -> None:
    from modman.export.mjcf import compile_mjcf, joint_addresses
    from modman.statics import gravity_torques

    model = build_model(codes)
    mj = compile_mjcf(model)
    data = mujoco.MjData(mj)
    qpos_adr, dof_adr = joint_addresses(model, mj)
    q = np.random.default_rng(0).uniform(0.8 * model.lower, 0.8 * model.upper, (8, model.dof))
    tau = gravity_torques(model, q)
    for k in range(len(q)):
        data.qpos[qpos_adr] = q[k]
        data.qvel[:] = 0.0
        data.qacc[:] = 0.0
        mujoco.mj_inverse(mj, data)
        assert np.abs(data.qfrc_inverse).max() > 1.0
        np.testing.assert_allclose(tau[k], data.qfrc_inverse[dof_adr], atol=1e-9, rtol=1e-9)


def test_rotor_bodies_leave_the_statics_alone() -> None:
    from modman.statics import gravity_torques

    model = build_model(PAPER_7DOF)
    physics = Physics(model)
    q = np.array([0.3, 0.8, 0.2, 1.0, 0.1, 0.5, 0.2])
    physics.set_state(q)
    # the rotors weigh 1e-6 kg each
    np.testing.assert_allclose(physics.gravity_torques(), gravity_torques(model, q), atol=1e-4)


def one_joint(compliance: bool = True, friction: bool = False) -> Physics:
    """The 1-DOF module on the base, no gravity: a rotor and one link about a vertical axis."""
    model = build_model("00010-11111-00101")
    return Physics(
        model, Drivetrain.for_model(model, compliance=compliance, friction=friction), gravity=(0.0, 0.0, 0.0)
    )


def test_transmission_deflects_by_load_over_stiffness_plus_half_the_lost_motion() -> None:
    physics = one_joint()
    k, b = SIZE_DEFAULTS["large"].stiffness, SIZE_DEFAULTS["large"].backlash
    assert physics.drivetrain.stiffness[0] == k
    physics.set_brakes(True)  # the rotor is locked where it is: at zero
    load = 40.0  # Nm on the link
    m = physics.mj_model
    link_dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "m1_j1")]
    physics.mj_data.qfrc_applied[link_dof] = load
    for _ in range(4000):
        physics.step([0.0], 1)
    state = physics.state()
    assert abs(state.qd[0]) < 1e-6
    # the spring, stretched to L = rotor - link, pulls the link back with k (|L| - b/2) = load
    assert state.rotor_q[0] - state.q[0] == pytest.approx(-(load / k + b / 2), rel=1e-6)
    assert state.q[0] > load / k  # the link turned by the deflection


def test_no_torque_crosses_the_dead_band() -> None:
    physics = one_joint()
    b = physics.drivetrain.backlash[0]
    physics.set_state([0.0], rotor_q=[0.45 * b])  # rotor inside the lost motion
    physics.set_brakes(True)
    for _ in range(500):
        physics.step([0.0], 1)
    assert physics.q[0] == 0.0 and physics.qd[0] == 0.0
    physics.set_state([0.0], rotor_q=[0.55 * b])  # just past it: the link is dragged along
    physics.set_brakes(True)
    for _ in range(500):
        physics.step([0.0], 1)
    assert physics.q[0] > 0.0


def test_rigid_and_compliant_reach_the_same_steady_speed() -> None:
    """A constant torque against viscous friction: steady speed tau / b in both drivetrains."""
    model = build_model("00010-11111-00101")
    for stiffness in (0.0, 3.1e4):
        dt = Drivetrain(
            armature=[1.2],
            stiffness=[stiffness],
            backlash=[0.0],
            damping=[30.0],
            coulomb=[0.0],
            viscous=[50.0],
        )
        physics = Physics(model, dt, gravity=(0.0, 0.0, 0.0))
        for _ in range(1000):  # 0.5 s, 20 time constants of J / b
            physics.step([5.0], 1)
        assert physics.qd[0] == pytest.approx(5.0 / 50.0, rel=1e-6)
        assert physics.rotor_qd[0] == pytest.approx(5.0 / 50.0, rel=1e-6)


def test_brakes_hold_a_loaded_arm() -> None:
    model = build_model(PAPER_6DOF)
    physics = Physics(model)
    q = np.array([0.2, 1.0, 0.0, 0.8, 0.0, 0.5])
    physics.set_state(q)
    physics.settle_springs()
    physics.set_brakes(True)
    assert physics.brakes.all()
    for _ in range(2000):
        physics.step(np.zeros(6), 2)
    assert np.abs(physics.q - q).max() < 2e-3  # the transmission springs and the soft lock give a little
    physics.set_brakes(False)
    for _ in range(200):
        physics.step(np.zeros(6), 2)
    assert np.abs(physics.q - q).max() > 1e-2  # released with no torque: it falls


def test_ee_sites_follow_the_true_state() -> None:
    from modman import forward_kinematics

    model = build_model(PAPER_7DOF)
    physics = Physics(model)
    for _ in range(300):
        physics.step(np.full(7, 3.0), 2)
    np.testing.assert_allclose(physics.ee_poses(), forward_kinematics(model, physics.q), atol=1e-9)


def test_drivetrain_validation() -> None:
    model = build_model(PAPER_6DOF)
    dt = Drivetrain.for_model(model)
    assert dt.compliant and not dt.rigid().compliant
    assert not Drivetrain.for_model(model, backlash=False).backlash.any()
    with pytest.raises(ConfigurationError, match="armature"):
        Drivetrain(
            armature=np.zeros(6),
            stiffness=np.ones(6),
            backlash=np.zeros(6),
            damping=np.zeros(6),
            coulomb=np.zeros(6),
            viscous=np.zeros(6),
        )
    with pytest.raises(ConfigurationError, match="every joint"):
        Drivetrain(
            armature=np.ones(6),
            stiffness=np.array([1.0, 0, 0, 0, 0, 0]),
            backlash=np.zeros(6),
            damping=np.zeros(6),
            coulomb=np.zeros(6),
            viscous=np.zeros(6),
        )
