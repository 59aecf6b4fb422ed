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

A change during a motion hands over the motion too: per joint that stays, the old reference and
its speed, the filtered speed, the last reading and the last duty. The new controller continues
from them (the master e-stops it: the reference brakes to rest from its speed, and the duty
leaves the old one at the stop's slew-rate limit), so the PWM does not step at the change; a
controller started at the new reading from rest would see a reference standing still beside a
moving joint, and a derivative term restarting from zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modman.control import ActuatorModel, JointController, Motion
from modman.model import Model
from modman.typing import Array

__all__ = ["Handover"]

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
        motion: ``{(serial, module joint): (reference, reference speed, filtered speed, last
            reading, last duty)}`` of the old controller.
    """

    integral: dict[Key, float]
    load: dict[Key, float]
    motion: dict[Key, tuple[float, float, float, float, float]]

    @classmethod
    def take(cls, controller: JointController, model: Model, keys: tuple[Key, ...], q: Array) -> Handover:
        """The old controller's integrals and the old model's loads at its last reading ``q``."""
        integral = controller.integral
        load = _holding_duty(model, q)
        rows = np.vstack(
            [
                controller.reference,
                controller.reference_velocity,
                controller.velocity,
                controller.previous_measurement,
                controller.duty,
            ]
        )
        return cls(
            integral={k: float(integral[i]) for i, k in enumerate(keys)},
            load={k: float(load[i]) for i, k in enumerate(keys)},
            motion={k: (r, rv, v, p, u) for k, (r, rv, v, p, u) in zip(keys, rows.T.tolist(), strict=True)},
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
        """Start the new controller at ``q`` with the handed-over integrals and motion.

        A joint new to the model starts at rest at its reading, from duty zero (its slave starts
        braked, driving no current).
        """
        q = np.asarray(q, dtype=np.float64)
        rest = [(float(q[i]), 0.0, 0.0, float(q[i]), 0.0) for i in range(len(keys))]
        m = np.array([self.motion.get(k, rest[i]) for i, k in enumerate(keys)]).reshape(len(keys), 5).T
        controller.reset(q, integral=self.integrals(controller, model, keys, q), motion=Motion(*m))
