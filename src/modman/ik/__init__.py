"""Inverse kinematics for any assembly: serial arms, prismatic joints, trees.

::

    from modman.ik import solve
    res = solve(model, T_world_target)             # (4, 4) or (B, 4, 4) targets
    res.q, res.success, res.position_error         # (n,) / (B, n), flags and residuals

Two methods share one loop (random restarts, joint limits, tolerances): ``dls``, damped least
squares with residual-adaptive damping, step limiting and joint-limit locking (the default), and
``nr``, the paper's Newton-Raphson with the Moore-Penrose pseudo-inverse of the body Jacobian.
Redundant arms take the minimum-norm step plus a null-space motion toward ``rest``. Task masks
(:class:`TaskMask`) solve for position only or position + approach axis. Batches run in compiled
kernels (:mod:`modman.ik.compiled`) with a readable numpy twin (:mod:`modman.ik.reference`).
"""

from modman.ik.options import Method, SolverOptions
from modman.ik.result import IKResult
from modman.ik.solver import solve
from modman.ik.task import Task, TaskMask, build_task

__all__ = ["IKResult", "Method", "SolverOptions", "Task", "TaskMask", "build_task", "solve"]
