"""Simulation speed: the 7-DOF arm under joint PID at 1 kHz, and what each part of a period costs.

Rows give microseconds of wall time per simulated control period (1 ms). The closed-loop rows use
"real time" (1000 us per period) as the peer, so their ratio is the real-time factor; the target of
issue 4 is 20x on one core. The parts rows time each call of the loop alone (the controller is
``modman.control.JointController``, the encoder and actuator models are ``modman.control``'s); the
MuJoCo row's peer is ``mujoco.mj_step`` on the same compiled model with nothing around it.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from common import per_call_us, row
from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.control import JointController
from modman.planning import plan_joint_move
from modman.sim import SimConfig, SimulatedHardware
from modman.sim import run as run_loop

Q_GOAL = np.array([0.5, 0.6, -0.4, 0.8, 0.3, -0.5, 0.4])


def _loop_us(config: SimConfig, seconds: float, repeats: int) -> float:
    """Median wall microseconds per control period of a move plus settling, closed loop."""
    model = build_model(PAPER_7DOF)
    traj = plan_joint_move(model.zero(), Q_GOAL, model=model)
    out = []
    for _ in range(repeats):
        hw = SimulatedHardware(model, config=config, seed=0)
        log = run_loop(hw, JointController.for_model(model), traj, duration=seconds)
        out.append(log.wall_time / len(log.t) * 1e6)
    return statistics.median(out)


def _master_us(seconds: float) -> float:
    from modman.bus import Master, SimulatedBus

    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    master = Master(bus)
    steps = round(seconds / bus.period)
    t0 = time.perf_counter()
    master.move_to(np.array([0.5, 0.6, -0.4, 0.8, 0.3, -0.5]), settle=0.0)
    master.hold(max(0.0, seconds - master.time()))
    wall = time.perf_counter() - t0
    return wall / max(steps, round(master.time() / bus.period)) * 1e6


def run(quick: bool = False) -> list[dict[str, Any]]:
    import mujoco

    reps = 1 if quick else 3
    seconds = 1.0 if quick else 3.0
    rows = []
    for label, config in (
        ("compliant, 2 x 0.5 ms physics", SimConfig()),
        ("compliant, 1 x 1 ms physics", SimConfig(substeps=1)),
        ("rigid, 1 x 1 ms physics", SimConfig(compliance=False, substeps=1)),
    ):
        us = _loop_us(config, seconds, reps)
        rows.append(row(f"closed loop 7-DOF, PID at 1 kHz, {label}", 1, us, "real time", 1000.0))
    rows.append(
        row("master cycle, 6-DOF bus (scan, PID, process image)", 1, _master_us(seconds), "real time", 1000.0)
    )

    # the parts of one period
    model = build_model(PAPER_7DOF)
    hw = SimulatedHardware(model, seed=0)
    ctrl = JointController.for_model(model)
    q = hw.read_encoders()
    clock = [0.0]

    def controller_step() -> None:
        clock[0] += 1e-3
        ctrl.step(clock[0], q, q)

    calls = 200 if quick else 1000
    rows.append(
        row(
            "part: JointController.step",
            1,
            statistics.median(per_call_us(controller_step, calls=calls, repeats=reps + 2)),
            "",
            None,
        )
    )
    rows.append(
        row(
            "part: encoder read (modman.control.Encoder)",
            1,
            statistics.median(per_call_us(hw.read_encoders, calls=calls, repeats=reps + 2)),
            "",
            None,
        )
    )
    rows.append(
        row(
            "part: actuator torque (modman.control.ActuatorModel)",
            1,
            statistics.median(
                per_call_us(
                    lambda: hw.actuator.torque(q * 0.0, q, friction=False), calls=calls, repeats=reps + 2
                )
            ),
            "",
            None,
        )
    )
    m, d = hw.physics.mj_model, hw.physics.mj_data
    tau = np.zeros(model.dof)
    ours = statistics.median(per_call_us(lambda: hw.physics.step(tau, 2), calls=calls, repeats=reps + 2))
    peer = statistics.median(per_call_us(lambda: mujoco.mj_step(m, d, 2), calls=calls, repeats=reps + 2))
    rows.append(row("part: physics, 2 MuJoCo steps (rotors, tendons)", 1, ours, "bare mj_step x 2", peer))
    return rows
