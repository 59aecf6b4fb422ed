"""Motion around obstacles (issue 14): planning in a cluttered cell, and the clearance query.

- Planning: 50 random start/goal pairs (free configurations of the paper's 6-DOF arm, seeded) in
  a cell with a table, a shelf board and a post (``CELL``: OUR CHOICE of geometry), planned with
  ``modman.planning.path.plan_path`` (OMPL RRTConnect, certified motions, shortcuts). Reported:
  the share solved within the 5 s limit, the median planning time (search and shortcuts), and
  the simplified path's joint-space length against the best of 10 runs (seeds 0-9) of the same
  pair. The peer is OMPL's stock set-up on the same problems with the same state checks: its
  ``DiscreteMotionValidator`` (states every 1% of the space's extent) and ``simplifySolution``;
  its paths are then checked with modman's certified motion check, and the share that cut
  through an obstacle or the robot (closer than half the padding between its states) is
  reported (``peer_unsafe``).
- Clearance: the exact distance from the robot to the nearest obstacle, per configuration,
  batched, against MuJoCo's ``mj_geomDistance`` over the same pairs of the exported MJCF (the
  answers are checked equal first).

Timings on this shared 2-core machine are noisy (medians; report the load average beside them).
The full run plans about 550 times (30-90 s); ``--quick`` 10 problems with 3 runs each.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from common import row, side_by_side
from modman import PAPER_6DOF, build_model
from modman.planning.path import NoPathError, PathOptions, plan_path
from modman.planning.scene_collision import SceneCollision
from modman.scene import Box, Capsule, Scene

CELL = Scene(
    (
        Box("table", np.array([0.30, -0.60, -0.05]), np.array([0.90, 0.60, 0.10])),
        Box("shelf", np.array([-0.30, 0.40, 0.45]), np.array([0.30, 0.70, 0.47])),
        Capsule("post", np.array([-0.35, -0.35, 0.0]), np.array([-0.35, -0.35, 0.9]), 0.04),
    )
)
"""The benchmark's cell (OUR CHOICE): the same as examples/cell.scene.yaml."""


def _problems(checker: SceneCollision, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    model = checker.model
    q = np.random.default_rng(0).uniform(model.lower, model.upper, (40 * count, model.dof))
    q = q[~checker.in_collision(q)]
    return [(q[2 * i], q[2 * i + 1]) for i in range(count)]


def _ompl_stock(
    checker: SceneCollision, a: np.ndarray, b: np.ndarray, seed: int
) -> tuple[float, np.ndarray | None]:
    """OMPL RRTConnect with its default motion validator and simplifier: (time s, path or None)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(seed + 1)
    model = checker.model
    n = model.dof
    valid, _ = checker.predicates()
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for j in range(n):
        bounds.setLow(j, float(model.lower[j]))
        bounds.setHigh(j, float(model.upper[j]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: valid(np.array([s[j] for j in range(n)])))
    start, goal = space.allocState(), space.allocState()
    for j in range(n):
        start[j], goal[j] = float(a[j]), float(b[j])
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    t0 = time.perf_counter()
    ss.solve(5.0)
    if not ss.haveExactSolutionPath():
        return time.perf_counter() - t0, None
    ss.simplifySolution(1.0)
    elapsed = time.perf_counter() - t0
    path = ss.getSolutionPath()
    return elapsed, np.array([[path.getState(k)[j] for j in range(n)] for k in range(path.getStateCount())])


def _length(W: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(W, axis=0), axis=1).sum())


def run(quick: bool = False) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    model = build_model(PAPER_6DOF)
    checker = SceneCollision.for_model(model, CELL)
    count, runs = (10, 3) if quick else (50, 10)
    problems = _problems(checker, count)
    plan_path(checker, *problems[0])  # compile and import first

    times, ratios, solved = [], [], 0
    peer_times, peer_solved, peer_unsafe = [], 0, 0
    for a, b in problems:  # ours and the peer interleaved, problem by problem
        lengths = []
        for seed in range(runs):
            try:
                plan = plan_path(checker, a, b, options=PathOptions(seed=seed))
            except NoPathError:
                if seed == 0:
                    times.append(float("inf"))
                continue
            lengths.append(plan.length)
            if seed == 0:
                solved += 1
                times.append(plan.planning_time_s)
                first = plan.length
        if lengths and np.isfinite(times[-1]):
            ratios.append(first / min(lengths))
        t, path = _ompl_stock(checker, a, b, 0)
        peer_times.append(t if path is not None else float("inf"))
        if path is not None:
            peer_solved += 1
            peer_unsafe += int(not checker.motion_free(path[:-1], path[1:]).all())
    rows.append(
        row(
            "path around obstacles (table, shelf, post), median planning time, 6-DOF",
            count,
            statistics.median(times) * 1e6,
            "OMPL RRTConnect, stock motion validator + simplifier",
            statistics.median(peer_times) * 1e6,
            solved=solved / count,
            peer_solved=peer_solved / count,
            peer_unsafe=peer_unsafe / max(peer_solved, 1),
            p90_ms=float(np.percentile(times, 90)) * 1e3,
            length_vs_best_of_runs_median=statistics.median(ratios),
            length_vs_best_of_runs_max=max(ratios),
            runs_per_problem=runs,
        )
    )

    # --- clearance: ours batched against MuJoCo's geom distances ------------------------------
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.planning.mujoco_reference import MujocoScene

    mj = MujocoScene(model, CELL)
    q = np.random.default_rng(1).uniform(model.lower, model.upper, (200, model.dof))
    ref = mj.clearance(q, distmax=10.0)
    ours = checker.clearance(q)
    apart = ref > 1e-4
    assert np.allclose(ours[apart], ref[apart], atol=5e-5)
    ours_us, peer_us = side_by_side(
        lambda: checker.clearance(q),
        lambda: mj.clearance(q, distmax=10.0),
        calls=1,
        repeats=3 if quick else 7,
        per=len(q),
    )
    rows.append(
        row(
            "clearance to the scene, per configuration (batched)",
            len(q),
            ours_us,
            "MuJoCo mj_geomDistance",
            peer_us,
        )
    )
    return rows
