"""Plan a joint move and a Cartesian path on the 7-DOF arm, run the joint controller, check loads.

The closed loop here drives each joint as an independent rigid inertia (reflected rotor inertia
plus a nominal link inertia) under gravity from the static model: enough to show the controller
and actuator APIs. The full multibody simulation is `modman simulate` (MuJoCo).
"""

from __future__ import annotations

import numpy as np

import modman
from modman.control import ActuatorModel, Encoder, JointController
from modman.planning import plan_cartesian, plan_joint_move
from modman.statics import check_loads, gravity_torques

model = modman.build_model(modman.PAPER_7DOF)
home = np.array([0.0, 0.4, 0.0, 0.9, 0.0, 0.5, 0.0])
goal = np.array([0.8, 0.1, -0.4, 1.4, 0.5, -0.3, 0.6])

# 1. A synchronised trapezoidal move at the rated speeds (Table 2), checked for self-collision.
move = plan_joint_move(home, goal, model=model)
print(f"joint move: {move.duration:.3f} s, straight in joint space: {move.is_straight}")

# 2. The joint controller (PID per module size from the catalog, limits, watchdog, e-stop) with
#    gravity and back-EMF feed-forward, the actuator model and 0.002 deg encoders.
ctrl = JointController.for_model(model, gravity_compensation=True, velocity_feedforward=True)
act = ActuatorModel.for_model(model)
enc = Encoder.for_model(model)
inertia = act.armature + 0.5  # kg m^2 per joint: rotor reflected through 1:100, plus a nominal link
q, qd, dt = home.copy(), np.zeros(model.dof), 1e-3
errors = []
for k in range(int((move.duration + 0.5) / dt)):
    q_ref = move.sample(k * dt)[0]
    pwm = ctrl.step(k * dt, enc.read(q), q_ref)
    g = gravity_torques(model, q)  # held over the period
    for _ in range(4):  # integrate the plant at 4 kHz
        tau = act.torque(pwm, qd) - g
        qd = qd + tau / inertia * dt / 4
        q = q + qd * dt / 4
    errors.append(np.abs(move.sample((k + 1) * dt)[0] - q).max())
print(f"tracking: max error {max(errors):.4f} rad, final error {np.abs(goal - q).max():.2e} rad")

# 3. A Cartesian path at constant orientation (the paper's Fig. 12), pseudo-inverse IK.
p0 = modman.forward_kinematics(model, goal)[0, :3, 3]
path = plan_cartesian(model, goal, p0 + np.array([[0.1, 0.0, 0.0], [0.1, 0.1, -0.05]]))
print(
    f"Cartesian path: {path.position_length:.3f} m in {path.duration:.2f} s, "
    f"deviation {path.max_deviation_mm:.1e} mm, orientation error {path.max_orientation_error:.1e} rad"
)

# 4. Can the arm hold these poses with 2 kg? Static torques against rated / peak torques.
loads = check_loads(model, np.stack([home, goal, path.q[-1]]), payload_kg=2.0)
print("within rated torque:", loads.within_rated.tolist(), " within peak:", loads.within_peak.tolist())
print("worst joint torque / rated:", np.round(loads.torque_ratio.max(axis=0), 2).tolist())
