"""The paper's repeatability experiment (section IV-B, Table 3) in the simulator, with ISO 9283 RP.

The left 6-DOF arm moves between two postures with the trapezoidal planner under PID, twenty
times; at the second posture a dial gauge, its tip touching the tool, reads the displacement along
its axis. The left arm mirrors the right arm of Fig. 8 with the same module family: the large and
small joints are type B instead of A and the medium joint type A instead of B (Fig. 9 shows both
arms), with the paper's offsets::

    00010-21214-00212-22114-00512-23212-00101   base-LargeB-LinkA-MedA-LinkB-SmallB-Dummy

The two postures are ours (the paper gives none): A (0, 0.3, 0, 0.6, 0, 0.3) and B (0.4, 0.7,
-0.3, 1.1, 0.2, 0.6) rad, a move of about 0.6 s with the planner's default limits. The gauge sits
at the tool centre point of posture B, its axis along the direction the tool arrives from (the
most sensitive direction), preloaded to 0.2 mm like the paper's readings. The gauge does not push
back on the tool (its ~1 N spring is not modelled) and reads to ``resolution_mm`` (0.001 mm: a
digital indicator; the paper's table has 0.01 mm steps).

Statistics. With readings ``x_j`` along one axis, ISO 9283 pose repeatability becomes
``RP = mean(l) + 3 S_l`` with ``l_j = |x_j - mean(x)|`` and ``S_l`` the sample standard deviation of
the ``l_j`` (n - 1). The paper's 0.0169 mm is the population standard deviation of Table 3 (n; the
sample one is 0.0173 mm); ISO 9283 applied to Table 3 gives RP = 0.044 mm. The UR5 datasheet states
+-0.1 mm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from modman import validate
from modman.catalog import Catalog
from modman.errors import ConfigurationError
from modman.kinematics import forward_kinematics
from modman.model import Model, build_model
from modman.sim.runner import run
from modman.sim.simulated import SimConfig, SimulatedHardware
from modman.typing import Array
from modman.validate import real_array, shown

__all__ = [
    "LEFT_ARM",
    "PAPER_MAX_DIFF_MM",
    "PAPER_READINGS_MM",
    "PAPER_STD_MM",
    "POSTURE_A",
    "POSTURE_B",
    "UR5_REPEATABILITY_MM",
    "DialGauge",
    "RepeatabilityResult",
    "RepeatabilityStats",
    "run_repeatability",
]


LEFT_ARM = "00010-21214-00212-22114-00512-23212-00101"
"""The left 6-DOF arm: base-LargeB-LinkA-MedA-LinkB-SmallB-Dummy (see the module docstring)."""
POSTURE_A = (0.0, 0.3, 0.0, 0.6, 0.0, 0.3)
POSTURE_B = (0.4, 0.7, -0.3, 1.1, 0.2, 0.6)
PAPER_READINGS_MM = (
    0.20, 0.18, 0.17, 0.20, 0.19, 0.21, 0.22, 0.22, 0.20, 0.21,
    0.22, 0.23, 0.22, 0.20, 0.20, 0.18, 0.21, 0.19, 0.17, 0.19,
)  # fmt: skip
"""Table 3: dial gauge displacement (mm), trials 1-20."""
MAX_TRIALS = 1000
"""Most trials of one experiment (our bound: each is a simulated motion of a few seconds; the paper
ran 20)."""
PAPER_STD_MM = 0.0169
PAPER_MAX_DIFF_MM = 0.06
UR5_REPEATABILITY_MM = 0.1


@dataclass(frozen=True, slots=True)
class RepeatabilityStats:
    """Statistics of dial gauge readings (mm).

    Attributes:
        n: Number of readings.
        mean: Mean reading.
        std: Population standard deviation (the paper's figure).
        std_sample: Sample standard deviation (n - 1).
        max_diff: Largest minus smallest reading.
        l_mean: Mean distance from the barycentre, ``mean(|x - mean(x)|)``.
        s_l: Sample standard deviation of those distances.
        rp: ISO 9283 pose repeatability ``l_mean + 3 s_l``.
    """

    n: int
    mean: float
    std: float
    std_sample: float
    max_diff: float
    l_mean: float
    s_l: float
    rp: float

    @classmethod
    def of(cls, readings_mm: ArrayLike) -> RepeatabilityStats:
        """Statistics of ``(n,)`` readings, ``n >= 2``.

        Raises:
            ConfigurationError: ``readings_mm`` is not a 1-D array of at least two finite numbers.
        """
        try:
            x = real_array(readings_mm, "repeatability readings")
        except ConfigurationError:
            x = np.zeros(0)  # reported below, with what is needed
        if x.ndim != 1 or len(x) < 2 or not np.all(np.isfinite(x)):
            raise ConfigurationError("repeatability needs at least two finite readings")
        d = np.abs(x - x.mean())
        l_mean = float(d.mean())
        s_l = float(np.std(d, ddof=1))
        return cls(
            n=len(x),
            mean=float(x.mean()),
            std=float(np.std(x)),
            std_sample=float(np.std(x, ddof=1)),
            max_diff=float(x.max() - x.min()),
            l_mean=l_mean,
            s_l=s_l,
            rp=l_mean + 3.0 * s_l,
        )


@dataclass(frozen=True, slots=True)
class DialGauge:
    """A dial gauge whose tip touches the tool at ``point``, reading along ``axis``.

    Attributes:
        point: ``(3,)`` where the tool centre point is when the gauge reads ``preload_mm``.
        axis: ``(3,)`` unit vector: the reading grows as the tool moves along it.
        preload_mm: Reading at ``point``.
        resolution_mm: Reading step.
    """

    point: tuple[float, float, float]
    axis: tuple[float, float, float]
    preload_mm: float = 0.2
    resolution_mm: float = 0.001

    def read(self, p_tool: ArrayLike) -> float:
        """The reading (mm) for the tool centre point at ``p_tool (3,)`` (m).

        Raises:
            ConfigurationError: ``p_tool`` is not three finite numbers.
        """
        try:
            p = real_array(p_tool, "tool position")
        except ConfigurationError:
            p = np.zeros(0)  # reported below, with what is needed
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ConfigurationError(f"tool position must be three finite numbers (m), got {shown(p_tool)}")
        d = float(np.dot(p - self.point, self.axis)) * 1e3
        raw = self.preload_mm + d
        return round(raw / self.resolution_mm) * self.resolution_mm


@dataclass(frozen=True, eq=False)
class RepeatabilityResult:
    """The outcome of :func:`run_repeatability`.

    Attributes:
        codes: The arm.
        seed: Seed of the run.
        readings_mm: ``(trials,)`` gauge readings.
        stats: Their statistics.
        paper: Statistics of Table 3.
        gauge: The gauge.
        q_a: Posture A.
        q_b: Posture B.
        move_duration: Duration of one move (s).
        config: Simulation options.
        sim_time: Simulated seconds.
        wall_time: Wall-clock seconds.
    """

    codes: str
    seed: int
    readings_mm: Array
    stats: RepeatabilityStats
    paper: RepeatabilityStats
    gauge: DialGauge
    q_a: Array
    q_b: Array
    move_duration: float
    config: SimConfig
    sim_time: float
    wall_time: float
    final_errors: Array = field(repr=False)
    """``(trials, n)`` joint error ``q_b - q`` at each reading (rad)."""


def _gauge_for(model: Model, q_a: Array, q_b: Array, traj_end: Array) -> DialGauge:
    p_b = forward_kinematics(model, q_b)[0, :3, 3]
    p_before = forward_kinematics(model, traj_end)[0, :3, 3]
    approach = p_b - p_before
    norm = float(np.linalg.norm(approach))
    if norm < 1e-9:
        raise ConfigurationError("postures A and B put the tool at the same place: nothing to gauge")
    axis = approach / norm
    return DialGauge(point=tuple(p_b.tolist()), axis=tuple(axis.tolist()))  # type: ignore[arg-type]


def run_repeatability(
    codes: str = LEFT_ARM,
    *,
    trials: int = 20,
    seed: int = 0,
    q_a: Sequence[float] = POSTURE_A,
    q_b: Sequence[float] = POSTURE_B,
    dwell: float = 1.0,
    rest: float = 0.3,
    read_window: float = 0.05,
    config: SimConfig | None = None,
    catalog: Catalog | None = None,
) -> RepeatabilityResult:
    """Repeat A -> B -> A ``trials`` times and read the gauge at B each time.

    Args:
        codes: The arm (one end effector: the gauge touches ``ee0``).
        trials: Number of trials (the paper's 20).
        seed: Seed of the encoder noise: the same seed gives the same readings.
        q_a: Posture A (rad).
        q_b: Posture B (rad), where the gauge is.
        dwell: Seconds at B after the move before the reading.
        rest: Seconds at A after the return.
        read_window: The reading is the gauge's mean over the last ``read_window`` seconds of the
            dwell, as the needle settles for the eye.
        config: Simulation options (default: compliance, backlash, friction, encoder noise).
        catalog: Catalog of the codes.
    """
    from modman.control import JointController
    from modman.planning.trapezoid import plan_joint_move

    trials = validate.integer(trials, "trials", low=2, high=MAX_TRIALS)
    seed = validate.integer(seed, "seed", low=0)  # numpy's generators refuse negative seeds
    dwell = validate.number(dwell, "dwell", low=0.0, low_open=True)
    rest = validate.number(rest, "rest", low=0.0, low_open=True)
    read_window = validate.number(read_window, "read_window", low=0.0, low_open=True)
    if read_window > dwell:
        raise ConfigurationError("read_window must not be longer than dwell")
    model = build_model(codes, catalog=catalog)
    qa, qb = model.check_q(q_a), model.check_q(q_b)
    cfg = config or SimConfig()
    hw = SimulatedHardware(model, config=cfg, q0=qa, seed=seed)
    controller = JointController.for_model(model, dt=cfg.period)
    go = plan_joint_move(qa, qb, model=model)
    back = plan_joint_move(qb, qa, model=model)
    end_q, _, _ = go.sample(max(go.duration - 0.01, 0.0))
    gauge = _gauge_for(model, qa, qb, np.asarray(end_q))
    window = max(1, round(read_window / cfg.period))
    readings = np.empty(trials)
    errors = np.empty((trials, model.dof))
    sim_time = wall_time = 0.0
    run(hw, controller, duration=rest)  # start at rest, holding A
    for k in range(trials):
        log = run(hw, controller, go, settle=dwell)
        assert log.q is not None
        tail = log.q[-window:]
        p = forward_kinematics(model, tail)[:, 0, :3, 3]
        readings[k] = gauge.read(p.mean(axis=0))
        errors[k] = qb - tail[-1]
        back_log = run(hw, controller, back, settle=rest)
        sim_time += log.duration + back_log.duration
        wall_time += log.wall_time + back_log.wall_time
    return RepeatabilityResult(
        codes=model.codes,
        seed=seed,
        readings_mm=readings,
        stats=RepeatabilityStats.of(readings),
        paper=RepeatabilityStats.of(PAPER_READINGS_MM),
        gauge=gauge,
        q_a=qa,
        q_b=qb,
        move_duration=go.duration,
        config=cfg,
        sim_time=sim_time,
        wall_time=wall_time,
        final_errors=errors,
    )
