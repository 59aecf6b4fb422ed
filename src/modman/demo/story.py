"""The paper's story on the simulated ModMan: joint move, Cartesian line, hot plug to 7 DOF, and back.

One loop (:meth:`Story.steps`), on the simulated bus under its master (PID at 1 kHz, MuJoCo):

1. the 6-DOF right arm (``PAPER_6DOF``) on a trapezoidal joint move;
2. a Cartesian line with constant end-effector orientation, out and back (paper Fig. 12);
3. the 1-DOF module ``111`` plugged in after the large 2-DOF module (unplug the arm below it,
   plug the new module in, plug the arm back onto it): the master rebuilds the model from the new
   codes, 6 -> 7 DOF (paper Fig. 11, ``PAPER_7DOF``);
4. the 7-DOF arm on a joint move and the Fig. 12 line (the 6 x 7 Jacobian's Moore-Penrose
   pseudo-inverse);
4b. a pick-and-place trial of the 6-DOF arm with the gripper (:mod:`modman.pickplace`, its own
   simulation: camera, perception, grasp, force-controlled grip, tray) while this arm holds;
5. the 1-DOF module unplugged again, so the next loop starts where this one did.

The poses are ours (the paper gives none), chosen with the tool pointing down and clear of
singularities, joint limits and self-collision; the Cartesian lines are planned once, from the
exact end points of the joint moves (a planned move ends on its goal bit for bit).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from modman import PAPER_6DOF, PAPER_7DOF
from modman.bus import BusEvent, Master, Motion, SimulatedBus
from modman.errors import ConfigurationError, ModmanError
from modman.kinematics import forward_kinematics
from modman.model import Model, build_model
from modman.validate import shown

if TYPE_CHECKING:
    from modman.planning import CartesianPlan

__all__ = ["PICKS_KEPT", "Q6_LINE", "Q6_PLUG", "Q7_LINE", "Pace", "Step", "Story"]

Array = NDArray[np.float64]
PICKS_KEPT = 8
"""Pick-and-place results the story keeps (:attr:`Story.picks`), the newest (our choice)."""

Q6_PLUG = np.array([0.0, 0.3, 0.6, 0.6, 0.0, 0.6])
"""6-DOF pose where modules are plugged and unplugged (rad)."""
Q6_LINE = np.array([0.422, 0.276, 1.636, -1.126, -0.311, -1.426])
"""6-DOF start of the Cartesian line: the tool points down at (0.55, -0.20, 0.55) m."""
Q7_LINE = np.array([0.673, 0.336, 0.44, 1.658, -0.407, -0.297, -1.273])
"""7-DOF start of the Fig. 12 line: the tool points down at (0.65, -0.20, 0.60) m."""
LINE6_DIRECTION = np.array([1.0, 0.0, 0.0])  # reaching out, then back
LINE7_DIRECTION = np.array([0.0, 0.0, 1.0])  # lifting, then lowering
JOINT_SERIAL = "S7"  # the 1-DOF module's slave (S0..S6 are the 6-DOF arm's)


@dataclass(frozen=True, kw_only=True)
class Pace:
    """How long the story lingers.

    Attributes:
        hold: Seconds holding still after each motion.
        plug_hold: Seconds holding after each plug or unplug (the viewer redraws the new model).
        settle: Seconds commanding a motion's end point after it (part of each motion).
        line_length: Length of the Cartesian lines (m).
        line_speed: Tool speed on the lines (m/s).
    """

    hold: float = 1.0
    plug_hold: float = 1.5
    settle: float = 0.3
    line_length: float = 0.25
    line_speed: float = 0.1

    def __post_init__(self) -> None:
        for name in ("hold", "plug_hold", "settle", "line_length", "line_speed"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigurationError(f"pace {name} must be a positive number, got {value!r}")

    @classmethod
    def quick(cls) -> Pace:
        """The short story (``modman demo --quick``): 7 DOF about 5 s after the start."""
        return cls(hold=0.1, plug_hold=0.2, settle=0.1, line_length=0.05)


@dataclass(frozen=True, slots=True)
class Step:
    """One step of the story.

    Attributes:
        label: What it shows, one line.
        run: Runs it on the master (blocking, paced to the wall clock when the story is).
    """

    label: str
    run: Callable[[], None]


class Story:
    """The simulated ModMan and the paper's story on it.

    Args:
        pace: Timing of the story.
        seed: Seed of the simulated encoder noise.
        realtime: Pace the master to the wall clock (the live demo); False runs as fast as it can.
        cancel: Setting this event (e.g. on Ctrl-C) ends the current step at the next cycle and
            the story with it.
        on_event: Called with every :class:`~modman.bus.BusEvent` of the master.

    Attributes:
        bus: The simulated bus (its modules, connectors and physics).
        master: Its master, the stream's source.
    """

    def __init__(
        self,
        *,
        pace: Pace | None = None,
        seed: int = 0,
        realtime: bool = True,
        cancel: threading.Event | None = None,
        on_event: Callable[[BusEvent], None] | None = None,
        on_note: Callable[[str], None] | None = None,
    ) -> None:
        self.pace = pace or Pace()
        self._on_note = on_note  # one-line outcomes of steps whose result is not on the stream
        self._realtime = realtime
        self._cancel = cancel or threading.Event()
        self._on_event = on_event
        self.bus = SimulatedBus.from_codes(PAPER_6DOF, seed=seed, q0=Q6_PLUG)
        self.master = Master(self.bus, on_event=self._event)
        self.master.hold(0.5)  # the integrals take the load before anyone watches
        self.bus.new_module("111", serial=JOINT_SERIAL)  # in the box until step 3
        self.failures: list[str] = []
        # the last pick-and-place steps' TrialResults (without their images and scans) or error
        # lines: a small bounded record, so that a demo left running does not keep the pictures
        self.picks: deque[object] = deque(maxlen=PICKS_KEPT)
        self._picks_run = 0
        p = self.pace
        m6, m7 = build_model(PAPER_6DOF), build_model(PAPER_7DOF)
        self._line6 = _line(m6, Q6_LINE, LINE6_DIRECTION * p.line_length, p.line_speed)
        self._line7 = _line(m7, Q7_LINE, LINE7_DIRECTION * p.line_length, p.line_speed)

    @property
    def cancelled(self) -> bool:
        """True once the cancel event is set."""
        return self._cancel.is_set()

    def steps(self) -> tuple[Step, ...]:
        """One loop of the story."""
        q7_plug = np.insert(Q6_PLUG, 2, 0.0)  # the 7-DOF arm with the 1-DOF module at zero
        d6 = f"{100 * self.pace.line_length:.0f} cm"
        return (
            *self._arm(
                ("6-DOF right arm", "6-DOF"),
                Q6_LINE,
                (self._line6, f"{d6} out and back, constant tool orientation (Fig. 12)"),
                Q6_PLUG,
            ),
            Step("hot plug: unplug the arm below the large 2-DOF module (S2..S6)", self._unplug_arm),
            Step(
                f"hot plug: plug the 1-DOF module 111 ({JOINT_SERIAL}) into its distal port", self._plug_joint
            ),
            Step(
                "hot plug: plug the arm back onto the 1-DOF module -> 7 DOF, model rebuilt",
                self._arm_on_joint,
            ),
            *self._arm(
                ("7-DOF arm", "7-DOF"),
                Q7_LINE,
                (self._line7, f"{d6} up and down, constant orientation, 6x7 pseudo-inverse"),
                q7_plug,
            ),
            Step(
                "pick-and-place: the 6-DOF arm with the gripper picks what its wrist camera sees"
                " (its own simulation, modman.pickplace; this arm holds)",
                self._pick_and_place,
            ),
            Step("hot plug: unplug the arm from the 1-DOF module", self._unplug_arm),
            Step("hot plug: unplug the 1-DOF module", self._unplug_joint),
            Step(
                "hot plug: plug the arm back onto the large module -> 6 DOF, model rebuilt", self._arm_on_s1
            ),
        )

    def run(
        self,
        *,
        loops: int | None = None,
        on_step: Callable[[int, Step], None] | None = None,
    ) -> int:
        """Run the story until cancelled (or for ``loops`` loops); returns the steps started."""
        started = 0
        loop = 0
        while not self.cancelled and (loops is None or loop < loops):
            for step in self.steps():
                if self.cancelled:
                    break
                if on_step is not None:
                    on_step(started, step)
                started += 1
                step.run()
            loop += 1
        return started

    # --- the steps -----------------------------------------------------------------------------

    def _event(self, event: BusEvent) -> None:
        if self._on_event is not None:
            self._on_event(event)

    def _hold(self, seconds: float) -> None:
        self.master.hold(seconds, realtime=self._realtime, cancel=self._cancel)

    def _check(self, motion: Motion) -> None:
        if motion.completed or motion.reason == "cancelled":
            return
        # never expected; the demo goes on: clear the fault and hold where the arm is
        self.failures.append(str(motion.reason))
        self.master.reset()

    def _arm(
        self,
        names: tuple[str, str],
        q_line: Array,
        line: tuple[tuple[CartesianPlan, CartesianPlan], str],
        q_plug: Array,
    ) -> tuple[Step, Step, Step]:
        """One arm's three steps: a joint move to ``q_line``, its Cartesian line, a move to ``q_plug``.

        Args:
            names: The arm's name and its short name, as the step lines tell them.
            q_line: Where the Cartesian line starts.
            line: The line's two plans (out and back) and how the step line describes them.
            q_plug: The plugging pose.
        """
        arm, short = names
        plans, told = line
        return (
            Step(f"{arm}: trapezoidal joint move", lambda: self._move(q_line)),
            Step(f"{short}: Cartesian line, {told}", lambda: self._lines(plans)),
            Step(f"{short}: joint move to the plugging pose", lambda: self._move(q_plug)),
        )

    def _move(self, q: Array) -> None:
        p = self.pace
        self._check(self.master.move_to(q, settle=p.settle, realtime=self._realtime, cancel=self._cancel))
        self._hold(p.hold)

    def _lines(self, plans: tuple[CartesianPlan, CartesianPlan]) -> None:
        p = self.pace
        for plan in plans:
            motion = self.master.follow(
                plan.trajectory,
                settle=p.settle,
                realtime=self._realtime,
                cancel=self._cancel,
            )
            self._check(motion)
            self._hold(p.hold)

    def _pick_and_place(self) -> None:
        """The paper's use case (section II-C): one trial of :mod:`modman.pickplace` in a child
        process, in its own simulation, while this arm holds (the stream goes on); its result is
        appended to :attr:`picks`.

        A child process, not a thread: the trial builds and frees a MuJoCo world with a renderer
        (swings of about 100 MB), and in this long-running process the freed pages crept up
        (about 0.16 MB per trial in threads); a child's memory goes back with it. Spawned, not
        forked: a fork would copy the stream's and the bus's threads' locks mid-use.
        """
        import concurrent.futures as cf
        import multiprocessing
        import os

        from modman.design.executor import die_with_parent

        out: list[object] = []
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(
            max_workers=1, mp_context=ctx, initializer=die_with_parent, initargs=(os.getpid(),)
        ) as pool:
            future = pool.submit(_one_trial, self._picks_run)
            while not future.done():
                if self._realtime and not self.cancelled:
                    self._hold(0.1)
                else:
                    cf.wait([future], timeout=0.1)
            try:
                out.append(future.result())
            except Exception as exc:  # the child died or could not start: the demo goes on
                out.append(f"the trial's process failed: {shown(exc, 200)}")
        self._picks_run += 1
        self.picks.extend(out)
        if self._on_note is not None:
            self._on_note(_pick_summary(out[0]) if out else "pick-and-place: cancelled")
        self._hold(self.pace.hold)

    def _unplug_arm(self) -> None:
        self.bus.detach("S2")
        self._hold(self.pace.plug_hold)

    def _plug_joint(self) -> None:
        self.bus.attach(JOINT_SERIAL, parent="S1", parent_port=1)
        self._hold(self.pace.plug_hold)

    def _arm_on_joint(self) -> None:
        self.bus.attach("S2", parent=JOINT_SERIAL, parent_port=1, offset=90)
        self._hold(self.pace.plug_hold)

    def _unplug_joint(self) -> None:
        self.bus.detach(JOINT_SERIAL)
        self._hold(self.pace.plug_hold)

    def _arm_on_s1(self) -> None:
        self.bus.attach("S2", parent="S1", parent_port=1, offset=90)
        self._hold(self.pace.plug_hold)


def _line(model: Model, q: Array, offset: Array, speed: float) -> tuple[CartesianPlan, CartesianPlan]:
    """A straight line from the tool position of ``q`` by ``offset`` and back, orientation constant."""
    from modman.planning import CartesianOptions, plan_cartesian

    start = forward_kinematics(model, q)[0, :3, 3]
    options = CartesianOptions(speed=speed)
    out = plan_cartesian(model, q, [start + offset], options=options)
    end = np.asarray(out.trajectory.sample(np.array([out.duration]))[0][0])
    back = plan_cartesian(model, end, [start], options=options)
    return out, back


def _pick_summary(result: object) -> str:
    """One line for the demo's output: a trial's outcome (the viewer does not show that world)."""
    if isinstance(result, str):
        return f"pick-and-place: error: {result}"
    r: Any = result
    if not r.success:
        return f"pick-and-place: failed: {r.failure}"
    parts = [
        f"detected within {r.detection_error_mm:.2f} mm" if r.detection_error_mm is not None else None,
        f"held at {r.grip_force_n:.1f} N" if r.grip_force_n is not None else None,
        f"placed {r.place_error_mm:.2f} mm from the tray's centre" if r.place_error_mm is not None else None,
    ]
    return "pick-and-place: done: " + ", ".join(p for p in parts if p)


def _one_trial(seed: int) -> object:
    """One pick-and-place trial (in the child process of :meth:`Story._pick_and_place`): its
    result without its images, or the error's line."""
    from modman.pickplace.task import DEFAULT_CODES, run_trials

    try:
        result = run_trials(build_model(DEFAULT_CODES), trials=1, seed=seed).trials[0]
    except ModmanError as exc:  # never expected: the demo goes on
        return str(exc)
    return replace(result, image=None, scan=None)  # the pictures and what perception made of them
