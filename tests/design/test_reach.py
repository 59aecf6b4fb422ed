"""The inventory reach bound: rigorous on random assemblies and configurations, tight by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from modman import build_model, forward_kinematics, se3
from modman.design import load_task, task_from_dict
from modman.design.bounds import dof_needed, piece_reach, reach_by_dof
from modman.design.enumerate import codes_of
from modman.design.genetic import _Space
from modman.design.skeleton import pieces_of

DATA = Path(__file__).parent.parent / "data"
EXAMPLES = Path(__file__).parent.parent.parent / "examples"


@pytest.mark.parametrize("catalog", ["builtin", "test"])
def test_no_assembly_reaches_beyond_the_bound_of_its_dof(catalog: str) -> None:
    inventory = (
        {"000": 1, "211": 1, "221": 1, "231": 1, "111": 1, "002": 1, "005": 1, "003": 1, "004": 1}
        if catalog == "builtin"
        else {"900": 1, "901": 1, "902": 1, "903": 1, "905": 1, "906": 1, "904": 1, "907": 1, "908": 1}
    )
    data = {"inventory": inventory, "goals": [{"xyz": [0.3, 0.2, 0.5]}], "search": {"max_modules": 7}}
    data["base"] = {"xyz": [0.2, -0.1, 0.3], "rpy": [0.1, 0.0, 0.7]}
    task = task_from_dict(data, catalog_path=None if catalog == "builtin" else DATA / "test_catalog.yaml")
    bound = reach_by_dof(task)
    assert all(bound[d] <= bound[d + 1] for d in range(max(bound)))
    space = _Space(task, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    closest = np.inf
    for _ in range(150):
        genes = space.random()
        model = build_model(codes_of(genes), catalog=task.catalog, T_world_base=task.T_world_base)
        q = rng.uniform(model.lower, model.upper, (200, model.dof))
        reach = np.linalg.norm(forward_kinematics(model, q)[:, 0, :3, 3] - task.T_world_base[:3, 3], axis=1)
        assert reach.max() <= bound[model.dof] + 1e-12
        closest = min(closest, bound[model.dof] - reach.max())
    # and each module's own bound holds for every configuration of its joints (module frame)
    for (mid, _), piece in pieces_of(task.catalog).items():
        if mid not in inventory or not piece.dof:
            continue
        p_in = se3.inverse(piece.X_in)[:3, 3]
        q = rng.uniform(piece.lower, piece.upper, (300, piece.dof))
        T = np.broadcast_to(np.eye(4), (300, 4, 4))
        for k in range(piece.dof):
            T = T @ se3.exp(piece.screws[k], q[:, k])
        p_out = (T @ piece.T_out)[:, :3, 3]
        assert np.linalg.norm(p_out - p_in, axis=1).max() <= piece_reach(piece) + 1e-12
    assert closest < 0.5  # not vacuous: some assembly comes within half a metre of its bound


def test_shelf_needs_seven_joints_by_hand() -> None:
    task = load_task(EXAMPLES / "11_design_shelf_and_bin.yaml")
    bound = reach_by_dof(task)
    # base 0.10 + link A 0.35 + link B 0.30 + 2-DOF large 0.23, medium 0.20, small 0.16 + gripper 0.16
    assert bound[6] == pytest.approx(0.10 + 0.35 + 0.30 + 0.23 + 0.20 + 0.16 + 0.16, abs=1e-9)
    assert bound[7] == pytest.approx(bound[6] + 0.14, abs=1e-9)  # and the 1-DOF module 111
    assert dof_needed(task) == (7, "shelf")
    pick = load_task(EXAMPLES / "10_design_pick_and_place.yaml")
    need, _ = dof_needed(pick)
    assert need is not None and need <= 5
