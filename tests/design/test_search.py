"""The search: the brute-force reference agrees with the pruned parallel search, on every backend."""

from __future__ import annotations

import ast
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modman import build_model, forward_kinematics
from modman.design import (
    Candidate,
    DesignError,
    ExecutorSpec,
    SchedulerError,
    enumerate_raw,
    evaluate,
    genetic,
    rank,
    search,
    task_from_dict,
)
from modman.design.bounds import reach_by_dof
from modman.design.evaluate import evaluate_many
from modman.design.executor import open_pool, run_batches
from modman.design.genetic import evolve
from modman.design.skeleton import build_steps, signature

ARM = "00010-21111-23111-00101"
INVENTORY = {"000": 1, "211": 1, "231": 1, "002": 1, "001": 1}


def small_task(**search: Any) -> Any:
    model = build_model(ARM)
    T = forward_kinematics(model, np.array([[0.3, 0.5, -0.4, 0.6], [-1.0, 0.2, 0.9, -0.3]]))[:, 0]
    data = {
        "name": "small",
        "payload_kg": 0.5,
        "inventory": INVENTORY,
        "goals": [
            {"name": "a", "xyz": T[0, :3, 3].tolist(), "axis": T[0, :3, 2].tolist(), "tol_position": 2e-3},
            {"name": "b", "xyz": T[1, :3, 3].tolist(), "tol_position": 2e-3},
        ],
        "keep_out": [{"name": "floor", "min": [-2, -2, -1], "max": [2, 2, 0.0]}],
        "search": {"max_modules": 4, "method": "exhaustive", **search},
    }
    return task_from_dict(data)


@pytest.fixture(scope="module")
def task() -> Any:
    return small_task()


@pytest.fixture(scope="module")
def pooled(task: Any) -> Any:
    return search(task, executor=ExecutorSpec(kind="local", workers=2), keep="all")


def test_brute_force_reference_agrees_with_the_pruned_parallel_search(task: Any, pooled: Any) -> None:
    # the reference: every raw assembly, no pruning, in this process, the readable filters
    raw = list(enumerate_raw(task.inventory, task.catalog, max_modules=4))
    brute = [evaluate(Candidate(g), task) for g in raw]
    assert pooled.raw_count == len(raw) and pooled.distinct is not None and pooled.distinct < len(raw)
    key = {g: signature(build_steps(g, task.catalog, task.T_world_base)) for g in raw}
    feasible_classes = {key[e.genes] for e in brute if e.feasible}
    assert feasible_classes, "the task must have feasible assemblies for the comparison to mean anything"
    pruned_feasible = {
        signature(build_steps(e.genes, task.catalog, task.T_world_base)) for _, e in pooled.ranked
    }
    assert pruned_feasible == feasible_classes
    # merged assemblies are the same robot: all members of a class pass or fail together
    by_class: dict[bytes, set[bool]] = {}
    for e in brute:
        by_class.setdefault(key[e.genes], set()).add(e.feasible)
    assert all(len(v) == 1 for v in by_class.values())
    best_brute = rank(brute)[0][1]
    best = pooled.ranked[0][1]
    assert best.codes == best_brute.codes
    assert best.mass == pytest.approx(best_brute.mass) and best.dof == best_brute.dof
    assert best.min_manipulability == pytest.approx(best_brute.min_manipulability, rel=1e-6)
    assert best.torque_margin == pytest.approx(best_brute.torque_margin, rel=1e-6)
    # the arm the goals were made from is feasible
    assert any(e.codes == ARM for e in brute if e.feasible)
    assert pooled.rejected and sum(pooled.rejected.values()) + pooled.feasible == pooled.evaluated


def summary(result: Any) -> list[tuple[Any, ...]]:
    return (
        [(result.evaluated, result.feasible, tuple(sorted(result.rejected.items())))]
        + [
            (f, e.codes, e.feasible, e.failed, e.min_manipulability, e.torque_margin)
            for f, e in result.ranked
        ]
        + [(e.codes, e.failed) for e in result.evaluations]
    )


def test_same_results_in_process_and_on_a_dask_local_cluster(task: Any, pooled: Any) -> None:
    serial = search(task, executor=ExecutorSpec(kind="serial"), keep="all")
    assert summary(serial) == summary(pooled)
    ga = small_task(method="genetic", population=12, generations=4, seed=3)
    with open_pool(ExecutorSpec(kind="dask", workers=2, timeout=60)) as pool:
        dask = search(task, pool=pool, batch_size=16, keep="all")
        dask_ga = search(ga, pool=pool, keep="all")
    assert summary(dask) == summary(pooled)
    assert "Dask" in dask.backend and "2 worker" in dask.backend
    # the pipelined genetic search: the same on Dask as in process
    assert summary(dask_ga) == summary(search(ga, executor=ExecutorSpec(kind="serial"), keep="all"))


def test_unreachable_scheduler_is_a_clear_error(task: Any) -> None:
    with pytest.raises(SchedulerError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:9"):
        search(task, executor=ExecutorSpec(kind="dask", scheduler="tcp://127.0.0.1:9", timeout=1))
    with pytest.raises(SchedulerError, match="not of the form"):
        ExecutorSpec(kind="dask", scheduler="localhost")


def _die_once(marker: str, x: int) -> int:
    if x == 3 and not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)  # a worker dying mid-batch
    return x * x


def _die_always(x: int) -> int:
    if x == 3:
        os._exit(1)
    return x * x


def test_a_dead_worker_is_retried_or_reported(tmp_path: Path) -> None:
    with open_pool(ExecutorSpec(kind="local", workers=2)) as pool:
        out = run_batches(pool, _die_once, list(range(8)), args=(str(tmp_path / "died"),))
        assert out.results == {i: i * i for i in range(8)} and not out.failed
        out = run_batches(pool, _die_always, list(range(8)), retries=1)
        assert set(out.results) == set(range(8)) - {3}
        assert list(out.failed) == [3] and "died 2 times" in out.failed[3]


def test_genetic_search_is_seeded(task: Any) -> None:
    ga = small_task(method="genetic", population=12, generations=4, seed=3)
    a = search(ga, executor=ExecutorSpec(kind="serial"), keep="all")
    b = search(ga, executor=ExecutorSpec(kind="local", workers=2), keep="all")
    c = search(ga, executor=ExecutorSpec(kind="local", workers=1), keep="all", batch_size=1)
    assert a.method == "genetic" and summary(a) == summary(b) == summary(c)
    assert 0 < a.evaluated <= 12 * 5 and a.ranked
    # another seed searches differently (the comparison above can fail)
    other = search(
        small_task(method="genetic", population=12, generations=4, seed=4),
        executor=ExecutorSpec(kind="serial"),
        keep="all",
    )
    assert summary(other) != summary(a)


def test_the_genetic_search_asks_and_is_told(task: Any) -> None:
    """``evolve`` evaluates nothing: driven by hand (each ask evaluated only when the generator
    asks for its evaluations, in a shuffled order of the asks out) it gives what the search gives,
    it keeps several asks out at once, it asks each skeleton once, and it does not import the
    search."""
    from collections import deque

    ga = small_task(method="genetic", population=10, generations=3, seed=5)
    gen = evolve(ga)
    asked_keys: list[bytes] = []
    out: deque[list[Candidate]] = deque()
    done: dict[int, list[Any]] = {}
    most = 0
    rng = np.random.default_rng(0)
    try:
        asked = next(gen)
        while True:
            if asked is not None:
                assert asked and all(isinstance(c, Candidate) for c in asked)
                asked_keys += [c.key for c in asked]
                out.append(asked)
                most = max(most, len(out))
                # evaluations finish in any order: evaluate a random ask that is out
                pick = out[int(rng.integers(len(out)))]
                if id(pick) not in done:
                    done[id(pick)] = evaluate_many(pick, ga)
                asked = gen.send(None)
            else:
                oldest = out.popleft()
                asked = gen.send(done.pop(id(oldest), None) or evaluate_many(oldest, ga))
    except StopIteration as finished:
        by_hand = finished.value
    assert most == genetic.IN_FLIGHT and not out
    assert len(asked_keys) == len(set(asked_keys)) == len(by_hand)
    result = search(ga, executor=ExecutorSpec(kind="serial"), keep="all")
    assert [e.summary() for e in by_hand] == [e.summary() for e in result.evaluations]
    # no import cycle: the generator's module imports nothing of the search (at any level)
    tree = ast.parse(Path(genetic.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert "modman.design.search" not in imported and "modman.design.executor" not in imported


@pytest.mark.parametrize("batch_size", [-1, 0, "x", 2.5, True, pytest.param(-(10**5000), id="huge-negative")])
def test_a_bad_batch_size_is_refused_before_anything_runs(task: Any, batch_size: Any) -> None:
    # -1 used to make no batch at all: an empty result that looked like "nothing feasible"
    with pytest.raises(DesignError, match="batch_size must be a positive integer or None"):
        search(task, executor=ExecutorSpec(kind="serial"), batch_size=batch_size)


@pytest.mark.parametrize("retries", [-1, "x", 1.5, None, True, 10**9])
def test_bad_retries_are_refused(task: Any, retries: Any) -> None:
    with pytest.raises(DesignError, match=r"retries must be an integer in \[0, 100\]"):
        search(task, executor=ExecutorSpec(kind="serial"), retries=retries)
    with open_pool(ExecutorSpec(kind="serial")) as pool, pytest.raises(DesignError, match="retries"):
        run_batches(pool, abs, [1], retries=retries)


def test_search_takes_a_task_and_an_executor_spec(task: Any) -> None:
    with pytest.raises(DesignError, match="search needs a Task"):
        search(dict(task.data))  # type: ignore[arg-type]
    with pytest.raises(DesignError, match="executor must be an ExecutorSpec"):
        search(task, executor="serial")  # type: ignore[arg-type]
    small = search(task, executor=ExecutorSpec(kind="serial"), batch_size=np.int64(3), retries=0)
    assert small.evaluated > 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"workers": "2"}, "workers must be an integer in"),
        ({"workers": 2.5}, "workers must be an integer in"),
        ({"workers": float("nan")}, "workers must be an integer in"),
        ({"workers": True}, "workers must be an integer in"),
        ({"workers": 0}, "workers must be an integer in"),
        ({"workers": 10**6}, "workers must be an integer in"),
        ({"timeout": None}, "timeout must be a positive number of seconds"),
        ({"timeout": float("nan")}, "timeout must be a positive number of seconds"),
        ({"timeout": "1"}, "timeout must be a positive number of seconds"),
        ({"timeout": 0}, "timeout must be a positive number of seconds"),
        ({"scheduler": 5}, "is not of the form tcp://HOST:PORT"),
        ({"kind": ["local"]}, "unknown executor kind"),
        ({"dashboard": 8787}, "dashboard address must be a string"),
    ],
)
def test_bad_executor_specs_are_design_errors(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(DesignError, match=message) as info:
        ExecutorSpec(**kwargs)
    assert "\n" not in str(info.value)


def test_numpy_worker_counts_are_integers() -> None:
    spec = ExecutorSpec(kind="local", workers=np.int64(2))
    assert spec.workers == 2 and type(spec.workers) is int


def test_counts_beyond_max_modules_change_nothing_and_cost_nothing() -> None:
    """An inventory may own any number of a module; no assembly holds more than max_modules."""
    few = small_task(max_modules=4, method="exhaustive")
    data = dict(few.data)
    data["inventory"] = {**INVENTORY, "211": 10**9}
    many = task_from_dict(data)
    assert many.inventory["211"] == 10**9  # kept as given
    capped = dict(data, inventory={**INVENTORY, "211": 4})
    assert reach_by_dof(many) == reach_by_dof(task_from_dict(capped))  # at once, not after 10^9 steps
    a = search(task_from_dict(capped), executor=ExecutorSpec(kind="serial"))
    b = search(many, executor=ExecutorSpec(kind="serial"))
    assert summary(a) == summary(b)
    ga = dict(data, search={"max_modules": 4, "method": "genetic", "population": 6, "generations": 2})
    assert search(task_from_dict(ga), executor=ExecutorSpec(kind="serial")).evaluated > 0
