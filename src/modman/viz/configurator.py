"""Editing an assembly the way a user re-plugs modules: attach, insert, remove, re-mount.

Pure functions from one validated :class:`~modman.assembly.Assembly` to another (no viser here),
so the viewer's configurator panel and the tests share them. After every edit the instances are
renumbered depth first (parents before children, child ports ascending) and the chains are put
in canonical order. A chain keeps ending where it ended while that port stays free; a leaf module
whose chains all went ends one chain at each of its free ports.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from modman.assembly import OFFSET_DEGREES, Assembly, Instance
from modman.catalog import Catalog
from modman.errors import AssemblyError, ConfigurationError, one_of

__all__ = ["Slot", "attach", "module_tree", "remove", "set_offset", "slots"]


@dataclass(frozen=True, slots=True)
class Slot:
    """A child port of an instance: free, or holding ``child``.

    Attributes:
        instance: The instance owning the port.
        port: The port index.
        child: Instance plugged into it, ``None`` when free.
    """

    instance: int
    port: int
    child: int | None = None

    def label(self, asm: Assembly) -> str:
        """Human-readable name, e.g. ``m5 231 joint_small_a: port 1 (distal), free``."""
        spec = asm.module(self.instance)
        where = f"m{self.instance} {spec.id} {spec.name}: port {self.port} ({spec.ports[self.port].name})"
        if self.child is None:
            return f"{where}, free"
        return f"{where}, insert before m{self.child} {asm.instances[self.child].module_id}"


def slots(asm: Assembly, *, free_only: bool = False) -> tuple[Slot, ...]:
    """Every child port of every instance that can take a module, in instance order."""
    out = []
    for i in range(len(asm.instances)):
        spec = asm.module(i)
        if spec.is_terminal:
            continue
        children = asm.children(i)
        for p in range(len(spec.ports)):
            if p == asm.instances[i].port or (free_only and p in children):
                continue
            out.append(Slot(i, p, children.get(p)))
    return tuple(out)


def _offset_digit(offset_deg: int) -> int:
    if offset_deg not in OFFSET_DEGREES:
        raise ConfigurationError(f"offset {offset_deg!r} degrees is not {one_of(OFFSET_DEGREES)}")
    return OFFSET_DEGREES.index(offset_deg) + 1


def _chain_ports(asm: Assembly) -> dict[int, list[int]]:
    ends: dict[int, list[int]] = {}
    for end in asm.chains:
        if end.port is not None:
            ends.setdefault(end.instance, []).append(end.port)
    return ends


def _rebuild(
    instances: Sequence[Instance | None], ends: Mapping[int, Sequence[int]], catalog: Catalog
) -> tuple[Assembly, list[int]]:
    """Renumber ``instances`` (``None``: removed) depth first and build the assembly.

    Returns:
        The assembly and, per old index, the new index (``-1`` when removed).
    """
    children: dict[int, list[tuple[int, int]]] = {}
    for i, inst in enumerate(instances):
        if inst is not None and inst.parent is not None:
            assert inst.parent_port is not None
            children.setdefault(inst.parent, []).append((inst.parent_port, i))
    order: list[int] = []

    def visit(i: int) -> None:
        order.append(i)
        for _, c in sorted(children.get(i, [])):
            visit(c)

    visit(0)
    new_index = [-1] * len(instances)
    for new, old in enumerate(order):
        new_index[old] = new
    renumbered = []
    for old in order:
        inst = instances[old]
        assert inst is not None
        if inst.parent is not None:
            inst = dataclasses.replace(inst, parent=new_index[inst.parent])
        renumbered.append(inst)
    end_ports: dict[int, list[int]] = {}
    for new, old in enumerate(order):
        inst = renumbered[new]
        spec = catalog[inst.module_id]
        if spec.is_terminal:
            continue
        used = {inst.port} | {p for p, _ in children.get(old, [])}
        free = [p for p in range(len(spec.ports)) if p not in used]
        kept = [p for p in ends.get(old, ()) if p in free]
        if not kept and not children.get(old):
            kept = free
        if kept:
            end_ports[new] = kept
    return Assembly.from_instances(renumbered, catalog, end_ports=end_ports), new_index


def attach(
    asm: Assembly, slot: Slot | tuple[int, int], module_id: str, *, port: int = 0, offset_deg: int = 0
) -> tuple[Assembly, int]:
    """Plug module ``module_id`` by its port ``port`` into ``slot`` with an offset.

    A slot that holds a child is an insertion: the child moves, with its own port and offset, to
    the new module's lowest port other than ``port``.

    Returns:
        The new assembly and the new module's instance index in it.

    Raises:
        ModmanError: Unknown module, a base, a bad port or offset, a slot that is not a child
            port, or an end effector inserted before another module.
    """
    catalog = asm.catalog
    spec = catalog[module_id]
    if spec.kind == "base":
        raise AssemblyError(f"module {spec.id} ({spec.name}) is a base; a base only starts an assembly")
    if isinstance(port, bool) or not (isinstance(port, int) and 0 <= port < len(spec.ports)):
        raise AssemblyError(
            f"module {spec.id} ({spec.name}) has no port {port!r}, {one_of(range(len(spec.ports)))}"
        )
    digit = _offset_digit(offset_deg)
    instance, p = (slot.instance, slot.port) if isinstance(slot, Slot) else slot
    valid = {(s.instance, s.port): s for s in slots(asm)}
    if (instance, p) not in valid:
        raise AssemblyError(
            f"instance {instance} port {p} is not a child port that takes a module, "
            f"{one_of(f'{s.instance}:{s.port}' for s in valid.values())}"
        )
    child = valid[(instance, p)].child
    instances: list[Instance | None] = list(asm.instances)
    new = len(instances)
    instances.append(Instance(spec.id, parent=instance, parent_port=p, port=port, offset=digit))
    if child is not None:
        others = [k for k in range(len(spec.ports)) if k != port]
        if spec.is_terminal or not others:
            raise AssemblyError(
                f"module {spec.id} ({spec.name}) has no second port: it cannot go between "
                f"instance {instance} and instance {child}"
            )
        old = instances[child]
        assert old is not None
        instances[child] = dataclasses.replace(old, parent=new, parent_port=others[0])
    result, index = _rebuild(instances, _chain_ports(asm), catalog)
    return result, index[new]


def remove(asm: Assembly, instance: int) -> Assembly:
    """Unplug ``instance`` and everything hanging from it.

    Raises:
        AssemblyError: The base, or an index that is not an instance.
    """
    if not 1 <= instance < len(asm.instances):
        raise AssemblyError(
            f"cannot remove instance {instance}: {one_of(range(1, len(asm.instances)))} (the base stays)"
        )
    instances: list[Instance | None] = list(asm.instances)
    doomed = {instance}
    for i in range(instance + 1, len(instances)):  # parents come before children
        parent = asm.instances[i].parent
        if parent in doomed:
            doomed.add(i)
    for i in doomed:
        instances[i] = None
    return _rebuild(instances, _chain_ports(asm), asm.catalog)[0]


def set_offset(asm: Assembly, instance: int, offset_deg: int) -> Assembly:
    """Re-mount ``instance`` on its parent with another offset (0, 90, 180, 270 degrees)."""
    if not 1 <= instance < len(asm.instances):
        raise AssemblyError(f"instance {instance} has no offset: {one_of(range(1, len(asm.instances)))}")
    instances: list[Instance | None] = list(asm.instances)
    instances[instance] = dataclasses.replace(asm.instances[instance], offset=_offset_digit(offset_deg))
    return _rebuild(instances, _chain_ports(asm), asm.catalog)[0]


def module_tree(asm: Assembly) -> str:
    """The module tree as a Markdown list: instance, module, ports, offset, DOF, chain ends."""
    ends = {k: [] for k in range(len(asm.instances))}  # type: dict[int, list[str]]
    for k, end in enumerate(asm.chains):
        ends[end.instance].append(f"ee{k}")
    lines = []

    def visit(i: int, depth: int) -> None:
        inst = asm.instances[i]
        spec = asm.module(i)
        text = f"**m{i}** `{spec.id}` {spec.name}"
        if inst.parent is not None:
            text += f" (on port {inst.parent_port} by port {inst.port}, {OFFSET_DEGREES[inst.offset - 1]}°)"
        if spec.dof:
            text += f", {spec.dof} DOF"
        if ends[i]:
            text += " → " + ", ".join(ends[i])
        lines.append("  " * depth + "- " + text)
        for _, child in sorted(asm.children(i).items()):
            visit(child, depth + 1)

    visit(0, 0)
    return "\n".join(lines)
