"""Planners: trapezoidal joint-space moves."""

from modman.planning.errors import CollisionError, PlanningError
from modman.planning.trapezoid import DEFAULT_RAMP_TIME, JointTrajectory, joint_limits, plan_joint_move

__all__ = [
    "DEFAULT_RAMP_TIME",
    "CollisionError",
    "JointTrajectory",
    "PlanningError",
    "joint_limits",
    "plan_joint_move",
]
