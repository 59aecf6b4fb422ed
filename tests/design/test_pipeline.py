"""The scaled-out exhaustive search: the orderly walk against the brute force, partitions that add
up to the whole, checkpoints that survive a kill, workers that die, and a real Dask cluster."""

from __future__ import annotations

import importlib
import json
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from modman import se3
from modman.catalog import Catalog
from modman.design import (
    DesignError,
    ExecutorSpec,
    enumerate_raw,
    partition,
    search,
    task_from_dict,
)
from modman.design import enumerate as enumeration
from modman.design.enumerate import Walk, space_of, walk
from modman.design.partition import (
    Checkpoint,
    PartResult,
    Sizer,
    completions,
    decode,
    encode,
    plan,
    space_for_task,
)
from modman.design.skeleton import build_steps, signature

from .test_search import small_task, summary

BASE = se3.from_xyz_rpy([0.1, -0.2, 0.3], [0.0, 0.0, 0.4])
TORSO = {"000": 1, "003": 1, "002": 1, "211": 1, "004": 1}


def rows(space: Any, prefix: tuple[int, ...] = (), **kw: Any) -> list[tuple[Any, int]]:
    out = []
    for ch, ln, mu in walk(space, prefix, **kw):
        out += [(space.genes(r[:n]), int(m)) for r, n, m in zip(ch, ln, mu, strict=True)]
    return out


@pytest.mark.parametrize("position_only", [False, True])
def test_the_walk_emits_each_class_once_as_its_smallest_code(builtin: Catalog, position_only: bool) -> None:
    """Against the brute force: every raw assembly's signature (the step digests), grouped."""
    inv = TORSO
    classes: dict[bytes, list[Any]] = defaultdict(list)
    for genes in enumerate_raw(inv, builtin, max_modules=4):
        classes[signature(build_steps(genes, builtin, BASE), position_only=position_only)].append(genes)
    space = space_of(inv, builtin, max_modules=4, T_world_base=BASE, position_only=position_only)
    got = rows(space)
    want = sorted((min(m), len(m)) for m in classes.values())
    assert got == want  # in code order, one row per class, multiplicity = class size
    assert sum(m for _, m in got) == completions(space, (), 4) > len(got)


def test_a_walk_resumes_where_its_batch_ended_and_grows_its_capacity(
    builtin: Catalog, monkeypatch: pytest.MonkeyPatch
) -> None:
    space = space_of(TORSO, builtin, max_modules=4, T_world_base=BASE)
    whole = rows(space, batch=100000)
    w = Walk(space, alternatives=4096)
    pieces = []
    while not w.done:
        ch, ln, mu = w.next_batch(7)
        assert len(ln) <= 7
        pieces += [(space.genes(r[:n]), int(m)) for r, n, m in zip(ch, ln, mu, strict=True)]
    assert pieces == whole
    monkeypatch.setattr(enumeration, "ALTERNATIVES", 1)  # every set overflows: restarts, no repeats
    assert rows(space, batch=5) == whole


def test_partitions_add_up_to_the_whole_enumeration(builtin: Catalog) -> None:
    inv = {"000": 1, "002": 1, "005": 1, "211": 1, "231": 1, "001": 1, "004": 1}
    task = task_from_dict(
        {"inventory": inv, "goals": [{"xyz": [0.3, 0.2, 0.4]}], "search": {"max_modules": 5}}
    )
    space = space_for_task(task)
    parts = plan(space)
    assert len(parts) >= partition.PARTITIONS or parts[0].max_modules == 4  # the deepest cut
    together = sorted(r for p in parts for r in rows(space, p.prefix, max_modules=p.max_modules))
    assert together == rows(space)  # each class in exactly one partition
    # a partition's cost is its raw assemblies: by counting the brute force's prefixes
    raw = list(enumerate_raw(inv, builtin, max_modules=5))
    for p in parts[1:6]:
        g = space.genes(np.array(p.prefix))
        assert p.cost == sum(1 for r in raw if r[: len(g)] == g)
    # tasks by measured cost: consecutive partitions, each once; PROBE_PARTS each until every
    # worker's first task is measured, then as many as the measured rate predicts in the target
    # time, never more than the counted cap, shorter near the end
    total = sum(p.cost for p in parts)
    for workers, rate in ((1, 2e-5), (3, 2e-5), (2, 1e-9)):  # 1e-9: a rate far too low
        sizer = Sizer(parts, workers, target=0.05)
        tasks = []
        for _ in range(workers):
            tasks.append(next(sizer))
            assert len(tasks[-1]) == partition.PROBE_PARTS and sizer.rate is None
        for t in tasks:
            sizer.measured([PartResult(p.key, rate * p.cost, [], 0, {}, {}) for p in t])
        assert sizer.rate == pytest.approx(rate)
        cap = -(-total // (partition.TASKS_PER_WORKER * workers))  # whole raw assemblies, rounded up
        left = total - sum(p.cost for t in tasks for p in t)
        biggest = max(p.cost for p in parts)
        for t in sizer:
            cost = sum(p.cost for p in t)
            seconds = max(partition.MIN_TASK_S, min(0.05, left * rate / (2 * workers)))
            want = min(seconds / rate, cap, max(1.0, left / (2 * workers)))
            assert cost <= want or len(t) == 1  # within the budget, unless one partition exceeds it
            assert cost + biggest > want or cost == left  # and filled up to it (but the last)
            tasks.append(t)
            left -= cost
        assert [p for t in tasks for p in t] == parts and sizer.tasks == tasks and left == 0
        if rate < 1e-6:  # the cap, not the rate, sized these tasks
            assert max(sum(p.cost for p in t) for t in tasks[workers:]) <= max(cap, biggest)


def test_evaluations_survive_the_checkpoint_encoding(task: Any) -> None:
    result = search(task, executor=ExecutorSpec(kind="serial"), keep="all")
    evals = list(result.evaluations)
    back = decode(encode(evals))
    assert [e.summary() for e in back] == [e.summary() for e in evals]
    assert [(e.q, e.reason, e.failed, e.seconds) for e in back] == [
        (e.q, e.reason, e.failed, e.seconds) for e in evals
    ]


@pytest.fixture(scope="module")
def task() -> Any:
    return small_task()


@pytest.fixture(scope="module")
def reference(task: Any) -> Any:
    return search(task, executor=ExecutorSpec(kind="serial"), keep="all")


def test_a_resumed_search_gives_the_uninterrupted_result(task: Any, reference: Any, tmp_path: Path) -> None:
    path = tmp_path / "run.sqlite"
    first = search(task, executor=ExecutorSpec(kind="serial"), checkpoint=path, keep="all")
    assert summary(first) == summary(reference)
    db = sqlite3.connect(path)
    n = db.execute("SELECT count(*) FROM part").fetchone()[0]
    db.execute("DELETE FROM part WHERE rowid % 2 = 0")  # as if killed after half the partitions
    db.commit()
    db.close()
    seen: list[tuple[int, int]] = []
    again = search(
        task,
        executor=ExecutorSpec(kind="local", workers=2),
        checkpoint=path,
        resume=True,
        progress=lambda d, t: seen.append((d, t)),
        keep="all",
    )
    assert summary(again) == summary(reference) and again.distinct == reference.distinct
    assert seen[0][0] > 0 and seen[-1][0] == seen[-1][1] and n > 2
    with pytest.raises(DesignError, match="checkpoint file exists; continue it with --resume"):
        search(task, executor=ExecutorSpec(kind="serial"), checkpoint=path)
    other = small_task(max_modules=3)
    with pytest.raises(DesignError, match="checkpoint of another search"):
        search(other, executor=ExecutorSpec(kind="serial"), checkpoint=path, resume=True)
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"not a database at all" * 100)
    with pytest.raises(DesignError, match="not a modman checkpoint"):
        Checkpoint(junk, {}, resume=True)


_REAL_RUN_PARTS = partition.run_parts


def _die_once(marker: str, job: Any, parts: Any) -> Any:
    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)  # a pool worker killed mid-task
    return _REAL_RUN_PARTS(job, parts)


def test_a_killed_pool_worker_loses_nothing(
    task: Any, reference: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import functools

    marker = str(tmp_path / "died")
    search_module = importlib.import_module("modman.design.search")
    monkeypatch.setattr(search_module, "run_parts", functools.partial(_die_once, marker))
    result = search(task, executor=ExecutorSpec(kind="local", workers=2), keep="all")
    assert os.path.exists(marker) and not result.failed
    assert summary(result) == summary(reference)


def _die_once_evaluating(marker: str, ref: Any, cheap_only: bool, batch: Any) -> Any:
    from modman.design.evaluate import evaluate_batch

    if not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)  # a pool worker killed while a genetic ask is out
    return evaluate_batch(ref, cheap_only, batch)


def test_a_killed_pool_worker_loses_nothing_in_the_pipelined_genetic_search(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import functools

    ga = small_task(method="genetic", population=12, generations=4, seed=3)
    want = search(ga, executor=ExecutorSpec(kind="serial"), keep="all")
    marker = str(tmp_path / "died")
    search_module = importlib.import_module("modman.design.search")
    monkeypatch.setattr(search_module, "evaluate_batch", functools.partial(_die_once_evaluating, marker))
    result = search(ga, executor=ExecutorSpec(kind="local", workers=2), keep="all")
    assert os.path.exists(marker) and not result.failed
    assert summary(result) == summary(want)


def _doc(result: Any) -> dict[str, Any]:
    drop = ("seconds_by_filter", "elapsed_s", "assemblies_per_s", "backend")
    return {k: v for k, v in result.to_json(10**6).items() if k not in drop}


def test_a_search_keeps_only_the_feasible_evaluations_and_gives_the_same_result(
    task: Any, reference: Any, tmp_path: Path
) -> None:
    lean = search(task, executor=ExecutorSpec(kind="local", workers=2))
    feasible = [e for e in reference.evaluations if e.feasible]
    assert len(reference.evaluations) == reference.evaluated > len(feasible) > 0
    assert [e.summary() for e in lean.evaluations] == [e.summary() for e in feasible]
    assert _doc(lean) == _doc(reference) and lean.ranked == reference.ranked
    assert lean.seconds.keys() == reference.seconds.keys()
    # with a checkpoint every evaluation goes to the file, and a resume reads it back lean
    path = tmp_path / "lean.sqlite"
    first = search(task, executor=ExecutorSpec(kind="serial"), checkpoint=path)
    assert _doc(first) == _doc(reference)
    with sqlite3.connect(path) as db:
        stored = [e for (blob,) in db.execute("SELECT evals FROM part") for e in decode(blob)]
    assert sorted(e.codes for e in stored) == sorted(e.codes for e in reference.evaluations)
    again = search(task, executor=ExecutorSpec(kind="serial"), checkpoint=path, resume=True)
    assert _doc(again) == _doc(reference) and again.evaluations == lean.evaluations
    with pytest.raises(DesignError, match="unknown keep 'some', one of: feasible, all"):
        search(task, executor=ExecutorSpec(kind="serial"), keep="some")  # type: ignore[arg-type]


def _write_task(tmp_path: Path) -> Path:
    goals = small_task().data["goals"]  # reached by 00010-21111-23111-00101, so some are feasible
    data = {
        "schema": "modman-design-task/1",
        "name": "kill test",
        "payload_kg": 0.5,
        "inventory": {"000": 1, "211": 1, "231": 1, "221": 1, "002": 1, "001": 1},
        "goals": [dict(g) for g in goals],
        "search": {"max_modules": 5, "method": "exhaustive"},
        "ik": {"restarts": 2, "max_iterations": 40},
    }
    path = tmp_path / "task.yaml"
    path.write_text(yaml.safe_dump(json.loads(json.dumps(data))))
    return path


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-c", "from modman.cli import main; main()", *args]


def test_sigkill_then_resume_gives_the_same_json(tmp_path: Path) -> None:
    task_file = _write_task(tmp_path)
    ckpt = tmp_path / "ckpt.sqlite"
    args = ("design", str(task_file), "--workers", "1", "--top", "100000", "--json")
    proc = subprocess.Popen(
        _cli(*args, "--checkpoint", str(ckpt)), stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    finished = 0
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.01)
            if ckpt.exists():
                try:
                    with sqlite3.connect(ckpt, timeout=0.1) as db:
                        finished = db.execute("SELECT count(*) FROM part").fetchone()[0]
                except sqlite3.OperationalError:
                    continue
                if finished:
                    break
        os.kill(proc.pid, signal.SIGKILL)  # the search process itself, mid-run
    finally:
        proc.wait(30)
        proc.stdout.close()  # type: ignore[union-attr]
        proc.stderr.close()  # type: ignore[union-attr]
    assert proc.returncode == -signal.SIGKILL and finished > 0
    resumed = subprocess.run(_cli(*args, "--resume", str(ckpt)), capture_output=True, timeout=300)
    whole = subprocess.run(_cli(*args), capture_output=True, timeout=300)
    assert resumed.returncode == whole.returncode == 0, resumed.stderr.decode()[-500:]
    a, b = json.loads(resumed.stdout), json.loads(whole.stdout)
    assert a["feasible"] > 0 and len(a["best"]) == a["feasible"]
    drop = ("seconds_by_filter", "elapsed_s", "assemblies_per_s")
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}
    with sqlite3.connect(ckpt) as db:
        parts = db.execute("SELECT count(*) FROM part").fetchone()[0]
    assert parts > finished


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.skipif(shutil.which("dask", path=os.path.dirname(sys.executable)) is None, reason="no dask CLI")
def test_a_real_dask_cluster_with_a_worker_killed_mid_run(task: Any, reference: Any) -> None:
    """``dask scheduler`` and two ``dask worker`` processes started on their own (no nanny, so a
    killed worker stays dead); they stop by themselves (the scheduler's idle timeout, the workers'
    lifetime and death timeout) if this test dies."""
    bindir = os.path.dirname(sys.executable)
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, DASK_DISTRIBUTED__WORKER__DAEMON="False")
    procs = [
        subprocess.Popen(
            [
                f"{bindir}/dask",
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                str(port),
                "--no-dashboard",
                "--idle-timeout",
                "120",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    ]
    try:
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        f"{bindir}/dask",
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--lifetime",
                        "180",
                        "--death-timeout",
                        "20",
                        "--host",
                        "127.0.0.1",
                    ],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                    env=env,
                )
            )
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        killed: list[int] = []

        def kill_one(done: int, total: int) -> None:
            if done > 0 and not killed:
                os.kill(procs[1].pid, signal.SIGKILL)
                killed.append(done)

        spec = ExecutorSpec(kind="dask", scheduler=address, timeout=60)
        result = search(task, executor=spec, progress=kill_one, keep="all")
        assert killed and killed[0] < sum(p.cost for p in plan(space_for_task(task)))
        assert procs[1].wait(10) == -signal.SIGKILL
        assert not result.failed and summary(result) == summary(reference)
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:  # a worker's graceful close can take 20 s and more
                p.kill()
                p.wait(5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pareto_fronts_match_the_peeling_reference(seed: int) -> None:
    from modman.design.ranking import pareto_fronts

    from .reference import pareto_fronts_by_peeling

    rng = np.random.default_rng(seed)
    # ties and duplicates (small integers), and a continuous set with many fronts
    for pts in (rng.integers(0, 4, (300, 5)).astype(float), rng.normal(size=(400, 2)), np.zeros((3, 5))):
        np.testing.assert_array_equal(pareto_fronts(pts), pareto_fronts_by_peeling(pts))


def test_checkpoint_options_on_the_command_line(tmp_path: Path) -> None:
    task_file = _write_task(tmp_path)
    a, b = str(tmp_path / "a.sqlite"), str(tmp_path / "b.sqlite")
    both = subprocess.run(
        _cli("design", str(task_file), "--checkpoint", a, "--resume", b), capture_output=True
    )
    assert both.returncode == 2 and both.stderr.decode().startswith("error: give either --checkpoint FILE")
    genetic_task = subprocess.run(
        _cli("design", str(task_file), "--method", "genetic", "--checkpoint", a), capture_output=True
    )
    assert genetic_task.returncode == 2 and "exhaustive search only" in genetic_task.stderr.decode()
    Path(a).write_text("x")
    exists = subprocess.run(_cli("design", str(task_file), "--checkpoint", a), capture_output=True)
    assert (
        exists.returncode == 2
        and "checkpoint file exists; continue it with --resume" in exists.stderr.decode()
    )
