"""Planners: trapezoidal joint-space moves and self-collision checks."""

from modman.planning.collision import CollisionModel, collision_model
from modman.planning.errors import CollisionError, PlanningError
from modman.planning.trapezoid import DEFAULT_RAMP_TIME, JointTrajectory, joint_limits, plan_joint_move

__all__ = [
    "DEFAULT_RAMP_TIME",
    "CollisionError",
    "CollisionModel",
    "JointTrajectory",
    "PlanningError",
    "collision_model",
    "joint_limits",
    "plan_joint_move",
]
