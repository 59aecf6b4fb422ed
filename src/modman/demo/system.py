"""The whole demo: simulated ModMan (slaves, master, physics, PID), stream server, viewer process.

:class:`Demo` starts, in this order, the simulated bus and its master with the story
(:class:`~modman.demo.story.Story`), the stream server publishing the story's source at 100 Hz
(the master's joints and codes; during the pick-and-place step the trial's arm, its world and the
wrist camera's picture), and the viewer in its own process following the stream; then it runs
the story paced to the wall clock on the calling thread until the stop event is set (Ctrl-C) or
the duration has passed, and shuts everything down: the story ends at the next 1 kHz cycle, the
stream server closes its sockets and joins its threads, the viewer process is terminated and
reaped.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from modman.bus import BusEvent
from modman.demo.story import Pace, Story
from modman.demo.viewer_process import ViewerProcess

__all__ = ["Demo", "DemoReport"]

_ANY_ADDRESS = ("", "0.0.0.0", "::")


@dataclass(frozen=True, slots=True)
class DemoReport:
    """How a demo run went.

    Attributes:
        steps: Story steps started.
        seconds: Wall seconds the story ran.
        frames_sent: Stream frames sent to all clients.
        frames_dropped: Stream frames dropped for slow clients.
        skipped_ticks: Stream ticks the publisher missed.
        clients: Stream connections since the start.
        viewer_exit: The viewer process's exit status (``None`` without a viewer).
        failures: Motions that failed (never expected; each was reset and the story went on).
    """

    steps: int
    seconds: float
    frames_sent: int
    frames_dropped: int
    skipped_ticks: int
    clients: int
    viewer_exit: int | None
    failures: tuple[str, ...]

    @property
    def clean(self) -> bool:
        """Every part stopped as asked and no motion failed."""
        return self.viewer_exit in (None, 0) and not self.failures


class Demo:
    """The simulated ModMan, streamed to the browser viewer, running the paper's story.

    Args:
        pace: Timing of the story (:meth:`Pace.quick` for the short one).
        host: Address the web page and the stream bind (127.0.0.1 unless asked otherwise).
        port: Web page port (0: any free one).
        stream_port: Stream server port (0: any free one).
        viewer: Start the viewer process (False: the stream only, e.g. to follow it yourself).
        seed: Seed of the simulated encoder noise.
        realtime: Run the stream's publisher thread under SCHED_FIFO when permitted (steadier
            frame periods on a busy machine; see :class:`~modman.stream.StreamServer`).
        out: Where progress lines go (one call per line).
    """

    def __init__(
        self,
        *,
        pace: Pace | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        stream_port: int = 5800,
        viewer: bool = True,
        seed: int = 0,
        realtime: bool = False,
        out: Callable[[str], None] = print,
    ) -> None:
        self.pace = pace or Pace()
        self.host = host
        self.port = port
        self.stream_port = stream_port
        self.viewer = viewer
        self.seed = seed
        self.realtime = realtime
        self._out = out
        self._t0 = time.monotonic()

    def run(self, stop: threading.Event, *, duration: float | None = None) -> DemoReport:
        """Run until ``stop`` is set or ``duration`` seconds of story have passed.

        Raises:
            ModmanError: The stream cannot listen on its port, or the viewer does not start.
        """
        from modman.stream import StreamServer

        out = self._out
        story = Story(
            pace=self.pace,
            seed=self.seed,
            realtime=True,
            cancel=stop,
            on_event=self._event,
            on_note=lambda text: out(f"[{time.monotonic() - self._t0:7.1f} s]   {text}"),
        )
        out(
            f"modman demo: simulated ModMan, {len(story.bus.connected())} slaves, master at "
            f"{1 / story.bus.period:g} Hz (PID, MuJoCo physics); model {story.master.codes}"
        )
        viewer: ViewerProcess | None = None
        timer: threading.Timer | None = None
        steps, started, seconds = 0, time.monotonic(), 0.0
        server = StreamServer(story.source, host=self.host, port=self.stream_port, realtime=self.realtime)
        with server:
            try:
                rt = f", real-time priority {server.realtime_refused or 'granted'}" if self.realtime else ""
                out(f"modman demo: stream on {server.host}:{server.port} at 100 Hz{rt}")
                if self.viewer:
                    connect_host = "127.0.0.1" if server.host in _ANY_ADDRESS else server.host
                    viewer = ViewerProcess(
                        connect=f"{connect_host}:{server.port}", host=self.host, port=self.port, out=out
                    )
                    url = viewer.start()
                    moved = (
                        f" (port {self.port} was taken)"
                        if self.port and not url.endswith(f":{self.port}")
                        else ""
                    )
                    out(f"modman demo: viewer at {url}{moved} (pid {viewer.pid}); open it in a browser")
                out(
                    "modman demo: running the story"
                    + (f" for {duration:g} s" if duration else "; Ctrl-C stops")
                )
                if duration is not None:
                    timer = threading.Timer(duration, stop.set)
                    timer.name = "modman-demo-timer"
                    timer.daemon = True
                    timer.start()
                started = self._t0 = time.monotonic()
                steps = story.run(
                    on_step=lambda k, step: out(f"[{time.monotonic() - self._t0:7.1f} s] {step.label}")
                )
                seconds = time.monotonic() - started
            finally:
                if timer is not None:
                    timer.cancel()
                    timer.join()
                viewer_exit = viewer.stop() if viewer is not None else None
            stats = server.stats
        report = DemoReport(
            steps=steps,
            seconds=seconds,
            frames_sent=stats.frames_sent,
            frames_dropped=stats.frames_dropped,
            skipped_ticks=stats.skipped_ticks,
            clients=stats.clients_total,
            viewer_exit=viewer_exit,
            failures=tuple(story.failures),
        )
        viewer_note = "" if viewer_exit is None else f"; viewer exited with status {viewer_exit}"
        out(
            f"modman demo: stopped after {report.steps} steps in {report.seconds:.1f} s; stream: "
            f"{report.frames_sent} frames, {report.clients} connections, {report.frames_dropped} dropped, "
            f"{report.skipped_ticks} ticks skipped{viewer_note}"
        )
        for failure in report.failures:
            out(f"modman demo: a motion failed and was reset: {failure}")
        return report

    def _event(self, event: BusEvent) -> None:
        if event.kind != "scan":
            self._out(f"{'':11}master: {event.message}")
