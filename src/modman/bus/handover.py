"""Controller handover on a topology change: the new controller starts with the old one's integrals.

After a hot plug the master builds a new :class:`~modman.control.JointController` for the new
model. Started from rest with zero integrals, every joint that carries a load sags (a few mrad on
the paper's arms) until its integral has wound up again. :class:`Handover` keeps, per physical
joint ``(serial, module joint)``, the integral term the old controller had built, and gives it to
the new controller at its first measurement.

The load of a joint that stays changes when modules come or go (the shoulder holds less once the
arm below it is unplugged, more once it is plugged back). Without feed-forward the integral term is
what holds gravity, so it is corrected by the change of the static joint torque through the
inverse actuator model: ``I_new = I_old + c (g_new(q) - g_old(q_old))``, and a joint that is new to
the model starts at ``c g_new(q)`` (``c`` = duty per Nm at rest, the same module on both sides).
A controller with feed-forward (``gravity_compensation``) takes the plain integrals: its
feed-forward follows the new model by itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modman.control import ActuatorModel, JointController
from modman.model import Model

__all__ = ["Handover"]

Array = NDArray[np.float64]
Key = tuple[str, int]


def _holding_duty(model: Model, q: Array) -> Array:
    """Duty ``(n,)`` of the static joint torques at ``q`` through the inverse actuator model."""
    from modman.statics import gravity_torques

    out: Array = ActuatorModel.for_model(model).pwm_for_torque(gravity_torques(model, q))
    return out


@dataclass(frozen=True, eq=False)
class Handover:
    """What the old controller knew, per physical joint, taken at the topology change.

    Attributes:
        integral: ``{(serial, module joint): integral term (duty)}`` of the old controller.
        load: ``{(serial, module joint): holding duty of the old model at the old pose}``.
    """

    integral: dict[Key, float]
    load: dict[Key, float]

    @classmethod
    def take(cls, controller: JointController, model: Model, keys: tuple[Key, ...], q: Array) -> Handover:
        """The old controller's integrals and the old model's loads at its last reading ``q``."""
        integral = controller.integral
        load = _holding_duty(model, q)
        return cls(
            integral={k: float(integral[i]) for i, k in enumerate(keys)},
            load={k: float(load[i]) for i, k in enumerate(keys)},
        )

    def integrals(self, controller: JointController, model: Model, keys: tuple[Key, ...], q: Array) -> Array:
        """``(n,)`` initial integrals of the new controller at its first reading ``q``."""
        if controller.feedforward is not None:
            return np.array([self.integral.get(k, 0.0) for k in keys])
        load = _holding_duty(model, q)
        return np.array(
            [
                self.integral[k] + load[i] - self.load[k] if k in self.integral else load[i]
                for i, k in enumerate(keys)
            ]
        )

    def start(self, controller: JointController, model: Model, keys: tuple[Key, ...], q: Array) -> None:
        """Start the new controller holding at ``q`` with the handed-over integrals."""
        controller.reset(q, integral=self.integrals(controller, model, keys, q))
