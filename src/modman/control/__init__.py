"""Joint control: PID per joint, the joint controller's safety layer, actuator and encoder models.

The hardware boundary is explicit: a controller consumes encoder readings (:class:`Encoder` in
simulation) and produces PWM duties (turned into torque by :class:`ActuatorModel` in simulation).
"""

from modman.control.actuator import ActuatorModel, ActuatorParams
from modman.control.controller import ControllerParams, ControllerState, JointController, LoopState, Motion
from modman.control.encoder import Encoder
from modman.control.pid import JointPID, PIDGains, PIDState, design_gains

__all__ = [
    "ActuatorModel",
    "ActuatorParams",
    "ControllerParams",
    "ControllerState",
    "Encoder",
    "JointController",
    "JointPID",
    "LoopState",
    "Motion",
    "PIDGains",
    "PIDState",
    "design_gains",
]
