"""A seeded genetic search over the same serial assemblies, for inventories too large to enumerate.

An individual is a serial assembly (base, modules, end effector) that the inventory allows. Each
generation keeps the best quarter (elitism) and fills the rest with children of binary
tournaments: one-point crossover of the middle modules (repaired to the inventory) and mutations
(an offset, a mounting direction, a module swapped, inserted or removed, another end effector).
Individuals are compared by feasibility, then Pareto front, then how many filters they passed,
then DOF, mass and code. Assemblies with equal skeletons are evaluated once. Every random choice
comes from one generator seeded with the task's seed, and evaluations come back in submission
order, so the search is reproducible on every backend. :func:`evolve` asks for evaluations and is
told them (a generator): it does not know how they are made.
"""

from __future__ import annotations

from collections.abc import Generator

import numpy as np

from modman.design.enumerate import Candidate, moves
from modman.design.evaluate import FILTERS, Evaluation
from modman.design.ranking import rank
from modman.design.skeleton import Gene, build_steps, signature
from modman.design.task import Task

__all__ = ["evolve"]

Genome = tuple[Gene, ...]


class _Space:
    """The inventory's choices, and random individuals and operators over them."""

    def __init__(self, task: Task, rng: np.random.Generator) -> None:
        self.task, self.rng = task, rng
        cat, inv = task.catalog, task.inventory
        ids = tuple(sorted(inv))
        self.max_modules = task.search.max_modules
        self.bases = [(m, b.index, 0) for m in ids if cat[m].kind == "base" for b in cat[m].branches]
        self.moves = moves(cat, ids)
        self.ends = [m for m in ids if m in self.moves and cat[m].is_terminal]
        self.middle = [m for m in ids if m in self.moves and not cat[m].is_terminal]

    def gene(self, mid: str) -> Gene:
        s, d = self.moves[mid][int(self.rng.integers(len(self.moves[mid])))]
        return (mid, s, d)

    def valid(self, g: Genome) -> bool:
        used: dict[str, int] = {}
        for m, _, _ in g:
            used[m] = used.get(m, 0) + 1
        return len(g) <= self.max_modules and all(used[m] <= self.task.inventory[m] for m in used)

    def repair(self, base: Gene, mid: list[Gene], end: Gene) -> Genome:
        left = dict(self.task.inventory)
        left[base[0]] -= 1
        left[end[0]] -= 1
        kept: list[Gene] = []
        for g in mid:
            if left.get(g[0], 0) > 0 and len(kept) + 2 < self.max_modules:
                left[g[0]] -= 1
                kept.append(g)
        return (base, *kept, end)

    def random(self) -> Genome:
        base = self.bases[int(self.rng.integers(len(self.bases)))]
        end = self.gene(self.ends[int(self.rng.integers(len(self.ends)))])
        # no genome holds more than max_modules of one module: the pool needs no more copies
        pool = [m for m in self.middle for _ in range(min(self.task.inventory[m], self.max_modules))]
        n = int(self.rng.integers(0, min(len(pool), self.max_modules - 2) + 1))
        picks = [pool[i] for i in self.rng.permutation(len(pool))[:n]]
        return self.repair(base, [self.gene(m) for m in picks], end)

    def crossover(self, a: Genome, b: Genome) -> Genome:
        ma, mb = list(a[1:-1]), list(b[1:-1])
        i = int(self.rng.integers(len(ma) + 1))
        j = int(self.rng.integers(len(mb) + 1))
        return self.repair(a[0], ma[:i] + mb[j:], b[-1] if self.rng.random() < 0.5 else a[-1])

    def mutate(self, g: Genome) -> Genome:
        base, mid, end = g[0], list(g[1:-1]), g[-1]
        kind = int(self.rng.integers(6))
        if kind == 5:  # another base or end effector
            if self.rng.random() < 0.5 and len(self.bases) > 1:
                base = self.bases[int(self.rng.integers(len(self.bases)))]
            else:
                end = self.gene(self.ends[int(self.rng.integers(len(self.ends)))])
            return self.repair(base, mid, end)
        if not mid:
            kind = 3
        k = int(self.rng.integers(len(mid))) if mid else 0
        if kind == 0 and mid:  # another offset
            m, s, _ = mid[k]
            mid[k] = (m, s, int(self.rng.integers(1, 5)))
        elif kind == 1 and mid:  # another branch (mounting direction)
            mid[k] = (mid[k][0], *self.gene(mid[k][0])[1:])
        elif kind == 2 and mid:  # another module
            mid[k] = self.gene(self.middle[int(self.rng.integers(len(self.middle)))])
        elif kind == 3 and self.middle:  # insert one
            new = self.gene(self.middle[int(self.rng.integers(len(self.middle)))])
            mid.insert(int(self.rng.integers(len(mid) + 1)), new)
        elif kind == 4 and mid:  # remove one
            del mid[k]
        return self.repair(base, mid, end)


def _sort_key(e: Evaluation, front: dict[tuple[Gene, ...], int]) -> tuple[object, ...]:
    passed = FILTERS.index(e.failed) if e.failed is not None else len(FILTERS)
    return (
        0 if e.feasible else 1,
        front.get(e.genes, 0),
        -passed,
        e.dof,
        round(e.mass, 9),
        e.genes,
    )


def evolve(task: Task) -> Generator[list[Candidate], list[Evaluation], list[Evaluation]]:
    """The genetic search as an ask/tell generator: it yields the candidates to evaluate next
    (assemblies not evaluated yet, one per skeleton) and is sent their evaluations, in order (those
    whose evaluation failed left out); it returns every distinct evaluation made, sorted by genes.

    It evaluates nothing itself, so :func:`modman.design.search.search` drives it on any backend::

        gen = evolve(task)
        try:
            batch = next(gen)
            while True:
                batch = gen.send(evaluate(batch))
        except StopIteration as done:
            evaluations = done.value
    """
    opts = task.search
    rng = np.random.default_rng(opts.seed)
    space = _Space(task, rng)
    position_only = task.position_only
    by_key: dict[bytes, Evaluation] = {}
    key_of: dict[Genome, bytes] = {}

    def key(g: Genome) -> bytes:
        if g not in key_of:
            key_of[g] = signature(
                build_steps(g, task.catalog, task.T_world_base), position_only=position_only
            )
        return key_of[g]

    def fresh(genomes: list[Genome]) -> dict[bytes, Candidate]:
        out: dict[bytes, Candidate] = {}
        for g in genomes:
            k = key(g)
            if k not in by_key and k not in out:
                out[k] = Candidate(g, 1, k)
        return out

    def told(asked: dict[bytes, Candidate], evals: list[Evaluation]) -> None:
        done = {e.genes: e for e in evals}
        for k, c in asked.items():
            if c.genes in done:
                by_key[k] = done[c.genes]

    population = [space.random() for _ in range(opts.population)]
    for _ in range(opts.generations):
        asked = fresh(population)
        if asked:
            told(asked, (yield list(asked.values())))
        scored = [by_key[key(g)] for g in population if key(g) in by_key]
        front = {e.genes: f for f, e in rank(list(by_key.values()))}
        scored.sort(key=lambda e: _sort_key(e, front))
        elite = [e.genes for e in scored[: max(1, opts.population // 4)]]
        parents = [e.genes for e in scored] or population
        children: list[Genome] = list(elite)
        while len(children) < opts.population:
            a = _tournament(parents, rng)
            b = _tournament(parents, rng)
            child = space.crossover(a, b) if rng.random() < 0.7 else a
            if rng.random() < 0.8:
                child = space.mutate(child)
            if space.valid(child):
                children.append(child)
        population = children
    asked = fresh(population)
    if asked:
        told(asked, (yield list(asked.values())))
    return sorted(by_key.values(), key=lambda e: e.genes)


def _tournament(parents: list[Genome], rng: np.random.Generator) -> Genome:
    """The better of two random parents (``parents`` is sorted best first)."""
    i, j = int(rng.integers(len(parents))), int(rng.integers(len(parents)))
    return parents[min(i, j)]
