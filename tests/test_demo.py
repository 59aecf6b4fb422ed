"""``modman demo``: the story on the simulated ModMan, and the whole system in processes.

The story tests run it unpaced (as fast as the simulator goes). The system tests start
``modman demo --quick`` (the short story: 7 DOF about 5 s after the start) on free ports, with its
viewer process, follow its stream from here and stop it.
"""

from __future__ import annotations

import os
import queue
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from modman.errors import ConfigurationError

pytest.importorskip("mujoco")
pytest.importorskip("viser")
pytestmark = pytest.mark.timeout(120)


def test_the_story_loops_through_the_hot_plug_and_keeps_the_lines_straight() -> None:
    from modman.demo import Pace, Story
    from modman.demo.story import LINE6_DIRECTION, LINE7_DIRECTION, Q6_LINE, Q7_LINE

    notes: list[str] = []
    story = Story(pace=Pace.quick(), realtime=False, on_note=notes.append)
    label: list[str] = [""]
    lines: dict[str, list[tuple[object, np.ndarray]]] = {}
    wait = story.bus.wait

    def recording_wait() -> None:  # the true joint angles of every cycle of the Cartesian lines
        wait()
        if "Cartesian" in label[0]:
            lines.setdefault(label[0], []).append((story.bus.model, story.bus.hardware.q_true.copy()))

    story.bus.wait = recording_wait  # type: ignore[method-assign]
    codes: list[str] = []
    started = story.run(
        loops=2, on_step=lambda k, step: (label.__setitem__(0, step.label), codes.append(story.master.codes))
    )
    assert started == 2 * len(story.steps()) and story.failures == [] and story.master.fault is None
    events = [(e.kind, e.codes) for e in story.master.events if e.kind != "scan"]
    plug = [
        ("detached", "00010-21114"),
        ("attached", "00010-21114-11111"),
        ("attached", PAPER_7DOF),  # the model rebuilt live from the new codes
        ("detached", "00010-21114-11111"),
        ("detached", "00010-21114"),
        ("attached", PAPER_6DOF),
    ]
    assert events == plug + plug  # two loops, the same story
    assert codes[6] == PAPER_7DOF and story.master.codes == PAPER_6DOF  # as each step starts
    # the pick-and-place step of each loop: one trial each, its outcome reported in one line
    assert len(story.picks) == 2 and all(getattr(r, "success", False) for r in story.picks), story.picks
    assert all(getattr(r, "image", 0) is None and getattr(r, "scan", 0) is None for r in story.picks)
    assert len(notes) == 2 and all(n.startswith("pick-and-place: done: detected within") for n in notes), (
        notes
    )
    # the Cartesian lines under PID: the tool stays on the straight line, its orientation constant
    assert len(lines) == 2
    for rows in lines.values():
        model = rows[0][0]
        q = np.array([r[1] for r in rows])
        start, direction = (Q6_LINE, LINE6_DIRECTION) if q.shape[1] == 6 else (Q7_LINE, LINE7_DIRECTION)
        T0 = forward_kinematics(model, start)[0]  # type: ignore[arg-type]
        T = forward_kinematics(model, q)[:, 0]  # type: ignore[arg-type]
        p = T[:, :3, 3] - T0[:3, 3]
        along = p @ direction
        off_line = np.linalg.norm(p - along[:, None] * direction, axis=1)
        R = np.einsum("ji,tjk->tik", T0[:3, :3], T[:, :3, :3])
        angle = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1))
        assert along.max() > 0.95 * story.pace.line_length  # it went the whole way (and back)
        assert off_line.max() < 2e-3 and angle.max() < 5e-3  # measured: 1.0 mm, 2 mrad


def test_the_story_stops_at_once_when_cancelled() -> None:
    from modman.demo import Story

    cancel = threading.Event()
    story = Story(realtime=True, cancel=cancel)
    timer = threading.Timer(0.5, cancel.set)
    timer.start()
    t0 = time.monotonic()
    started = story.run()
    timer.join()
    assert started == 1 and time.monotonic() - t0 < 1.0  # mid-move, at the next cycle
    assert story.failures == []


def test_pace_is_validated() -> None:
    from modman.demo import Pace

    with pytest.raises(ConfigurationError, match="hold"):
        Pace(hold=0.0)
    with pytest.raises(ConfigurationError, match="line_speed"):
        Pace(line_speed=float("nan"))


class DemoProcess:
    """``modman demo`` as a child process, its output lines collected by a thread."""

    def __init__(self, *args: str) -> None:
        cmd = [sys.executable, "-c", "from modman.cli import main; main()", "demo", "--quick"]
        cmd += ["--port", "0", "--stream-port", "0", *args]
        self.proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
        self.lines: list[str] = []
        self._new: queue.Queue[str] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())
            self._new.put(line.rstrip())

    def wait_line(self, pattern: str, timeout: float) -> re.Match[str]:
        deadline = time.monotonic() + timeout
        for line in list(self.lines):
            if m := re.search(pattern, line):
                return m
        while time.monotonic() < deadline:
            try:
                line = self._new.get(timeout=0.1)
            except queue.Empty:
                if self.proc.poll() is not None and self._new.empty():
                    break
                continue
            if m := re.search(pattern, line):
                return m
        raise AssertionError(f"no line matching {pattern!r}; output:\n" + "\n".join(self.lines))

    def finish(self, timeout: float) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait(timeout=10)
            self._reader.join(timeout=5)
            if self.proc.stdout is not None:
                self.proc.stdout.close()
        return code


@contextmanager
def demo(*args: str) -> Iterator[DemoProcess]:
    d = DemoProcess(*args)
    try:
        yield d
    finally:
        if d.proc.poll() is None:
            d.proc.kill()
            d.proc.wait(timeout=10)


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def closed(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) != 0


@pytest.mark.slow
def test_demo_runs_the_story_over_the_stream_and_exits_after_its_duration() -> None:
    from modman.stream import StreamClient

    with demo("--duration", "7") as d:
        port = int(d.wait_line(r"stream on 127\.0\.0\.1:(\d+)", 60).group(1))
        seen: list[tuple[str, int, bool]] = []
        with StreamClient(f"127.0.0.1:{port}") as client:
            client.on_state(lambda s: seen.append((s.codes, len(s.q), s.q_ref is not None)))
            viewer = d.wait_line(r"viewer at (http://127\.0\.0\.1:\d+) \(pid (\d+)\)", 60)
            d.wait_line(r"model rebuilt", 30)
            assert client.wait_for_state(30, lambda s: s.codes == PAPER_7DOF) is not None
            code = d.finish(timeout=40)
        stats = client.stats
    assert code == 0, "\n".join(d.lines)
    out = "\n".join(d.lines)
    # the story's steps, printed as they start, in order
    steps = [
        "6-DOF right arm: trapezoidal joint move",
        "6-DOF: Cartesian line",
        "unplug the arm below the large 2-DOF module",
        "plug the 1-DOF module 111",
        "plug the arm back onto the 1-DOF module -> 7 DOF",
        "7-DOF arm: trapezoidal joint move",
    ]
    positions = [out.index(s) for s in steps]
    assert positions == sorted(positions)
    assert f"model {PAPER_7DOF} (7 DOF)" in out and "viewer exited with status 0" in out
    # joint frames of both topologies arrived, with the reference for the tracking error
    codes = [c for c, _, _ in seen]
    assert codes[0] == PAPER_6DOF and PAPER_7DOF in codes
    dof = {c: build_model(c).dof for c in set(codes)}  # 6, 2, 3, 7: the hot plug's topologies
    assert all(n == dof[c] for c, n, _ in seen) and dof[PAPER_7DOF] == 7
    assert sum(c == PAPER_6DOF for c in codes) > 100 and all(ref for _, _, ref in seen)
    assert stats.lost == 0 and stats.dropped == 0
    # everything stopped: the viewer process was reaped, the sockets are closed
    assert gone(int(viewer.group(2)))
    assert closed(port) and closed(int(viewer.group(1).rsplit(":", 1)[1]))


@pytest.mark.slow
def test_ctrl_c_stops_everything_cleanly() -> None:
    with demo() as d:
        port = int(d.wait_line(r"stream on 127\.0\.0\.1:(\d+)", 60).group(1))
        viewer_pid = int(d.wait_line(r"viewer at http://\S+ \(pid (\d+)\)", 60).group(1))
        d.wait_line(r"\] 6-DOF: Cartesian line", 30)  # mid-story, a motion running
        d.proc.send_signal(signal.SIGINT)
        code = d.finish(timeout=20)
    assert code == 0, "\n".join(d.lines)
    assert re.search(r"stopped after [23] steps", "\n".join(d.lines))
    assert gone(viewer_pid) and closed(port)


def test_pace_values_are_positive_numbers_not_bools() -> None:
    from modman.demo import Pace

    assert Pace(hold=np.float32(0.5)).hold == 0.5
    for bad in (0, -1.0, True, "1", float("nan")):
        with pytest.raises(ConfigurationError, match="pace hold must be a positive number"):
            Pace(hold=bad)  # type: ignore[arg-type]
