"""Slaves report codes, the master joins them in topology order and builds the model."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from modman.bus import BusError, SimulatedBus, Slave, SlaveReport, collect
from modman.catalog import builtin_catalog, load_catalog
from modman.model import Model
from tests.conftest import DATA
from tests.strategies import assemblies
from tests.test_assembly import DUAL

pytest.importorskip("mujoco")
TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")


def same_model(a: Model, b: Model, samples: int = 5, *, names: bool = True) -> None:
    """Same codes, same kinematics; same names too unless the instances are numbered differently."""
    assert a.codes == b.codes
    if names:
        assert a.joint_names == b.joint_names
        assert [link.name for link in a.links] == [link.name for link in b.links]
        np.testing.assert_array_equal(a.node_parent, b.node_parent)
        np.testing.assert_array_equal(a.node_X, b.node_X)
        np.testing.assert_array_equal(a.node_screw, b.node_screw)
    q = np.random.default_rng(0).uniform(a.lower, a.upper, (samples, a.dof))
    np.testing.assert_array_equal(forward_kinematics(a, q), forward_kinematics(b, q))


def test_slave_codes_follow_the_connection() -> None:
    catalog = builtin_catalog()
    s = Slave("S1", catalog["211"])
    s.connect(0, 270)
    assert s.code(1) == "21114"  # proximal -> distal, offset 270 degrees
    s.connect(1, 0)
    assert s.code(0) == "21121"  # mounted the other way round
    base = Slave("S0", catalog["000"])
    assert base.code(0) == "00010"
    tip = Slave("S2", catalog["001"])
    tip.connect(0, 0)
    assert tip.code(None) == "00101"
    with pytest.raises(BusError, match="mates at"):
        s.connect(0, 45)
    with pytest.raises(BusError, match="no port 2"):
        s.connect(2, 0)
    with pytest.raises(BusError, match="never connected"):
        base.connect(0, 0)


@pytest.mark.parametrize("codes", [PAPER_6DOF, PAPER_7DOF, DUAL])
def test_scan_gives_the_codes_and_the_model(codes: str) -> None:
    bus = SimulatedBus.from_codes(codes)
    topology = collect(bus.scan())
    assert topology.codes == codes
    same_model(topology.model, build_model(codes))
    assert topology.serials[0] == "S0" and len(topology.reports) == len(bus.serials)
    # the process image holds each slave's module joints in topology order
    assert topology.image_size == sum(bus.slave(s).spec.dof for s in topology.serials)


@given(data=st.data())
@settings(max_examples=20)
def test_random_trees_round_trip_through_the_bus(data: st.DataObject) -> None:
    catalog = data.draw(st.sampled_from([TEST_CATALOG, builtin_catalog()]))
    asm = data.draw(assemblies(catalog, max_modules=6))
    bus = SimulatedBus.from_codes(asm)
    topology = collect(bus.scan(), catalog)
    same_model(topology.model, bus.model)  # the master's model is the simulator's truth
    # the bus walks the tree depth first, child ports ascending: the canonical chain order, with
    # the instances numbered in that order. Chains end at every free port of a leaf and nowhere
    # else (the hardware cannot know which ports the assembly meant): compare when that is so.
    canonical = asm.canonical()
    implied = set()
    for i in range(len(asm.instances)):
        if asm.module(i).is_terminal:
            implied.add((i, None))
        elif not asm.children(i):
            implied |= {(i, p) for p in asm.free_ports(i)}
    if implied == {(c.instance, c.port) for c in asm.chains}:
        same_model(topology.model, build_model(canonical), names=False)


def report(
    serial: str, parent: int | None, port: int | None, codes: list[tuple[int | None, str]]
) -> SlaveReport:
    return SlaveReport(serial, parent, port, tuple(codes), joints=2 if codes[0][1].startswith("2") else 0)


def test_bad_codes_are_rejected_naming_the_slave() -> None:
    good = [
        report("A", None, None, [(0, "00010")]),
        report("B", 0, 0, [(1, "21114")]),
        report("C", 1, 1, [(None, "00101")]),
    ]
    assert collect(tuple(good)).codes == "00010-21114-00101"
    cases = [
        ("2111x", "slave B (position 1) reported a bad code '2111x'"),
        ("99914", "unknown module ID '999'"),
        ("21115", "offset digit 5, must be 1..4"),
        ("21194", "branch digit 9 is out of range"),
        ("00010", "only the first slave may be a base"),
    ]
    for code, message in cases:
        bad = [good[0], report("B", 0, 0, [(1, code)]), good[2]]
        with pytest.raises(BusError) as info:
            collect(tuple(bad))
        assert message in str(info.value) and "\n" not in str(info.value)
        assert "slave B" in str(info.value) or "rejected" in str(info.value)
    # a child hangs from port 1, but the slave sent only a code for port 0
    with pytest.raises(BusError, match=r"slave B .* no code for its port 1"):
        collect((good[0], report("B", 0, 0, [(0, "21121")]), good[2]))
    # per-slave codes that are fine alone, but not as a chain: a link after the end effector
    with pytest.raises(BusError, match=r"rejected: .* after an end effector"):
        collect(
            (
                good[0],
                SlaveReport("B", 0, 0, ((0, "00101"),), joints=0),
                SlaveReport("C", 1, 0, ((None, "00101"),), joints=0),
            )
        )
    with pytest.raises(BusError, match="no slaves"):
        collect(())
    with pytest.raises(BusError, match="has 0 joint values"):
        collect((good[0], SlaveReport("B", 0, 0, ((1, "21114"),), joints=0), good[2]))
