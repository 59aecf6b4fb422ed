"""Hot plug on the simulated bus: the 6-DOF arm becomes the 7-DOF arm while the master runs.

Each module is a slave that reports its five-digit code; the master collects them in topology
order, builds the model with the core algorithm, runs PID on every joint and publishes
`snapshot()` = (topology version, codes, t, q, q_ref) for the live viewer. Plugging a connector makes the
master remodel; a slave that stops answering makes it stop the arm and hold.
"""

from __future__ import annotations

import numpy as np

import modman
from modman.bus import Master, SimulatedBus

bus = SimulatedBus.from_codes(modman.PAPER_6DOF, seed=0)  # slaves S0 (base) ... S6 (dummy tool)
master = Master(bus, on_event=lambda e: print(f"  [{e.t:6.3f} s] {e.kind}: {e.message}"))
print("6-DOF trapezoidal move:", master.move_to([0.3, 0.5, 0.0, 0.8, 0.0, 0.4]))

# The paper's reconfiguration: the 1-DOF module goes in after the large 2-DOF module. Unplug the
# arm below it, plug the new module in, plug the arm back onto it; the master holds meanwhile.
bus.detach("S2")
master.hold(0.05)
joint = bus.plug("111", parent="S1", parent_port=1)
master.hold(0.05)
bus.attach("S2", parent=joint, parent_port=1, offset=90)
master.hold(0.3)
version, codes, t, q, q_ref = master.snapshot()
print(f"topology version {version}: {codes} ({len(q)} DOF), == PAPER_7DOF: {codes == modman.PAPER_7DOF}")
print("7-DOF move:", master.move_to(np.array([0.3, 0.5, 0.6, 0.0, 0.8, 0.0, 0.4])))

# A slave that stops answering (the small joint module, and the tool behind it on the line): the
# master aborts the motion within 3 cycles, brakes the reference to rest and holds.
bus.fail("S5")
print("move with a dead slave:", master.move_to(np.zeros(7)))
bus.recover("S5")
master.reset()
print("after reset:", master.move_to(np.zeros(7)))
