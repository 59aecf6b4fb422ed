"""Solver options: method, tolerances, iteration bounds, damping and the posture term.

Defaults were tuned on 1000 random reachable targets of the paper's 6- and 7-DOF arms (see
docs/ik-workspace.md): they reach every target at 1e-6 m / 1e-6 rad within the joint
limits while keeping the mean work per target at about 20 iterations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from modman.ik import layout
from modman.validate import check_fields, choice, integer_field, number_field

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
    """How :func:`modman.ik.solve` iterates: every option of the solver, validated once.

    Numbers may be any real number type (``np.float32``, ``np.int64``, ...) but not bools or
    text; they are stored as ``float`` and ``int``. A value is built once and passed to any
    number of solves (``solve(model, T, options=opts)``).

    Attributes:
        method: ``dls`` (default): damped least squares (Levenberg-Marquardt) with damping
            ``lambda = damping_scale * |e|^2 / 2 + damping`` that falls with the residual ``e``,
            step limiting, joint-limit clamping with locking of joints held at a limit, and
            abandoning of attempts that stall. ``nr``: the paper's Newton-Raphson on the body
            Jacobian, the minimum-norm step ``J^+ e`` (Moore-Penrose), joints only wrapped by
            whole turns; limits are checked on the answer.
        tol_position: Success threshold on the position error of every target, m (> 0).
        tol_orientation: Success threshold on the orientation error of every target, rad (> 0).
        max_iterations: Steps per attempt, in [1, :data:`MAX_ITERATIONS`].
        restarts: Attempts after the first, each from a random configuration within limits, in
            [0, :data:`MAX_RESTARTS`].
        start: First attempt without ``q0``: ``nearest``, from the configuration of the model's
            seed table (:mod:`modman.ik.seeds`) whose poses are nearest the targets, or ``random``.
        seed: Seed of the random restarts, in [0, 2^63 - 1]; the k-th restart depends on
            ``seed`` and ``k`` only, so a target gets the same answer alone or anywhere in a batch.
        damping: ``dls``: the damping floor ``lambda_min`` (> 0).
        damping_scale: ``dls``: how much damping per unit of ``|e|^2 / 2`` (>= 0).
        max_step: ``dls``: largest joint change per step (rad or m, > 0); larger steps are
            scaled down.
        nullspace_gain: Gain of the posture motion ``gain * (rest - q)`` projected into the null
            space of the task (>= 0; used only with a rest posture).
        stall_iterations: ``dls``: an attempt whose ``|e|^2`` has not fallen below
            ``stall_ratio`` times its best for this many steps while a joint is held at a limit
            (three times as many when none is) is abandoned for a restart (>= 1).
        stall_ratio: See ``stall_iterations``, in (0, 1].

    Raises:
        ConfigurationError: A number or integer of the wrong type or out of its range.
        UnknownNameError: An unknown ``method`` or ``start``.
    """

    method: Method = "dls"
    tol_position: float = number_field(1e-6, low=0.0, low_open=True)
    tol_orientation: float = number_field(1e-6, low=0.0, low_open=True)
    # bounded so that a solve always ends: a compiled batch cannot be interrupted
    max_iterations: int = integer_field(30, low=1, high=MAX_ITERATIONS)
    restarts: int = integer_field(100, low=0, high=MAX_RESTARTS)
    start: Start = "nearest"
    seed: int = integer_field(0, low=0, high=2**63 - 1)
    damping: float = number_field(1e-9, low=0.0, low_open=True)
    damping_scale: float = number_field(0.1, low=0.0)
    max_step: float = number_field(1.0, low=0.0, low_open=True)
    nullspace_gain: float = number_field(0.5, low=0.0)
    stall_iterations: int = integer_field(2, low=1)
    stall_ratio: float = number_field(0.5, low=0.0, low_open=True, high=1.0)
    # the kernels' option arrays, packed once here: a single solve then only picks one of them
    _fp: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _ip: tuple[NDArray[np.int64], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "method", choice(self.method, "IK method", METHODS))
        put(self, "start", choice(self.start, "IK start", STARTS))
        check_fields(self)
        fp, ip = _pack(self)
        put(self, "_fp", fp)
        put(self, "_ip", ip)

    def packed(self, *, has_q0: bool, has_rest: bool) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The read-only float and integer option arrays of the compiled kernels (see
        :mod:`modman.ik.layout`), for a solve with or without first guesses and rest posture."""
        return self._fp, self._ip[2 * bool(has_q0) + bool(has_rest)]


def _pack(opts: SolverOptions) -> tuple[NDArray[np.float64], tuple[NDArray[np.int64], ...]]:
    fp = np.zeros(layout.N_FP)
    fp[layout.TOL_P] = opts.tol_position
    fp[layout.TOL_O] = opts.tol_orientation
    fp[layout.LAMBDA_MIN] = opts.damping
    fp[layout.LAMBDA_SCALE] = opts.damping_scale
    fp[layout.STEP_MAX] = opts.max_step
    fp[layout.NULL_GAIN] = opts.nullspace_gain
    fp[layout.PROGRESS] = opts.stall_ratio
    fp.setflags(write=False)
    variants = []
    for has_q0 in (False, True):
        for has_rest in (False, True):
            ip = np.zeros(layout.N_IP, dtype=np.int64)
            ip[layout.METHOD] = layout.NR if opts.method == "nr" else layout.DLS
            ip[layout.MAX_ITER] = opts.max_iterations
            ip[layout.RESTARTS] = opts.restarts
            ip[layout.SEED] = opts.seed
            # Newton-Raphson is not monotone: its attempts run to max_iterations
            ip[layout.PATIENCE] = opts.stall_iterations if opts.method == "dls" else opts.max_iterations + 1
            ip[layout.HAS_Q0] = int(has_q0)
            ip[layout.HAS_REST] = int(has_rest)
            ip.setflags(write=False)
            variants.append(ip)
    return fp, tuple(variants)
