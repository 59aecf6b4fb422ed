"""Simulated ModMan hardware: MuJoCo physics behind an explicit hardware boundary.

Quick start::

    from modman.control import JointController
    from modman.planning import plan_joint_move
    from modman.sim import SimulatedHardware, run

    hw = SimulatedHardware(model, seed=0)                        # MuJoCo, 1 kHz control period
    log = run(hw, JointController.for_model(model), plan_joint_move(q0, q1, model=model))
    log.summary()                                                # tracking error, torque, saturation
"""

from modman.sim.drivetrain import Drivetrain, Transmission
from modman.sim.hardware import Hardware, Instrumented
from modman.sim.physics import JointState, Physics
from modman.sim.runner import Controller, JointSummary, RunLog, Trajectory, run
from modman.sim.simulated import SimConfig, SimulatedHardware

__all__ = [
    "Controller",
    "Drivetrain",
    "Hardware",
    "Instrumented",
    "JointState",
    "JointSummary",
    "Physics",
    "RunLog",
    "SimConfig",
    "SimulatedHardware",
    "Trajectory",
    "Transmission",
    "run",
]
