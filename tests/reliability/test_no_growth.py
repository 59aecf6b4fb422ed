"""No growth: whatever modman derives from a model is freed with it."""

from __future__ import annotations

import gc
import weakref

import numpy as np

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.ik import SolverOptions, solve
from modman.kinematics import fk_and_jacobian, forward_kinematics
from modman.planning import plan_joint_move
from modman.planning.collision import collision_model
from modman.statics import check_loads
from modman.workspace import analyze


def _use(codes: str) -> weakref.ref:  # type: ignore[type-arg]
    model = build_model(codes)
    q = np.zeros(model.dof)
    collision_model(model).in_collision(q[None])
    check_loads(model, q, payload_kg=1.0)
    fk_and_jacobian(model, q)
    plan_joint_move(q, np.full(model.dof, 0.1), model=model, check_collisions=False)
    analyze(model, samples=2000)
    target = forward_kinematics(model, np.full(model.dof, 0.2))[0]
    solve(model, target)
    solve(model, target[None], options=SolverOptions(restarts=1))
    return weakref.ref(model)


def test_models_and_what_was_derived_from_them_are_freed() -> None:
    refs = [_use(codes) for codes in (PAPER_6DOF, PAPER_7DOF) * 5]
    gc.collect()
    alive = [r for r in refs if r() is not None]
    assert alive == [], f"{len(alive)} of {len(refs)} models still alive: {gc.get_referrers(alive[0]())[:3]}"
