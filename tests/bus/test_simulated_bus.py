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
