"""Errors of the planners: a move or path that cannot be executed as asked."""

from __future__ import annotations

from modman.errors import ModmanError

__all__ = ["CollisionError", "PlanningError"]


class PlanningError(ModmanError):
    """A move or path is infeasible: out of joint limits, through a singularity, an IK failure."""


class CollisionError(PlanningError):
    """A configuration or a path makes two link elements of the robot collide."""
