"""Plan collision-free motions around a table, a shelf and a post, time them, and check them.

The cell is examples/cell.scene.yaml (``modman-scene/1``). The planner is OMPL's RRTConnect
(a built-in RRT-Connect when OMPL is not installed); every edge is certified by the continuous
motion check, the path is shortcut, then timed with toppra within the joint limits. The same from
the shell: ``modman plan path CODES --from Q --to Q --scene examples/cell.scene.yaml --json``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import modman
from modman.planning.path import PathOptions, PoseGoal, plan_motion
from modman.planning.scene_collision import SceneCollision
from modman.scene import read_scene

model = modman.build_model(modman.PAPER_6DOF)
scene = read_scene(Path(__file__).parent / "cell.scene.yaml")
checker = SceneCollision.for_model(model, scene)  # capsules vs obstacles, plus self-collision
print(f"scene: {', '.join(scene.names)}; {len(checker.pairs)} checked pairs")

# 1. A joint goal: the bent arm swings from one side of the table to the other.
start = np.array([-1.2, 0.9, 0.0, 0.0, 0.0, 0.0])
goal = np.array([1.2, 0.9, 0.0, 0.0, 0.0, 0.0])
motion = plan_motion(checker, start, goal, rate_hz=100.0, options=PathOptions(seed=0))
plan = motion.plan
print(
    f"{plan.planner}: {plan.planning_time_s * 1e3:.0f} ms, {len(plan.raw_waypoints)} -> "
    f"{len(plan.waypoints)} waypoints, {plan.raw_length:.2f} -> {plan.length:.2f} rad"
)
print(
    f"timed: {motion.timed.duration:.2f} s, {len(motion.q)} samples at 100 Hz, largest joint step "
    f"{np.degrees(np.abs(np.diff(motion.q, axis=0)).max()):.2f} deg, least clearance "
    f"{motion.min_clearance_m * 1e3:.1f} mm"
)
assert np.array_equal(motion.q[0], start) and np.array_equal(motion.q[-1], goal)

# 2. A pose goal: IK solutions (collision-free ones) become the goal states.
target = modman.forward_kinematics(model, np.array([0.5, 0.6, 0.3, 0.2, 0.5, 0.1]))[0]
to_pose = plan_motion(checker, start, PoseGoal(target), options=PathOptions(seed=1))
reached = modman.forward_kinematics(model, to_pose.q[-1])[0]
print(f"pose goal reached to {np.abs(reached[:3, 3] - target[:3, 3]).max() * 1e3:.2e} mm")

# 3. Where a configuration collides, the check says with what.
hit = int(checker.first_collision(np.array([1.5708, 1.8, 0.0, 0.0, 0.0, 0.0])))
print("bent over the table:", checker.describe(hit, np.array([1.5708, 1.8, 0.0, 0.0, 0.0, 0.0])))
