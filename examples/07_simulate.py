"""Simulate the paper's 6-DOF arm under joint PID at 1 kHz in MuJoCo, and report the tracking.

The hardware boundary is explicit: the loop below only reads encoders, writes PWM duties and
waits for the next period, so the same code would drive a real robot through another `Hardware`.
"""

from __future__ import annotations

import numpy as np

import modman
from modman.control import JointController
from modman.planning import plan_joint_move
from modman.sim import SimConfig, SimulatedHardware, run

model = modman.build_model(modman.PAPER_6DOF)
q_goal = np.array([0.4, 0.7, -0.3, 1.1, 0.2, 0.6])
hw = SimulatedHardware(model, config=SimConfig(), seed=0)  # compliant gears, backlash, noisy encoders
controller = JointController.for_model(model)  # the catalog's PID gains, 1 kHz
move = plan_joint_move(model.zero(), q_goal, model=model)  # trapezoidal, rated speeds

log = run(hw, controller, move, settle=0.5)
print(f"{model.codes}: {move.duration:.2f} s move + 0.5 s settle, {log.real_time_factor:.1f}x real time")
print(f"{'joint':8} {'max err':>10} {'final err':>11} {'max |tau|':>10} {'saturated':>10}")
for s in log.summary():
    print(
        f"{s.name:8} {1e3 * s.max_error:7.2f} mrad {1e3 * s.final_error:8.3f} mrad "
        f"{s.max_torque:7.1f} Nm {s.saturation_time:8.3f} s"
    )
assert log.q is not None
tcp = modman.forward_kinematics(model, log.q[-1])[0, :3, 3]
goal = modman.forward_kinematics(model, q_goal)[0, :3, 3]
print(f"tool centre point {1e3 * np.linalg.norm(tcp - goal):.3f} mm from the goal after settling")
