"""Planners: trapezoidal joint moves, Cartesian paths, and the self-collision checks they use.

- :func:`plan_joint_move`: synchronised trapezoidal joint-space moves (:class:`JointTrajectory`).
- :func:`plan_cartesian`: B-spline task-space paths solved by pseudo-inverse IK and timed within
  the joint limits (:class:`CartesianPlan`, its joint trajectory a :class:`HermiteTrajectory`),
  its options one validated value (:class:`CartesianOptions`).
- :func:`load_waypoints`: the waypoint file format (``modman-waypoints/1``) as a
  :class:`WaypointFile`, whose :meth:`~WaypointFile.plan` plans its path.
- :class:`CollisionModel`: self-collision of the catalog geometry, batched over configurations.

Every trajectory has ``duration``, ``sample(t) -> (q, qd, qdd)`` and ``sampled(rate_hz)``.
Moves and paths last at most :data:`MAX_DURATION`; ``sampled`` returns at most :data:`MAX_SAMPLES`.
"""

from modman.planning._checks import MAX_DURATION, MAX_SAMPLES
from modman.planning.cartesian import CartesianOptions, CartesianPath, CartesianPlan, plan_cartesian
from modman.planning.collision import CollisionModel, collision_model
from modman.planning.errors import CollisionError, PlanningError
from modman.planning.hermite import HermiteTrajectory
from modman.planning.trapezoid import DEFAULT_RAMP_TIME, JointTrajectory, joint_limits, plan_joint_move
from modman.planning.waypoints import WaypointFile, load_waypoints

__all__ = [
    "DEFAULT_RAMP_TIME",
    "MAX_DURATION",
    "MAX_SAMPLES",
    "CartesianOptions",
    "CartesianPath",
    "CartesianPlan",
    "CollisionError",
    "CollisionModel",
    "HermiteTrajectory",
    "JointTrajectory",
    "PlanningError",
    "WaypointFile",
    "collision_model",
    "joint_limits",
    "load_waypoints",
    "plan_cartesian",
    "plan_joint_move",
]
