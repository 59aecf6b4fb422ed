"""Hot plug without a sag: the new controller starts from the old one's integrals, load-corrected."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.bus import Master, SimulatedBus
from modman.bus.handover import Handover
from modman.control import ActuatorModel, JointController
from modman.statics import gravity_torques

pytest.importorskip("mujoco")
POSE = np.array([-0.4, 0.9, 0.3, 0.6, -0.2, 0.3])  # the shoulder holds about 80 Nm here
HOLD = 0.8  # s watched after each change


def story(handover: bool) -> dict[str, float]:
    """Largest deviation (rad) of the joints that stay, over HOLD s after each change of the story."""
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    master = Master(bus, handover=handover)
    assert master.move_to(POSE).completed
    master.hold(0.5)
    worst: dict[str, float] = {}

    def change(label: str, action: Callable[[], object]) -> None:
        before = bus.joint_angles()  # every module joint, connected or loose (those keep their angles)
        action()
        dev = 0.0
        for _ in range(round(HOLD / bus.period)):
            master.cycle(None)
            now = bus.joint_angles()
            dev = max(dev, max(abs(now[k] - before[k]) for k in master.topology.joint_keys() if k in before))
        assert master.fault is None
        worst[label] = dev

    change("detach tool", lambda: bus.detach("S6"))  # the load barely changes
    change("attach tool", lambda: bus.attach("S6", parent="S5", parent_port=1))
    change("detach arm", lambda: bus.detach("S2"))  # the shoulder loses the arm
    joint = bus.new_module("111")
    change("plug 111", lambda: bus.attach(joint, parent="S1", parent_port=1))
    change("attach arm", lambda: bus.attach("S2", parent=joint, parent_port=1, offset=90))
    assert master.codes == PAPER_7DOF
    return worst


@pytest.fixture(scope="module")
def before_and_after() -> tuple[dict[str, float], dict[str, float]]:
    return story(handover=False), story(handover=True)


def test_joints_that_stay_do_not_sag(before_and_after: tuple[dict[str, float], dict[str, float]]) -> None:
    fresh, carried = before_and_after
    # before: a fresh controller's integrals wind up from zero and every loaded joint sags
    # (sim-bus.md documented 2-5 mrad; 11 mrad at this pose)
    assert fresh["detach tool"] > 5e-3 and fresh["attach arm"] > 5e-3
    # after: a change that keeps the load leaves the joints within a fraction of a mrad
    assert carried["detach tool"] < 0.5e-3 and carried["attach tool"] < 0.5e-3
    assert carried["detach tool"] < fresh["detach tool"] / 20
    # when the load changes (the arm comes back), what remains is the transmissions deflecting
    # under the new load (load / stiffness, physics), not the controller
    assert carried["attach arm"] < 2e-3 and carried["attach arm"] < fresh["attach arm"] / 5
    assert carried["detach arm"] < 3e-3 and carried["plug 111"] < 0.5e-3


def test_handover_integrals_are_corrected_for_the_load() -> None:
    old, new = build_model(PAPER_6DOF), build_model(PAPER_7DOF)
    old_keys = (("S1", 0), ("S1", 1), ("S3", 0), ("S3", 1), ("S5", 0), ("S5", 1))
    new_keys = (("S1", 0), ("S1", 1), ("S7", 0), *old_keys[2:])  # 111 (serial S7) after the large joint
    ctrl = JointController.for_model(old)
    rng = np.random.default_rng(0)
    integral = rng.uniform(-0.2, 0.2, 6)
    ctrl.reset(POSE, integral=integral)
    h = Handover.take(ctrl, old, old_keys, POSE)
    q_new = np.insert(POSE, 2, 0.0)
    new_ctrl = JointController.for_model(new)
    got = h.integrals(new_ctrl, new, new_keys, q_new)
    c_old = ActuatorModel.for_model(old).pwm_for_torque(gravity_torques(old, POSE))
    c_new = ActuatorModel.for_model(new).pwm_for_torque(gravity_torques(new, q_new))
    stay = [0, 1, 3, 4, 5, 6]
    np.testing.assert_allclose(got[stay], integral + c_new[stay] - c_old, atol=1e-12)
    assert got[2] == pytest.approx(c_new[2])  # a joint new to the model: the duty of its load
    h.start(new_ctrl, new, new_keys, q_new)
    np.testing.assert_allclose(new_ctrl.pid.integral, np.clip(got, -0.3, 0.3), atol=1e-15)
    assert new_ctrl.state == "idle"
    # with gravity feed-forward the integrals carry over as they are
    ff = JointController.for_model(new, gravity_compensation=True)
    np.testing.assert_array_equal(h.integrals(ff, new, new_keys, q_new)[stay], integral)
    assert h.integrals(ff, new, new_keys, q_new)[2] == 0.0
