"""Assemblies: which module instances hang from which ports, with which offsets.

An :class:`Assembly` is the tree of module instances that connection codes (or an assembly file)
describe, plus its chains in order: chain ``k`` ends at end effector ``ee{k}``. It is validated
against a catalog when built and is immutable afterwards.

Two entries of different chains are the same instance iff their parents are the same instance,
they hang from the same child port of it, and they have the same module ID, parent port and
offset. Chains never re-merge after they diverge.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from modman.catalog import Catalog, ModuleSpec, as_catalog, builtin_catalog
from modman.catalog.loader import read_yaml
from modman.errors import AssemblyError, CatalogError, CodeError, ModmanError, one_of
from modman.fileschema import Index, Integer, ModuleId, NonEmpty, Schema, convert, read_text
from modman.protocol import (
    MAX_MODULES,
    OFFSET_DEGREES,
    ModuleCode,
    format_chains,
    offset_degrees,
    offset_digit,
    parse_chains,
    where,
)

__all__ = ["OFFSET_DEGREES", "Assembly", "ChainEnd", "Instance", "assemble"]

FILE_SCHEMA = "modman-assembly/1"


@dataclass(frozen=True, slots=True)
class Instance:
    """One module instance of an assembly.

    Attributes:
        module_id: Catalog module ID.
        parent: Index of the parent instance, ``None`` for the base.
        parent_port: Port of the parent this instance hangs from (the parent's child port).
        port: This instance's own port toward the parent (its parent port ``pa``).
        offset: Offset digit ``d`` (1..4 for 0..270 degrees); 0 for the base.
    """

    module_id: str
    parent: int | None = None
    parent_port: int | None = None
    port: int | None = None
    offset: int = 0


@dataclass(frozen=True, slots=True)
class ChainEnd:
    """Where a chain ends: an instance and its child port (``None``: the module's tool frame)."""

    instance: int
    port: int | None


@dataclass(frozen=True)
class Assembly:
    """A validated tree of module instances with its chains in order.

    Build one with :func:`assemble` (from codes), :meth:`from_file`, or :meth:`from_instances`.

    Attributes:
        instances: Module instances; ``instances[0]`` is the base, parents come before children.
        chains: Chain ends in order; chain ``k`` ends at end effector ``ee{k}``.
        catalog: The catalog the module IDs refer to.
    """

    instances: tuple[Instance, ...]
    chains: tuple[ChainEnd, ...]
    catalog: Catalog = field(compare=False, repr=False)

    def __post_init__(self) -> None:
        _validate(self.instances, self.chains, self.catalog)

    # --- construction ----------------------------------------------------------------------

    @classmethod
    def from_codes(cls, codes: str, catalog: Catalog | None = None) -> Assembly:
        """Parse connection codes (chains joined by ``;``), keeping the typed chain order."""
        return assemble(codes, catalog)

    @classmethod
    def from_instances(
        cls,
        instances: Sequence[Instance],
        catalog: Catalog | None = None,
        *,
        end_ports: Mapping[int, Sequence[int]] | None = None,
    ) -> Assembly:
        """Build from instances, with chains in canonical order (depth first, ports ascending).

        A leaf instance ends a chain at its only free port (a single-port module at its tool
        frame). ``end_ports`` names chain-ending ports explicitly: required for leaves with
        several free ports, and allowed on any free port of any instance.
        """
        catalog = catalog or builtin_catalog()
        instances = tuple(instances)
        _validate_tree(instances, catalog)
        end_ports = {int(k): tuple(v) for k, v in (end_ports or {}).items()}
        children: dict[tuple[int, int], int] = {}
        for i, inst in enumerate(instances[1:], start=1):
            assert inst.parent is not None and inst.parent_port is not None
            children[(inst.parent, inst.parent_port)] = i
        chains: list[ChainEnd] = []

        def visit(i: int) -> None:
            inst = instances[i]
            spec = catalog[inst.module_id]
            if spec.is_terminal:
                if i in end_ports:
                    raise AssemblyError(
                        f"instance {i} ({spec.id} {spec.name}): a single-port module ends its chain at "
                        "its tool frame and takes no end_port"
                    )
                chains.append(ChainEnd(i, None))
                return
            free = [p for p in range(len(spec.ports)) if p != inst.port and (i, p) not in children]
            ends = end_ports.get(i, ())
            for p in ends:
                if p not in free:
                    raise AssemblyError(
                        f"instance {i} ({spec.id} {spec.name}): end_port {p} is not a free port, "
                        f"{one_of(free)}"
                    )
            has_child = any((i, p) in children for p in range(len(spec.ports)))
            if not has_child and not ends:
                if len(free) != 1:
                    raise AssemblyError(
                        f"instance {i} ({spec.id} {spec.name}): nothing hangs from it and it has "
                        f"{len(free)} free ports, so it needs 'end_port', {one_of(free)}"
                    )
                ends = (free[0],)
            for p in range(len(spec.ports)):
                if (i, p) in children:
                    visit(children[(i, p)])
                elif p in ends:
                    chains.append(ChainEnd(i, p))

        visit(0)
        return cls(instances=instances, chains=tuple(chains), catalog=catalog)

    @classmethod
    def from_file(cls, path: str | Path, catalog: Catalog | None = None) -> Assembly:
        """Read an assembly file (JSON or YAML); its chains are taken in canonical order.

        The file holds a list of instances (or a mapping with ``schema: modman-assembly/1`` and
        ``modules: [...]``). Each instance has ``module`` (ID string), and all but the first (the
        base) have ``parent`` (instance index), ``parent_port``, ``port`` and ``offset`` (degrees:
        0, 90, 180 or 270); optional ``end_port`` (an int or a list) names chain-ending ports.
        """
        p = Path(path)
        text = read_text(p, "assembly file", error=AssemblyError)
        try:
            data = json.loads(text) if p.suffix.lower() == ".json" else read_yaml(text, p.name)
        except json.JSONDecodeError as exc:
            raise AssemblyError(f"{p.name}: not valid JSON at line {exc.lineno}: {exc.msg}") from None
        except RecursionError:
            raise AssemblyError(f"{p.name}: not valid JSON: nested too deeply") from None
        except ValueError as exc:  # e.g. an integer beyond Python's 4300-digit conversion limit
            raise AssemblyError(f"{p.name}: not valid JSON: {exc}") from None
        except CatalogError as exc:
            raise AssemblyError(str(exc)) from None
        return cls.from_data(data, catalog, source=p.name)

    @classmethod
    def from_data(cls, data: Any, catalog: Catalog | None = None, *, source: str = "<data>") -> Assembly:
        """Build from parsed assembly-file data (see :meth:`from_file`)."""
        if isinstance(data, Mapping):
            if data.get("schema", FILE_SCHEMA) != FILE_SCHEMA:
                raise AssemblyError(
                    f"{source}: unsupported 'schema' {data.get('schema')!r}, expected {FILE_SCHEMA!r}"
                )
            data = convert(data, _AssemblyFile, source, error=AssemblyError).modules
        elif not isinstance(data, list) or not data:
            raise AssemblyError(f"{source}: an assembly is a non-empty list of module instances")
        else:
            data = convert(data, list[_Instance], source, error=AssemblyError)
        instances: list[Instance] = []
        end_ports: dict[int, list[int]] = {}
        for i, entry in enumerate(data):
            at = f"{source}, instance {i}"
            if i == 0:
                for key in ("parent", "parent_port", "port"):
                    if getattr(entry, key) is not None:
                        raise AssemblyError(f"{at}: the base (first instance) takes no {key!r}")
                if entry.offset not in (0, None):
                    raise AssemblyError(f"{at}: the base (first instance) has no offset")
                instances.append(Instance(module_id=entry.module))
            else:
                for key in ("parent", "parent_port", "port", "offset"):
                    if getattr(entry, key) is None:
                        raise AssemblyError(f"{at}: missing key {key!r}")
                assert entry.parent is not None and entry.offset is not None
                if entry.offset not in OFFSET_DEGREES:
                    raise AssemblyError(
                        f"{at}: 'offset' is {entry.offset!r} degrees, {one_of(OFFSET_DEGREES)}"
                    )
                if not 0 <= entry.parent < i:
                    raise AssemblyError(
                        f"{at}: 'parent' must be the index of an earlier instance (0..{i - 1}), "
                        f"got {entry.parent}"
                    )
                instances.append(
                    Instance(
                        module_id=entry.module,
                        parent=entry.parent,
                        parent_port=entry.parent_port,
                        port=entry.port,
                        offset=offset_digit(entry.offset),
                    )
                )
            if entry.end_port is not None:
                end_ports[i] = entry.end_port if isinstance(entry.end_port, list) else [entry.end_port]
        try:
            return cls.from_instances(instances, catalog, end_ports=end_ports)
        except ModmanError as exc:
            raise AssemblyError(f"{source}: {exc}") from None

    # --- views -----------------------------------------------------------------------------

    def module(self, i: int) -> ModuleSpec:
        """Catalog entry of instance ``i``."""
        return self.catalog[self.instances[i].module_id]

    def chain_path(self, k: int) -> tuple[int, ...]:
        """Instance indices of chain ``k``, base first."""
        path = [self.chains[k].instance]
        while (parent := self.instances[path[-1]].parent) is not None:
            path.append(parent)
        return tuple(reversed(path))

    def chain_codes(self, k: int) -> tuple[ModuleCode, ...]:
        """The five-digit codes of chain ``k``, base first."""
        path = self.chain_path(k)
        out = []
        for n, i in enumerate(path):
            inst = self.instances[i]
            child_port = self.instances[path[n + 1]].parent_port if n + 1 < len(path) else self.chains[k].port
            branch = self.module(i).branch_for(inst.port, child_port)
            out.append(ModuleCode(inst.module_id, branch.index, inst.offset))
        return tuple(out)

    def codes(self) -> str:
        """The connection-code string, chains in this assembly's order."""
        return format_chains(self.chain_codes(k) for k in range(len(self.chains)))

    def canonical(self) -> Assembly:
        """The same tree with its chains in canonical order (depth first, child ports ascending)."""
        ends: dict[int, list[int]] = {}
        for end in self.chains:
            if end.port is not None:
                ends.setdefault(end.instance, []).append(end.port)
        return Assembly.from_instances(self.instances, self.catalog, end_ports=ends)

    def children(self, i: int) -> dict[int, int]:
        """``{child port: child instance}`` of instance ``i``."""
        return {
            inst.parent_port: j
            for j, inst in enumerate(self.instances)
            if inst.parent == i and inst.parent_port is not None
        }

    def free_ports(self, i: int) -> tuple[int, ...]:
        """Ports of instance ``i`` that neither its parent nor a child uses."""
        inst = self.instances[i]
        used = set(self.children(i)) | ({inst.port} if inst.port is not None else set())
        return tuple(p for p in range(len(self.module(i).ports)) if p not in used)

    def to_data(self) -> dict[str, Any]:
        """The assembly-file form (see :meth:`from_file`), JSON- and YAML-serialisable."""
        modules: list[dict[str, Any]] = []
        ends: dict[int, list[int]] = {}
        for end in self.chains:
            if end.port is not None:
                ends.setdefault(end.instance, []).append(end.port)
        for i, inst in enumerate(self.instances):
            entry: dict[str, Any] = {"module": inst.module_id}
            if inst.parent is not None:
                entry.update(
                    parent=inst.parent,
                    parent_port=inst.parent_port,
                    port=inst.port,
                    offset=offset_degrees(inst.offset),
                )
            if i in ends:
                entry["end_port"] = ends[i][0] if len(ends[i]) == 1 else ends[i]
            modules.append(entry)
        return {"schema": FILE_SCHEMA, "modules": modules}

    def __str__(self) -> str:
        return self.codes()


# --- the file schema (see modman.fileschema) ----------------------------------------------------


class _Instance(Schema, frozen=True):
    label: ClassVar[tuple[str, ...]] = ("instance {index}",)
    module: ModuleId
    # required for every instance but the base (checked with the index, in Assembly.from_data)
    parent: Index | None = None
    parent_port: Index | None = None
    port: Index | None = None
    offset: Integer | None = None  # degrees: 0, 90, 180 or 270
    end_port: Index | list[Index] | None = None
    name: str | None = None  # a label for people; not interpreted


class _AssemblyFile(Schema, frozen=True):
    modules: NonEmpty[list[_Instance]]
    schema: str = FILE_SCHEMA


def assemble(codes: str, catalog: Catalog | None = None) -> Assembly:
    """Build the :class:`Assembly` that connection codes describe, keeping the typed order.

    Args:
        codes: Chains of five-digit codes, ``-`` within a chain and ``;`` between chains; every
            chain starts at the base. Example: ``"00010-21114-00212-22214-00512-23112-00101"``.
        catalog: Module catalog; the built-in ModMan catalog by default.

    Raises:
        CodeError: A malformed code, unknown module, bad branch or offset digit, a base that is
            not first, a module after an end effector.
        AssemblyError: Chains that put different modules on one port, a chain ending on a port
            another chain continues through, or a duplicate chain.
    """
    catalog = as_catalog(catalog)
    chains = parse_chains(codes)
    instances: list[Instance] = []
    children: dict[tuple[int, int], int] = {}  # (instance, child port) -> instance
    ends: list[ChainEnd] = []
    end_at: dict[tuple[int, int | None], int] = {}  # chain end -> chain index
    for c, chain in enumerate(chains):
        current, child_port = -1, None
        for pos, code in enumerate(chain):
            at = _Where(c, pos, code)
            spec = _lookup(catalog, code, at)
            if pos == 0:
                if spec.kind != "base":
                    raise CodeError(
                        f"{at}: a chain starts with a base module, {spec.id} is kind {spec.kind!r}"
                    )
                if code.offset != 0:
                    raise CodeError(f"{at}: the base's offset digit is always 0, got {code.offset}")
                branch = _branch(spec, code, at)
                if not instances:
                    instances.append(Instance(module_id=spec.id))
                elif instances[0].module_id != spec.id:
                    raise CodeError(
                        f"{at}: every chain starts with the same base, chain 1 starts with "
                        f"{instances[0].module_id}"
                    )
                current, child_port = 0, branch.child_port
                continue
            if spec.kind == "base":
                raise CodeError(f"{at}: a base module may only be first in a chain")
            if child_port is None:
                prev = chain[pos - 1]
                raise CodeError(f"{at}: a module after an end effector ({prev.module_id} ends the chain)")
            if not 1 <= code.offset <= 4:
                raise CodeError(
                    f"{at}: offset digit must be 1..4 (0, 90, 180, 270 degrees), got {code.offset}"
                )
            branch = _branch(spec, code, at)
            key = (current, child_port)
            if key in end_at:
                raise AssemblyError(
                    f"{at}: chain {end_at[key] + 1} ends on port {child_port} of instance {current}, "
                    "which this chain continues through"
                )
            inst = Instance(
                module_id=spec.id,
                parent=current,
                parent_port=child_port,
                port=branch.parent_port,
                offset=code.offset,
            )
            if key in children:
                existing = instances[children[key]]
                if existing != inst:
                    raise AssemblyError(
                        f"{at}: port {child_port} of instance {current} "
                        f"({instances[current].module_id}) is already taken by "
                        f"{existing.module_id} (parent port {existing.port}, offset digit "
                        f"{existing.offset}) in an earlier chain"
                    )
                current = children[key]
            else:
                instances.append(inst)
                current = len(instances) - 1
                children[key] = current
            child_port = branch.child_port
        end_key = (current, child_port)
        last = where(c, len(chain) - 1, chain[-1])
        if end_key in end_at:
            raise AssemblyError(f"{last}: chain {c + 1} duplicates chain {end_at[end_key] + 1}")
        if child_port is not None and end_key in children:
            raise AssemblyError(
                f"{last}: chain {c + 1} ends on port {child_port} of instance {current}, which an "
                "earlier chain continues through"
            )
        end_at[end_key] = c
        ends.append(ChainEnd(current, child_port))
    return Assembly(instances=tuple(instances), chains=tuple(ends), catalog=catalog)


class _Where:
    """The place of a code for error messages, formatted only when an error is raised."""

    __slots__ = ("chain", "code", "position")

    def __init__(self, chain: int, position: int, code: ModuleCode) -> None:
        self.chain, self.position, self.code = chain, position, code

    def __str__(self) -> str:
        return where(self.chain, self.position, self.code)

    def __format__(self, spec: str) -> str:
        return str(self)


def _lookup(catalog: Catalog, code: ModuleCode, at: _Where) -> ModuleSpec:
    try:
        return catalog[code.module_id]
    except ModmanError as exc:
        raise type(exc)(f"{at}: {exc}") from None


def _branch(spec: ModuleSpec, code: ModuleCode, at: _Where) -> Any:
    try:
        return spec.branch(code.branch)
    except CodeError as exc:
        raise CodeError(f"{at}: {exc}") from None


def _validate_tree(instances: Sequence[Instance], catalog: Catalog) -> None:
    if not instances:
        raise AssemblyError("an assembly needs at least a base")
    if len(instances) > MAX_MODULES:
        raise AssemblyError(
            f"an assembly has at most {MAX_MODULES} modules (modman.protocol.MAX_MODULES), "
            f"this one has {len(instances):,}"
        )
    taken: dict[tuple[int, int], int] = {}
    for i, inst in enumerate(instances):
        at = f"instance {i} ({inst.module_id})"
        spec = catalog[inst.module_id]
        if i == 0:
            if spec.kind != "base":
                raise AssemblyError(
                    f"{at}: the first instance must be a base, {spec.id} is kind {spec.kind!r}"
                )
            if inst.parent is not None or inst.offset != 0:
                raise AssemblyError(f"{at}: the base has no parent and offset digit 0")
            continue
        if spec.kind == "base":
            raise AssemblyError(f"{at}: only the first instance may be a base")
        if inst.parent is None or not 0 <= inst.parent < i:
            raise AssemblyError(f"{at}: parent must be an earlier instance, got {inst.parent}")
        if not 1 <= inst.offset <= 4:
            raise AssemblyError(f"{at}: offset digit must be 1..4, got {inst.offset}")
        parent_spec = catalog[instances[inst.parent].module_id]
        if inst.parent_port is None or not 0 <= inst.parent_port < len(parent_spec.ports):
            raise AssemblyError(
                f"{at}: parent_port {inst.parent_port} is not a port of {parent_spec.id} "
                f"({parent_spec.name}), {one_of(range(len(parent_spec.ports)))}"
            )
        if inst.parent_port == instances[inst.parent].port:
            raise AssemblyError(
                f"{at}: parent_port {inst.parent_port} is the parent's own port toward its parent"
            )
        if parent_spec.is_terminal:
            raise AssemblyError(
                f"{at}: nothing can hang from end effector {parent_spec.id} ({parent_spec.name})"
            )
        if inst.port is None or not 0 <= inst.port < len(spec.ports):
            raise AssemblyError(
                f"{at}: port {inst.port} is not a port of {spec.id} ({spec.name}), "
                f"{one_of(range(len(spec.ports)))}"
            )
        key = (inst.parent, inst.parent_port)
        if key in taken:
            raise AssemblyError(
                f"{at}: port {inst.parent_port} of instance {inst.parent} is also taken by "
                f"instance {taken[key]}"
            )
        taken[key] = i


def _validate(instances: Sequence[Instance], chains: Sequence[ChainEnd], catalog: Catalog) -> None:
    _validate_tree(instances, catalog)
    if not chains:
        raise AssemblyError("an assembly needs at least one chain")
    children = {(inst.parent, inst.parent_port) for inst in instances[1:]}
    has_child = {inst.parent for inst in instances[1:]}
    seen: set[tuple[int, int | None]] = set()
    for k, end in enumerate(chains):
        if not 0 <= end.instance < len(instances):
            raise AssemblyError(f"chain {k + 1}: ends at unknown instance {end.instance}")
        spec = catalog[instances[end.instance].module_id]
        if spec.is_terminal != (end.port is None):
            raise AssemblyError(
                f"chain {k + 1}: a chain ends at a tool frame exactly when it ends at a single-port module"
            )
        if end.port is not None:
            if end.port == instances[end.instance].port or not 0 <= end.port < len(spec.ports):
                raise AssemblyError(f"chain {k + 1}: end port {end.port} is not a child port of {spec.id}")
            if (end.instance, end.port) in children:
                raise AssemblyError(
                    f"chain {k + 1}: ends on port {end.port} of instance {end.instance}, which another "
                    "chain continues through"
                )
        key = (end.instance, end.port)
        if key in seen:
            raise AssemblyError(f"chain {k + 1}: duplicate chain")
        seen.add(key)
    ended = {end.instance for end in chains}
    for i in range(len(instances)):
        if i not in has_child and i not in ended:
            raise AssemblyError(f"instance {i} ({instances[i].module_id}) ends no chain and has no children")
