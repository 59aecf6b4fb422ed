"""The search: the brute-force reference agrees with the pruned parallel search, on every backend."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modman import build_model, forward_kinematics
from modman.design import (
    Candidate,
    ExecutorSpec,
    SchedulerError,
    enumerate_raw,
    evaluate,
    rank,
    search,
    task_from_dict,
)
from modman.design.executor import open_pool, run_batches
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
    return search(task, executor=ExecutorSpec(kind="local", workers=2))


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
    return [
        (f, e.codes, e.feasible, e.failed, e.min_manipulability, e.torque_margin) for f, e in result.ranked
    ] + [(e.codes, e.failed) for e in result.evaluations]


def test_same_results_in_process_and_on_a_dask_local_cluster(task: Any, pooled: Any) -> None:
    serial = search(task, executor=ExecutorSpec(kind="serial"))
    assert summary(serial) == summary(pooled)
    dask = search(task, executor=ExecutorSpec(kind="dask", workers=2, timeout=60), batch_size=16)
    assert summary(dask) == summary(pooled)
    assert "Dask" in dask.backend and "2 worker" in dask.backend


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
    a = search(ga, executor=ExecutorSpec(kind="serial"))
    b = search(ga, executor=ExecutorSpec(kind="local", workers=2))
    assert a.method == "genetic" and summary(a) == summary(b)
    assert 0 < a.evaluated <= 12 * 5
