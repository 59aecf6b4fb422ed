"""Plants for the control tests, independent of modman's own dynamics: a rigid single joint, and
the whole arm through pinocchio's ABA on the exported URDF (rotor inertia as armature)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from modman import Model
from modman.control import ActuatorModel
from modman.export import to_urdf


class RigidJoint:
    """One joint, inertia ``J`` and a gravity torque ``-m g l sin(q)``, semi-implicit Euler."""

    def __init__(self, J: float, mgl: float = 0.0, substeps: int = 4) -> None:
        self.J, self.mgl, self.substeps = J, mgl, substeps
        self.q, self.qd = 0.0, 0.0

    def advance(self, torque: Callable[[float], float], dt: float) -> None:
        h = dt / self.substeps
        for _ in range(self.substeps):
            qdd = (torque(self.qd) - self.mgl * np.sin(self.q)) / self.J
            self.qd += qdd * h
            self.q += self.qd * h


class PinocchioArm:
    """The arm's rigid-body dynamics from pinocchio, driven by the actuator model."""

    def __init__(self, model: Model, act: ActuatorModel, substeps: int = 4) -> None:
        self.pm = pin.buildModelFromXML(to_urdf(model))
        self.pd = self.pm.createData()
        self.order = [self.pm.joints[self.pm.getJointId(n)].idx_q for n in model.joint_names]
        armature = np.zeros(self.pm.nv)
        armature[self.order] = act.armature
        self.pm.armature = armature
        self.act, self.substeps = act, substeps
        self.q = np.zeros(model.dof)
        self.qd = np.zeros(model.dof)

    def _pin(self, x: np.ndarray) -> np.ndarray:
        out = np.zeros(self.pm.nv)
        out[self.order] = x
        return out

    def gravity(self, q: np.ndarray) -> np.ndarray:
        return pin.computeGeneralizedGravity(self.pm, self.pd, self._pin(q))[self.order]  # type: ignore[no-any-return]

    def advance(self, pwm: np.ndarray, dt: float) -> np.ndarray:
        """Integrate one control period; returns the mean joint torque over it."""
        h = dt / self.substeps
        tau_sum = np.zeros_like(self.q)
        for _ in range(self.substeps):
            tau = self.act.torque(pwm, self.qd)
            tau_sum += tau
            qdd = pin.aba(self.pm, self.pd, self._pin(self.q), self._pin(self.qd), self._pin(tau))[self.order]
            self.qd = self.qd + qdd * h
            self.q = self.q + self.qd * h
        return tau_sum / self.substeps
