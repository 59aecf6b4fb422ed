"""Which assembly of my modules should I build? The assembly search on the two example tasks.

1. Pick and place on a table (10_design_pick_and_place.yaml): the seeded genetic search of the
   task file finds the best arm; a 6-DOF one wins.
2. A high shelf and a low bin (11_design_shelf_and_bin.yaml): the inventory reach bound shows that
   no assembly with 6 joints or fewer reaches the shelf (each module adds at most its port-to-port
   reach, summed over the best modules within the DOF budget), and the genetic search finds the
   7-DOF assemblies that do both goals, with every filter (IK, joint limits, torques, connector
   loads, the floor) passed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from modman.design import ExecutorSpec, SearchResult, load_task, search
from modman.design.bounds import reach_by_dof

HERE = Path(__file__).parent


def show(r: SearchResult) -> None:
    print(f"{r.task}: {r.raw_count:,} assemblies, {r.method} search")
    print(f"  evaluated {r.evaluated} in {r.elapsed:.1f} s, {r.feasible} feasible; the best:")
    for e in r.best(3):
        print(f"  {e.codes}  {e.dof} DOF  {e.mass:.2f} kg  manipulability {e.min_manipulability:.4f}")


if __name__ == "__main__":
    pool = ExecutorSpec(kind="local", workers=2)
    show(search(load_task(HERE / "10_design_pick_and_place.yaml"), executor=pool))

    shelf = load_task(HERE / "11_design_shelf_and_bin.yaml")
    goal = next(g for g in shelf.goals if g.name == "shelf")
    distance = float(np.linalg.norm(goal.position - shelf.T_world_base[:3, 3]))
    bound = reach_by_dof(shelf)
    print(f"{shelf.name}: the shelf is {distance:.3f} m from the base; the farthest any assembly reaches:")
    for dof in (5, 6, 7):
        verdict = "cannot reach it" if bound[dof] + goal.tol_position < distance else "not ruled out"
        print(f"  with at most {dof} joints: {bound[dof]:.3f} m ({verdict})")
    result = search(shelf, executor=pool)
    show(result)
    assert bound[6] + goal.tol_position < distance and result.ranked and result.ranked[0][1].dof == 7
