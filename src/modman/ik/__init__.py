"""Inverse kinematics for any assembly: serial arms, prismatic joints, trees.

::

    from modman.ik import SolverOptions, solve
    res = solve(model, T_world_target)             # (4, 4) or (B, 4, 4) targets
    res.q, res.success, res.position_error         # (n,) / (B, n), flags and residuals
    res = solve(model, T, options=SolverOptions(method="nr", tol_position=1e-9))

Two methods share one loop (random restarts, joint limits, tolerances): ``dls``, damped least
squares with residual-adaptive damping, step limiting and joint-limit locking (the default), and
``nr``, the paper's Newton-Raphson with the Moore-Penrose pseudo-inverse of the body Jacobian.
Redundant arms take the minimum-norm step plus a null-space motion toward ``rest``. Task masks
(:class:`TaskMask`) solve for position only or position + approach axis. How to iterate is one
validated :class:`SolverOptions` value. Batches run in compiled kernels (:mod:`modman.ik.compiled`),
whose inputs are packed in one place (:mod:`modman.ik.layout`, also the design search's entry
for a padded batch of assemblies).
"""

from modman.ik.options import Method, SolverOptions
from modman.ik.result import IKResult
from modman.ik.solver import solve
from modman.ik.task import Task, TaskMask, build_task

__all__ = ["IKResult", "Method", "SolverOptions", "Task", "TaskMask", "build_task", "solve"]
