"""Search the example inventories for the best assembly of two tasks (a small genetic search each)."""

from __future__ import annotations

from pathlib import Path

from modman.design import ExecutorSpec, load_task, search

HERE = Path(__file__).parent

if __name__ == "__main__":
    for name in ("10_design_pick_and_place.yaml", "11_design_shelf_and_bin.yaml"):
        task = load_task(HERE / name).with_search(population=16, generations=4)
        result = search(task, executor=ExecutorSpec(kind="local", workers=2))
        print(f"{task.name}: {result.evaluated} evaluated, {result.feasible} feasible")
        for e in result.best(3):
            print(f"  {e.codes}  {e.dof} DOF  {e.mass:.2f} kg  manipulability {e.min_manipulability:.4f}")
