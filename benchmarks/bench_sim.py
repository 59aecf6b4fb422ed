"""Simulation speed: the 7-DOF arm under joint PID at 1 kHz, and what each part of a period costs.

Rows give microseconds of wall time per simulated control period (1 ms). The closed-loop rows use
"real time" (1000 us per period) as the peer, so their ratio is the real-time factor; the target of
issue 4 is 20x on one core. The closed loop (``modman.sim.run`` on ``SimulatedHardware``) is one
compiled call (encoder, controller, actuator) and one ``mj_step`` per period (``modman.sim.fused``);
the master cycle goes through the bus boundary (process image, slaves, brakes) with
``JointController.step``. The parts rows time each call alone; the MuJoCo row's peer is
``mujoco.mj_step`` on the same compiled model with nothing around it.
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


def _master_us(codes: str, seconds: float, repeats: int) -> float:
    """Median wall microseconds per master cycle of a move plus holding (first run: a warm-up).

    The move is planned before the clock starts (``plan_joint_move`` takes milliseconds, which
    are not the cycle's); what is timed is :meth:`Master.follow` and :meth:`Master.hold`.
    """
    from modman.bus import Master, SimulatedBus

    out = []
    for k in range(repeats + 1):
        bus = SimulatedBus.from_codes(codes, seed=0)
        master = Master(bus)
        traj = plan_joint_move(master.q, Q_GOAL[: master.model.dof], model=master.model)
        t0 = time.perf_counter()
        master.follow(traj, settle=0.0)
        master.hold(max(0.0, seconds - master.time()))
        wall = time.perf_counter() - t0
        if k:
            out.append(wall / round(master.time() / bus.period) * 1e6)
    return statistics.median(out)


def _fused_part(hw: SimulatedHardware, ctrl: JointController, calls: int, reps: int) -> dict[str, Any]:
    """One fused compiled call (encoder, controller, actuator, logging) without the physics step."""
    from modman.sim import fused
    from modman.sim._kernels import fused_period

    n = hw.model.dof
    d = hw.physics.mj_data
    idx = np.ascontiguousarray(hw.physics.index)
    hw_par = fused.hardware_rows(hw)
    p = ctrl.params
    s = ctrl.loop_state
    x = s.x.copy()
    cmd, noise, log = np.zeros((1, n)), np.zeros((1, n)), np.zeros((5, 1, n))
    pwm, tau = np.zeros(n), np.zeros(n)

    def call() -> None:
        fused_period(0, 0.0, d.qpos, d.qvel, d.ctrl, idx, noise, 0, True, hw_par, p.rows, p.dt,
                     p.watchdog_timeout, x, 1, 0.0, True, cmd, pwm, tau, log)  # fmt: skip

    us = statistics.median(per_call_us(call, calls=calls, repeats=reps + 2))
    return row("part: fused encoder + controller + actuator (one compiled call)", 1, us, "", None)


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
    for dof, codes in ((6, PAPER_6DOF), (7, PAPER_7DOF)):
        us = _master_us(codes, seconds, reps)
        rows.append(row(f"master cycle, {dof}-DOF bus (PID, process image)", 1, us, "real time", 1000.0))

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
            "part: encoder read (SimulatedHardware.read_encoders, compiled)",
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
    rows.append(_fused_part(hw, ctrl, calls, reps))
    m, d = hw.physics.mj_model, hw.physics.mj_data
    tau = np.zeros(model.dof)
    ours = statistics.median(per_call_us(lambda: hw.physics.step(tau, 2), calls=calls, repeats=reps + 2))
    peer = statistics.median(per_call_us(lambda: mujoco.mj_step(m, d, 2), calls=calls, repeats=reps + 2))
    rows.append(row("part: physics, 2 MuJoCo steps (rotors, tendons)", 1, ours, "bare mj_step x 2", peer))
    return rows
