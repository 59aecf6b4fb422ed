"""No growth: whatever modman derives from a model is freed with it."""

from __future__ import annotations

import concurrent.futures as cf
import gc
import multiprocessing as mp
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


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def _hot_plug_growth() -> tuple[float, int]:
    """In a fresh process: MB of resident growth over 48 topology changes, and the models alive."""
    from modman.bus import Master, SimulatedBus
    from modman.model import Model

    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    master = Master(bus)

    def cycle(k: int) -> None:  # the demo's hot plug: 6 -> 7 -> 6 DOF, a move on each
        bus.detach("S2")
        master.hold(0.02)
        joint = bus.plug("111", parent="S1", parent_port=1)
        master.hold(0.02)
        bus.attach("S2", parent=joint, parent_port=1, offset=90)
        master.hold(0.05)
        master.move_to(np.full(7, 0.05 * (k % 3)))
        bus.detach("S2")
        master.hold(0.02)
        bus.detach(joint)
        master.hold(0.02)
        bus.attach("S2", parent="S1", parent_port=1, offset=270)
        master.hold(0.05)
        master.move_to(np.full(6, 0.05 * (k % 3)))

    for k in range(4):  # warm: kernels, caches, the allocator's first arenas
        cycle(k)
    gc.collect()
    before = _rss_mb()
    for k in range(12):  # 48 topology changes and 24 moves
        cycle(k)
    gc.collect()
    grown = _rss_mb() - before  # before listing every object, which takes megabytes itself
    return grown, sum(isinstance(o, Model) for o in gc.get_objects())


def test_hot_plugs_and_moves_leave_no_models_and_no_resident_growth() -> None:
    # a fresh process: in the suite's, other tests' threads and heap moved the resident size by
    # up to 2 MB (seen once in three runs of the suite; 0.45-0.5 MB alone)
    with cf.ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        grown, live = pool.submit(_hot_plug_growth).result(timeout=120)
    assert live <= 3, live  # the current model (and the hardware's), not one per change
    # measured in the fresh process: 0.1-0.5 MB with the freed heap handed back at each change,
    # 2.4-2.9 MB without (physics._TRIM = False)
    assert grown < 1.0, f"resident size grew {grown:.1f} MB over 48 topology changes"
