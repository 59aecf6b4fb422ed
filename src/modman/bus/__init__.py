"""The slave/master bus: slaves report connection codes, the master models, controls and streams.

Quick start (simulated)::

    from modman.bus import Master, SimulatedBus

    bus = SimulatedBus.from_codes(modman.PAPER_6DOF, seed=0)   # slaves S0 (base) .. S6
    master = Master(bus)                                        # scans, builds the model
    master.move_to([0.3, 0.5, 0.0, 0.8, 0.0, 0.4])              # trapezoidal move under PID
    rest = bus.detach("S2")                                     # hot plug: unplug link A and below
    j = bus.plug("111", parent="S1", parent_port=1)             # the 1-DOF module ...
    bus.attach("S2", parent=j, parent_port=1, offset=90)        # ... and the arm back on it
    master.hold(0.2)                                            # the master remodels: 7 DOF
    master.snapshot()                           # a stream.Snapshot (topology, codes, t, q, q_ref)
"""

from modman.bus.errors import BusError
from modman.bus.interface import Bus, BusInputs
from modman.bus.master import BusEvent, Master, Motion
from modman.bus.simulated import SimulatedBus
from modman.bus.slave import Slave
from modman.bus.topology import SlaveReport, Topology, collect

__all__ = [
    "Bus",
    "BusError",
    "BusEvent",
    "BusInputs",
    "Master",
    "Motion",
    "SimulatedBus",
    "Slave",
    "SlaveReport",
    "Topology",
    "collect",
]
