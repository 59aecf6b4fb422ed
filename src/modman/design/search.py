"""The assembly search: enumerate (or evolve) candidates, evaluate them on a backend, rank them.

``search(task)`` picks the method from ``task.search.method``: ``exhaustive`` enumerates every
distinct serial assembly, partition by partition on the workers, each worker evaluating what it
enumerates (:mod:`modman.design.partition`, optionally checkpointed to an SQLite file);
``genetic`` runs the seeded genetic search
(:mod:`modman.design.genetic`); ``auto`` enumerates unless the space holds more than
``max_candidates`` distinct assemblies (counted by the compiled walk, without evaluating). The
ranking (:mod:`modman.design.ranking`) depends only on the evaluations, which depend only on the
candidate and the task (IK seeds come from the task's seed), so every backend gives the same
result.
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter, deque
from collections.abc import Callable, Generator, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np

from modman.design.bounds import dof_needed
from modman.design.enumerate import Candidate, count_raw, walk
from modman.design.errors import DesignError
from modman.design.evaluate import FILTERS, Evaluation, evaluate_batch, ref_of
from modman.design.executor import (
    ExecutorSpec,
    Pool,
    Submitted,
    check_retries,
    collect,
    default_workers,
    open_pool,
    run_batches,
    submit,
)
from modman.design.genetic import IN_FLIGHT, evolve
from modman.design.partition import (
    Checkpoint,
    Job,
    PartResult,
    Sizer,
    catalog_digest,
    plan,
    plan_digest,
    run_parts,
    space_for_task,
    tally,
)
from modman.design.ranking import rank
from modman.design.task import Task
from modman.validate import choice, shown

__all__ = ["SearchResult", "check_batch_size", "evaluate_candidates", "search"]

Keep = Literal["feasible", "all"]
"""Which evaluations a search keeps in :attr:`SearchResult.evaluations`."""

PRUNING_HEADROOM = 64
"""``auto`` goes straight to the genetic search when the raw count exceeds this many times
``max_candidates`` (pruning seldom merges more than that many raw assemblies into one)."""


@dataclass(frozen=True)
class SearchResult:
    """What a search found.

    Attributes:
        task: Task name.
        method: ``exhaustive`` or ``genetic``.
        raw_count: Serial assemblies of the inventory before pruning.
        distinct: Distinct assemblies after symmetry pruning (exhaustive), ``None`` (genetic).
        evaluated: Candidates evaluated.
        ranked: Feasible evaluations as ``(front, evaluation)``, best first.
        rejected: Filter name -> candidates it rejected.
        failed: ``(codes, reason)`` of candidates whose evaluation could not run (dead workers).
        seconds: Filter name -> total evaluation time spent in it (s, summed over workers).
        elapsed: Wall-clock time of the evaluation (s).
        backend: Where the evaluations ran.
        evaluations: The feasible evaluations (``keep="feasible"``, the default) or every
            evaluation (``keep="all"``), sorted by code; ``evaluated``, ``rejected`` and
            ``seconds`` count every one either way.
        dof_needed: The fewest joints with which any assembly of the inventory could reach every
            goal by the inventory reach bound (:func:`modman.design.bounds.dof_needed`; ``None``:
            none can), and the goal that sets it.
    """

    task: str
    method: str
    raw_count: int
    distinct: int | None
    evaluated: int
    ranked: tuple[tuple[int, Evaluation], ...]
    rejected: dict[str, int]
    failed: tuple[tuple[str, str], ...]
    seconds: dict[str, float]
    elapsed: float
    backend: str
    evaluations: tuple[Evaluation, ...] = field(repr=False)
    dof_needed: tuple[int | None, str] = (0, "")

    @property
    def feasible(self) -> int:
        """Number of feasible candidates."""
        return len(self.ranked)

    @property
    def rate(self) -> float:
        """Candidates evaluated per second of wall-clock time."""
        return self.evaluated / self.elapsed if self.elapsed > 0 else math.inf

    def best(self, k: int = 5) -> list[Evaluation]:
        """The ``k`` best feasible assemblies."""
        return [e for _, e in self.ranked[:k]]

    def front(self) -> list[Evaluation]:
        """The Pareto front (front 0)."""
        return [e for f, e in self.ranked if f == 0]

    def to_json(self, top: int = 5) -> dict[str, Any]:
        """The ``modman design --json`` document."""
        return {
            "task": self.task,
            "method": self.method,
            "assemblies_before_pruning": self.raw_count,
            "assemblies_after_pruning": self.distinct,
            "evaluated": self.evaluated,
            "feasible": self.feasible,
            "pareto_front": len(self.front()),
            "best": [dict(e.summary(), front=f) for f, e in self.ranked[:top]],
            "rejected_by": self.rejected,
            "failed": [{"code": c, "reason": r} for c, r in self.failed],
            "seconds_by_filter": {k: round(v, 6) for k, v in self.seconds.items()},
            "elapsed_s": round(self.elapsed, 3),
            "assemblies_per_s": round(self.rate, 1),
            "backend": self.backend,
            "dof_needed_by_reach": {"dof": self.dof_needed[0], "goal": self.dof_needed[1] or None},
        }


Progress = Callable[[int, int], None]
"""``progress(done, total)``: called as candidates finish."""


def check_batch_size(batch_size: object) -> int | None:
    """``batch_size`` as a positive integer, or ``None`` (chosen from the count and the workers).

    Raises:
        DesignError: Anything else: 0 or a negative size would make no batch at all (and look
            like a search that found nothing), a float or a string fails in ``range``.
    """
    if batch_size is None:
        return None
    if isinstance(batch_size, bool) or not isinstance(batch_size, int | np.integer) or batch_size < 1:
        raise DesignError(f"batch_size must be a positive integer or None, got {shown(batch_size)}")
    return int(batch_size)


def _batches(candidates: Sequence[Candidate], capacity: int, batch_size: int | None) -> list[list[Candidate]]:
    if batch_size is None:
        # enough batches to balance the workers, big enough to amortise the round trips
        batch_size = max(8, min(128, math.ceil(len(candidates) / (8 * capacity))))
    return [list(candidates[i : i + batch_size]) for i in range(0, len(candidates), batch_size)]


def evaluate_candidates(
    task: Task,
    candidates: Sequence[Candidate],
    pool: Pool,
    *,
    cheap_only: bool = False,
    batch_size: int | None = None,
    retries: int = 2,
    progress: Progress | None = None,
) -> tuple[list[Evaluation], list[tuple[str, str]]]:
    """Evaluate candidates on ``pool``; evaluations in candidate order, and the failed ones.

    Raises:
        DesignError: ``batch_size`` not a positive integer (or ``None``), ``retries`` not an
            integer in ``[0, MAX_RETRIES]``.
    """
    batch_size = check_batch_size(batch_size)
    retries = check_retries(retries)
    ref = ref_of(task)
    batches = _batches(candidates, pool.capacity, batch_size)
    done = 0

    def on_done(i: int, result: list[Evaluation]) -> None:
        nonlocal done
        done += len(result)
        if progress is not None:
            progress(done, len(candidates))

    outcome = run_batches(
        pool, evaluate_batch, batches, args=(ref, cheap_only), retries=retries, on_done=on_done
    )
    evaluations: list[Evaluation] = []
    failed: list[tuple[str, str]] = []
    for i, batch in enumerate(batches):
        if i in outcome.results:
            evaluations.extend(outcome.results[i])
        else:
            failed.extend((c.codes, outcome.failed[i]) for c in batch)
    return evaluations, failed


def _chunks(asked: list[Candidate], capacity: int, batch_size: int | None) -> list[list[Candidate]]:
    """One ask cut into tasks: enough that the asks out at once keep every worker busy (two
    tasks per worker), or of ``batch_size`` candidates."""
    if batch_size is None:
        n = max(1, math.ceil(2 * capacity / IN_FLIGHT))
        batch_size = max(1, math.ceil(len(asked) / n))
    return _batches(asked, capacity, batch_size)


def _drive(
    gen: Generator[list[Candidate] | None, list[Evaluation] | None, list[Evaluation]],
    task: Task,
    pool: Pool,
    *,
    total: int,
    batch_size: int | None,
    retries: int,
    progress: Progress | None,
) -> tuple[list[Evaluation], list[tuple[str, str]]]:
    """Run a pipelined ask/tell search (:func:`modman.design.genetic.evolve`) on ``pool``: each
    ask is submitted at once, without waiting; when the search yields ``None`` it is told the
    evaluations of its oldest ask. Its evaluations and the candidates that failed."""
    ref = ref_of(task)
    capacity = pool.capacity  # a running scheduler is asked once, not per ask
    out: deque[list[Submitted]] = deque()
    failed: list[tuple[str, str]] = []
    told = 0
    try:
        asked = next(gen)
        while True:
            if asked is not None:
                chunks = _chunks(asked, capacity, batch_size)
                out.append([submit(pool, evaluate_batch, c, args=(ref, False)) for c in chunks])
                asked = gen.send(None)
                continue
            evals: list[Evaluation] = []
            for sub in out.popleft():
                ok, result = collect(pool, sub, retries=retries)
                if ok:
                    evals.extend(result)
                else:
                    failed.extend((c.codes, result) for c in sub.batch)
            told += len(evals)
            if progress is not None:
                progress(min(told, total), total)
            asked = gen.send(evals)
    except StopIteration as done:
        return done.value, failed


class _Kept:
    """What the result keeps of the evaluations: every one (``keep="all"``) or the feasible ones
    (all the ranking needs), and the counts of all (evaluated, rejections and seconds per filter)."""

    def __init__(self, keep: Keep) -> None:
        self.all = keep == "all"
        self.evaluations: list[Evaluation] = []
        self.evaluated = 0
        self.rejected: Counter[str] = Counter()
        self.seconds: Counter[str] = Counter()

    def add(self, r: PartResult) -> None:
        self.evaluations.extend(r.evaluations if self.all else [e for e in r.evaluations if e.feasible])
        self.evaluated += r.evaluated
        self.rejected.update(r.rejected)
        self.seconds.update(r.filter_seconds)


def _exhaustive(
    task: Task,
    pool: Pool,
    kept: _Kept,
    *,
    cheap_only: bool,
    retries: int,
    progress: Progress | None,
    checkpoint: str | os.PathLike[str] | None,
    resume: bool,
) -> list[tuple[str, str]]:
    """Enumerate, prune and evaluate on the workers, partition by partition
    (:mod:`modman.design.partition`), into ``kept``; finished partitions are appended to
    ``checkpoint`` (every evaluation: the searching process keeps only what ``kept`` needs)."""
    space = space_for_task(task)
    parts = plan(space)
    total = sum(p.cost for p in parts)
    ref = ref_of(task)
    store = None
    finished: set[str] = set()
    if checkpoint is not None:
        identity = {
            "task": ref.data_json,
            "catalog": catalog_digest(space),
            "plan": plan_digest(parts),
            "cheap_only": cheap_only,
        }
        store = Checkpoint(checkpoint, identity, resume=resume)
        for key, evals in store.rows():  # one partition in memory at a time
            kept.add(tally(key, 0.0, evals, full=kept.all))
            finished.add(key)
    todo = [p for p in parts if p.key not in finished]
    done_cost = total - sum(p.cost for p in todo)
    if progress is not None:
        progress(done_cost, total)
    sizer = Sizer(todo, pool.capacity)
    job = Job(ref, cheap_only=cheap_only, full=kept.all or store is not None)

    def on_done(i: int, result: list[PartResult]) -> None:
        nonlocal done_cost
        sizer.measured(result)
        if store is not None:
            store.add((r.key, r.evaluations) for r in result)
        for r in result:
            kept.add(r)
        done_cost += sum(p.cost for p in sizer.tasks[i])
        if progress is not None:
            progress(done_cost, total)

    try:
        outcome = run_batches(pool, run_parts, sizer, args=(job,), retries=retries, on_done=on_done)
    finally:
        if store is not None:
            store.close()
    return [
        (f"{p.key}*", f"partition {p.key}: {outcome.failed[i]}")
        for i in sorted(outcome.failed)
        for p in sizer.tasks[i]
    ]


def search(
    task: Task,
    *,
    executor: ExecutorSpec | None = None,
    pool: Pool | None = None,
    cheap_only: bool = False,
    batch_size: int | None = None,
    retries: int = 2,
    progress: Progress | None = None,
    on_method: Callable[[str, int, int | None], None] | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    resume: bool = False,
    keep: Keep = "feasible",
) -> SearchResult:
    """Search the task's inventory for the best assemblies (see the module docstring).

    Args:
        task: The task.
        executor: Backend; a local process pool on every core by default.
        pool: An open backend to use instead of opening ``executor`` (the caller closes it).
        cheap_only: Run only the model-free filters (for benchmarks).
        batch_size: Candidates per submitted batch (default: from the count and the workers).
        retries: Attempts after the first for a batch whose worker died.
        progress: ``progress(done, total)`` as candidates finish (exhaustive: in raw assemblies
            of the finished partitions, :mod:`modman.design.partition`).
        on_method: ``on_method(method, raw_count, distinct)`` once the method is chosen
            (``distinct`` is ``None`` until the exhaustive search has run).
        checkpoint: Exhaustive search: append every finished partition to this SQLite file
            (:mod:`modman.design.partition`).
        resume: Continue the search in ``checkpoint`` (a missing file starts it).
        keep: ``feasible``: :attr:`SearchResult.evaluations` holds the feasible evaluations
            (all the ranking needs; the counts cover every one, and a checkpoint holds them
            all); ``all``: every evaluation, which the searching process then holds (about
            1.7 kB each: 3 GB at 7 modules).

    Raises:
        DesignError: ``task`` is not a :class:`Task`, ``executor`` not an :class:`ExecutorSpec`,
            ``pool`` not a :class:`Pool`, ``batch_size`` not a positive integer (or ``None``),
            ``retries`` not an integer in ``[0, MAX_RETRIES]``, ``keep`` not ``feasible`` or
            ``all``, or the inventory allows no assembly.
    """
    # checked before anything runs: a bad batch size would otherwise evaluate nothing and look
    # like a search that found no feasible assembly
    if not isinstance(task, Task):
        raise DesignError(
            f"search needs a Task (from load_task or task_from_dict), got {type(task).__name__}"
        )
    if executor is not None and not isinstance(executor, ExecutorSpec):
        raise DesignError(f"executor must be an ExecutorSpec, got {type(executor).__name__}")
    if pool is not None and not isinstance(pool, Pool):
        raise DesignError(f"pool must be an open Pool (from open_pool), got {type(pool).__name__}")
    batch_size = check_batch_size(batch_size)
    retries = check_retries(retries)
    choice(keep, "keep", get_args(Keep), error=DesignError)
    executor = executor or ExecutorSpec(kind="local", workers=default_workers())
    opts = task.search
    raw = count_raw(task.inventory, task.catalog, max_modules=opts.max_modules)
    if raw == 0:
        raise DesignError(
            f"{task.source}: the inventory allows no serial assembly of at most {opts.max_modules} modules"
        )
    method = opts.method
    if method in ("auto", "exhaustive"):
        if method == "auto" and raw > PRUNING_HEADROOM * opts.max_candidates:
            method = "genetic"
        elif method == "auto":
            # count the distinct assemblies (the compiled walk, no evaluation) up to the limit
            space = space_for_task(task)
            seen = 0
            for rows in walk(space, batch=65536):
                seen += len(rows[1])
                if seen > opts.max_candidates:
                    break
            method = "exhaustive" if seen <= opts.max_candidates else "genetic"
        else:
            method = "exhaustive"
    if checkpoint is not None and method != "exhaustive":
        raise DesignError("a checkpoint is kept for the exhaustive search only (method exhaustive)")
    if on_method is not None:
        on_method(method, raw, None)
    start = time.perf_counter()
    kept = _Kept(keep)
    with nullcontext(pool) if pool is not None else open_pool(executor) as pool:
        if method == "exhaustive":
            failed = _exhaustive(
                task, pool, kept, cheap_only=cheap_only, retries=retries, progress=progress,
                checkpoint=checkpoint, resume=resume,
            )  # fmt: skip
            distinct: int | None = kept.evaluated
        else:
            evaluations, failed = _drive(
                evolve(task),
                task,
                pool,
                total=opts.population * (opts.generations + 1),
                batch_size=batch_size,
                retries=retries,
                progress=progress,
            )
            kept.add(tally("genetic", 0.0, evaluations, full=kept.all))
            distinct = None
        backend = pool.description
    elapsed = time.perf_counter() - start
    kept.evaluations.sort(key=lambda e: e.genes)
    return SearchResult(
        task=task.name,
        method=method,
        raw_count=raw,
        distinct=distinct,
        evaluated=kept.evaluated,
        ranked=tuple(rank(kept.evaluations)),
        rejected={f: kept.rejected[f] for f in FILTERS if kept.rejected[f]},
        failed=tuple(failed),
        seconds=dict(kept.seconds),
        elapsed=elapsed,
        backend=backend,
        evaluations=tuple(kept.evaluations),
        dof_needed=dof_needed(task),
    )
