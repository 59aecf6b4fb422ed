"""A module's slave controller: it knows its module and reports its five-digit connection code.

Each ModMan module carries a controller and an EtherCAT board (paper sections II-B/C, IV-A). On
connection the slave detects which of its own ports is mated toward its parent (``pa``) and, from
the detection pin, the offset angle between the two connectors; it knows which of its other ports
have a child mated. From those and its intrinsic branches ``B_s`` it reports one code per chain
through it: module ID, branch digit ``s`` of ``(pa, ch)`` and offset digit ``d``.
"""

from __future__ import annotations

from modman import validate
from modman.bus.errors import BusError
from modman.catalog import ModuleSpec
from modman.errors import CodeError, one_of

__all__ = ["OFFSET_DEGREES", "Slave"]

OFFSET_DEGREES = (0, 90, 180, 270)
"""Offset angles the genderless connector mates at; the offset digit is ``index + 1``."""


class Slave:
    """The slave of one module instance.

    Args:
        serial: Unique identity of the physical module (it survives unplugging).
        spec: The module's intrinsic parameters (in the slave's firmware).

    Attributes:
        serial: Identity.
        spec: Intrinsic parameters.
        port: Own port mated toward the parent (``pa``), ``None`` for a base or a loose module.
        offset: Offset digit 1..4 detected on connection (0 for a base or a loose module).
        forced_code: When set, the slave reports this string instead of its codes (a firmware
            fault, for tests).
    """

    def __init__(self, serial: str, spec: ModuleSpec) -> None:
        self.serial = serial
        self.spec = spec
        self.port: int | None = None
        self.offset = 0
        self.forced_code: str | None = None

    def __repr__(self) -> str:
        return f"Slave({self.serial!r}, {self.spec.id} {self.spec.name})"

    def connect(self, port: int, offset_deg: int) -> None:
        """Detect a connection on own ``port`` toward the parent at ``offset_deg`` degrees.

        Raises:
            BusError: A base (it has no parent), a port the module does not have, or an angle
                the connector cannot mate at.
        """
        where = f"slave {self.serial} ({self.spec.id} {self.spec.name})"
        if self.spec.kind == "base":
            raise BusError(f"{where}: a base module is never connected to a parent")
        if not validate.is_integer(port) or not 0 <= port < len(self.spec.ports):
            raise BusError(f"{where}: has no port {port!r}, {one_of(range(len(self.spec.ports)))}")
        if offset_deg not in OFFSET_DEGREES:
            raise BusError(
                f"{where}: the connector mates at {one_of(OFFSET_DEGREES)} degrees, not {offset_deg!r}"
            )
        self.port = int(port)
        self.offset = OFFSET_DEGREES.index(offset_deg) + 1

    def disconnect(self) -> None:
        """The module is unplugged from its parent."""
        self.port = None
        self.offset = 0

    def code(self, child_port: int | None) -> str:
        """The five-digit code of the chain that leaves through ``child_port``.

        ``child_port`` is ``None`` for a single-port module that ends its chain at its tool frame.

        Raises:
            BusError: The slave is not connected, or ``(pa, child_port)`` is not one of its branches.
        """
        if self.forced_code is not None:
            return self.forced_code
        spec = self.spec
        if spec.kind == "base":
            if child_port is None or not 0 <= child_port < len(spec.ports):
                raise BusError(f"slave {self.serial}: base {spec.id} has no child port {child_port!r}")
            return f"{spec.id}{child_port + 1}0"
        if self.port is None:
            raise BusError(f"slave {self.serial} ({spec.id} {spec.name}) is not connected")
        try:
            branch = spec.branch_for(self.port, child_port)
        except CodeError as exc:
            raise BusError(f"slave {self.serial}: {exc}") from None
        return f"{spec.id}{branch.index}{self.offset}"
