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
from modman.design.skeleton import Gene, build_steps, signature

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


def enumerate_assemblies(
    inventory: Mapping[str, int],
    catalog: Catalog,
    *,
    max_modules: int,
    T_world_base: NDArray[np.float64] | None = None,
    position_only: bool = False,
    limit: int | None = None,
    keys: bool = True,
) -> Enumeration:
    """All distinct serial assemblies of an inventory (see the module docstring), in code order.

    The compiled orderly walk (:mod:`modman.design.canonical`) emits each class once, as its
    smallest code, with its multiplicity; no set of classes is kept. The search runs the same
    walk partitioned on its workers (:mod:`modman.design.partition`).

    Args:
        inventory: Module ID -> count owned.
        catalog: The catalog of the IDs.
        max_modules: Most modules in an assembly, base and end effector included.
        T_world_base: ``(4, 4)`` base pose (the skeletons are in world coordinates).
        position_only: Merge assemblies that differ only in the tool frame's orientation.
        limit: Stop (``complete=False``) once more than this many distinct assemblies are found.
        keys: Compute each candidate's :func:`~modman.design.skeleton.signature` (``key``; about
            30 us each).
    """
    from modman.design.canonical import space_of, walk

    base_pose = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=np.float64)
    space = space_of(
        inventory, catalog, max_modules=max_modules, T_world_base=base_pose, position_only=position_only
    )
    out: list[Candidate] = []
    raw = 0
    complete = True
    for ch, ln, mu in walk(space):
        for row, n, m in zip(ch, ln, mu, strict=True):
            genes = space.genes(row[:n])
            key = b""
            if keys:
                key = signature(build_steps(genes, catalog, base_pose), position_only=position_only)
            out.append(Candidate(genes, int(m), key))
            raw += int(m)
            if limit is not None and len(out) > limit:
                complete = False
                break
        if not complete:
            break
    return Enumeration(candidates=tuple(out), raw_count=raw, complete=complete)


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
