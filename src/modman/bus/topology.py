"""From slave reports to a kinematic model: the master's side of automatic modeling.

A bus scan lists the slaves in topology order (EtherCAT's: depth first from the base, child ports
ascending), each with its parent, the parent port it hangs from, the codes it reports (one per
chain through it) and the size of its slot in the process image (one value per module joint).
:func:`collect` joins the codes into chains in that order, builds the assembly and the model with
the core algorithm (:func:`modman.assembly.assemble`, :func:`modman.model.build_model`), and maps
every model joint to its slave and its place in the process image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modman.assembly import Assembly, assemble
from modman.bus.errors import BusError
from modman.catalog import Catalog, as_catalog
from modman.errors import ModmanError
from modman.model import Model, build_model
from modman.protocol import ModuleCode

__all__ = ["SlaveReport", "Topology", "collect"]


@dataclass(frozen=True, slots=True)
class SlaveReport:
    """What one slave tells the master during a scan.

    Attributes:
        serial: The slave's identity.
        parent: Position (in the scan) of its parent, ``None`` for the base.
        parent_port: The parent's port it is mated to, ``None`` for the base.
        codes: ``((child_port, code), ...)``, one per chain through the slave: ``child_port``
            is the port the chain leaves by, ``None`` at a single-port module's tool frame.
        joints: Number of joint values in its process-image slot (its module's joints).
    """

    serial: str
    parent: int | None
    parent_port: int | None
    codes: tuple[tuple[int | None, str], ...]
    joints: int


@dataclass(frozen=True, eq=False)
class Topology:
    """A validated scan.

    Attributes:
        reports: The scan, in topology order.
        codes: The connection codes, chains in topology order.
        model: The kinematic model built from them.
        instance_serial: Serial of the slave of each assembly instance.
        image_index: ``(n,)`` position of each model joint in the process image.
        image_size: Number of values in the process image.
    """

    reports: tuple[SlaveReport, ...]
    codes: str
    model: Model
    instance_serial: tuple[str, ...]
    image_index: NDArray[np.int64]
    image_size: int

    @property
    def assembly(self) -> Assembly:
        """The assembly the codes describe."""
        return self.model.assembly

    @property
    def serials(self) -> tuple[str, ...]:
        """Serials in topology order."""
        return tuple(r.serial for r in self.reports)

    def joint_keys(self) -> tuple[tuple[str, int], ...]:
        """``(serial, module joint)`` of every model joint: stable across topology changes."""
        return tuple((self.instance_serial[j.instance], j.module_joint) for j in self.model.joints)

    def joint_slaves(self) -> tuple[str, ...]:
        """Serial of the slave of every model joint."""
        return tuple(self.instance_serial[j.instance] for j in self.model.joints)


def _check_code(text: str, catalog: Catalog, who: str, is_base: bool) -> ModuleCode:
    """One slave's code, checked on its own against the catalog (errors name the slave)."""
    if not isinstance(text, str):  # a driver passes on whatever the slave sent
        raise BusError(f"{who} reported a bad code {text!r}: not a string of five digits")
    try:
        code = ModuleCode.parse(text)
    except ModmanError:
        raise BusError(f"{who} reported a bad code {text!r}: not five digits") from None
    try:
        spec = catalog[code.module_id]
        spec.branch(code.branch)
    except ModmanError as exc:
        raise BusError(f"{who} reported a bad code {text!r}: {exc}") from None
    if is_base != (spec.kind == "base"):
        where = "the first slave must be a base" if is_base else "only the first slave may be a base"
        raise BusError(f"{who} reported a bad code {text!r}: {where}, {spec.id} is kind {spec.kind!r}")
    if (code.offset != 0) if is_base else not 1 <= code.offset <= 4:
        valid = "0 for a base" if is_base else "1..4 (0, 90, 180, 270 degrees)"
        raise BusError(f"{who} reported a bad code {text!r}: offset digit {code.offset}, must be {valid}")
    return code


def collect(reports: tuple[SlaveReport, ...], catalog: Catalog | None = None) -> Topology:
    """Build the model of a scan.

    Raises:
        BusError: No slaves, a malformed or inconsistent code (naming the slave that sent it), or
            a process-image slot that does not fit the reported module.
        ConfigurationError: ``catalog`` is not a :class:`~modman.catalog.Catalog`.
    """
    catalog = as_catalog(catalog)
    if not reports:
        raise BusError("the bus scan found no slaves (no base module)")
    children: dict[tuple[int, int], int] = {}
    for pos, r in enumerate(reports):
        if (r.parent is None) != (pos == 0):
            raise BusError(f"slave {r.serial} (position {pos}): only the first slave of a scan is the base")
        if r.parent is not None:
            if not 0 <= r.parent < pos or r.parent_port is None:
                raise BusError(f"slave {r.serial} (position {pos}): bad parent position {r.parent}")
            children[(r.parent, r.parent_port)] = pos
    parsed: list[dict[int | None, ModuleCode]] = []
    for pos, r in enumerate(reports):
        if not r.codes:
            raise BusError(f"slave {r.serial} (position {pos}) reported no code")
        mine: dict[int | None, ModuleCode] = {}
        for child_port, text in r.codes:
            mine[child_port] = _check_code(text, catalog, f"slave {r.serial} (position {pos})", pos == 0)
        parsed.append(mine)

    # chains in topology order: wherever a chain leaves a slave through no child
    ends = [(pos, port) for pos in range(len(reports)) for port in parsed[pos] if (pos, port) not in children]
    paths: list[list[tuple[int, int | None]]] = []
    parent_of = {pos: (r.parent, r.parent_port) for pos, r in enumerate(reports)}
    for pos, port in ends:
        path: list[tuple[int, int | None]] = [(pos, port)]
        while (up := parent_of[path[-1][0]])[0] is not None:
            assert up[0] is not None
            path.append((up[0], up[1]))
        paths.append(list(reversed(path)))
    chains = []
    for path in paths:
        tokens = []
        for pos, port in path:
            if port not in parsed[pos]:
                raise BusError(
                    f"slave {reports[pos].serial} (position {pos}) reported no code for its port {port}, "
                    "where a child is connected"
                )
            tokens.append(str(parsed[pos][port]))
        chains.append("-".join(tokens))
    codes = ";".join(chains)
    try:
        model = build_model(assemble(codes, catalog))
    except ModmanError as exc:
        raise BusError(f"the slaves' codes {codes} are rejected: {exc}") from None

    # assembly instances <- slaves, along the same chains
    asm = model.assembly
    instance_pos: dict[int, int] = {}
    for k, path in enumerate(paths):
        for inst, (pos, _) in zip(asm.chain_path(k), path, strict=True):
            if instance_pos.setdefault(inst, pos) != pos:
                raise BusError(f"the slaves' codes {codes} do not match the bus topology")
    if sorted(instance_pos.values()) != list(range(len(reports))):
        raise BusError(f"the slaves' codes {codes} do not match the bus topology")
    offsets = np.cumsum([0] + [r.joints for r in reports])
    for inst, pos in instance_pos.items():
        spec = asm.module(inst)
        if reports[pos].joints != spec.dof:
            raise BusError(
                f"slave {reports[pos].serial} (position {pos}) has {reports[pos].joints} joint values, but "
                f"module {spec.id} ({spec.name}) has {spec.dof} joints"
            )
    image_index = np.array(
        [offsets[instance_pos[j.instance]] + j.module_joint for j in model.joints], dtype=np.int64
    )
    image_index.setflags(write=False)
    return Topology(
        reports=tuple(reports),
        codes=codes,
        model=model,
        instance_serial=tuple(reports[instance_pos[i]].serial for i in range(len(asm.instances))),
        image_index=image_index,
        image_size=int(offsets[-1]),
    )
