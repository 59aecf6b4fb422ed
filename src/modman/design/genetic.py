"""A seeded genetic search over the same serial assemblies, for inventories too large to enumerate.

An individual is a serial assembly (base, modules, end effector) that the inventory allows.
**Steady state, pipelined (changed).** The search asks for evaluations in asks of a quarter of the
population (:data:`ASKS_PER_GENERATION`), keeps up to :data:`IN_FLIGHT` asks out at once, and
breeds each new ask from the evaluations that have been told: the best ``population`` of the
archive (so the archive is the elite) as parents of binary tournaments, one-point crossover of the
middle modules (repaired to the inventory) and mutations (an offset, a mounting direction, a
module swapped, inserted or removed, another end effector). It proposes ``population x
(generations + 1)`` genomes in all, as the generational search it replaced did, but never waits
for a whole generation: it waits only for the oldest ask, and only when :data:`IN_FLIGHT` are out.
Individuals are compared by feasibility, then Pareto front, then how many filters they passed,
then DOF, mass and code. Assemblies with equal skeletons are evaluated once.

**Reproducible on every backend.** Every random choice comes from one generator seeded with the
task's seed, and the generator itself decides when it is told which ask's evaluations (always the
oldest, in submission order): what it breeds from never depends on when or where an evaluation
finished, so the same seed gives the same search in process, on a pool of any size or on Dask.
:func:`evolve` asks for evaluations and is told them (a generator): it does not know how they are
made.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from collections.abc import Generator

import numpy as np

from modman.design.enumerate import Candidate, moves
from modman.design.evaluate import FILTERS, Evaluation
from modman.design.ranking import objectives, pareto_fronts
from modman.design.skeleton import Gene, build_steps, signature
from modman.design.task import Task

__all__ = ["ASKS_PER_GENERATION", "IN_FLIGHT", "evolve"]

ASKS_PER_GENERATION = 4
"""Asks per population's worth of genomes (OUR CHOICE): an ask of a quarter of the population is
small enough that several are out at once and large enough to be worth a round trip."""
IN_FLIGHT = 4
"""Asks out at once at most (OUR CHOICE): one generation's worth, so breeding overlaps the
evaluation of the previous three asks and waits only for the oldest."""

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


def evolve(task: Task) -> Generator[list[Candidate] | None, list[Evaluation] | None, list[Evaluation]]:
    """The genetic search as a pipelined ask/tell generator (module docstring).

    It yields either an **ask** (a list of candidates to evaluate: assemblies not evaluated or
    asked yet, one per skeleton), to which the driver replies ``None`` at once (and starts
    evaluating it), or ``None``, to which the driver replies with the evaluations of the oldest
    ask not yet told, in its order (those whose evaluation failed left out). It returns every
    distinct evaluation made, sorted by genes. The generator alone decides when it waits, so its
    result does not depend on when or where the evaluations finish; it evaluates nothing itself,
    so :func:`modman.design.search.search` drives it on any backend::

        gen, out = evolve(task), collections.deque()
        try:
            asked = next(gen)
            while True:
                if asked is not None:
                    out.append(submit(asked))  # start evaluating, do not wait
                    asked = gen.send(None)
                else:
                    asked = gen.send(wait(out.popleft()))
        except StopIteration as done:
            evaluations = done.value
    """
    opts = task.search
    rng = np.random.default_rng(opts.seed)
    space = _Space(task, rng)
    position_only = task.position_only
    by_key: dict[bytes, Evaluation] = {}
    key_of: dict[Genome, bytes] = {}
    pending: set[bytes] = set()
    out: deque[dict[bytes, Candidate]] = deque()

    def key(g: Genome) -> bytes:
        if g not in key_of:
            key_of[g] = signature(
                build_steps(g, task.catalog, task.T_world_base), position_only=position_only
            )
        return key_of[g]

    def fresh(genomes: list[Genome]) -> dict[bytes, Candidate]:
        new: dict[bytes, Candidate] = {}
        for g in genomes:
            k = key(g)
            if k not in by_key and k not in pending and k not in new:
                new[k] = Candidate(g, 1, k)
        return new

    # the archive, kept sorted as it grows (breeding reads its best P after every ask): the
    # feasible ones with their objectives (fronts recomputed when one is added), the others by
    # their sort key, which no front changes
    feasible: list[Evaluation] = []
    objs: list[tuple[float, ...]] = []
    others: list[tuple[tuple[object, ...], Genome]] = []
    best: list[Genome] = []

    def told(asked: dict[bytes, Candidate], evals: list[Evaluation]) -> None:
        done = {e.genes: e for e in evals}
        added = False
        for k, c in asked.items():
            pending.discard(k)
            if c.genes in done:
                e = by_key[k] = done[c.genes]
                if e.feasible:
                    feasible.append(e)
                    objs.append(objectives(e))
                    added = True
                else:
                    bisect.insort(others, (_sort_key(e, {}), e.genes))
        if added:
            fronts = pareto_fronts(np.array(objs, dtype=np.float64))
            front = {e.genes: int(f) for e, f in zip(feasible, fronts, strict=True)}
            order = sorted(range(len(feasible)), key=lambda i: _sort_key(feasible[i], front))
            feasible[:] = [feasible[i] for i in order]
            objs[:] = [objs[i] for i in order]
        best[:] = [e.genes for e in feasible[:P]] + [g for _, g in others[: max(0, P - len(feasible))]]

    P = opts.population
    initial = [space.random() for _ in range(P)]

    def breed(n: int) -> list[Genome]:
        """``n`` children of the best ``P`` evaluated so far (the archive is the elite)."""
        parents = best or initial
        children: list[Genome] = []
        while len(children) < n:
            a = _tournament(parents, rng)
            b = _tournament(parents, rng)
            child = space.crossover(a, b) if rng.random() < 0.7 else a
            if rng.random() < 0.8:
                child = space.mutate(child)
            if space.valid(child):
                children.append(child)
        return children

    size = max(1, math.ceil(P / ASKS_PER_GENERATION))
    total = P * (opts.generations + 1)  # genomes proposed: the initial population and G broods
    proposed = 0
    while proposed < total or out:
        if proposed < total and len(out) < IN_FLIGHT:
            n = min(size, total - proposed, P - proposed if proposed < P else size)
            genomes = initial[proposed : proposed + n] if proposed < P else breed(n)
            proposed += n
            asked = fresh(genomes)
            if asked:
                pending.update(asked)
                out.append(asked)
                yield list(asked.values())
        else:
            evals = yield None
            told(out.popleft(), evals or [])
    return sorted(by_key.values(), key=lambda e: e.genes)


def _tournament(parents: list[Genome], rng: np.random.Generator) -> Genome:
    """The better of two random parents (``parents`` is sorted best first)."""
    i, j = int(rng.integers(len(parents))), int(rng.integers(len(parents)))
    return parents[min(i, j)]
