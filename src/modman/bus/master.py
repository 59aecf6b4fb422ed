"""The bus master: automatic modeling from the slaves' codes, joint control, safety, streaming.

Every cycle (1 ms) :meth:`Master.cycle` checks the bus topology, reads the process image, runs the
joint controller (:class:`modman.control.JointController`) on the model's joints, writes the PWM
duties, and publishes a :meth:`~Master.snapshot` for the live stream (readings and the reference,
so a viewer can plot the tracking error). The paper's data flow
(section IV-A): the slaves send their codes, the master builds the kinematics with the algorithm
of section III, and joint readings go to the viewer.

Topology changes (hot plug): when the bus generation changes the master rescans, joins the codes in
topology order and rebuilds the model (:func:`modman.bus.topology.collect`) and the controller,
which holds the joints where they are, starting from the old controller's integral terms
corrected for the change of load (:mod:`modman.bus.handover`), so the joints that stay do not
sag; :attr:`Master.topology_version` increments. A change while
a motion runs is unexpected: the motion is aborted and the master faults. A slave that misses
``lost_after`` cycles in a row is lost: the master faults. A fault stops motion the safe way, a
category-2 stop: the controller's e-stop brakes the reference to rest at its acceleration limit
and holds there under servo control, its duty slew-rate limited (no step in the PWM), while the
lost slaves brake on their own (the master disables them and drives none of their joints until
:meth:`reset`). A topology change during a motion hands the motion over
(:mod:`modman.bus.handover`): the new controller brakes on from the old reference, speed and
duty. Bad codes are rejected (any :class:`~modman.errors.ModmanError` from the scan, the model
build or the new controller): the master keeps the last good model, disables every slave (the
brakes hold the arm) and faults with the reason, ``topology rejected: ...``. An unexpected error
there (a bug, not bad codes) leaves the master in that same braked, faulted state and propagates.
Faults latch until :meth:`Master.reset`, which rescans and installs the new model with the joint
readings of the new layout. A slave that failed and answers again while outside the last scan is
a topology change (the bus increments its generation): the master rescans and models it.

Everything that happens is an :class:`BusEvent` in :attr:`Master.events`.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import validate
from modman._attributes import Attribute
from modman.bus.errors import BusError
from modman.bus.handover import Handover
from modman.bus.interface import Bus
from modman.bus.topology import SlaveReport, Topology, collect
from modman.catalog import Catalog, as_catalog
from modman.control import JointController
from modman.control.gripper import GripperCommand, GripperState
from modman.errors import ConfigurationError, ModmanError, one_of
from modman.model import Model
from modman.sim.runner import Trajectory
from modman.stream.source import Snapshot
from modman.typing import Array

__all__ = ["MAX_FOLLOW_CYCLES", "MAX_HOLD_CYCLES", "BusEvent", "EventKind", "Master", "Motion"]

EventKind = Literal["scan", "attached", "detached", "lost", "rejected", "aborted", "reset"]

MAX_FOLLOW_CYCLES = 600_000
"""Most cycles one :meth:`Master.follow` runs (10 minutes at 1 kHz): its whole reference is sampled
and checked up front, ``(cycles, n)`` values, so the bound keeps that allocation in the megabytes."""

MAX_HOLD_CYCLES = 10**9
"""Most cycles one :meth:`Master.hold` runs (11.6 days at 1 kHz; a longer hold is a mistyped
duration: use ``cancel`` to hold until told otherwise)."""

_LIMIT_TOL = 1e-9
"""Slack (rad or m) on the joint limits for a followed reference: a planned move that ends on a
limit may pass it by rounding."""


@dataclass(frozen=True, slots=True)
class BusEvent:
    """Something the master noticed.

    Attributes:
        t: Bus time (s).
        kind: ``scan`` (model built), ``attached`` / ``detached`` (hot plug, model rebuilt),
            ``lost`` (a slave stopped answering), ``rejected`` (bad codes), ``aborted`` (a motion
            stopped by a fault), ``reset`` (fault cleared).
        message: One line for a human.
        codes: The model's connection codes after the event.
        topology_version: The topology version after the event.
    """

    t: float
    kind: EventKind
    message: str
    codes: str
    topology_version: int


@dataclass(frozen=True, slots=True)
class Motion:
    """How a motion ended.

    Attributes:
        completed: True when the trajectory ran to its end without a fault.
        reason: Why it stopped early (a fault, or ``"cancelled"``), or ``None``.
        t_start: Bus time at its start (s).
        t_end: Bus time when it ended (after the settle time) (s).
        final_error: Largest ``|q_goal - q_meas|`` at the end (rad), ``nan`` if aborted.
    """

    completed: bool
    reason: str | None
    t_start: float
    t_end: float
    final_error: float


ControllerFactory = Callable[[Model, float], JointController]


def _default_controller(model: Model, dt: float) -> JointController:
    return JointController.for_model(model, dt=dt)


class Master:
    """The master of a ModMan bus.

    Args:
        bus: The bus (:class:`~modman.bus.simulated.SimulatedBus` or a real one).
        catalog: The catalog the codes refer to (built-in by default).
        lost_after: Cycles without an answer after which a slave is lost.
        controller: ``f(model, dt) -> JointController`` (default: the catalog gains, no
            feed-forward).
        on_event: Called with every :class:`BusEvent` (from the master's thread).
        handover: Start the controller of a new topology with the old one's integrals, corrected
            for the change of load (:mod:`modman.bus.handover`); False restarts them from zero
            (the joints sag while they wind up again).

    Raises:
        BusError: The first scan is rejected (bad codes, no base).
        ConfigurationError: ``bus`` does not implement :class:`~modman.bus.interface.Bus`, a
            ``catalog`` that is not a :class:`~modman.catalog.Catalog`, a bad ``lost_after``, a
            ``controller`` or ``on_event`` that is not callable, or a controller factory that
            does not return a :class:`~modman.control.JointController`.
    """

    def __init__(
        self,
        bus: Bus,
        *,
        catalog: Catalog | None = None,
        lost_after: int = 3,
        controller: ControllerFactory | None = None,
        on_event: Callable[[BusEvent], None] | None = None,
        handover: bool = True,
    ) -> None:
        if not isinstance(bus, Bus):
            raise ConfigurationError(
                "bus must implement modman.bus.Bus (period, generation, time, scan, read, write, "
                f"wait), got {type(bus).__name__}"
            )
        catalog = as_catalog(catalog)
        lost_after = validate.integer(lost_after, "lost_after", low=1)
        if controller is not None and not callable(controller):
            raise ConfigurationError(
                "controller must be a function (model, dt) -> JointController, "
                f"got {type(controller).__name__}"
            )
        if on_event is not None and not callable(on_event):
            raise ConfigurationError(
                f"on_event must be a function of a BusEvent, got {type(on_event).__name__}"
            )
        self.bus = bus
        self.catalog = catalog
        self.lost_after = lost_after
        self.events: list[BusEvent] = []
        self._on_event = on_event
        self._factory = controller or _default_controller
        self._handover_on = bool(handover)
        self._handover: Handover | None = None
        self._snapshot: Snapshot
        from modman.bus import _kernels  # numba, compiled (or loaded) when a master is made

        self._k = _kernels
        self._version = 0
        self._fault: str | None = None
        # (image size, slaves) of an unmodelled layout, (-1, -1) when unknown: nothing is written, so
        # every slave's watchdog brakes
        self._rejected: tuple[int, int] | None = None
        self._moving = False
        self._generation = bus.generation
        self._misses = np.zeros(0, dtype=np.int64)
        self._all_answered: NDArray[np.bool_] | None = None
        self._pwm_image = np.zeros(0)
        self._identity = False  # the model's joints are the whole process image, in its order
        self._enable = np.zeros(0, dtype=bool)
        self._silent: NDArray[np.bool_] | None = None  # joints of lost slaves: duty zero
        topology = collect(bus.scan(), self.catalog)
        self._install(topology, self._new_controller(topology))
        self._q = self._read_q()
        self._publish()
        self._event(
            "scan", f"{len(self._topology.reports)} slaves, model {self.codes} ({self.model.dof} DOF)"
        )

    # --- state ---------------------------------------------------------------------------------

    model = Attribute[Model](
        lambda self: self._topology.model, "The kinematic model of the current topology."
    )
    topology = Attribute[Topology](
        lambda self: self._topology, "The current topology (slaves, codes, model, joint map)."
    )
    codes = Attribute[str](lambda self: self._topology.codes, "Connection codes of the current topology.")
    topology_version = Attribute[int](
        lambda self: self._version, "Increments on every topology change the master has modelled."
    )
    controller = Attribute[JointController](
        lambda self: self._controller, "The joint controller of the current model."
    )

    @property
    def gripper_serials(self) -> tuple[str, ...]:
        """Serials of the gripper slaves of the current topology (:attr:`Model.grippers
        <modman.model.Model.grippers>`, instance order)."""
        topology = self._topology
        return tuple(topology.instance_serial[g.instance] for g in topology.model.grippers)

    def grip(self, command: GripperCommand, *, serial: str | None = None) -> None:
        """Send a gripper command (to ``serial``, default the only gripper) over the bus.

        Raises:
            BusError: No such gripper, several and no ``serial``, or a bus without a gripper channel.
        """
        target = self._gripper_serial(serial)
        send = getattr(self.bus, "gripper_command", None)
        if send is None:
            raise BusError(f"this bus ({type(self.bus).__name__}) carries no gripper commands")
        send(target, command)

    def gripper_state(self, serial: str | None = None) -> GripperState:
        """What a gripper slave (``serial``, default the only gripper) reports.

        Raises:
            BusError: As for :meth:`grip`.
        """
        target = self._gripper_serial(serial)
        read = getattr(self.bus, "gripper_state", None)
        if read is None:
            raise BusError(f"this bus ({type(self.bus).__name__}) carries no gripper state")
        state: GripperState = read(target)
        return state

    def _gripper_serial(self, serial: str | None) -> str:
        grippers = self.gripper_serials
        if serial is None:
            if len(grippers) != 1:
                raise BusError(
                    f"the robot has {len(grippers)} grippers: name one by serial, {one_of(grippers)}"
                )
            return grippers[0]
        if serial not in grippers:
            raise BusError(f"no gripper slave {serial!r} in {self.codes}, {one_of(grippers)}")
        return serial

    fault = Attribute[str | None](
        lambda self: self._fault, "Why the master stopped (latched until :meth:`reset`), or ``None``."
    )

    @property
    def q(self) -> Array:
        """``(n,)`` the latest joint readings, model order."""
        return self._q.copy()

    def time(self) -> float:
        """Bus time (s)."""
        return self.bus.time()

    def snapshot(self) -> Snapshot:
        """The latest state for the live stream: a :class:`~modman.stream.Snapshot`
        ``(topology, codes, t, q, q_ref)`` (a named tuple: it unpacks as one).

        ``q`` are the joint readings of the cycle, ``q_ref`` the reference the controller tracked in
        it (the commanded position of a planned motion, bit for bit; the held position otherwise;
        the braking ramp after a fault); ``None`` before the first cycle and while the topology is
        rejected (nothing is controlled). Thread-safe and cheap: the snapshot is replaced whole
        once per cycle.
        """
        return self._snapshot

    # --- the cycle -----------------------------------------------------------------------------

    def cycle(self, command: ArrayLike | None = None) -> Array:
        """One bus cycle: topology check, read, control, write, wait.

        Args:
            command: ``(n,)`` joint position command, or ``None`` (the controller holds). Ignored
                while faulted.

        Returns:
            ``(n,)`` the joint readings of this cycle.
        """
        if self.bus.generation != self._generation:
            self._topology_changed()
        inputs = self.bus.read()
        if self._rejected is not None:  # nothing to control: every slave brakes, joints frozen
            t = self.bus.time()
            size, slaves = self._rejected
            if size >= 0:  # else the layout is unknown: no commands, so the slaves' watchdogs brake
                self.bus.write(np.zeros(size), np.zeros(slaves, dtype=bool))
            self._snapshot = Snapshot(self._version, self._topology.codes, t, self._q.copy(), None)
            self.bus.wait()
            return self._q.copy()
        # the model's joints are the whole image in its order (no end effector without joints
        # in between): a copy, else the joints' slots
        q = inputs.encoders.copy() if self._identity else inputs.encoders[self._topology.image_index]
        self._q = q  # at once: a command the controller rejects must not leave the old model's readings
        answered = inputs.answered
        if answered is self._all_answered:
            lost: bool = False  # the same read-only flags as last cycle, every slave answered: no misses
        else:
            lost = bool(self._k.count_misses(answered, self._misses, self.lost_after))
            # a bus that hands out the same read-only flags until they change (SimulatedBus) needs
            # counting only when they do
            clean = not answered.flags.writeable and not self._misses.any()
            self._all_answered = answered if clean else None
        if self._fault is None and lost:
            gone = [self._topology.serials[k] for k in np.flatnonzero(self._misses >= self.lost_after)]
            self._silence(gone)
            self._fail("lost", f"slave{'s' if len(gone) > 1 else ''} {', '.join(gone)} stopped answering")
        if self._handover is not None:
            self._handover.start(self._controller, self.model, self._topology.joint_keys(), q)
            self._handover = None
            if self._fault is not None:
                self._controller.estop()
        t = self.bus.time()
        cmd = None if self._fault is not None or command is None else command
        u = self._controller.step(t, q, cmd)
        self._stepped = True
        if self._silent is not None:
            u[self._silent] = 0.0  # a fresh array of the controller's
        if self._identity:
            pwm = u  # a fresh array of the controller's
        else:
            pwm = self._pwm_image
            pwm[self._topology.image_index] = u
        self.bus.write(pwm, self._enable)
        self._snapshot = Snapshot(
            self._version, self._topology.codes, t, q.copy(), self._controller.reference
        )
        self.bus.wait()
        return q

    def hold(self, duration: float, *, realtime: bool = False, cancel: threading.Event | None = None) -> None:
        """Hold the joints for ``duration`` seconds (hot plug is welcome meanwhile).

        Args:
            duration: Seconds of bus time.
            realtime: Pace the cycles to the wall clock.
            cancel: Return at the next cycle once this event is set (from another thread).

        Raises:
            ConfigurationError: ``duration`` is not a non-negative number of seconds or is longer
                than :data:`MAX_HOLD_CYCLES` cycles, or ``cancel`` has no ``is_set()``.
        """
        _check_cancel(cancel)
        steps = self._steps(duration, "duration", MAX_HOLD_CYCLES)
        pacer = _Pacer(self, realtime)
        for _ in range(steps):
            if cancel is not None and cancel.is_set():
                return
            self.cycle(None)
            pacer.tick()

    def follow(
        self,
        trajectory: Trajectory,
        *,
        settle: float = 0.3,
        realtime: bool = False,
        cancel: threading.Event | None = None,
    ) -> Motion:
        """Run a joint trajectory from now, then command its end point for ``settle`` seconds.

        A fault (lost slave, topology change) aborts it: the robot stops and holds. Setting
        ``cancel`` (from another thread) ends it at the next cycle, reason ``"cancelled"``: the
        commands stop, so the controller's watchdog brakes the reference to rest and holds.

        The whole reference (trajectory and settle time, sampled at the bus period) is checked
        before the first cycle: its shape, finite values, and the joint limits.

        Raises:
            BusError: The master is faulted (call :meth:`reset`), or the trajectory does not fit
                the model (its number of joints).
            ConfigurationError: Not a trajectory (``duration`` and ``sample(t) -> (q, qd, qdd)``),
                a bad ``duration`` or ``settle``, more than :data:`MAX_FOLLOW_CYCLES` cycles, a
                reference that is not finite or leaves a joint's limits (naming the joint), or a
                ``cancel`` without ``is_set()``.
        """
        if self._fault is not None:
            raise BusError(f"the master is stopped ({self._fault}): call reset() first")
        _check_cancel(cancel)
        steps, q_ref = self._reference(trajectory, settle)
        t_start = self.bus.time()
        version = self._version
        pacer = _Pacer(self, realtime)
        self._moving = True
        try:
            for k in range(steps):
                if cancel is not None and cancel.is_set():
                    return Motion(False, "cancelled", t_start, self.bus.time(), math.nan)
                self.cycle(q_ref[k])
                pacer.tick()
                if self._fault is not None or self._version != version:
                    break
        finally:
            self._moving = False
        if self._fault is not None:
            return Motion(False, self._fault, t_start, self.bus.time(), math.nan)
        return Motion(True, None, t_start, self.bus.time(), float(np.abs(q_ref[-1] - self._q).max()))

    def move_to(
        self,
        q_goal: ArrayLike,
        *,
        v_max: ArrayLike | None = None,
        a_max: ArrayLike | None = None,
        settle: float = 0.3,
        realtime: bool = False,
        cancel: threading.Event | None = None,
    ) -> Motion:
        """Plan a trapezoidal move from the current reference to ``q_goal`` and follow it.

        Raises:
            BusError: The master is faulted (call :meth:`reset`).
            ConfigurationError: A bad goal, limits, ``settle`` or ``cancel``.
            PlanningError: A goal outside the joint limits.
        """
        from modman.planning.trapezoid import plan_joint_move

        if self._fault is not None:
            raise BusError(f"the master is stopped ({self._fault}): call reset() first")
        _check_settle(settle)
        _check_cancel(cancel)
        fresh = self._controller.state == "idle" or not self._stepped
        start = self._q if fresh else self._controller.reference
        start = np.clip(start, self.model.lower, self.model.upper)
        traj = plan_joint_move(start, q_goal, model=self.model, v_max=v_max, a_max=a_max)
        return self.follow(traj, settle=settle, realtime=realtime, cancel=cancel)

    def reset(self) -> None:
        """Clear a fault: rescan, rebuild the model and hold where the joints are.

        The joint readings (:attr:`q`, :meth:`snapshot`) are those of the new scan at once.

        Raises:
            BusError: The scan is still rejected (the fault stays, with this reason; the master
                brakes every slave of the new scan, as for a rejected topology change).
        """
        generation = self.bus.generation  # before the scan: a change during it rescans next cycle
        reports: tuple[SlaveReport, ...] | None = None
        try:
            reports = self.bus.scan()
            topology = collect(reports, self.catalog)
            controller = self._new_controller(topology)
        except ModmanError as exc:
            # the scan set the bus's process-image layout: brake against that one, not the old
            self._reject(reports, str(exc), moving=False)
            if isinstance(exc, BusError):
                raise
            raise BusError(f"the topology is rejected: {exc}") from None
        except BaseException as exc:
            self._reject(reports, f"internal error: {type(exc).__name__}: {exc}", moving=False)
            raise
        self._generation = generation
        changed = topology.codes != self._topology.codes or topology.serials != self._topology.serials
        self._fault = None
        self._rejected = None
        self._install(topology, controller)
        if changed:
            self._version += 1
        self._q = self._read_q()  # the new layout's readings: the old ones may be other joints
        self._publish()
        self._event("reset", f"fault cleared, model {self.codes} ({self.model.dof} DOF)")

    # --- internals -----------------------------------------------------------------------------

    def _steps(self, duration: object, what: str, limit: int) -> int:
        duration = validate.number(duration, what, low=0.0)
        cycles = duration / self.bus.period
        if not cycles <= limit:
            raise ConfigurationError(
                f"{what} {duration!r} s is {cycles:.3g} cycles of {self.bus.period:g} s, at most {limit} "
                f"({limit * self.bus.period:g} s) in one call"
            )
        return max(1, round(cycles))

    def _reference(self, trajectory: Trajectory, settle: object) -> tuple[int, Array]:
        """The sampled reference of :meth:`follow`, checked whole before its first cycle."""
        duration = getattr(trajectory, "duration", None)
        sample = getattr(trajectory, "sample", None)
        if duration is None or not callable(sample):
            raise ConfigurationError(
                "trajectory must have a duration (s) and a sample(t) -> (q, qd, qdd) method, "
                f"got {type(trajectory).__name__}"
            )
        duration = validate.number(duration, "trajectory duration", low=0.0)
        settle = _check_settle(settle)
        steps = self._steps(float(duration) + settle, "trajectory duration + settle", MAX_FOLLOW_CYCLES)
        t_rel = np.arange(steps) * self.bus.period
        out = sample(t_rel)
        if not isinstance(out, tuple | list) or len(out) != 3:
            raise ConfigurationError(
                f"trajectory sample(t) must return (q, qd, qdd), got {type(out).__name__}"
                + (f" of {len(out)}" if isinstance(out, tuple | list) else "")
            )
        try:
            q_ref = np.asarray(out[0], dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"trajectory sample(t) returned q that is not an array of numbers: {type(out[0]).__name__}"
            ) from None
        dof = self.model.dof
        if q_ref.shape != (steps, dof):
            if q_ref.ndim == 2 and q_ref.shape[0] == steps:
                raise BusError(
                    f"the trajectory has {q_ref.shape[1]} joints, the model {self.codes} has {dof}"
                )
            raise BusError(
                f"the trajectory's sample(t) of {steps} times returned q of shape {q_ref.shape}, "
                f"expected ({steps}, {dof}) for the model {self.codes}"
            )
        names = self.model.joint_names
        bad = ~np.isfinite(q_ref)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise ConfigurationError(
                f"the trajectory is not finite: joint {names[j]} = {q_ref[k, j]} at t = {t_rel[k]:.3f} s"
            )
        lower, upper = self.model.lower, self.model.upper
        out_of = (q_ref < lower - _LIMIT_TOL) | (q_ref > upper + _LIMIT_TOL)
        if out_of.any():
            k, j = np.argwhere(out_of)[0]
            raise ConfigurationError(
                f"the trajectory leaves the joint limits: joint {names[j]} = {q_ref[k, j]:.6g} at "
                f"t = {t_rel[k]:.3f} s is outside [{lower[j]:.6g}, {upper[j]:.6g}]"
            )
        return steps, q_ref

    def _new_controller(self, topology: Topology) -> JointController:
        controller = self._factory(topology.model, self.bus.period)
        if not isinstance(controller, JointController):
            raise ConfigurationError(
                f"the controller factory returned {type(controller).__name__}, not a JointController"
            )
        return controller

    def _install(self, topology: Topology, controller: JointController) -> None:
        self._topology = topology
        self._controller = controller
        self._stepped = False
        self._handover = None
        self._misses = np.zeros(len(topology.reports), dtype=np.int64)
        self._all_answered = None
        self._pwm_image = np.zeros(topology.image_size)
        self._identity = bool(np.array_equal(topology.image_index, np.arange(topology.image_size)))
        self._enable = np.ones(len(topology.reports), dtype=bool)
        self._silent = None
        if self._fault is not None:
            self._controller.estop()  # a latched fault keeps the new controller holding too

    def _read_q(self) -> Array:
        q: Array = self.bus.read().encoders[self._topology.image_index]
        return q

    def _publish(self) -> None:
        self._snapshot = Snapshot(self._version, self._topology.codes, self.bus.time(), self._q.copy(), None)

    def _event(self, kind: EventKind, message: str) -> None:
        event = BusEvent(self.bus.time(), kind, message, self._topology.codes, self._version)
        self.events.append(event)
        if self._on_event is not None:
            self._on_event(event)

    def _silence(self, serials: list[str]) -> None:
        """Disable the lost slaves and zero their joints' duty until :meth:`reset`.

        Their readings are frozen, so the controller's error and integral on those joints grow
        with nothing to answer them: a slave that answered again while the fault latches must
        find itself braked, not driven by that wound-up duty.
        """
        lost = set(serials)
        self._enable = np.array([s not in lost for s in self._topology.serials], dtype=bool)
        self._silent = np.array([s in lost for s in self._topology.joint_slaves()], dtype=bool)

    def _fail(self, kind: EventKind, reason: str) -> None:
        moving = self._moving
        self._fault = reason
        self._controller.estop()
        self._event(kind, f"{reason}: motion stopped, holding" if moving else f"{reason}: holding")
        if moving:
            self._event("aborted", f"motion aborted: {reason}")

    def _reject(self, reports: tuple[SlaveReport, ...] | None, reason: str, *, moving: bool) -> None:
        """No model for what is connected: every slave brakes, the last good model is kept."""
        layout = (-1, -1)  # unknown (no scan, or reports the bus got wrong): write nothing at all
        if reports is not None:
            with contextlib.suppress(TypeError, ValueError, AttributeError):
                layout = (sum(int(r.joints) for r in reports), len(reports))
        self._rejected = layout
        self._handover = None
        self._fault = f"topology rejected: {reason}"
        self._event("rejected", reason)
        if moving:
            self._event("aborted", f"motion aborted: {self._fault}")

    def _topology_changed(self) -> None:
        # the generation is taken first: whatever happens below, this change is handled once
        self._generation = self.bus.generation
        old = self._topology
        reports: tuple[SlaveReport, ...] | None = None
        try:
            reports = self.bus.scan()
            topology = collect(reports, self.catalog)
            controller = self._new_controller(topology)
        except ModmanError as exc:
            self._reject(reports, str(exc), moving=self._moving)
            return
        except BaseException as exc:
            # a bug, not bad codes: it propagates, but with the master faulted and braking rather
            # than driving a model of a topology that is gone
            self._reject(reports, f"internal error: {type(exc).__name__}: {exc}", moving=self._moving)
            raise
        handover = None
        if self._handover_on and self._fault is None and self._rejected is None and self._stepped:
            handover = Handover.take(self._controller, old.model, old.joint_keys(), self._q)
        self._rejected = None
        before, after = set(old.serials), set(topology.serials)
        added = [s for s in topology.serials if s not in before]
        removed = [s for s in old.serials if s not in after]
        moving = self._moving
        self._install(topology, controller)
        self._handover = handover
        self._version += 1
        modules = {r.serial: code for r in topology.reports for _, code in r.codes[:1]}
        if added:
            names = ", ".join(f"{s} ({modules[s][:3]})" for s in added)
            self._event("attached", f"attached {names}: model {self.codes} ({self.model.dof} DOF)")
        if removed or not added:
            self._event(
                "detached",
                f"detached {', '.join(removed) or 'nothing'}: model {self.codes} ({self.model.dof} DOF)",
            )
        if moving and self._fault is None:
            self._fault = "the topology changed during a motion"
            self._controller.estop()
            self._event("aborted", f"motion aborted: {self._fault}, holding")


def _check_settle(settle: object) -> float:
    return validate.number(settle, "settle", low=0.0)


def _check_cancel(cancel: object) -> None:
    if cancel is not None and not callable(getattr(cancel, "is_set", None)):
        raise ConfigurationError(
            f"cancel must be a threading.Event (anything with is_set()) or None, got {type(cancel).__name__}"
        )


class _Pacer:
    """Keeps a loop at the bus clock's pace against the wall clock (when asked to)."""

    def __init__(self, master: Master, realtime: bool) -> None:
        self._master = master
        self._on = realtime
        self._count = 0
        self._wall0 = time.perf_counter()
        self._t0 = master.time()

    def tick(self) -> None:
        if not self._on:
            return
        self._count += 1
        if self._count % 10:
            return
        ahead = (self._master.time() - self._t0) - (time.perf_counter() - self._wall0)
        if ahead > 1e-3:
            time.sleep(ahead)
