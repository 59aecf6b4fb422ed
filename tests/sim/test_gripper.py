"""The simulated gripper in MuJoCo: its sensors, grasping a rigid box of known width and a soft box
without crushing it, "no object", and no slip of a held object over a fast arm move."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from modman import build_model, forward_kinematics, so3
from modman.control import JointController
from modman.planning import plan_joint_move
from modman.sim import SimConfig, SimulatedHardware, run
from modman.sim.gripper import DeflectionSensor, SoftBox, add_soft_box

mujoco = pytest.importorskip("mujoco")

HAND = "00010-00401"  # the gripper alone, pointing up: grasp centre (the TCP) at z = 0.26 m
ARM = "00010-21114-00212-22214-00512-23112-00401"
NO_GRAVITY = SimConfig(contacts=True, gravity=(0.0, 0.0, 0.0))


def box_at(pos: Any, half: Any, mass: float, quat: Any = (1.0, 0.0, 0.0, 0.0)) -> Any:
    def edit(spec: Any) -> None:
        body = spec.worldbody.add_body(name="box", pos=list(pos), quat=list(quat))
        body.add_freejoint()
        body.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), mass=mass)

    return edit


def run_periods(hw: SimulatedHardware, periods: int) -> None:
    for _ in range(periods):
        hw.wait()


def test_sensor_quantises_and_adds_noise() -> None:
    sensor = DeflectionSensor(resolution=5e-6, noise=2e-6, drive_resolution=1e-6)
    rng = np.random.default_rng(3)
    true_d = 1.2345e-4
    r = [sensor.read(0.0123456, true_d, rng) for _ in range(20000)]
    d = np.array([x.deflection_m for x in r])
    np.testing.assert_allclose(d / 5e-6, np.round(d / 5e-6), atol=1e-9)  # on the 5 um grid
    assert abs(d.mean() - true_d) < 1e-7
    # a quantised Gaussian: variance noise^2 + step^2 / 12 (Sheppard's correction)
    assert d.std() == pytest.approx(np.sqrt(2e-6**2 + 5e-6**2 / 12), rel=0.05)
    assert {x.drive_m for x in r} == {0.012346}  # the drive encoder: 1 um steps, no noise
    assert sensor.read(0.0, 0.0, rng).deflection_m in (-5e-6, 0.0, 5e-6)


def test_rigid_box_measured_within_the_quantisation() -> None:
    width = 0.05
    hw = SimulatedHardware(
        HAND, config=NO_GRAVITY, edit_spec=box_at((0, 0, 0.26), (0.015, width / 2, 0.02), 0.2)
    )
    (g,) = hw.grippers
    assert g.state().phase == "idle" and g.true_width_m == pytest.approx(0.08)
    g.close(force_n=15.0)
    run_periods(hw, 800)
    s = g.state()
    assert s.phase == "holding" and s.settled and s.contact and not s.no_object
    sensor = g.sensor
    # width = 2 (p + d): each jaw's error is at most half a step of each sensor plus 4 sigma
    bound = (
        2 * (sensor.drive_resolution / 2 + sensor.resolution / 2 + 4 * sensor.noise) + 2e-6
    )  # + pad contact
    assert abs(s.width_m - width) <= bound
    assert abs(s.force_n - 15.0) <= 0.05 * 15.0
    # the spring's force is what MuJoCo's contacts press on the box with (the left pad's share)
    m, d = hw.physics.mj_model, hw.physics.mj_data
    left = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"m1_jaw_left_pad{i}") for i in range(6)}
    f6, normal = np.zeros(6), 0.0
    for i in range(d.ncon):
        if {d.contact[i].geom1, d.contact[i].geom2} & left:
            mujoco.mj_contactForce(m, d, i, f6)
            normal += f6[0]
    assert normal == pytest.approx(g.true_force_n, rel=0.01)
    g.open()
    run_periods(hw, 600)
    assert g.state().phase == "open" and g.state().force_n == pytest.approx(0.0, abs=0.05)


def test_soft_box_is_held_without_crushing() -> None:
    added: dict[str, SoftBox] = {}

    def edit(spec: Any) -> None:
        added["box"] = add_soft_box(spec, "soft", size=(0.03, 0.05, 0.04), pos=(0.0, 0.0, 0.26))

    hw = SimulatedHardware(HAND, config=NO_GRAVITY, edit_spec=edit)
    soft, (g,) = added["box"], hw.grippers
    assert soft.crush_force_n == 8.0 and soft.crush_compression_m == pytest.approx(0.01)
    g.close(force_n=4.0)
    squeeze = hw.physics.mj_data.joint(soft.joint)
    peak_force = peak_compression = 0.0
    for _ in range(1500):
        hw.wait()
        peak_force = max(peak_force, g.true_force_n)
        peak_compression = max(peak_compression, -float(squeeze.qpos[0]))
    s = g.state()
    assert s.phase == "holding" and s.settled
    assert peak_force <= 4.0 * 1.05 < soft.crush_force_n  # the stated limit is never reached
    assert peak_compression <= soft.crush_compression_m
    # compression F / k_object (closed form) and the measured width shows it
    assert -float(squeeze.qpos[0]) == pytest.approx(4.0 / soft.stiffness, rel=0.02)
    assert s.width_m == pytest.approx(0.05 - 4.0 / soft.stiffness, abs=3e-5)


def test_no_object() -> None:
    hw = SimulatedHardware(HAND, config=SimConfig(contacts=True), seed=0)
    (g,) = hw.grippers
    g.close(force_n=10.0)
    run_periods(hw, 1000)  # 80 mm at 100 mm/s of opening: 0.8 s
    s = g.state()
    assert s.no_object and not s.contact and s.width_m <= 1e-3


def test_held_box_does_not_slip_over_a_fast_move() -> None:
    model = build_model(ARM)
    q0 = np.array([0.0, 0.4, 0.0, 0.8, 0.0, 0.6])
    T = forward_kinematics(model, q0)[0]
    edit = box_at(T[:3, 3], (0.015, 0.02, 0.025), 0.3, so3.to_quaternion(T[:3, :3]))
    hw = SimulatedHardware(model, config=SimConfig(contacts=True), edit_spec=edit, q0=q0, seed=0)
    m, d = hw.physics.mj_model, hw.physics.mj_data
    box = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "box")
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "ee0")
    m.body_gravcomp[box] = 1.0  # float while the jaws close on it
    (g,) = hw.grippers
    g.reset(width_m=0.044)
    g.close(force_n=15.0)
    ctrl = JointController.for_model(model)

    def hold(q: np.ndarray, periods: int) -> None:
        for _ in range(periods):
            hw.write_pwm(ctrl.step(hw.time(), hw.read_encoders(), q))
            hw.wait()

    def in_tcp() -> np.ndarray:
        mujoco.mj_kinematics(m, d)
        return d.site_xmat[site].reshape(3, 3).T @ (d.xpos[box] - d.site_xpos[site])

    hold(q0, 300)
    m.body_gravcomp[box] = 0.0
    hold(q0, 200)
    assert g.state().phase == "holding"
    p0 = in_tcp()
    q1 = q0 + np.array([1.2, -0.5, 0.8, -0.6, 1.0, -0.8])
    traj = plan_joint_move(q0, q1, model=model)  # rated speed, 1 s ramps: 1.04 s, all six joints
    t = np.arange(round(traj.duration / hw.period) + 300) * hw.period
    q_ref = traj.sample(t)
    q_ref = q_ref[0] if isinstance(q_ref, tuple) else q_ref
    rel, q, qd = [], [], []
    for k in range(len(t)):
        hw.write_pwm(ctrl.step(hw.time(), hw.read_encoders(), q_ref[k]))
        hw.wait()
        rel.append(in_tcp() - p0)
        q.append(hw.physics.mj_data.qpos[:6].copy())
        qd.append(hw.physics.mj_data.qvel[:6].copy())
    moved = np.array(rel)
    slip = float(np.linalg.norm(moved, axis=1).max())
    assert slip <= 1e-3  # the target; measured 0.62 mm
    assert g.state().phase == "holding" and g.state().force_n == pytest.approx(15.0, abs=0.5)
    # The mechanism (docs/sim-bus.md): the contacts leave the velocity-product (centripetal and
    # Coriolis) acceleration a_vp of the box's centre to their velocity feedback, so the box lags
    # along the pads at v = c tau |a_vp|; c = 1/4 was measured on four pick-and-place carries
    # (0.1-2.8 mm), not fitted here. a_vp from the model's FK by central differences along qdot
    # (at zero qddot), the pads' normal (the TCP's y) excluded: the normal contact holds position.
    tau = model.grippers[0].spec.contact.solref[0]
    q_arr, qd_arr, h = np.array(q), np.array(qd), 1e-3
    p_h = np.append(p0, 1.0)

    def centre(qq: np.ndarray) -> np.ndarray:
        return (forward_kinematics(model, qq)[:, 0] @ p_h)[:, :3]

    T_tcp = forward_kinematics(model, q_arr)[:, 0]
    a_vp = (centre(q_arr + h * qd_arr) - 2.0 * centre(q_arr) + centre(q_arr - h * qd_arr)) / h**2
    a_tcp = np.einsum("tji,tj->ti", T_tcp[:, :3, :3], a_vp)
    a_tcp[:, 1] = 0.0
    predicted = -0.25 * tau * hw.period * a_tcp.sum(axis=0)
    # measured (-0.302, -0.001, 0.538) mm, predicted (-0.298, 0, 0.546) mm
    assert np.linalg.norm(moved[-1] - predicted) <= 0.1 * np.linalg.norm(predicted)


def test_run_uses_the_stepped_loop_with_a_gripper() -> None:
    from modman.sim import fused

    hw = SimulatedHardware(ARM, seed=0)
    ctrl = JointController.for_model(hw.model)
    assert not fused.supports(hw, ctrl)
    hw.grippers[0].close(force_n=5.0)
    log = run(hw, ctrl, duration=0.2)
    assert log.q.shape == (200, 6)
    assert hw.grippers[0].true_width_m < 0.08 - 0.015  # it closed while the arm was held
    assert SimulatedHardware("00010-21114-00212-22214-00512-23112-00101", seed=0).grippers == ()
