"""The simulated bus: plugging rules, the process image, slave-side brakes."""

from __future__ import annotations

import numpy as np
import pytest

from modman import PAPER_6DOF
from modman.bus import Bus, BusError, Master, SimulatedBus
from modman.errors import ConfigurationError, UnknownNameError

pytest.importorskip("mujoco")


def test_plugging_rules() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF)
    assert isinstance(bus, Bus)
    assert bus.connected() == ("S0", "S1", "S2", "S3", "S4", "S5", "S6")
    with pytest.raises(BusError, match="port 1 is taken by module S2"):
        bus.plug("111", parent="S1", parent_port=1)
    with pytest.raises(BusError, match="its own connection toward its parent"):
        bus.plug("111", parent="S1", parent_port=0)
    with pytest.raises(BusError, match="end effector: nothing plugs into it"):
        bus.plug("111", parent="S6", parent_port=0)
    with pytest.raises(BusError, match="already plugged in"):
        bus.attach("S3", parent="S0", parent_port=0)
    with pytest.raises(BusError, match="is a base"):
        bus.new_module("000")
    with pytest.raises(UnknownNameError, match="no module with serial 'S9'"):
        bus.detach("S9")
    with pytest.raises(BusError, match="not plugged into anything"):
        bus.detach("S0")
    assert bus.generation == 0 and bus.serials == ("S0", "S1", "S2", "S3", "S4", "S5", "S6")  # no leftovers
    loose = bus.detach("S4")
    assert loose == ("S4", "S5", "S6") and bus.generation == 1
    with pytest.raises(BusError, match="mates at"):
        bus.attach("S4", parent="S3", parent_port=1, offset=45)
    with pytest.raises(BusError, match="hangs from S4"):
        bus.attach("S4", parent="S5", parent_port=1)
    bus.attach("S4", parent="S3", parent_port=1, offset=90)
    assert bus.generation == 2 and bus.model.codes == PAPER_6DOF


def test_process_image_and_slave_brakes() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0, q0=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    reports = bus.scan()
    assert [r.joints for r in reports] == [0, 2, 0, 2, 0, 2, 0]
    inputs = bus.read()
    assert inputs.encoders.shape == (6,) and inputs.answered.all()
    np.testing.assert_allclose(inputs.encoders, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], atol=1e-4)
    assert bus.hardware.physics.brakes.all()  # plugged in, not yet enabled by a master
    bus.write(np.zeros(6), np.array([True, True, True, True, False, False, False]))
    np.testing.assert_array_equal(bus.hardware.physics.brakes, [False] * 4 + [True] * 2)
    bus.wait()
    bus.wait()  # a cycle without commands: every slave brakes (its watchdog)
    assert bus.hardware.physics.brakes.all()
    with pytest.raises(ConfigurationError, match="6 PWM values and 7 enable flags"):
        bus.write(np.zeros(5), np.ones(7, dtype=bool))
    bus.fail("S3")
    assert not bus.read().answered[3:].any() and bus.read().answered[:3].all()
    assert len(bus.scan()) == 3  # nothing behind a silent slave answers the scan


def test_the_master_is_a_stream_source() -> None:
    from modman.stream.source import StreamSource

    master = Master(SimulatedBus.from_codes(PAPER_6DOF))
    assert isinstance(master, StreamSource)
    version, codes, t, q, q_ref = master.snapshot()
    assert q.shape == (6,) and q_ref is None  # nothing controlled before the first cycle
    assert isinstance(version, int) and isinstance(codes, str) and isinstance(t, float)


def _state(bus: SimulatedBus) -> tuple[object, ...]:
    """What a rejected plug must leave as it was."""
    return (bus.generation, bus.connected(), bus.serials, bus.model.codes, bus.time(), len(bus.scan()))


def test_attach_checks_everything_before_it_changes_anything() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    loose = bus.new_module("002")
    bus.detach("S6")
    before = _state(bus)
    with pytest.raises(BusError, match=f"module {loose} is loose"):  # as the docstring promises
        bus.attach("S6", parent=loose, parent_port=0)
    assert _state(bus) == before and bus.slave("S6").port is None
    gone = bus.detach("S4")  # S5 hangs from S4's port 1
    assert gone == ("S4", "S5")
    before = _state(bus)
    with pytest.raises(BusError, match="its port 1 is taken by module S5"):
        bus.attach("S4", parent="S3", parent_port=1, port=1)
    assert _state(bus) == before and bus.slave("S4").port is None
    with pytest.raises(BusError, match="mates at"):
        bus.attach("S4", parent="S3", parent_port=1, offset=45)
    assert _state(bus) == before and bus.slave("S4").port is None
    bus.attach("S4", parent="S3", parent_port=1, offset=90)
    assert bus.generation == before[0] + 1 and bus.model.codes == "00010-21114-00212-22214-00512-23112"


def test_bad_arguments_are_bus_errors() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match="codes must be a connection code string or an Assembly"):
        SimulatedBus.from_codes(12345)  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="seed must be a non-negative integer"):
        SimulatedBus.from_codes(PAPER_6DOF, seed="x")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="catalog must be a Catalog"):
        SimulatedBus(catalog="x")  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match="a serial is a string, got list"):
        bus.slave(["S1"])  # type: ignore[arg-type]
    with pytest.raises(BusError, match="serial must be a non-empty string, got 5"):
        bus.new_module("111", serial=5)  # type: ignore[arg-type]
    with pytest.raises(BusError, match=r"code must be a string .* got 12345"):
        bus.corrupt("S3", 12345)  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match="no module with serial 'S9'"):
        bus.recover("S9")
    assert bus.serials == ("S0", "S1", "S2", "S3", "S4", "S5", "S6") and bus.slave("S3").forced_code is None
    bus.corrupt("S3", "garbage")  # any string: a slave reporting garbage is what corrupt is for
    assert bus.scan()[3].codes == ((1, "garbage"),)


def test_a_recovery_the_last_scan_did_not_see_is_a_topology_change() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF)
    bus.scan()
    bus.fail("S4")
    bus.recover("S4")  # S4..S6 are in the last scan: they simply answer again
    assert bus.generation == 0 and bus.read().answered.all()
    bus.fail("S4")
    assert bus.generation == 0 and len(bus.scan()) == 4  # silence is no topology change
    bus.recover("S4")  # but S4..S6 coming back after that scan are: the master must rescan
    assert bus.generation == 1 and len(bus.scan()) == 7
    bus.recover("S4")  # not failed: nothing happens
    assert bus.generation == 1
