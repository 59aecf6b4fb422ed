"""Hypothesis strategies: random valid assemblies over a catalog, in random chain order."""

from __future__ import annotations

from hypothesis import strategies as st

from modman.assembly import Assembly, Instance
from modman.catalog import Catalog


@st.composite
def assemblies(draw: st.DrawFn, catalog: Catalog, max_modules: int = 7, shuffle: bool = True) -> Assembly:
    """A random tree of modules from ``catalog``: random modules, ports, offsets and chain ends.

    Chains come in a random order (codes keep the typed order), unless ``shuffle`` is False.
    """
    bases = sorted(mid for mid, spec in catalog.items() if spec.kind == "base")
    others = sorted(mid for mid, spec in catalog.items() if spec.kind != "base")
    instances = [Instance(module_id=draw(st.sampled_from(bases)))]
    used: set[tuple[int, int]] = set()

    def free(i: int) -> list[int]:
        inst = instances[i]
        spec = catalog[inst.module_id]
        if spec.is_terminal:
            return []
        return [p for p in range(len(spec.ports)) if p != inst.port and (i, p) not in used]

    for _ in range(draw(st.integers(0, max_modules - 1))):
        slots = [(i, p) for i in range(len(instances)) for p in free(i)]
        if not slots:
            break
        parent, parent_port = draw(st.sampled_from(slots))
        mid = draw(st.sampled_from(others))
        spec = catalog[mid]
        port = draw(st.integers(0, len(spec.ports) - 1))
        instances.append(
            Instance(mid, parent=parent, parent_port=parent_port, port=port, offset=draw(st.integers(1, 4)))
        )
        used.add((parent, parent_port))
    end_ports: dict[int, list[int]] = {}
    for i in range(len(instances)):
        spec = catalog[instances[i].module_id]
        if spec.is_terminal:
            continue
        ports = free(i)
        has_child = any((i, p) in used for p in range(len(spec.ports)))
        if not has_child:  # a leaf: end a chain on one (or more) of its free ports
            end_ports[i] = sorted(draw(st.sets(st.sampled_from(ports), min_size=1)))
        elif ports and draw(st.booleans()):  # sometimes a chain also ends on a free port mid-tree
            end_ports[i] = [draw(st.sampled_from(ports))]
    asm = Assembly.from_instances(instances, catalog, end_ports=end_ports)
    if shuffle and len(asm.chains) > 1:
        order = draw(st.permutations(range(len(asm.chains))))
        asm = Assembly(instances=asm.instances, chains=tuple(asm.chains[k] for k in order), catalog=catalog)
    return asm
