"""Every serial assembly an inventory allows, with assemblies of identical kinematics counted once.

A serial assembly is a base, any sequence of the inventory's link and joint modules, each in any
of its branches (both mounting directions, or any port pair of a torso) and any of the four
offsets, and one end effector; at most ``max_modules`` modules in all.

Symmetry pruning is exact: two assemblies are merged only when their :class:`Skeleton` s are equal
(same world screws and tool frame at zero, hence the same map ``q -> T`` by the product of
exponentials; the same joint limits and ratings; the same masses, capsules and connector axes per
body; the same modules in the same order). Prefixes are merged the same way, together with the
port frame they end on, which makes every completion of them equal as well: a link tube turned by
90 degrees with the next module turned back, or mounted the other way round, is one assembly.
Offsets that a roll joint could absorb are *not* merged: they move that joint's range.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray

from modman.catalog import Catalog
from modman.design.skeleton import Gene, Step, apply_piece, pieces_of, signature, state_key

__all__ = [
    "Candidate",
    "Enumeration",
    "codes_of",
    "count_raw",
    "enumerate_assemblies",
    "enumerate_raw",
    "moves",
]

OFFSETS = (1, 2, 3, 4)


@dataclass(frozen=True, eq=False)
class Candidate:
    """A distinct assembly of the search.

    Attributes:
        genes: The representative's modules ``(ID, branch, offset)``, base first: the smallest
            code of its class of identical skeletons.
        multiplicity: How many raw assemblies (codes) it stands for.
        key: Its signature (empty when not computed).
    """

    genes: tuple[Gene, ...]
    multiplicity: int = 1
    key: bytes = b""

    @property
    def codes(self) -> str:
        """Connection codes of the representative."""
        return codes_of(self.genes)

    @property
    def modules(self) -> int:
        """Number of modules."""
        return len(self.genes)


def codes_of(genes: tuple[Gene, ...]) -> str:
    """Connection codes of a serial assembly given by its genes."""
    return "-".join(f"{m}{s}{d}" for m, s, d in genes)


@dataclass(frozen=True)
class Enumeration:
    """Result of :func:`enumerate_assemblies`.

    Attributes:
        candidates: Distinct assemblies, sorted by code.
        raw_count: Assemblies before pruning (the sum of multiplicities).
        complete: False when ``limit`` stopped the enumeration early.
    """

    candidates: tuple[Candidate, ...]
    raw_count: int
    complete: bool = True


def moves(catalog: Catalog, module_ids: tuple[str, ...]) -> dict[str, list[tuple[int, int]]]:
    """For each non-base module ID, its ``(branch, offset)`` choices."""
    out: dict[str, list[tuple[int, int]]] = {}
    for mid in module_ids:
        spec = catalog[mid]
        if spec.kind != "base":
            out[mid] = [(b.index, d) for b in spec.branches for d in OFFSETS]
    return out


@dataclass
class _State:
    genes: tuple[Gene, ...]
    steps: tuple[Step, ...]
    remaining: tuple[int, ...]
    multiplicity: int


class _LimitReachedError(Exception):
    pass


def enumerate_assemblies(
    inventory: Mapping[str, int],
    catalog: Catalog,
    *,
    max_modules: int,
    T_world_base: NDArray[np.float64] | None = None,
    position_only: bool = False,
    limit: int | None = None,
) -> Enumeration:
    """All distinct serial assemblies of an inventory (see the module docstring).

    Args:
        inventory: Module ID -> count owned.
        catalog: The catalog of the IDs.
        max_modules: Most modules in an assembly, base and end effector included.
        T_world_base: ``(4, 4)`` base pose (the skeletons are in world coordinates).
        position_only: Merge assemblies that differ only in the tool frame's orientation.
        limit: Stop (``complete=False``) once more than this many distinct assemblies are found.
    """
    base_pose = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=np.float64)
    ids = tuple(sorted(inventory))
    pieces = pieces_of(catalog)
    choice = moves(catalog, ids)
    finals: dict[bytes, _State] = {}
    raw = 0
    layer: dict[bytes, _State] = {}
    start = tuple(inventory[m] for m in ids)
    for k, mid in enumerate(ids):
        spec = catalog[mid]
        if spec.kind != "base":
            continue
        remaining = tuple(c - (i == k) for i, c in enumerate(start))
        for b in spec.branches:
            gene: Gene = (mid, b.index, 0)
            step = apply_piece(pieces[(mid, b.index)], gene, base_pose, 0, b"")
            _merge(layer, state_key(step), _State((gene,), (step,), remaining, 1))
    try:
        for depth in range(2, max_modules + 1):
            nxt: dict[bytes, _State] = {}
            for state in layer.values():
                last = state.steps[-1]
                seg0 = last.seg0 + pieces[(last.gene[0], last.gene[1])].dof
                for k, mid in enumerate(ids):
                    if state.remaining[k] == 0 or mid not in choice:
                        continue
                    terminal = catalog[mid].is_terminal
                    if not terminal and depth == max_modules:
                        continue  # no room left for an end effector
                    remaining = tuple(c - (i == k) for i, c in enumerate(state.remaining))
                    for s, d in choice[mid]:
                        gene = (mid, s, d)
                        step = apply_piece(pieces[(mid, s)], gene, last.out, seg0, last.digest)
                        new = _State(
                            (*state.genes, gene), (*state.steps, step), remaining, state.multiplicity
                        )
                        if terminal:
                            raw += state.multiplicity
                            _merge(finals, signature(new.steps, position_only=position_only), new)
                            if limit is not None and len(finals) > limit:
                                raise _LimitReachedError
                        else:
                            _merge(nxt, state_key(step), new)
            layer = nxt
    except _LimitReachedError:
        complete = False
    else:
        complete = True
    out = [Candidate(st.genes, st.multiplicity, key) for key, st in finals.items()]
    out.sort(key=lambda c: c.genes)
    return Enumeration(candidates=tuple(out), raw_count=raw, complete=complete)


def _merge(table: dict[bytes, _State], key: bytes, new: _State) -> None:
    old = table.get(key)
    if old is None:
        table[key] = new
        return
    # keep the smallest code as the representative: rankings break ties by code, so the pruned
    # and the unpruned search name the same assembly
    if new.genes < old.genes:
        new.multiplicity += old.multiplicity
        table[key] = new
    else:
        old.multiplicity += new.multiplicity


def enumerate_raw(
    inventory: Mapping[str, int], catalog: Catalog, *, max_modules: int
) -> Iterator[tuple[Gene, ...]]:
    """Every serial assembly without any pruning, as gene tuples (the brute-force reference)."""
    ids = tuple(sorted(inventory))
    choice = moves(catalog, ids)

    def extend(prefix: tuple[Gene, ...], left: dict[str, int]) -> Iterator[tuple[Gene, ...]]:
        depth = len(prefix) + 1
        for mid in ids:
            if left[mid] == 0 or mid not in choice:
                continue
            terminal = catalog[mid].is_terminal
            if not terminal and depth == max_modules:
                continue
            left[mid] -= 1
            for s, d in choice[mid]:
                genes = (*prefix, (mid, s, d))
                if terminal:
                    yield genes
                else:
                    yield from extend(genes, left)
            left[mid] += 1

    for mid in ids:
        spec = catalog[mid]
        if spec.kind == "base":
            left = dict(inventory)
            left[mid] -= 1
            for b in spec.branches:
                yield from extend(((mid, b.index, 0),), left)


def count_raw(inventory: Mapping[str, int], catalog: Catalog, *, max_modules: int) -> int:
    """Number of serial assemblies before pruning, by counting (no enumeration)."""
    ids = tuple(sorted(inventory))
    choice = moves(catalog, ids)
    width = {mid: len(v) for mid, v in choice.items()}
    terminal = {mid: catalog[mid].is_terminal for mid in choice}

    @cache
    def completions(left: tuple[int, ...], room: int) -> int:
        # room: modules that may still be added, the end effector included
        if room < 1:
            return 0
        total = 0
        for k, mid in enumerate(ids):
            if left[k] == 0 or mid not in choice:
                continue
            if terminal[mid]:
                total += width[mid]
            elif room >= 2:
                rest = tuple(c - (i == k) for i, c in enumerate(left))
                total += width[mid] * completions(rest, room - 1)
        return total

    start = tuple(inventory[m] for m in ids)
    total = 0
    for k, mid in enumerate(ids):
        spec = catalog[mid]
        if spec.kind == "base":
            left = tuple(c - (i == k) for i, c in enumerate(start))
            total += len(spec.branches) * completions(left, max_modules - 1)
    return total
