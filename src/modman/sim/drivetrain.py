"""Drivetrain parameters per joint: rotor inertia, friction, transmission compliance and backlash.

A ModMan joint unit is a frameless motor driving a 1:100 strain-wave (harmonic) gear, with the link
side measured by its own absolute encoder (paper section II-B). The simulator models each joint as
two masses: the rotor (motor and wave generator, reflected to the link side: ``armature``), with
the gear's Coulomb and viscous friction on it, and the link, coupled by a torsional spring of
``stiffness`` with a dead band of ``backlash`` (total lost motion) and structural ``damping``.
The motor torque acts on the rotor; the encoder reads the link.

Rotor inertia and friction are the actuator model's (:class:`modman.control.ActuatorModel`).
Stiffness and lost motion are not in the paper: they are estimates in the range of harmonic-drive
catalog data for the torque class of each size of Table 2 (large ~ CSF-25, medium ~ CSF-20, small
~ CSF-17; lost motion about 1 arcmin). Joints without a size (modules without ``actuator`` data)
are scaled from the large size by their rated torque.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike

from modman.control.actuator import ActuatorModel
from modman.errors import ConfigurationError
from modman.model import Model
from modman.typing import Array
from modman.validate import shown

__all__ = ["SIZE_DEFAULTS", "Drivetrain", "Transmission"]


ARCMIN = math.pi / (180.0 * 60.0)


@dataclass(frozen=True, slots=True)
class Transmission:
    """Transmission estimates for one joint size (link-side units).

    Attributes:
        stiffness: Torsional stiffness (Nm/rad).
        backlash: Total lost motion (rad).
        damping_ratio: Structural damping, as a ratio of the critical damping of the rotor on
            the spring.
    """

    stiffness: float
    backlash: float
    damping_ratio: float = 0.1


SIZE_DEFAULTS: Mapping[str, Transmission] = {
    "large": Transmission(stiffness=3.1e4, backlash=1.0 * ARCMIN),
    "medium": Transmission(stiffness=1.3e4, backlash=1.0 * ARCMIN),
    "small": Transmission(stiffness=7.0e3, backlash=1.0 * ARCMIN),
}
"""Estimates per size of Table 2 (see the module docstring)."""

_REFERENCE = ("large", 93.9)  # size and rated torque (Nm) the generic scaling starts from
_FIELDS = ("armature", "stiffness", "backlash", "damping", "coulomb", "viscous")


def _vector(value: ArrayLike, n: int, name: str) -> Array:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ConfigurationError(
            f"drivetrain {name} must be {n} finite non-negative values, got {shown(value, 80)}"
        )
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Drivetrain:
    """Per-joint drivetrain parameters, in model joint order (link-side units).

    Build it with :meth:`for_model`; :meth:`rigid` drops the compliance and backlash (the rotor
    inertia and friction stay, on the joint itself).

    Attributes:
        armature: ``(n,)`` reflected rotor inertia (kg m^2).
        stiffness: ``(n,)`` transmission stiffness (Nm/rad); 0 everywhere means rigid.
        backlash: ``(n,)`` total lost motion (rad); the spring is slack within +-backlash/2.
        damping: ``(n,)`` structural damping of the transmission (Nm s/rad).
        coulomb: ``(n,)`` Coulomb friction on the rotor (Nm), MuJoCo ``frictionloss``.
        viscous: ``(n,)`` viscous friction on the rotor (Nm s/rad), MuJoCo ``damping``.
    """

    armature: Array
    stiffness: Array
    backlash: Array
    damping: Array
    coulomb: Array
    viscous: Array
    dof: int = field(init=False)

    def __post_init__(self) -> None:
        n = np.asarray(self.armature).size
        for name in _FIELDS:
            object.__setattr__(self, name, _vector(getattr(self, name), n, name))
        if np.any(self.armature <= 0.0):
            raise ConfigurationError("drivetrain armature must be positive (the rotor has inertia)")
        compliant = self.stiffness > 0.0
        if compliant.any() and not compliant.all():
            raise ConfigurationError("drivetrain stiffness must be positive for every joint or zero for all")
        object.__setattr__(self, "dof", n)

    @property
    def compliant(self) -> bool:
        """True when the transmissions are springs (a rotor state per joint), False when rigid."""
        return bool(self.dof and self.stiffness[0] > 0.0)

    @classmethod
    def for_model(
        cls,
        model: Model,
        *,
        actuator: ActuatorModel | None = None,
        compliance: bool = True,
        backlash: bool = True,
        friction: bool = True,
    ) -> Drivetrain:
        """The drivetrain of each joint of a model.

        Args:
            model: The robot.
            actuator: Its actuator model (rotor inertia, friction); default
                ``ActuatorModel.for_model(model)``.
            compliance: Model the transmission stiffness (else the joints are rigid).
            backlash: Model the lost motion (only with ``compliance``).
            friction: Model the gear friction.
        """
        act = actuator if actuator is not None else ActuatorModel.for_model(model)
        if act.dof != model.dof:
            raise ConfigurationError(f"actuator model has {act.dof} joints, the model {model.dof}")
        rows = []
        for k, joint in enumerate(model.joints):
            spec = model.assembly.module(joint.instance).actuator
            if spec is not None and spec.size in SIZE_DEFAULTS:
                p, scale = SIZE_DEFAULTS[spec.size], 1.0
            else:
                p, scale = SIZE_DEFAULTS[_REFERENCE[0]], float(act.rated_torque[k]) / _REFERENCE[1]
            armature = float(act.armature[k])
            stiffness = p.stiffness * scale
            damping = 2.0 * p.damping_ratio * math.sqrt(stiffness * armature)
            rows.append((armature, stiffness, p.backlash, damping))
        a = np.array(rows, dtype=np.float64).reshape(-1, 4)
        on = 1.0 if friction else 0.0
        out = cls(
            armature=a[:, 0],
            stiffness=a[:, 1],
            backlash=a[:, 2] if backlash else np.zeros(model.dof),
            damping=a[:, 3],
            coulomb=on * act.coulomb_friction,
            viscous=on * act.viscous_friction,
        )
        return out if compliance else out.rigid()

    def rigid(self) -> Drivetrain:
        """The same rotors on rigid transmissions (no stiffness, backlash or transmission damping)."""
        zero = np.zeros(self.dof)
        return replace(self, stiffness=zero, backlash=zero, damping=zero)
