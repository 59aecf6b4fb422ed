"""Assembly search (modman.design): filter rates per core, time per filter, 1 vs 2 workers, Dask.

Candidates are fixed before timing, so every row measures the same work:

- **cheap filters**: the reach bound and the wrist torque of the batch kernel
  (:func:`modman.design.bounds.cheap_bounds`) over the first distinct assemblies of the
  pick-and-place inventory, per candidate on one core (target: 10,000 candidates/s/core).
- **full evaluation**: what a worker does with a candidate that passed the cheap filters (its
  skeleton, the IK of every goal, joint limits, manipulability, loads, keep-out), on one core,
  over seeded random assemblies of each example task that pass the cheap filters; separately over
  the feasible ones (every filter runs). Target: 200/s/core. ``share`` is the time per filter.
- **1 vs 2 workers**: the same seeded random candidates evaluated on a local pool of 1 and of 2
  processes (the 1-worker run is the "peer": ratio = speed-up), and on a Dask LocalCluster of 2
  workers (127.0.0.1, no dashboard); every backend is warmed up first (Dask workers are fresh
  interpreters that load the compiled kernels). ``same``: every evaluation equals the 1-worker one.
- **simulated cluster**: the seeded genetic search of the pick-and-place task on a 3-worker
  LocalCluster against the local pool of 2: ``same`` says whether the rankings and every
  evaluation agree (the time per assembly includes the generations' round trips).

The machine is shared: the single-core rows are medians of repeats; the scaling rows say how many
cores were free only as much as the load allows.
"""

from __future__ import annotations

import os
import statistics
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from common import row
from modman.design import Candidate, ExecutorSpec, enumerate_assemblies, load_task, search
from modman.design.bounds import cheap_bounds
from modman.design.evaluate import evaluate_batch, ref_of
from modman.design.executor import open_pool
from modman.design.genetic import _Space
from modman.design.search import evaluate_candidates
from modman.design.skeleton import build_steps, signature
from modman.design.task import Task

EXAMPLES = Path(__file__).parent.parent / "examples"
PICK = EXAMPLES / "10_design_pick_and_place.yaml"
SHELF = EXAMPLES / "11_design_shelf_and_bin.yaml"


def random_candidates(task: Task, n: int, seed: int = 1) -> list[Candidate]:
    """``n`` seeded random assemblies of the task's inventory (distinct skeletons)."""
    space = _Space(task, np.random.default_rng(seed))
    seen: set[bytes] = set()
    out = []
    tries = 0
    while len(out) < n and tries < 50 * n:
        tries += 1
        g = space.random()
        key = signature(build_steps(g, task.catalog, task.T_world_base), position_only=task.position_only)
        if key not in seen:
            seen.add(key)
            out.append(Candidate(g, 1, key))
    return out


def _passing(task: Task, candidates: list[Candidate]) -> list[Candidate]:
    b = cheap_bounds([c.genes for c in candidates], task)
    ok = (b.reach_excess <= 0.0) & ~((b.wrist_goal >= 0) & (b.wrist_torque > b.wrist_rated))
    return [c for c, k in zip(candidates, ok, strict=True) if k]


def _timed(fn: Any, repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _cheap_row(task: Task, quick: bool) -> dict[str, Any]:
    limit = 4000 if quick else 20000
    e = enumerate_assemblies(
        task.inventory, task.catalog, max_modules=5, T_world_base=task.T_world_base, limit=limit
    )
    genes = [c.genes for c in e.candidates]
    cheap_bounds(genes[:10], task)  # compile / load the kernel
    seconds, _ = _timed(lambda: cheap_bounds(genes, task), 3 if quick else 7)
    us = seconds / len(genes) * 1e6
    return row(
        "design cheap filters (reach + wrist torque kernel), per candidate, 1 core",
        len(genes),
        us,
        "-",
        None,
        per_s_per_core=round(1e6 / us),
        target_per_s_per_core=10_000,
    )


def _full_rows(name: str, task: Task, quick: bool) -> list[dict[str, Any]]:
    ref = ref_of(task)
    cands = _passing(task, random_candidates(task, 150 if quick else 600))
    evaluate_batch(ref, False, cands[:4])  # warm the kernels and caches
    repeats = 1 if quick else 3
    seconds, evals = _timed(lambda: evaluate_batch(ref, False, cands), repeats)
    feasible = [c for c, e in zip(cands, evals, strict=True) if e.feasible]
    shares: dict[str, float] = {}
    for e in evals:
        for k, v in e.seconds.items():
            shares[k] = shares.get(k, 0.0) + v
    total = sum(shares.values())
    us = seconds / len(cands) * 1e6
    rows = [
        row(
            f"design full evaluation ({name}), per candidate passing the cheap filters, 1 core",
            len(cands),
            us,
            "-",
            None,
            per_s_per_core=round(1e6 / us),
            target_per_s_per_core=200,
            feasible=len(feasible),
            share={k: round(v / total, 3) for k, v in sorted(shares.items(), key=lambda kv: -kv[1])},
            rejected=dict(sorted(Counter(e.failed for e in evals if e.failed).items())),
        )
    ]
    if feasible:
        seconds, evals = _timed(lambda: evaluate_batch(ref, False, feasible), repeats)
        assert all(e.feasible for e in evals)
        us = seconds / len(feasible) * 1e6
        ms = {
            k: round(statistics.mean(e.seconds.get(k, 0.0) for e in evals) * 1e3, 3) for k in evals[0].seconds
        }
        rows.append(
            row(
                f"design full evaluation ({name}), per feasible candidate (every filter), 1 core",
                len(feasible),
                us,
                "-",
                None,
                per_s_per_core=round(1e6 / us),
                target_per_s_per_core=200,
                ms_per_filter=ms,
            )
        )
    return rows


def _evaluate_on(spec: ExecutorSpec, task: Task, cands: list[Candidate]) -> tuple[float, list[Any]]:
    """Seconds to evaluate ``cands`` on a warmed-up backend, and the evaluations."""
    with open_pool(spec) as pool:
        pool.warm_up()
        evaluate_candidates(task, cands[:16], pool, batch_size=4)  # every worker loads the kernels
        t0 = time.perf_counter()
        evals, failed = evaluate_candidates(task, cands, pool)
        seconds = time.perf_counter() - t0
    assert not failed
    return seconds, evals


def _backend_rows(task: Task, quick: bool) -> list[dict[str, Any]]:
    cands = random_candidates(task, 200 if quick else 1000, seed=2)
    one = _evaluate_on(ExecutorSpec(kind="local", workers=1), task, cands)
    two = _evaluate_on(ExecutorSpec(kind="local", workers=2), task, cands)
    dask = _evaluate_on(ExecutorSpec(kind="dask", workers=2, timeout=60), task, cands)
    # summaries (NaN metrics as None): every evaluation the same whichever backend
    ref = [e.summary() for e in one[1]]
    load = round(os.getloadavg()[0], 2)
    us = {k: v[0] / len(cands) * 1e6 for k, v in (("1", one), ("2", two), ("dask", dask))}
    return [
        row(
            "design evaluation of a candidate list, local pool of 2 workers (peer: 1 worker), per assembly",
            len(cands),
            us["2"],
            "1 local worker",
            us["1"],
            assemblies_per_s={"1 worker": round(1e6 / us["1"]), "2 workers": round(1e6 / us["2"])},
            same=[e.summary() for e in two[1]] == ref,
            load_average=load,
        ),
        row(
            "design evaluation of a candidate list, Dask LocalCluster of 2 workers (peer: local pool of 2)",
            len(cands),
            us["dask"],
            "local pool, 2 workers",
            us["2"],
            assemblies_per_s=round(1e6 / us["dask"]),
            same=[e.summary() for e in dask[1]] == ref,
            load_average=load,
        ),
    ]


def _cluster_search_row(task: Task, quick: bool) -> dict[str, Any]:
    ga = task.with_search(population=16 if quick else 32, generations=3 if quick else 8)

    def summary(r: Any) -> list[Any]:
        return [(f, e.summary()) for f, e in r.ranked] + [e.summary() for e in r.evaluations]

    local = search(ga, executor=ExecutorSpec(kind="local", workers=2))
    with open_pool(ExecutorSpec(kind="dask", workers=3, timeout=60)) as pool:
        evaluate_candidates(task, random_candidates(task, 24, seed=3), pool, batch_size=4)  # warm up
        dask = search(ga, pool=pool)
    return row(
        "design genetic search (pick and place), Dask LocalCluster of 3 workers (peer: local pool of 2)",
        dask.evaluated,
        dask.elapsed / dask.evaluated * 1e6,
        "local pool, 2 workers",
        local.elapsed / local.evaluated * 1e6,
        same=summary(local) == summary(dask),
        best=dask.ranked[0][1].codes if dask.ranked else None,
    )


def run(quick: bool = False) -> list[dict[str, Any]]:
    pick, shelf = load_task(PICK), load_task(SHELF)
    rows = [_cheap_row(pick, quick)]
    rows += _full_rows("pick and place", pick, quick)
    rows += _full_rows("shelf and bin", shelf, quick)
    rows += _backend_rows(pick, quick)
    rows.append(_cluster_search_row(pick, quick))
    return rows


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=False), indent=1, default=str))
