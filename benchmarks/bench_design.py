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
- **enumeration**: the compiled orderly walk (:mod:`modman.design.enumerate`, each class decided
  locally) against the breadth-first merge over a global set of step digests that it replaced
  (kept here as the peer), over the pick-and-place inventory up to 5 modules; ``same``: identical
  candidates and multiplicities.
- **exhaustive pipeline**: the whole exhaustive search (enumerate, prune, evaluate on the
  workers, rank) end to end, local pool of 2 against 1 worker, and a Dask LocalCluster of 2
  against the local pool of 2 (each backend opened and warmed up before timing); ``same``: the
  counts, the full ranking and every evaluation agree. ``python benchmarks/bench_design.py
  --exhaustive N`` runs the pipeline rows for ``N`` modules (the 6- and 7-module rows of
  docs/design.md).
- **genetic search on Dask**: the pick-and-place task's own (pipelined, steady-state) genetic
  search on a Dask LocalCluster of 2 workers against the local pool of 2, both opened and warmed
  before timing, runs interleaved, medians; ``same``: the rankings and every evaluation agree.
- **cluster, CLI end to end** (``python benchmarks/bench_design.py --cluster N [REPEATS]``): the
  exhaustive search as a user runs it (``modman design ... --json``), on a Dask cluster started as
  on real machines (``dask scheduler`` and 2 ``dask worker --nthreads 1`` processes on 127.0.0.1,
  warmed by one small search) against the local pool of 2, interleaved; wall time, the searching
  process's peak resident size (``/usr/bin/time``) and ``same`` (the JSON documents but timings).
- **memory** (``--memory N``): the peak resident size of the searching process with the default
  ``keep="feasible"`` against ``keep="all"`` (every evaluation held, as before), each in a fresh
  process.

The machine is shared: the single-core rows are medians of repeats; the scaling rows say how many
cores were free only as much as the load allows.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterator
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
        task.inventory, task.catalog, max_modules=5, T_world_base=task.T_world_base, limit=limit, keys=False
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
    """The task's own pipelined genetic search on a Dask LocalCluster of 2 against the local pool
    of 2, both opened and warmed first, runs interleaved, medians."""
    ga = task.with_search(generations=3) if quick else task

    def summary(r: Any) -> list[Any]:
        return [(f, e.summary()) for f, e in r.ranked] + [e.summary() for e in r.evaluations]

    times: dict[str, list[float]] = {"local": [], "dask": []}
    results = {}
    with (
        open_pool(ExecutorSpec(kind="local", workers=2)) as local,
        open_pool(ExecutorSpec(kind="dask", workers=2, timeout=60)) as dask,
    ):
        local.warm_up()
        for pool in (local, dask):
            search(ga.with_search(generations=1), pool=pool)  # every worker loads the kernels
        for _ in range(1 if quick else 5):
            for name, pool in (("local", local), ("dask", dask)):
                results[name] = search(ga, pool=pool, keep="all")
                times[name].append(results[name].elapsed)
    n = results["dask"].evaluated
    return row(
        "design genetic search (pick and place, pipelined), Dask LocalCluster of 2 workers "
        "(peer: local pool of 2), per assembly",
        n,
        statistics.median(times["dask"]) / n * 1e6,
        "local pool, 2 workers",
        statistics.median(times["local"]) / n * 1e6,
        seconds={k: [round(t, 3) for t in v] for k, v in times.items()},
        same=summary(results["local"]) == summary(results["dask"]),
        best=results["dask"].ranked[0][1].codes if results["dask"].ranked else None,
        load_average=round(os.getloadavg()[0], 2),
    )


def _breadth_first(task: Task, max_modules: int) -> list[tuple[Any, int]]:
    """The enumeration before the orderly walk: layer by layer, prefixes merged in a global dict
    keyed by their step digest and port frame, complete assemblies by their signature."""
    from modman.design.enumerate import moves
    from modman.design.skeleton import apply_piece, pieces_of, state_key

    cat, inv = task.catalog, task.inventory
    ids = tuple(sorted(inv))
    pieces, choice = pieces_of(cat), moves(cat, ids)
    layer: dict[bytes, list[Any]] = {}
    finals: dict[bytes, list[Any]] = {}

    def merge(table: dict[bytes, list[Any]], key: bytes, new: list[Any]) -> None:
        old = table.get(key)
        if old is None:
            table[key] = new
        elif new[0] < old[0]:
            new[3] += old[3]
            table[key] = new
        else:
            old[3] += new[3]

    start = tuple(inv[m] for m in ids)
    for k, mid in enumerate(ids):
        if cat[mid].kind == "base":
            left = tuple(c - (i == k) for i, c in enumerate(start))
            for b in cat[mid].branches:
                gene = (mid, b.index, 0)
                step = apply_piece(pieces[(mid, b.index)], gene, task.T_world_base, 0, b"")
                merge(layer, state_key(step), [(gene,), step, left, 1])
    for depth in range(2, max_modules + 1):
        nxt: dict[bytes, list[Any]] = {}
        for genes, last, left, mult in layer.values():
            seg0 = last.seg0 + pieces[(last.gene[0], last.gene[1])].dof
            for k, mid in enumerate(ids):
                if left[k] == 0 or mid not in choice:
                    continue
                terminal = cat[mid].is_terminal
                if not terminal and depth == max_modules:
                    continue
                rest = tuple(c - (i == k) for i, c in enumerate(left))
                for s, d in choice[mid]:
                    step = apply_piece(pieces[(mid, s)], (mid, s, d), last.out, seg0, last.digest)
                    new = [(*genes, (mid, s, d)), step, rest, mult]
                    if terminal:
                        end = step.out_keys
                        sig = step.digest + (end[:, 3] if task.position_only else end).tobytes()
                        merge(finals, sig, new)
                    else:
                        merge(nxt, state_key(step), new)
        layer = nxt
    return sorted((v[0], v[3]) for v in finals.values())


def _enumeration_row(task: Task, quick: bool) -> dict[str, Any]:
    n = 4 if quick else 5
    walk_s, walked = _timed(
        lambda: enumerate_assemblies(
            task.inventory, task.catalog, max_modules=n, T_world_base=task.T_world_base,
            position_only=task.position_only, keys=False,
        ),
        3,
    )  # fmt: skip
    peer_s, peer = _timed(lambda: _breadth_first(task, n), 1 if quick else 3)
    same = [(c.genes, c.multiplicity) for c in walked.candidates] == peer
    return row(
        f"design enumeration with pruning, pick and place up to {n} modules, per distinct assembly, 1 core",
        len(peer),
        walk_s / len(peer) * 1e6,
        "breadth-first merge over a global set (before)",
        peer_s / len(peer) * 1e6,
        raw=walked.raw_count,
        same=same,
    )


def _timed_search(spec: ExecutorSpec, task: Task) -> tuple[float, Any]:
    with open_pool(spec) as pool:
        pool.warm_up()
        search(task.with_search(max_modules=3), pool=pool)  # every worker loads the kernels
        t0 = time.perf_counter()
        result = search(task, pool=pool)
        return time.perf_counter() - t0, result


def exhaustive_rows(max_modules: int, *, dask: bool = True) -> list[dict[str, Any]]:
    """The exhaustive pick-and-place search up to ``max_modules``, end to end on each backend."""
    task = load_task(PICK).with_search(max_modules=max_modules, method="exhaustive")

    def summary(r: Any) -> list[Any]:
        # the feasible evaluations are what a search keeps (keep="feasible"), the rest counted
        return [(r.raw_count, r.distinct, r.evaluated, r.feasible, r.rejected)] + [
            (f, e.summary()) for f, e in r.ranked
        ] + [(e.codes, e.failed) for e in r.evaluations]  # fmt: skip

    load = round(os.getloadavg()[0], 2)
    one = _timed_search(ExecutorSpec(kind="local", workers=1), task)
    two = _timed_search(ExecutorSpec(kind="local", workers=2), task)
    r = two[1]
    counts = {"raw": r.raw_count, "distinct": r.distinct, "feasible": r.feasible,
              "best": r.ranked[0][1].codes if r.ranked else None}  # fmt: skip
    rows = [
        row(
            f"design exhaustive search, pick and place up to {max_modules} modules, end to end, "
            "local pool of 2 (peer: 1 worker), per distinct assembly",
            r.evaluated,
            two[0] / r.evaluated * 1e6,
            "1 local worker",
            one[0] / r.evaluated * 1e6,
            seconds={"1 worker": round(one[0], 2), "2 workers": round(two[0], 2)},
            same=summary(one[1]) == summary(r),
            load_average=[load, round(os.getloadavg()[0], 2)],
            **counts,
        )
    ]
    if dask:
        d = _timed_search(ExecutorSpec(kind="dask", workers=2, timeout=60), task)
        rows.append(
            row(
                f"design exhaustive search, pick and place up to {max_modules} modules, end to end, "
                "Dask LocalCluster of 2 (peer: local pool of 2), per distinct assembly",
                r.evaluated,
                d[0] / r.evaluated * 1e6,
                "local pool, 2 workers",
                two[0] / r.evaluated * 1e6,
                seconds=round(d[0], 2),
                same=summary(d[1]) == summary(r),
                load_average=round(os.getloadavg()[0], 2),
            )
        )
    return rows


def _cli_run(args: list[str]) -> tuple[float, float, dict[str, Any]]:
    """Wall seconds, peak resident MB of the searching process (``/usr/bin/time``) and the JSON
    document of one ``modman design`` run."""
    cmd = [sys.executable, "-c", "from modman.cli import main; main()", "design", *args, "--json"]
    with tempfile.NamedTemporaryFile(suffix=".rss") as rss:
        timed = ["/usr/bin/time", "-f", "%M", "-o", rss.name, *cmd] if Path("/usr/bin/time").exists() else cmd
        t0 = time.perf_counter()
        out = subprocess.run(timed, capture_output=True, text=True, check=False)
        seconds = time.perf_counter() - t0
        text = Path(rss.name).read_text().strip().splitlines()
    if out.returncode not in (0, 1):
        raise RuntimeError(out.stderr[-2000:])
    mb = int(text[-1]) / 1024 if text and text[-1].isdigit() else math.nan
    return seconds, mb, json.loads(out.stdout)


@contextlib.contextmanager
def _dask_cluster(workers: int) -> Iterator[str]:
    """``dask scheduler`` and ``workers`` single-threaded ``dask worker`` processes on 127.0.0.1,
    started as a user would (no LocalCluster); the scheduler's address."""
    import socket

    from distributed import Client

    bindir = Path(sys.executable).parent
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    procs = [subprocess.Popen([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard", "--idle-timeout", "900"], **quiet)]  # type: ignore[call-overload]  # fmt: skip
    try:
        for _ in range(workers):
            procs.append(subprocess.Popen([str(bindir / "dask"), "worker", address, "--nthreads", "1",
                                           "--no-dashboard", "--host", "127.0.0.1"], **quiet))  # type: ignore[call-overload]  # fmt: skip
        with Client(address, timeout=60) as client:
            client.wait_for_workers(workers, timeout=60)
        yield address
    finally:
        for proc in procs[::-1]:
            proc.terminate()
        for proc in procs[::-1]:
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()


def cluster_cli_rows(max_modules: int, repeats: int = 3) -> list[dict[str, Any]]:
    """The exhaustive pick-and-place search, the CLI end to end (``modman design ... --json``):
    a Dask cluster of 2 worker processes (``dask scheduler`` + 2 ``dask worker``, started
    separately on 127.0.0.1 and warmed by one small search) against the local pool of 2, runs
    interleaved, medians of ``repeats``; ``same``: the JSON documents agree but for timings."""
    drop = ("seconds_by_filter", "elapsed_s", "assemblies_per_s", "backend")
    base = [str(PICK), "--method", "exhaustive", "--top", "100000"]
    runs: dict[str, list[tuple[float, float]]] = {"local": [], "dask": []}
    docs: dict[str, dict[str, Any]] = {}
    loads = [round(os.getloadavg()[0], 2)]
    with _dask_cluster(2) as address:
        backends = {"local": ["--workers", "2"], "dask": ["--scheduler", address]}
        for flags in backends.values():
            _cli_run([*base, "--max-modules", "4", *flags])  # warm: kernels loaded in the workers
        for _ in range(repeats):
            for name, flags in backends.items():
                seconds, mb, doc = _cli_run([*base, "--max-modules", str(max_modules), *flags])
                runs[name].append((seconds, mb))
                docs[name] = {k: v for k, v in doc.items() if k not in drop}
                loads.append(round(os.getloadavg()[0], 2))
    med = {k: statistics.median(s for s, _ in v) for k, v in runs.items()}
    n = int(docs["local"]["evaluated"])
    return [
        row(
            f"design exhaustive search, pick and place up to {max_modules} modules, CLI end to end, "
            "Dask cluster of 2 worker processes on 127.0.0.1 (peer: local pool of 2), per distinct assembly",
            n,
            med["dask"] / n * 1e6,
            "local pool, 2 workers (CLI)",
            med["local"] / n * 1e6,
            seconds={k: [round(s, 1) for s, _ in v] for k, v in runs.items()},
            peak_rss_mb={k: [round(m) for _, m in v] for k, v in runs.items()},
            same=docs["local"] == docs["dask"],
            feasible=docs["local"]["feasible"],
            best=docs["local"]["best"][0]["code"] if docs["local"]["best"] else None,
            load_average=loads,
        )
    ]


def memory_rows(max_modules: int) -> list[dict[str, Any]]:
    """Peak resident size of the searching process, the exhaustive search in this process's
    pool of 2 (``keep="feasible"``, the default, against ``keep="all"``, each in a fresh
    process: ``ru_maxrss`` only grows)."""
    out = {}
    for keep in ("feasible", "all"):
        code = (
            "import json, resource, time\n"
            "from modman.design import ExecutorSpec, load_task, search\n"
            f"task = load_task({str(PICK)!r}).with_search(max_modules={max_modules}, method='exhaustive')\n"
            "t0 = time.perf_counter()\n"
            f"r = search(task, executor=ExecutorSpec(kind='local', workers=2), keep={keep!r})\n"
            "mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
            "print(json.dumps([time.perf_counter() - t0, mb, r.evaluated, r.feasible, len(r.evaluations)]))\n"
        )
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
        out[keep] = json.loads(res.stdout)
    return [
        row(
            f"design exhaustive search up to {max_modules} modules, peak resident MB of the searching "
            "process (keep='feasible'; peer: keep='all', every evaluation held)",
            out["feasible"][2],
            out["feasible"][1],
            "keep='all'",
            out["all"][1],
            unit="MB, not us",
            seconds={k: round(v[0], 1) for k, v in out.items()},
            held={k: v[4] for k, v in out.items()},
            same=out["feasible"][2:4] == out["all"][2:4],
            load_average=round(os.getloadavg()[0], 2),
        )
    ]


def run(quick: bool = False) -> list[dict[str, Any]]:
    pick, shelf = load_task(PICK), load_task(SHELF)
    rows = [_cheap_row(pick, quick), _enumeration_row(pick, quick)]
    rows += exhaustive_rows(4 if quick else 5)
    rows += _full_rows("pick and place", pick, quick)
    rows += _full_rows("shelf and bin", shelf, quick)
    rows += _backend_rows(pick, quick)
    rows.append(_cluster_search_row(pick, quick))
    return rows


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--exhaustive":
        print(json.dumps(exhaustive_rows(int(sys.argv[2])), indent=1, default=str))
    elif len(sys.argv) in (3, 4) and sys.argv[1] == "--cluster":
        reps = int(sys.argv[3]) if len(sys.argv) == 4 else 3
        print(json.dumps(cluster_cli_rows(int(sys.argv[2]), reps), indent=1, default=str))
    elif len(sys.argv) == 3 and sys.argv[1] == "--memory":
        print(json.dumps(memory_rows(int(sys.argv[2])), indent=1, default=str))
    else:
        print(json.dumps(run(quick=False), indent=1, default=str))
