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
   simulation: camera, perception, grasp, force-controlled grip, tray) while this arm holds; the
   stream shows it meanwhile (:attr:`Story.source`): the trial's arm, the table, tray and objects
   and the wrist camera's picture, then the bus arm again;
5. the 1-DOF module unplugged again, so the next loop starts where this one did.

The poses are ours (the paper gives none), chosen with the tool pointing down and clear of
singularities, joint limits and self-collision; the Cartesian lines are planned once, from the
exact end points of the joint moves (a planned move ends on its goal bit for bit).
"""

from __future__ import annotations

import math
import queue
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from modman import PAPER_6DOF, PAPER_7DOF, validate
from modman.bus import BusEvent, Master, Motion, SimulatedBus
from modman.errors import ModmanError
from modman.kinematics import forward_kinematics
from modman.model import Model, build_model
from modman.stream.source import OverlaySource
from modman.typing import Array
from modman.validate import shown

if TYPE_CHECKING:
    from modman.planning import CartesianPlan

__all__ = ["PICKS_KEPT", "Q6_LINE", "Q6_PLUG", "Q7_LINE", "Pace", "Step", "Story", "TrialPlayback"]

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
PLAYBACK_HZ = 100.0
"""Rate of the trial's joints and object poses sent back from its process and played on the stream
(OUR CHOICE: the stream's own rate; the trial's simulation runs at 1 kHz)."""
PLAYBACK_STEP_S = 0.01
"""Bus time held between two playback updates (one stream period)."""
END_GRACE_S = 5.0
"""How long the story waits, after the trial's process returned, for the rest of its observations
(OUR CHOICE: they are flushed before the result; this only bounds a child that died)."""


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

    hold: float = validate.number_field(1.0, low=0.0, low_open=True, label="pace hold")
    plug_hold: float = validate.number_field(1.5, low=0.0, low_open=True, label="pace plug_hold")
    settle: float = validate.number_field(0.3, low=0.0, low_open=True, label="pace settle")
    line_length: float = validate.number_field(0.25, low=0.0, low_open=True, label="pace line_length")
    line_speed: float = validate.number_field(0.1, low=0.0, low_open=True, label="pace line_speed")

    def __post_init__(self) -> None:
        validate.check_fields(self)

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
        master: Its master.
        source: What the stream publishes: the master's robot, except during the pick-and-place
            step, when it is the trial's arm with its world (table, tray, objects, camera picture).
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
        self.source = OverlaySource(self.master)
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
        process, in its own simulation, while this arm holds; its result is appended to
        :attr:`picks`, and the stream shows the trial (:attr:`source`) while it runs.

        A child process, not a thread: the trial builds and frees a MuJoCo world with a renderer
        (swings of about 100 MB), and in this long-running process the freed pages crept up
        (about 0.16 MB per trial in threads); a child's memory goes back with it. Spawned, not
        forked: a fork would copy the stream's and the bus's threads' locks mid-use.

        The child sends what the trial's observer is told through a queue as it happens (the world,
        the picture as JPEG, every run of the arm at :data:`PLAYBACK_HZ`), and this thread plays it
        on the stream at the wall clock's pace between 10 ms holds of the bus arm: a queue rather
        than a recording returned at the end, because the trial simulates faster than real time
        (about 11 s of motion in 3-6 s), so the playback starts about a second in and the step
        lasts about the trial's simulated time instead of the computation plus the playback.
        Nothing is kept: each observation is dropped once shown, the picture with the world when
        the step ends.
        """
        import concurrent.futures as cf
        import multiprocessing
        import os

        from modman.pickplace.task import DEFAULT_CODES

        out: list[object] = []
        ctx = multiprocessing.get_context("spawn")
        feed: Any = ctx.Queue()
        stop: Any = ctx.Event()  # set when the demo stops: the trial ends at its next observation
        playback = TrialPlayback(self.source, DEFAULT_CODES, self._picks_run + 1)
        try:
            with cf.ProcessPoolExecutor(
                max_workers=1, mp_context=ctx, initializer=_child_init, initargs=(os.getpid(), feed, stop)
            ) as pool:
                future = pool.submit(_one_trial, self._picks_run)
                done_at: float | None = None
                while not self.cancelled:
                    playback.take(feed)
                    if future.done():
                        done_at = time.monotonic() if done_at is None else done_at
                        failed = future.exception() is not None  # the child died: nothing more comes
                        # the grace bounds the wait for the trial's last observations, not their
                        # playback: a child faster than the wall clock has queued seconds of runs
                        lost = not playback.complete and time.monotonic() - done_at > END_GRACE_S
                        if playback.finished or failed or lost:
                            break
                    if self._realtime:
                        self._hold(PLAYBACK_STEP_S)
                        playback.advance(time.monotonic())
                    else:
                        playback.advance(math.inf)  # unpaced: each run shown at its end
                        if not future.done():
                            cf.wait([future], timeout=0.05)
                if self.cancelled:
                    stop.set()
                while not future.done():  # cancelled: the child stops at the trial's next run
                    cf.wait([future], timeout=0.1)
                try:
                    result = future.result()
                    if result is not None:  # None: stopped
                        out.append(result)
                except Exception as exc:  # the child died or could not start: the demo goes on
                    out.append(f"the trial's process failed: {shown(exc, 200)}")
                except BaseException:  # e.g. a KeyboardInterrupt of the child's: stopped if cancelled
                    if not self.cancelled:
                        raise
        finally:
            playback.close()
            feed.close()
            feed.join_thread()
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


class TrialPlayback:
    """Plays a trial's observations (from its process, in order) on the stream's source.

    The observations are tuples, as the trial's process puts them on the queue:

    - ``("world", fixtures, objects)``: the cell, as :class:`~modman.stream.wire.Shape` tuples;
    - ``("image", data, width, height, caption)``: the annotated picture, JPEG bytes;
    - ``("motion", dt, q, poses)``: one run of the arm, ``q (T, n)`` every ``dt`` s, ``poses``
      ``{name: (T, 7) or (7,)}`` (x, y, z, qw, qx, qy, qz) of the object held and of the others;
    - ``("end",)``: the trial is over.

    ``advance(now)`` shows the sample of the current run due at wall time ``now`` (a run starts
    when it is reached, so a run that arrives late is played whole, from its start), and the world
    and picture as soon as the runs before them have been played; the first observation puts the
    trial's arm on the stream (at its home posture, zero), :meth:`close` the base's back.

    Args:
        source: The stream's source: its overlay shows the trial's arm, its world the cell.
        codes: The trial's arm.
        trial: The trial's number (for the picture's caption).

    Attributes:
        complete: The trial's last observation (its end) has been received: nothing more comes.
        finished: Everything received has been played, the end included.
    """

    def __init__(self, source: OverlaySource, codes: str, trial: int) -> None:
        self._source = source
        self._codes = codes
        self._trial = trial
        self._events: deque[tuple[Any, ...]] = deque()
        self._run: tuple[float, float, Array, Mapping[str, Array]] | None = None  # start, dt, q, poses
        self._shown = False
        self.finished = False
        self.complete = False

    def take(self, feed: Any) -> None:
        """Queue the observations waiting in ``feed`` (without blocking)."""
        while True:
            try:
                event = feed.get_nowait()
            except queue.Empty:
                return
            except (EOFError, OSError, ValueError):  # the child died mid-message: nothing more comes
                event = ("end",)
            self._events.append(event)
            if event[0] == "end":
                self.complete = True
                return

    def advance(self, now: float) -> None:
        """Show what is due at wall time ``now`` (``math.inf``: everything queued, at once)."""
        while True:
            if self._run is not None:
                start, dt, q, poses = self._run
                i = len(q) - 1 if now == math.inf else int((now - start) / dt)
                moving = {name: T for name, T in poses.items() if T.ndim == 2}
                if i < len(q) - 1:
                    self._source.set_q(q[i])
                    if moving:
                        self._source.world.set_poses({name: T[i] for name, T in moving.items()})
                    return
                self._source.set_q(q[-1])
                self._source.world.set_poses({name: T[-1] if T.ndim == 2 else T for name, T in poses.items()})
                self._run = None
            if not self._events:
                return
            event = self._events.popleft()
            kind = event[0]
            if kind == "end":
                self.finished = True
                self._events.clear()
                return
            if not self._shown:  # the trial's arm replaces the bus arm on the stream, at home
                self._source.show(self._codes)
                self._shown = True
            if kind == "world":
                self._source.world.set_world(event[1], event[2])
            elif kind == "image":
                _, data, width, height, caption = event
                self._source.world.set_image(
                    data, width=width, height=height, caption=f"Trial {self._trial}: {caption}"
                )
            elif kind == "motion":
                _, dt, q, poses = event
                self._run = (now, dt, q, poses)
                if now != math.inf:
                    start_poses = {name: T for name, T in poses.items() if T.ndim == 1}
                    self._source.world.set_poses(start_poses)  # the others' poses of this run

    def close(self) -> None:
        """The bus arm back on the stream, and no world."""
        self._source.release()
        self._source.world.clear()
        self._events.clear()
        self._run = None


_FEED: Any = None
"""In the trial's process: the queue its observations go to (set by :func:`_child_init`)."""
_STOP: Any = None
"""In the trial's process: set when the demo stops (the trial is abandoned)."""


class _StoppedError(Exception):
    """The demo stopped during the trial (raised by its observer, in the trial's process)."""


def _child_init(parent: int, feed: Any, stop: Any) -> None:
    """The trial's process: end with the demo, send observations to ``feed``, give up when
    ``stop`` is set."""
    from modman.design.executor import die_with_parent

    global _FEED, _STOP
    die_with_parent(parent)
    # Ctrl-C reaches the whole process group: the demo owns it and sets ``stop``, and the trial
    # ends at its next observation (a KeyboardInterrupt here would come back as the step's error)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the process may exit with observations unread (the demo was stopped mid-trial): exiting
    # must not wait for the parent to read them
    feed.cancel_join_thread()
    _FEED, _STOP = feed, stop


class _Sender:
    """The trial's observer in its process: each observation, made small, put on the queue.

    Runs are resampled to :data:`PLAYBACK_HZ` and poses written as ``(x, y, z, qw, qx, qy, qz)``;
    the picture is the annotated image as a 320 x 240 JPEG (:func:`modman.viz.pickplace.picture`).
    Each hook raises :class:`_StoppedError` once ``stop`` is set, which ends the trial.
    """

    def __init__(self, feed: Any, stop: Any) -> None:
        self._feed = feed
        self._stop = stop

    def _check(self) -> None:
        if self._stop is not None and self._stop.is_set():
            raise _StoppedError

    def world(self, workcell: Any, objects: tuple[Any, ...]) -> None:
        from modman.viz.pickplace import world_shapes

        self._check()
        self._feed.put(("world", *world_shapes(workcell, objects)))

    def image(self, image: Any, scan: Any) -> None:
        from modman.viz.pickplace import picture

        self._check()
        data, width, height = picture(image, scan)
        caption = "no table in view" if scan is None else f"{len(scan.detections)} object(s) detected"
        self._feed.put(("image", data, width, height, caption))

    def motion(self, period: float, q: Array, objects: Mapping[str, Array]) -> None:
        from modman import so3

        self._check()
        every = max(1, round(1.0 / (PLAYBACK_HZ * period)))
        idx = (
            np.r_[np.arange(0, len(q), every), len(q) - 1]
            if (len(q) - 1) % every
            else np.arange(0, len(q), every)
        )
        poses = {}
        for name, T in objects.items():
            TT = np.asarray(T)[idx] if np.ndim(T) == 3 else np.asarray(T)
            poses[name] = np.concatenate([TT[..., :3, 3], so3.to_quaternion(TT[..., :3, :3])], axis=-1)
        self._feed.put(("motion", every * period, np.ascontiguousarray(q[idx]), poses))

    def end(self) -> None:
        self._feed.put(("end",))


def _pick_summary(result: object) -> str:
    """One line for the demo's output: a trial's outcome."""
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
    result without its images, the error's line, or None when the demo stopped meanwhile."""
    from modman.pickplace.task import DEFAULT_CODES, run_trials

    sender = None if _FEED is None else _Sender(_FEED, _STOP)
    try:
        result = run_trials(build_model(DEFAULT_CODES), trials=1, seed=seed, observer=sender).trials[0]
    except ModmanError as exc:  # never expected: the demo goes on
        return str(exc)
    except _StoppedError:
        return None
    finally:
        if sender is not None:
            sender.end()
    return replace(result, image=None, scan=None)  # the pictures and what perception made of them
