"""Reference runs of the simulator, to check that speed work never changes the physics.

``tests/sim/data/golden_sim.npz`` holds these runs as computed by the code **before** the fused
1 kHz loop existed (commit 770b817, MuJoCo 3.x); ``test_golden.py`` recomputes them. Regenerate
only on purpose (a deliberate physics change, a MuJoCo upgrade): ``python -m tests.sim.golden``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.control import JointController
from modman.planning import plan_joint_move
from modman.sim import SimConfig, SimulatedHardware, run

PATH = Path(__file__).parent / "data" / "golden_sim.npz"
Q_GOAL_7 = np.array([0.5, 0.6, -0.4, 0.8, 0.3, -0.5, 0.4])
Q_GOAL_6 = np.array([0.6, 0.8, -0.5, 1.0, 0.4, 0.5])
CONFIGS = {
    "compliant": SimConfig(),
    "compliant1": SimConfig(substeps=1),
    "rigid": SimConfig(compliance=False, substeps=1),
}
EVERY = 10  # keep every 10th period (the file stays small)


def loop_run(name: str, *, duration: float = 1.2) -> dict[str, np.ndarray]:
    """The 7-DOF arm's closed loop on SimulatedHardware, seed 0: a trapezoid and settling."""
    model = build_model(PAPER_7DOF)
    hw = SimulatedHardware(model, config=CONFIGS[name], seed=0)
    traj = plan_joint_move(model.zero(), Q_GOAL_7, model=model)
    log = run(hw, JointController.for_model(model), traj, duration=duration)
    assert log.q is not None and log.tau is not None
    return {
        f"{name}_q": log.q[::EVERY],
        f"{name}_q_meas": log.q_meas[::EVERY],
        f"{name}_pwm": log.pwm[::EVERY],
        f"{name}_tau": log.tau[::EVERY],
        f"{name}_final": np.concatenate([hw.q_true, hw.qd_true]),
    }


def master_run() -> dict[str, np.ndarray]:
    """The 6-DOF bus under its master, seed 0: a trapezoidal move then a hold."""
    from modman.bus import Master, SimulatedBus

    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    master = Master(bus)
    seen: list[np.ndarray] = []
    master.move_to(Q_GOAL_6, settle=0.2)
    for _ in range(300):
        seen.append(master.cycle(None).copy())
    return {"master_q": np.array(seen)[::EVERY], "master_final": bus.hardware.q_true.copy()}


def compute() -> dict[str, np.ndarray]:
    """Every reference run."""
    out: dict[str, np.ndarray] = {}
    for name in CONFIGS:
        out.update(loop_run(name))
    out.update(master_run())
    return out


if __name__ == "__main__":
    PATH.parent.mkdir(exist_ok=True)
    np.savez_compressed(PATH, **compute())
    print(f"wrote {PATH}")
