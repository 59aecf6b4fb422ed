"""The exhaustive search as one streaming pipeline: the space is cut into subtrees by prefix, and
each worker enumerates (:func:`modman.design.enumerate.walk`), prunes and evaluates its subtrees itself.

**Partitions.** A partition is either the short assemblies (at most ``depth`` modules: a walk with
``max_modules = depth``) or one canonical non-terminal prefix of ``depth`` modules (a walk below
it, of the longer assemblies). Every distinct assembly is canonical in exactly one partition,
so the union of the partitions' outputs is the enumeration, with no set shared between workers.
``depth`` is the smallest that gives at least :data:`PARTITIONS` partitions. The plan depends on
the task only, not on the workers, so a checkpoint written on one backend resumes on any other.

**Cost (changed: measured).** A partition's counted cost is the number of raw assemblies below its
prefix (exact, without enumerating: :func:`completions`). Each worker times every partition it
runs (:class:`PartResult`), and :class:`Sizer` groups consecutive partitions into tasks of about
:data:`TARGET_TASK_S` of measured time: seconds per raw assembly measured so far times the counted
cost (the first tasks, before any measurement, hold :data:`PROBE_PARTS` partitions each; the last
ones are cut shorter so that the workers finish together). Results are keyed by partition, so the
grouping and the order of completion change nothing in the result.

**What travels back.** A task returns, per partition, its feasible evaluations in full and the
counts of the rest (evaluated, rejected per filter, seconds per filter): that is all the ranking
and the result need. Every evaluation travels back only for a checkpoint or a caller that keeps
them all (:class:`Job`'s ``full``).

**Checkpoints.** Finished partitions of an exhaustive search are appended to an SQLite file
(:class:`Checkpoint`).

**Why SQLite (decision).** It is in the standard library (no new dependency), every append is
one transaction that either is in the file or is not (a search killed by SIGKILL mid-write leaves
the file as it was after the last commit: SQLite's journal rolls the torn transaction back on the
next open), and a partition is one row keyed by its name, so a resumed search asks for exactly
the partitions that are missing. Parquet (pyarrow) appends by writing whole new files and has no
transaction across them. The journal is WAL with ``synchronous=NORMAL``: a commit survives the
death of the process; only a power loss may drop the last few, which a resume then recomputes.

The rows hold the evaluations as msgpack (:mod:`msgspec`), never pickle, so opening a checkpoint
runs no code from the file. A checkpoint belongs to one search: its ``meta`` row holds the task,
the catalog's digest, the partition plan's digest and the format, and resuming with anything else
is refused.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from modman.design.enumerate import Candidate, Space, codes_of, prefixes, space_of, walk
from modman.design.errors import DesignError
from modman.design.evaluate import Evaluation, TaskRef, evaluate_many, task_of
from modman.design.task import Task

__all__ = [
    "EVAL_BATCH",
    "FORMAT",
    "MIN_TASK_S",
    "PARTITIONS",
    "PROBE_PARTS",
    "RATE_DECAY",
    "TARGET_TASK_S",
    "TASKS_PER_WORKER",
    "Checkpoint",
    "Job",
    "Part",
    "PartResult",
    "Sizer",
    "catalog_digest",
    "completions",
    "decode",
    "encode",
    "plan",
    "plan_digest",
    "run_parts",
    "space_for",
    "space_for_task",
    "tally",
]

PARTITIONS = 512
"""Partitions at least (OUR CHOICE): enough to balance a few dozen workers, each still hundreds of
candidates in the 6-module example (905 partitions of 364 candidates on average)."""
TARGET_TASK_S = 1.0
"""Seconds a task should take (OUR CHOICE): each task is one round trip (a few ms on Dask) and
one checkpoint transaction, under 1% of a second; short enough that the tail and a rerun after a
lost worker cost little."""
TASKS_PER_WORKER = 12
"""A task holds at most ``1 / (TASKS_PER_WORKER * workers)`` of the raw assemblies (OUR CHOICE:
the counted grouping that the measured one replaced, kept as a bound)."""
RATE_DECAY = 0.8
"""Weight of the earlier tasks in the measured rate, per task (OUR CHOICE: about the last five
tasks count)."""
MIN_TASK_S = 0.1
"""Seconds a task takes at least (OUR CHOICE), when the last tasks are cut short."""
PROBE_PARTS = 2
"""Partitions per task before any partition has been timed (OUR CHOICE: a partition of the
6-module search takes about 0.1 s, of the 7-module search about 0.6 s)."""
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
    """The task's packed inventory (:func:`modman.design.enumerate.space_of`)."""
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


class Sizer:
    """Cuts the partitions, in order, into tasks of about :data:`TARGET_TASK_S` each, by their
    measured cost (module docstring).

    The model is linear in the counted cost: ``seconds = rate * raw assemblies``, ``rate`` the
    measured seconds over the counted raw assemblies of the finished tasks (the workers time each
    partition), both sums decaying by :data:`RATE_DECAY` per task, so the rate follows the
    partitions' drift in code order. Until every worker's first task has been measured, tasks take
    :data:`PROBE_PARTS` partitions. A task never holds more than ``1 / (TASKS_PER_WORKER *
    workers)`` of all raw assemblies (the counted grouping this replaced), whatever the rate says
    (a first rate measured on cheap partitions once made a task of 53 s), nor, near the end, more
    than the raw assemblies or the predicted time left over ``2 * workers`` (at least
    :data:`MIN_TASK_S`), so the last tasks end together. Which partitions share a task changes the
    timing only, never the result.

    Args:
        parts: The partitions to run, in order.
        workers: Tasks that run at once.
        target: Seconds a task should take.
    """

    def __init__(self, parts: Sequence[Part], workers: int, *, target: float = TARGET_TASK_S) -> None:
        self.parts = list(parts)
        self.workers = max(1, workers)
        self.target = target
        self.tasks: list[list[Part]] = []
        self._cost = {p.key: p.cost for p in self.parts}
        self._next = 0
        self._left = sum(p.cost for p in self.parts)
        self._cap = max(1, math.ceil(self._left / (TASKS_PER_WORKER * self.workers)))
        self._measured = 0
        self._cost_sum = 0.0
        self._seconds_sum = 0.0

    @property
    def rate(self) -> float | None:
        """Measured seconds per raw assembly (``None`` until every worker's first task is in)."""
        if self._measured < self.workers or self._cost_sum <= 0.0 or self._seconds_sum <= 0.0:
            return None
        return self._seconds_sum / self._cost_sum

    def measured(self, results: Sequence[PartResult]) -> None:
        """Record one finished task's partitions and times."""
        self._measured += 1
        self._cost_sum = RATE_DECAY * self._cost_sum + sum(self._cost.get(r.key, 0) for r in results)
        self._seconds_sum = RATE_DECAY * self._seconds_sum + sum(r.seconds for r in results)

    def budget(self) -> float | None:
        """Raw assemblies the next task may hold (``None``: a probe of :data:`PROBE_PARTS`)."""
        rate = self.rate
        if rate is None:
            return None
        seconds = max(MIN_TASK_S, min(self.target, self._left * rate / (2 * self.workers)))
        return min(seconds / rate, self._cap, max(1.0, self._left / (2 * self.workers)))

    def __iter__(self) -> Sizer:
        return self

    def __next__(self) -> list[Part]:
        if self._next >= len(self.parts):
            raise StopIteration
        budget = self.budget()
        if budget is None:
            task = self.parts[self._next : self._next + PROBE_PARTS]
        else:
            task, cost = [], 0
            for p in self.parts[self._next :]:
                if task and cost + p.cost > budget:
                    break
                task.append(p)
                cost += p.cost
        self._next += len(task)
        self._left -= sum(p.cost for p in task)
        self.tasks.append(task)
        return task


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


@dataclass(frozen=True, slots=True)
class Job:
    """What every task of one exhaustive search runs: the task reference, whether only the cheap
    filters run, and whether every evaluation travels back (``full``: for a checkpoint, or a
    caller that keeps them all) or only the feasible ones and the counts of the rest."""

    ref: TaskRef
    cheap_only: bool = False
    full: bool = False


@dataclass(frozen=True, slots=True)
class PartResult:
    """One finished partition.

    Attributes:
        key: The partition's key (:class:`Part`).
        seconds: Wall time the worker spent on it (walk and evaluation), for sizing tasks.
        evaluations: Every evaluation (a ``full`` job) or the feasible ones, in code order.
        evaluated: Distinct assemblies evaluated.
        rejected: Filter name -> assemblies it rejected.
        filter_seconds: Filter name -> time spent in it (s).
    """

    key: str
    seconds: float
    evaluations: list[Evaluation]
    evaluated: int
    rejected: dict[str, int]
    filter_seconds: dict[str, float]


def tally(key: str, seconds: float, evals: list[Evaluation], *, full: bool) -> PartResult:
    """A partition's result from its evaluations (all of them kept when ``full``)."""
    rejected: dict[str, int] = {}
    spent: dict[str, float] = {}
    for e in evals:
        if e.failed is not None:
            rejected[e.failed] = rejected.get(e.failed, 0) + 1
        for k, v in e.seconds.items():
            spent[k] = spent.get(k, 0.0) + v
    kept = evals if full else [e for e in evals if e.feasible]
    return PartResult(key, seconds, kept, len(evals), rejected, spent)


def run_parts(job: Job, parts: list[Part]) -> list[PartResult]:
    """What a worker runs: walk each partition and evaluate its canonical assemblies as they come,
    in batches of :data:`EVAL_BATCH`; one :class:`PartResult` per partition."""
    task = task_of(job.ref)
    space = space_for(job.ref)
    out = []
    for part in parts:
        t0 = time.perf_counter()
        evals: list[Evaluation] = []
        pending: list[Candidate] = []
        for ch, ln, mu in walk(space, part.prefix, max_modules=part.max_modules, batch=EVAL_BATCH):
            for row, n, m in zip(ch, ln, mu, strict=True):
                pending.append(Candidate(space.genes(row[:n]), int(m)))
            if len(pending) >= EVAL_BATCH:
                evals.extend(evaluate_many(pending, task, cheap_only=job.cheap_only))
                pending = []
        if pending:
            evals.extend(evaluate_many(pending, task, cheap_only=job.cheap_only))
        out.append(tally(part.key, time.perf_counter() - t0, evals, full=job.full))
    return out


FORMAT = "modman-design-checkpoint/1"


def _f(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def _unf(x: float | None) -> float:
    return math.nan if x is None else float(x)


def encode(evals: Iterable[Evaluation]) -> bytes:
    """The evaluations as msgpack rows (lossless: float64, infinities, NaN as nil)."""
    rows = [_row(e) for e in evals]
    return msgspec.msgpack.encode(rows)


def _row(e: Evaluation) -> tuple[Any, ...]:
    return (
        [list(g) for g in e.genes], e.multiplicity, e.feasible, e.failed, e.reason, e.mass, e.dof,
        e.modules, _f(e.min_manipulability), _f(e.torque_margin), _f(e.connector_margin),
        [list(r) for r in e.q], e.seconds,
    )  # fmt: skip


def decode(blob: bytes) -> list[Evaluation]:
    """The evaluations of :func:`encode`."""
    out = []
    for r in msgspec.msgpack.decode(blob):
        out.append(
            Evaluation(
                genes=tuple((str(m), int(s), int(d)) for m, s, d in r[0]),
                multiplicity=int(r[1]),
                feasible=bool(r[2]),
                failed=r[3],
                reason=r[4],
                mass=float(r[5]),
                dof=int(r[6]),
                modules=int(r[7]),
                min_manipulability=_unf(r[8]),
                torque_margin=_unf(r[9]),
                connector_margin=_unf(r[10]),
                q=tuple(tuple(float(x) for x in row) for row in r[11]),
                seconds={str(k): float(v) for k, v in r[12].items()},
            )
        )
    return out


class Checkpoint:
    """An open checkpoint file (see the module docstring).

    Args:
        path: The file; created when missing.
        identity: What the search is (task, catalog digest, plan digest): must match the file's.
        resume: False: the file must not exist yet (a new search never overwrites one).

    Raises:
        DesignError: The file exists and ``resume`` is False, it is not a checkpoint, or it
            belongs to another search.
    """

    def __init__(self, path: str | os.PathLike[str], identity: dict[str, Any], *, resume: bool) -> None:
        self.path = Path(path)
        if self.path.exists() and not resume:
            raise DesignError(f"{self.path}: checkpoint file exists; continue it with --resume {self.path}")
        if resume and self.path.exists() and not self.path.is_file():
            raise DesignError(f"{self.path}: not a regular file")
        want = json.dumps({"format": FORMAT, **identity}, sort_keys=True)
        try:
            self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.execute("CREATE TABLE IF NOT EXISTS meta (k TEXT PRIMARY KEY, v TEXT NOT NULL)")
            self.db.execute("CREATE TABLE IF NOT EXISTS part (k TEXT PRIMARY KEY, evals BLOB NOT NULL)")
            row = self.db.execute("SELECT v FROM meta WHERE k = 'identity'").fetchone()
            if row is None:
                self.db.execute("INSERT INTO meta VALUES ('identity', ?)", (want,))
            elif row[0] != want:
                self.db.close()
                raise DesignError(
                    f"{self.path}: checkpoint of another search (task, catalog, modules or plan differ)"
                )
        except sqlite3.DatabaseError as exc:
            raise DesignError(f"{self.path}: not a modman checkpoint ({exc})") from None

    def rows(self) -> Iterator[tuple[str, list[Evaluation]]]:
        """Each finished partition's key and evaluations, one partition at a time.

        Raises:
            DesignError: A row that does not decode.
        """
        try:
            for k, v in self.db.execute("SELECT k, evals FROM part ORDER BY k"):
                yield k, decode(v)
        except (sqlite3.DatabaseError, msgspec.DecodeError, ValueError, TypeError, IndexError) as exc:
            raise DesignError(f"{self.path}: damaged checkpoint row ({exc})") from None

    def add(self, results: Iterable[tuple[str, list[Evaluation]]]) -> None:
        """Append finished partitions in one transaction."""
        rows = [(k, encode(v)) for k, v in results]
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany("INSERT OR REPLACE INTO part VALUES (?, ?)", rows)

    def close(self) -> None:
        """Close the file."""
        self.db.close()
