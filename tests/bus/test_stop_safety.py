"""Stop safety over randomized trials: every stop path of the bus master stops the arm gently.

The paths: a detach during a move, a lost slave (``SimulatedBus.fail``), the controller's e-stop,
and the watchdog (the commands stop mid-move). The promise (docs/sim-bus.md): from the first
cycle after the change, the PWM of every joint that stays under control moves less than
:data:`STEP_BOUND` per 1 ms cycle, no such joint is driven at full duty, and the arm is at rest
(every true joint speed below :data:`REST_SPEED`) within :data:`REST_TIME`. Each trial draws the
victim, the time of the fault and the goal of a trapezoidal move of the paper's 6-DOF arm on
:class:`~modman.bus.SimulatedBus`; the PWM is compared per physical joint ``(serial, module
joint)``, across the controller rebuilt by a detach.
"""

from __future__ import annotations

import itertools
import threading

import numpy as np
import pytest

from modman import PAPER_6DOF
from modman.bus import Master, SimulatedBus
from modman.planning import plan_joint_move

pytest.importorskip("mujoco")

STEP_BOUND = 0.05
"""Largest PWM change per 1 ms cycle of a stop (the README's and docs/sim-bus.md's bound)."""
REST_SPEED = 0.01
"""rad/s: every true joint speed below this is at rest."""
REST_TIME = 1.0
"""s: a stop brings the arm to rest within this time of the change (20 trials per path measured
at most 0.41 s after a detach, 0.80 s after a lost slave, whose brakes jolt the arm)."""
TRIALS = 8


def _duties(master: Master) -> dict[tuple[str, int], float]:
    """The duty the master commanded this cycle, per physical joint."""
    duty = master.controller.duty
    return {key: float(duty[i]) for i, key in enumerate(master.topology.joint_keys())}


def _trial(seed: int, kind: str) -> tuple[float, float, float, str]:
    """One randomized stop: (largest step, largest |duty|, time to rest, what was drawn).

    The move runs through :meth:`Master.follow` (the master knows a motion runs, as in use); the
    fault is injected from inside the bus's cycle, after ``t_fault`` cycles.
    """
    rng = np.random.default_rng(seed)
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=seed)
    master = Master(bus)
    goal = rng.uniform(-0.6, 0.6, 6)
    traj = plan_joint_move(np.zeros(6), goal, model=master.model, check_collisions=False)
    t_fault = int(rng.integers(100, max(101, round(traj.duration * 1000) - 50)))
    victim = str(rng.choice(["S2", "S3", "S4", "S5"] if kind == "lost" else ["S2", "S4", "S5"]))
    drawn = f"{kind} {victim} at {t_fault} ms, goal {np.round(goal, 2)}"
    duties: list[dict[tuple[str, int], float]] = []
    speeds: list[float] = []
    lost: set[str] = set()
    wait = bus.wait
    cancel = threading.Event()

    def spy_wait() -> None:
        duties.append(_duties(master))  # this cycle's, before the bus advances
        wait()
        speeds.append(float(np.abs(bus.hardware.state().qd).max()))
        if len(speeds) == t_fault:
            if kind == "detach":
                bus.detach(victim)
            elif kind == "estop":
                master.controller.estop()
            elif kind == "watchdog":
                cancel.set()  # follow() returns: no more commands
            else:
                before = set(bus.connected())
                bus.fail(victim)
                lost.update(before - set(_answering(bus, master)))

    bus.wait = spy_wait  # type: ignore[method-assign]
    motion = master.follow(traj, settle=0.0, cancel=cancel)
    assert not motion.completed or kind == "estop", drawn
    assert (master.fault is not None) == (kind in ("detach", "lost")), drawn
    master.hold(REST_TIME + 0.1)
    after = duties[t_fault - 1 :]  # from the last cycle before the change on
    steps = max(
        abs(u - prev[key])
        for prev, now in itertools.pairwise(after)
        for key, u in now.items()
        if key in prev and key[0] not in lost
    )
    peak = max(abs(u) for now in after[1:] for key, u in now.items() if key[0] not in lost)
    moving = np.flatnonzero(np.array(speeds[t_fault:]) >= REST_SPEED)
    rest = 0.0 if len(moving) == 0 else (moving[-1] + 1) * 1e-3
    assert len(speeds) - t_fault > (rest + 0.05) * 1000, f"still moving at the end of {drawn}"
    return steps, peak, rest, drawn


def _answering(bus: SimulatedBus, master: Master) -> list[str]:
    """The slaves of the master's last scan that answer (their flags, in the scan's order)."""
    answered = bus.read().answered
    return [s for s, ok in zip(master.topology.serials, answered, strict=True) if ok]


@pytest.mark.parametrize("kind", ["detach", "lost", "estop", "watchdog"])
def test_stops_ramp_and_come_to_rest(kind: str) -> None:
    for seed in range(TRIALS):
        step, peak, rest, drawn = _trial(seed, kind)
        assert step < STEP_BOUND, f"PWM step {step:.3f} in {drawn}"
        assert peak < 1.0, f"a joint at full duty in {drawn}"
        assert rest <= REST_TIME, f"not at rest within {REST_TIME} s in {drawn}: {rest}"


def test_a_lost_slave_stays_disabled_until_reset_when_it_answers_again() -> None:
    """Its frozen readings wind the controller up on its joints: a slave that answers again while
    the fault latches is disabled and gets zero duty, until reset() models it afresh."""
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    master = Master(bus)
    writes: list[tuple[np.ndarray, np.ndarray]] = []
    write = bus.write

    def spy_write(pwm: np.ndarray, enable: np.ndarray) -> None:
        writes.append((np.array(pwm), np.array(enable)))
        write(pwm, enable)

    bus.write = spy_write  # type: ignore[method-assign]
    master.hold(0.05)
    bus.fail("S5")
    master.hold(0.05)
    assert master.fault is not None and "S5" in master.fault
    bus.recover("S5")
    master.hold(0.3)
    serials = master.topology.serials
    silent = [i for i, s in enumerate(master.topology.joint_slaves()) if s in ("S5", "S6")]
    slots = master.topology.image_index[silent]
    pwm, enable = writes[-1]
    assert len(silent) == 2
    assert not enable[serials.index("S5")] and not enable[serials.index("S6")]
    assert enable[serials.index("S1")]
    np.testing.assert_array_equal(pwm[slots], 0.0)
    assert bus.read().answered.all()  # it does answer: the master keeps it off on purpose
    master.reset()
    master.hold(0.05)
    pwm, enable = writes[-1]
    assert enable.all() and master.fault is None
