"""The gripper on the simulated bus: its slave reports 004 like any module, takes commands and
reports its state through the master; bad targets are refused with one-line errors."""

from __future__ import annotations

import pytest

from modman.bus.errors import BusError
from modman.bus.master import Master
from modman.bus.simulated import SimulatedBus
from modman.control.gripper import GripperCommand
from modman.errors import ConfigurationError, UnknownNameError

ARM = "00010-21114-00212-22214-00512-23112-00401"


@pytest.fixture(scope="module")
def bus_and_master() -> tuple[SimulatedBus, Master]:
    bus = SimulatedBus.from_codes(ARM, seed=0)
    return bus, Master(bus)


def test_gripper_slave_reports_its_code_and_takes_commands(
    bus_and_master: tuple[SimulatedBus, Master],
) -> None:
    bus, master = bus_and_master
    reports = bus.scan()
    last = reports[-1]
    assert last.codes == ((None, "00401"),) and last.joints == 0  # no joint values in the image
    assert master.codes == ARM and master.model.dof == 6
    (serial,) = master.gripper_serials
    assert serial == last.serial
    master.grip(GripperCommand(action="open", width_m=0.05))
    master.hold(0.5)
    s = master.gripper_state()
    assert s.phase == "open" and s.width_m == pytest.approx(0.05, abs=1e-4)
    master.grip(GripperCommand(action="close", force_n=10.0))
    master.hold(0.8)
    s = master.gripper_state()
    assert s.no_object and s.width_m <= 1e-3  # nothing between the jaws
    assert bus.gripper_state(serial) == s


def test_opening_survives_a_hot_plug(bus_and_master: tuple[SimulatedBus, Master]) -> None:
    bus, master = bus_and_master
    serial = master.gripper_serials[0]
    master.grip(GripperCommand(action="open", width_m=0.06))
    master.hold(0.8)
    assert master.gripper_state().phase == "open"
    parent = master.topology.instance_serial[-2]
    bus.detach(serial)
    with pytest.raises(BusError, match=rf"gripper slave {serial} does not answer"):
        bus.gripper_state(serial)
    bus.attach(serial, parent=parent, parent_port=1, offset=0)
    master.hold(0.05)
    assert master.codes == ARM
    assert bus.hardware.grippers[0].true_width_m == pytest.approx(0.06, abs=1e-4)


def test_bad_gripper_targets_and_commands(bus_and_master: tuple[SimulatedBus, Master]) -> None:
    bus, master = bus_and_master
    first_joint = master.topology.instance_serial[1]
    with pytest.raises(BusError, match=rf"slave {first_joint} \(211 joint_large_a\) has no gripper"):
        bus.gripper_command(first_joint, GripperCommand(action="open"))
    with pytest.raises(BusError, match=r"no gripper slave 'S99'"):
        master.grip(GripperCommand(action="open"), serial="S99")
    with pytest.raises(ConfigurationError, match=r"command must be a GripperCommand"):
        bus.gripper_command(master.gripper_serials[0], "open")  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match=r"unknown gripper action 'squeeze'"):
        GripperCommand(action="squeeze")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match=r"needs force_n"):
        GripperCommand(action="close")
    with pytest.raises(ConfigurationError, match=r"grip force \(N\) must be"):
        master.grip(GripperCommand(action="close", force_n=400.0))
    plain = Master(SimulatedBus.from_codes("00010-21114", seed=0))
    with pytest.raises(BusError, match=r"has 0 grippers"):
        plain.gripper_state()
