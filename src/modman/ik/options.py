"""Solver options: method, tolerances, iteration bounds, damping and the posture term.

Defaults were tuned on 1000 random reachable targets of the paper's 6- and 7-DOF arms (see
docs/ik-workspace.md): they reach every target at 1e-6 m / 1e-6 rad within the joint
limits while keeping the mean work per target at about 20 iterations.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from modman.validate import is_finite_real, shown
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.ik import layout

__all__ = ["MAX_ITERATIONS", "MAX_RESTARTS", "Method", "SolverOptions", "Start"]

Method = Literal["dls", "nr"]
Start = Literal["nearest", "random"]
METHODS: tuple[str, ...] = ("dls", "nr")
STARTS: tuple[str, ...] = ("nearest", "random")
MAX_ITERATIONS = 10_000
"""Most steps per attempt (an attempt costs about a microsecond a step)."""
MAX_RESTARTS = 10_000
"""Most restarts per target: with the iteration cap, a worst-case target ends within minutes."""


@dataclass(frozen=True, slots=True, kw_only=True)
class SolverOptions:
    """How :func:`modman.ik.solve` iterates.

    Attributes:
        method: ``dls`` (default): damped least squares (Levenberg-Marquardt) with damping
            ``lambda = damping_scale * |e|^2 / 2 + damping`` that falls with the residual ``e``,
            step limiting, joint-limit clamping with locking of joints held at a limit, and
            abandoning of attempts that stall. ``nr``: the paper's Newton-Raphson on the body
            Jacobian, the minimum-norm step ``J^+ e`` (Moore-Penrose), joints only wrapped by
            whole turns; limits are checked on the answer.
        tol_position: Success threshold on the position error of every target, m.
        tol_orientation: Success threshold on the orientation error of every target, rad.
        max_iterations: Steps per attempt, at most :data:`MAX_ITERATIONS`.
        restarts: Attempts after the first, each from a random configuration within limits, at
            most :data:`MAX_RESTARTS`.
        start: First attempt without ``q0``: ``nearest``, from the configuration of the model's
            seed table (:mod:`modman.ik.seeds`) whose poses are nearest the targets, or ``random``.
        seed: Seed of the random restarts; the k-th restart depends on ``seed`` and ``k`` only,
            so a target gets the same answer alone or anywhere in a batch.
        damping: ``dls``: the damping floor ``lambda_min``.
        damping_scale: ``dls``: how much damping per unit of ``|e|^2 / 2``.
        max_step: ``dls``: largest joint change per step (rad or m); larger steps are scaled down.
        nullspace_gain: Gain of the posture motion ``gain * (rest - q)`` projected into the null
            space of the task (used only with a rest posture).
        stall_iterations: ``dls``: an attempt whose ``|e|^2`` has not fallen below
            ``stall_ratio`` times its best for this many steps while a joint is held at a limit
            (three times as many when none is) is abandoned for a restart.
        stall_ratio: See ``stall_iterations``.
    """

    method: Method = "dls"
    tol_position: float = 1e-6
    tol_orientation: float = 1e-6
    max_iterations: int = 30
    restarts: int = 100
    start: Start = "nearest"
    seed: int = 0
    damping: float = 1e-9
    damping_scale: float = 0.1
    max_step: float = 1.0
    nullspace_gain: float = 0.5
    stall_iterations: int = 2
    stall_ratio: float = 0.5

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise UnknownNameError(f"unknown IK method {self.method!r}, {one_of(METHODS)}")
        if self.start not in STARTS:
            raise UnknownNameError(f"unknown IK start {self.start!r}, {one_of(STARTS)}")
        for name in ("tol_position", "tol_orientation", "damping", "max_step"):
            _positive(name, getattr(self, name))
        for name in ("damping_scale", "nullspace_gain"):
            _positive(name, getattr(self, name), allow_zero=True)
        if not (isinstance(self.stall_ratio, float | int) and 0.0 < self.stall_ratio <= 1.0):
            raise ConfigurationError(f"stall_ratio must be in (0, 1], got {shown(self.stall_ratio)}")
        # bounded so that a solve always ends: a compiled batch cannot be interrupted
        _integer("max_iterations", self.max_iterations, 1, MAX_ITERATIONS)
        _integer("restarts", self.restarts, 0, MAX_RESTARTS)
        _integer("stall_iterations", self.stall_iterations, 1)
        _integer("seed", self.seed, 0, 2**63 - 1)

    def packed(self, *, has_q0: bool, has_rest: bool) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The float and integer option arrays of the compiled kernels."""
        fp = np.zeros(layout.N_FP)
        fp[layout.TOL_P] = self.tol_position
        fp[layout.TOL_O] = self.tol_orientation
        fp[layout.LAMBDA_MIN] = self.damping
        fp[layout.LAMBDA_SCALE] = self.damping_scale
        fp[layout.STEP_MAX] = self.max_step
        fp[layout.NULL_GAIN] = self.nullspace_gain
        fp[layout.PROGRESS] = self.stall_ratio
        ip = np.zeros(layout.N_IP, dtype=np.int64)
        ip[layout.METHOD] = layout.NR if self.method == "nr" else layout.DLS
        ip[layout.MAX_ITER] = self.max_iterations
        ip[layout.RESTARTS] = self.restarts
        ip[layout.SEED] = self.seed
        # Newton-Raphson is not monotone: its attempts run to max_iterations
        ip[layout.PATIENCE] = self.stall_iterations if self.method == "dls" else self.max_iterations + 1
        ip[layout.HAS_Q0] = int(has_q0)
        ip[layout.HAS_REST] = int(has_rest)
        return fp, ip


def _positive(name: str, value: object, allow_zero: bool = False) -> None:
    # is_finite_real: math.isfinite raises OverflowError on a huge int
    ok = isinstance(value, float | int) and is_finite_real(value)
    if not ok or value < 0.0 or (value == 0.0 and not allow_zero):  # type: ignore[operator]
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigurationError(f"{name} must be a finite number {bound}, got {shown(value)}")


def _integer(name: str, value: object, lower: int, upper: int | None = None) -> None:
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool)
    if not ok or value < lower or (upper is not None and value > upper):  # type: ignore[operator]
        bound = f">= {lower}" if upper is None else f"in [{lower}, {upper}]"
        raise ConfigurationError(f"{name} must be an integer {bound}, got {shown(value)}")
