"""The hardware boundary: what a joint controller reads from and writes to a ModMan robot.

On the real system (paper section IV-A) every joint slave reports its link-side encoder angle and
takes a PWM duty for its motor driver, once per EtherCAT cycle (1 ms). :class:`Hardware` is that
boundary joint by joint, in model order, for a robot whose model is known;
:class:`~modman.sim.simulated.SimulatedHardware` (MuJoCo) implements it, and a driver for the real
robot would too. Code written against it (the closed loop of :func:`~modman.sim.runner.run`) runs
unchanged on either. The slave-level boundary (codes, process image, heartbeats), where the model
itself comes from the bus, is :class:`modman.bus.interface.Bus`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from numpy.typing import ArrayLike

from modman.model import Model
from modman.typing import Array

__all__ = ["Hardware", "Instrumented"]


@runtime_checkable
class Hardware(Protocol):
    """Joint-level hardware: encoders in, PWM out, and a clock that ticks once per control period."""

    @property
    def model(self) -> Model:
        """The kinematic model of the robot behind the boundary (joints in model order)."""
        ...

    @property
    def period(self) -> float:
        """Control period (s): 1e-3 for the paper's 1 kHz."""
        ...

    def time(self) -> float:
        """The hardware clock (s)."""
        ...

    def read_encoders(self) -> Array:
        """``(n,)`` link-side joint angles as the encoders report them (rad, model order)."""
        ...

    def write_pwm(self, duty: ArrayLike) -> None:
        """Command PWM duty cycles ``(n,)`` in ``[-1, 1]``; held until the next write."""
        ...

    def wait(self) -> None:
        """Block until the next control period (the simulator advances its physics by one)."""
        ...


@runtime_checkable
class Instrumented(Protocol):
    """What a simulator knows beyond the boundary: the true state and the applied torques."""

    @property
    def q_true(self) -> Array:
        """``(n,)`` true link positions."""
        ...

    @property
    def qd_true(self) -> Array:
        """``(n,)`` true link velocities."""
        ...

    @property
    def tau(self) -> Array:
        """``(n,)`` motor torque applied over the last period (link side, Nm)."""
        ...
