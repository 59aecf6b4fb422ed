"""The exhaustive search as one streaming pipeline: the space is cut into subtrees by prefix, and
each worker enumerates (:mod:`modman.design.canonical`), prunes and evaluates its subtrees itself.

**Partitions.** A partition is either the short assemblies (at most ``depth`` modules: a walk with
``max_modules = depth``) or one canonical non-terminal prefix of ``depth`` modules (a walk below
it, of the longer assemblies). Every distinct assembly is canonical in exactly one partition,
so the union of the partitions' outputs is the enumeration, with no set shared between workers.
``depth`` is the smallest that gives at least :data:`PARTITIONS` partitions. The plan depends on
the task only, not on the workers, so a checkpoint written on one backend resumes on any other.

**Cost.** A partition's cost is the number of raw assemblies below its prefix (counted exactly,
without enumerating: :func:`completions`); tasks group consecutive partitions up to
``1 / (TASKS_PER_WORKER * workers)`` of the total cost, so a worker's tasks take about equally long
and the slowest task bounds the tail. Results are keyed by partition, so the grouping and the
order of completion change nothing in the result.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

from modman.design.canonical import Space, space_of, walk
from modman.design.enumerate import Candidate
from modman.design.evaluate import Evaluation, TaskRef, evaluate_many, task_of
from modman.design.task import Task

__all__ = [
    "EVAL_BATCH",
    "PARTITIONS",
    "TASKS_PER_WORKER",
    "Part",
    "catalog_digest",
    "completions",
    "group",
    "plan",
    "plan_digest",
    "run_parts",
    "space_for",
    "space_for_task",
]

PARTITIONS = 512
"""Partitions at least (OUR CHOICE): enough to balance a few dozen workers, each still hundreds of
candidates in the 6-module example (905 partitions of 364 candidates on average)."""
TASKS_PER_WORKER = 12
"""Tasks per worker (OUR CHOICE): each task's result is one checkpoint transaction and one round
trip; a dozen per worker keeps both negligible and the last task short."""
EVAL_BATCH = 1024
"""Candidates evaluated per kernel batch inside a task (OUR CHOICE: the IK batch amortises its
call overhead from a few hundred on)."""


@dataclass(frozen=True, slots=True)
class Part:
    """One partition: ``prefix`` (choice indices) and the walk's ``max_modules``; ``cost`` its raw
    assemblies; ``key`` its name in a checkpoint (``short:D`` or the prefix's codes)."""

    prefix: tuple[int, ...]
    max_modules: int
    cost: int
    key: str


def space_for_task(task: Task) -> Space:
    """The task's packed inventory (:func:`modman.design.canonical.space_of`)."""
    return space_of(
        task.inventory,
        task.catalog,
        max_modules=task.search.max_modules,
        T_world_base=task.T_world_base,
        position_only=task.position_only,
    )


@lru_cache(maxsize=8)
def space_for(ref: TaskRef) -> Space:
    """The packed inventory of a task reference, built once per worker process."""
    return space_for_task(task_of(ref))


def completions(space: Space, prefix: tuple[int, ...], max_modules: int) -> int:
    """Raw assemblies that start with ``prefix`` (all of them, for ``()``), by counting."""
    width = (space.mod_hi - space.mod_lo).tolist()
    term = space.is_term.tolist()
    base = space.is_base.tolist()

    @cache
    def count(left: tuple[int, ...], room: int) -> int:
        # room: modules that may still be added, the end effector included
        total = 0
        for k, n in enumerate(left):
            if n == 0 or base[k]:
                continue
            if term[k]:
                total += width[k]
            elif room >= 2:
                total += width[k] * count(tuple(c - (i == k) for i, c in enumerate(left)), room - 1)
        return total

    left = list(space.counts.tolist())
    for c in prefix:
        left[int(space.ch_mod[c])] -= 1
    if not prefix:
        return sum(width[k] * count(tuple(c - (i == k) for i, c in enumerate(left)), max_modules - 1)
                   for k in range(len(left)) if base[k] and left[k] > 0)  # fmt: skip
    return count(tuple(left), max_modules - len(prefix))


def plan(space: Space) -> list[Part]:
    """The partitions of the space (module docstring), in code order of their prefixes."""
    from modman.design.canonical import prefixes
    from modman.design.enumerate import codes_of

    M = space.max_modules
    depth, found = 1, []
    for depth in range(1, M):
        found = prefixes(space, depth)
        if len(found) >= PARTITIONS:
            break
    if M <= 2:
        depth, found = M, []
    parts = [Part((), depth, completions(space, (), depth), f"short:{depth}")]
    for p in found:
        parts.append(Part(p, M, completions(space, p, M), codes_of(space.genes(np.array(p)))))
    return parts


def group(parts: Sequence[Part], workers: int) -> list[list[Part]]:
    """Consecutive partitions grouped into tasks of about equal cost (module docstring)."""
    total = sum(p.cost for p in parts)
    target = max(1, math.ceil(total / (TASKS_PER_WORKER * max(1, workers))))
    out: list[list[Part]] = []
    cur: list[Part] = []
    cost = 0
    for p in parts:
        cur.append(p)
        cost += p.cost
        if cost >= target:
            out.append(cur)
            cur, cost = [], 0
    if cur:
        out.append(cur)
    return out


def catalog_digest(space: Space) -> str:
    """A digest of the packed catalog and inventory a space was built from."""
    h = hashlib.sha256(repr((space.ids, sorted(space.pk.index.items()))).encode())
    names = ("X_in", "T_out", "nj", "screws", "lower", "upper", "rated", "nn", "node_mass", "nc", "points")
    for name in names:
        h.update(np.ascontiguousarray(getattr(space.pk, name)).tobytes())
    for a in (space.counts, space.base, space.pconst):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(bytes([space.position_only]))
    return h.hexdigest()[:32]


def plan_digest(parts: Sequence[Part]) -> str:
    """A digest of a plan (a checkpoint belongs to one plan)."""
    h = hashlib.sha256()
    for p in parts:
        h.update(f"{p.key}|{p.max_modules}|{p.cost};".encode())
    return h.hexdigest()[:32]


def run_parts(ref: TaskRef, cheap_only: bool, parts: list[Part]) -> list[tuple[str, list[Evaluation]]]:
    """What a worker runs: walk each partition and evaluate its canonical assemblies as they come,
    in batches of :data:`EVAL_BATCH`; ``(key, evaluations in code order)`` per partition."""
    task = task_of(ref)
    space = space_for(ref)
    out = []
    for part in parts:
        evals: list[Evaluation] = []
        pending: list[Candidate] = []
        for ch, ln, mu in walk(space, part.prefix, max_modules=part.max_modules, batch=EVAL_BATCH):
            for row, n, m in zip(ch, ln, mu, strict=True):
                pending.append(Candidate(space.genes(row[:n]), int(m)))
            if len(pending) >= EVAL_BATCH:
                evals.extend(evaluate_many(pending, task, cheap_only=cheap_only))
                pending = []
        if pending:
            evals.extend(evaluate_many(pending, task, cheap_only=cheap_only))
        out.append((part.key, evals))
    return out
