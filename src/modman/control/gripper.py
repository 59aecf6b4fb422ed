"""The gripper controller: close until a force threshold, hold that force, report "no object".

The gripper (paper section II-C) drives its coupled jaws with one actuator through a series
spring, and senses the grip force from the spring's deflection. In the driven jaw's coordinate
(``q``, travel from the closed position) the drive sits at ``p``, the spring deflects by
``d = q - p`` and each jaw presses with ``F = k d`` (``k``: :attr:`GripperSpec.stiffness
<modman.catalog.GripperSpec.stiffness>`). The controller reads the drive position ``p`` and the
deflection ``d`` (:class:`GripperReading`) once per control period and commands the drive's
position setpoint ``p_cmd`` (the drive's own servo follows it):

* **closing**: ``p_cmd`` moves toward the closed end at the rated speed ``v``. The jaws touch an
  object when ``F`` exceeds :attr:`GripperOptions.contact_force`; the force then rises at about
  ``k v`` (200 N/s with the built-in gripper), so one period's delay overshoots by ``k v dt``
  (0.2 N at 1 kHz).
* **holding** (``F >= F_target`` once): integral force control,
  ``dp_cmd/dt = -K_f (F_target - F)``, clamped to the rated speed. Against a rigid object
  ``F = k (q - p)`` with ``q`` fixed, so the force error decays as ``exp(-k K_f t)``:
  :attr:`GripperOptions.force_time_constant` sets ``K_f = 1 / (k tau)``. Against a compliant
  object of stiffness ``k_o`` in series the loop is slower (``k k_o / (k + k_o)``), never unstable.
* **no object**: the jaws' opening fell to the closed end (within
  :attr:`GripperOptions.closed_tolerance`) without the force reaching the threshold, or a held
  object was lost: the drive returns to the closed end (the spring unloaded) and the state says so.
* **opening**: ``p_cmd`` moves toward the open target at the rated speed; **open** once the
  opening is there.

Pure logic, no simulator: :mod:`modman.sim.gripper` runs it on simulated sensors, once per
period.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from modman import validate
from modman.catalog import GripperSpec
from modman.errors import ConfigurationError

__all__ = [
    "GripperCommand",
    "GripperController",
    "GripperOptions",
    "GripperReading",
    "GripperState",
    "Phase",
]

Phase = Literal["idle", "opening", "open", "closing", "holding", "no_object"]


@dataclass(frozen=True, kw_only=True)
class GripperOptions:
    """Options of :class:`GripperController` (all OUR CHOICE).

    Attributes:
        speed: Closing and opening speed of a jaw (m/s); ``None``: the gripper's rated speed.
        contact_force: Force (N) above which the jaws are taken to touch an object: 50 steps of
            the built-in deflection sensor (1 N), far above its noise (0.008 N) and the jaws'
            drag while moving freely (0.2 N at 50 mm/s).
        closed_tolerance: Opening (m) at or below which the jaws count as fully closed (1 mm).
        force_time_constant: Time constant of the force loop against a rigid object (s).
        settle_tolerance: Relative force error within which a hold counts as settled (5 %, at
            least 0.1 N).
        settle_time: How long (s) the force must stay within the tolerance to be settled.
    """

    speed: float | None = None
    contact_force: float = validate.number_field(1.0, low=0.0, low_open=True)
    closed_tolerance: float = validate.number_field(1e-3, low=0.0)
    force_time_constant: float = validate.number_field(0.02, low=0.0, low_open=True)
    settle_tolerance: float = validate.number_field(0.05, low=0.0, high=1.0)
    settle_time: float = validate.number_field(0.02, low=0.0)

    def __post_init__(self) -> None:
        if self.speed is not None:
            validate.number(self.speed, "gripper speed", low=0.0, low_open=True)
        validate.check_fields(self)


@dataclass(frozen=True, slots=True)
class GripperReading:
    """One period's sensor values of a gripper.

    Attributes:
        drive_m: The drive's position ``p`` (m, driven jaw's coordinate), from its encoder.
        deflection_m: The series spring's deflection ``d = q - p`` (m), from its sensor.
    """

    drive_m: float
    deflection_m: float


@dataclass(frozen=True, slots=True)
class GripperState:
    """What the gripper reports (from its sensors, not from ground truth).

    Attributes:
        width_m: Opening between the jaws (m), from ``q = p + d`` and the coupling.
        force_n: Grip force of a jaw (N): ``k d``.
        contact: The force exceeds the contact threshold (the jaws press on something).
        no_object: The jaws closed fully without gripping anything (or lost what they held).
        phase: ``idle`` (no command yet), ``opening``, ``open``, ``closing``, ``holding`` or
            ``no_object``.
        settled: Holding with the force within the settle tolerance of the target for the
            settle time.
        target_force_n: The commanded grip force (N), 0 unless closing or holding.
        drive_setpoint_m: The drive position the controller commands (m).
    """

    width_m: float
    force_n: float
    contact: bool
    no_object: bool
    phase: Phase
    settled: bool
    target_force_n: float
    drive_setpoint_m: float


@dataclass(frozen=True, kw_only=True)
class GripperCommand:
    """A command to a gripper's slave (what the bus carries to it).

    Attributes:
        action: ``close`` (until ``force_n``, then hold it) or ``open`` (to ``width_m``, default
            fully).
        force_n: Grip force per jaw (N), for ``close``.
        width_m: Opening (m) for ``open``; ``None``: fully.

    Raises:
        ConfigurationError: An unknown action, ``close`` without a force, or values that are not
            numbers (ranges are the gripper's: checked when applied).
    """

    action: Literal["close", "open"]
    force_n: float | None = None
    width_m: float | None = None

    def __post_init__(self) -> None:
        validate.choice(self.action, "gripper action", ("close", "open"))
        if self.action == "close":
            if self.force_n is None:
                raise ConfigurationError("a gripper 'close' command needs force_n (N)")
            validate.number(self.force_n, "grip force (N)")
        if self.width_m is not None:
            validate.number(self.width_m, "gripper width (m)")

    def apply(self, controller: GripperController) -> None:
        """Give the command to a controller."""
        if self.action == "close":
            assert self.force_n is not None
            controller.close(force_n=self.force_n)
        else:
            controller.open(width_m=self.width_m)


class GripperController:
    """Force-controlled closing and holding of a gripper with a series spring (see the module).

    Args:
        spec: The gripper mechanism.
        options: Controller options.

    Raises:
        ConfigurationError: ``spec`` is not a :class:`~modman.catalog.GripperSpec` or
            ``options`` not :class:`GripperOptions`.
    """

    def __init__(self, spec: GripperSpec, *, options: GripperOptions | None = None) -> None:
        if not isinstance(spec, GripperSpec):
            raise ConfigurationError(f"spec must be a GripperSpec, got {type(spec).__name__}")
        if options is not None and not isinstance(options, GripperOptions):
            raise ConfigurationError(f"options must be GripperOptions, got {type(options).__name__}")
        self.spec = spec
        self.options = options if options is not None else GripperOptions()
        lim = spec.driven.limits
        self._lower, self._upper = lim.lower, lim.upper
        self._speed = self.options.speed if self.options.speed is not None else spec.speed
        self._k_f = 1.0 / (spec.stiffness * self.options.force_time_constant)
        self._phase: Phase = "idle"
        self._target_force = 0.0
        self._open_to = self._upper
        self._setpoint: float | None = None
        self._in_band = 0.0
        self._last: GripperReading | None = None

    # --- commands ------------------------------------------------------------------------------

    def close(self, *, force_n: float) -> None:
        """Close at the rated speed until each jaw presses with ``force_n``, then hold it.

        Raises:
            ConfigurationError: ``force_n`` is not a number in ``(contact_force, max_force]``.
        """
        self._target_force = validate.number(
            force_n, "grip force (N)", low=self.options.contact_force, low_open=True, high=self.spec.max_force
        )
        self._phase = "closing"
        self._in_band = 0.0

    def open(self, *, width_m: float | None = None) -> None:
        """Open to ``width_m`` (m; default: fully) at the rated speed, releasing any object.

        Raises:
            ConfigurationError: ``width_m`` is outside the jaws' opening range.
        """
        closed, full = self.spec.width_range
        w = full if width_m is None else validate.number(width_m, "gripper width (m)", low=closed, high=full)
        self._open_to = self.spec.travel_for(w)
        self._target_force = 0.0
        self._phase = "opening"
        self._in_band = 0.0

    # --- the loop ------------------------------------------------------------------------------

    def update(self, reading: GripperReading, dt: float) -> float:
        """One control period: the drive setpoint (m) for this reading, ``dt`` seconds after the last.

        Raises:
            ConfigurationError: ``dt`` is not a positive number.
        """
        if dt <= 0.0:
            raise ConfigurationError(f"dt must be a positive number of seconds, got {dt!r}")
        self._last = reading
        p, d = reading.drive_m, reading.deflection_m
        force = self.spec.stiffness * d
        q = p + d
        opts = self.options
        if self._setpoint is None:
            self._setpoint = p  # hold where the drive is until told otherwise
        sp = self._setpoint
        step = self._speed * dt
        closed = self.spec.width(q) - self.spec.width(self._lower) <= opts.closed_tolerance
        if self._phase == "closing":
            if closed:
                self._phase = "no_object"
            elif force >= self._target_force:
                self._phase = "holding"
            else:
                sp = max(sp - step, self._drive_lower)
        if self._phase == "holding":
            if closed:  # what was held is gone (slipped out or crushed through)
                self._phase = "no_object"
            else:
                delta = -self._k_f * (self._target_force - force) * dt
                sp = min(max(sp + max(-step, min(step, delta)), self._drive_lower), self._upper)
                tol = max(opts.settle_tolerance * self._target_force, 0.1)
                self._in_band = self._in_band + dt if abs(force - self._target_force) <= tol else 0.0
        if self._phase == "no_object":
            sp = max(sp - step, self._lower) if sp > self._lower else self._lower
            self._target_force = 0.0
        if self._phase in ("opening", "open"):
            sp = min(sp + step, self._open_to) if sp < self._open_to else max(sp - step, self._open_to)
            if self._phase == "opening" and abs(q - self._open_to) <= 0.5 * opts.closed_tolerance:
                self._phase = "open"
        self._setpoint = sp
        return sp

    @property
    def _drive_lower(self) -> float:
        """How far the drive may go: past the closed end by the spring travel of the full force."""
        return self._lower - self.spec.max_force / self.spec.stiffness

    def state(self) -> GripperState:
        """The gripper's state after the last :meth:`update` (zeros before the first)."""
        r = self._last if self._last is not None else GripperReading(self._upper, 0.0)
        force = self.spec.stiffness * r.deflection_m
        return GripperState(
            width_m=self.spec.width(r.drive_m + r.deflection_m),
            force_n=force,
            contact=force >= self.options.contact_force,
            no_object=self._phase == "no_object",
            phase=self._phase,
            settled=self._phase == "holding" and self._in_band >= self.options.settle_time,
            target_force_n=self._target_force,
            drive_setpoint_m=self._setpoint if self._setpoint is not None else r.drive_m,
        )

    def reset(self) -> None:
        """Forget commands and setpoint (after the mechanism was moved by hand or rebuilt)."""
        self._phase = "idle"
        self._target_force = 0.0
        self._setpoint = None
        self._in_band = 0.0
        self._last = None
