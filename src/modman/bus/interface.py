"""The slave-level hardware boundary: what the master sees of the bus.

Like EtherCAT, the bus has a topology the master scans (slaves in order, each with its codes) and a
process image exchanged once per cycle: the master writes one PWM duty per joint value and an
enable flag per slave, and reads one encoder value per joint value and a per-slave flag telling
whether the slave answered in this cycle (its working counter). A topology change (a connector
mated or opened) increments :attr:`Bus.generation`, as the link-state change of a port would.
:class:`~modman.bus.simulated.SimulatedBus` implements it; an EtherCAT driver would too.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.bus.topology import SlaveReport

__all__ = ["Bus", "BusInputs"]


class BusInputs(NamedTuple):
    """The inputs of one bus cycle, in process-image (topology) order.

    Attributes:
        encoders: ``(image_size,)`` link-side encoder values (a slave's last values when it did
            not answer).
        answered: ``(n_slaves,)`` True for the slaves that answered in this cycle.
    """

    encoders: NDArray[np.float64]
    answered: NDArray[np.bool_]


@runtime_checkable
class Bus(Protocol):
    """A bus of module slaves."""

    @property
    def period(self) -> float:
        """Cycle time (s)."""
        ...

    @property
    def generation(self) -> int:
        """Topology generation: increments on every physical topology change."""
        ...

    def time(self) -> float:
        """The bus clock (s)."""
        ...

    def scan(self) -> tuple[SlaveReport, ...]:
        """Enumerate the reachable slaves in topology order."""
        ...

    def read(self) -> BusInputs:
        """The inputs of the current cycle (the process image of the last scan's layout)."""
        ...

    def write(self, pwm: ArrayLike, enable: ArrayLike) -> None:
        """Outputs: ``(image_size,)`` PWM duty per joint value, ``(n_slaves,)`` enable per slave.

        A disabled slave (or one that misses its commands) engages its brake and drives no current.
        """
        ...

    def wait(self) -> None:
        """Block until the next cycle (the simulator advances its physics)."""
        ...
