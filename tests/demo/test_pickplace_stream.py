"""The demo's pick-and-place step on the stream: the trial's arm, its world and the camera's
picture reach a stream client while the step runs, and the bus arm and an empty world after it."""

from __future__ import annotations

import io
import queue
import threading
import time

import numpy as np
import pytest

from modman import PAPER_6DOF, so3
from modman.stream import ManualSource, OverlaySource, StreamClient, StreamServer
from modman.stream.wire import Shape

pytest.importorskip("mujoco")
pytestmark = pytest.mark.timeout(120)

TRIAL_CODES = "00010-21114-00212-22214-00512-23112-00401"
TABLE = Shape(
    "table", "box", (0.75, 1.2, 0.05), (0.6, -0.15, -0.025, 1.0, 0.0, 0.0, 0.0), (0.6, 0.5, 0.4, 1.0)
)
BOX = Shape(
    "object0", "box", (0.05, 0.03, 0.04), (0.62, 0.05, 0.02, 1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 1.0)
)
JPEG = b"\xff\xd8\xff\xe0" + b"\x00" * 64


def _feed(*events: tuple[object, ...]) -> queue.Queue[tuple[object, ...]]:
    feed: queue.Queue[tuple[object, ...]] = queue.Queue()
    for e in events:
        feed.put(e)
    return feed


def test_the_playback_shows_the_trial_at_the_wall_clocks_pace_then_the_bus_arm_again() -> None:
    from modman.demo.story import TrialPlayback

    base = ManualSource(PAPER_6DOF)
    source = OverlaySource(base)
    q = np.linspace(0.0, 1.0, 11)[:, None] * np.arange(1, 7)  # 11 samples, 10 ms apart
    held = np.zeros((11, 7))
    held[:, 2] = np.linspace(0.02, 0.12, 11)  # lifted 10 cm
    held[:, 3] = 1.0
    play = TrialPlayback(source, TRIAL_CODES, 3)
    play.take(_feed(("world", (TABLE,), (BOX,)), ("motion", 0.01, q, {"object0": held})))
    assert not play.complete
    play.take(_feed(("image", JPEG, 4, 3, "1 object(s) detected"), ("end",)))
    assert play.complete and not play.finished  # all received, nothing played yet
    assert source.snapshot().codes == PAPER_6DOF and source.world.version == 0  # nothing yet
    t0 = 100.0
    play.advance(t0)  # the world, then the run's first sample
    snap, world = source.snapshot(), source.world.snapshot()
    assert snap.codes == TRIAL_CODES and np.allclose(snap.q, q[0])
    assert world.world.fixtures == (TABLE,) and world.world.objects == (BOX,) and world.image is None
    play.advance(t0 + 0.055)  # 55 ms in: sample 5
    assert np.allclose(source.snapshot().q, q[5])
    assert source.world.snapshot().objects is not None
    np.testing.assert_allclose(dict(source.world.snapshot().objects.poses)["object0"], held[5])  # type: ignore[union-attr]
    assert not play.finished
    play.advance(t0 + 0.2)  # the run is over: its last sample, then the picture and the end
    assert np.allclose(source.snapshot().q, q[-1]) and play.finished
    image = source.world.snapshot().image
    assert image is not None and image.data == JPEG and image.caption == "Trial 3: 1 object(s) detected"
    play.close()
    assert source.snapshot().codes == PAPER_6DOF and source.world.snapshot().world.empty


def test_the_demos_pick_and_place_step_reaches_a_stream_client() -> None:
    from PIL import Image

    from modman.demo import Pace, Story

    notes: list[str] = []
    story = Story(pace=Pace.quick(), realtime=True, on_note=notes.append)
    [step] = [s for s in story.steps() if s.label.startswith("pick-and-place")]
    seen: dict[str, list[object]] = {"codes": [], "worlds": [], "images": [], "poses": []}
    stop = threading.Event()
    with StreamServer(story.source, port=0) as server, StreamClient(server.address) as client:
        assert client.wait_for_state(5.0) is not None

        def watch() -> None:
            while not stop.is_set():
                state, world = client.state, client.world
                if state is not None and (not seen["codes"] or seen["codes"][-1] != state.codes):
                    seen["codes"].append(state.codes)
                if world is not None:
                    for key, value in (
                        ("worlds", world.world),
                        ("images", world.image),
                        ("poses", world.poses),
                    ):
                        if value is not None and (not seen[key] or seen[key][-1] is not value):
                            seen[key].append(value)
                time.sleep(0.005)

        watcher = threading.Thread(target=watch, name="test-watch", daemon=True)
        watcher.start()
        t0 = time.monotonic()
        step.run()
        took = time.monotonic() - t0
        time.sleep(0.2)
        stop.set()
        watcher.join()
    assert len(story.picks) == 1 and getattr(story.picks[0], "success", False), story.picks
    trial = story.picks[0]
    # the stream showed the trial's arm, then the bus arm again
    assert seen["codes"] == [PAPER_6DOF, TRIAL_CODES, PAPER_6DOF]
    # its world: the default cell's six boxes and the trial's objects; then no world
    first, last = seen["worlds"][0], seen["worlds"][-1]
    assert [s.name for s in first.fixtures][:2] == ["table", "tray"]  # type: ignore[attr-defined]
    assert len(first.fixtures) == 6 and len(first.objects) == len(trial.objects)  # type: ignore[attr-defined]
    assert last.empty  # type: ignore[attr-defined]
    # the objects at their true start poses (the trial's ground truth, not what was sent)
    for shape, spec in zip(first.objects, trial.objects, strict=True):  # type: ignore[attr-defined]
        np.testing.assert_allclose(shape.pose[:2], spec.xy, atol=1e-12)
        c, s = np.cos(spec.yaw), np.sin(spec.yaw)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # standing, turned by its yaw
        np.testing.assert_allclose(so3.from_quaternion(np.array(shape.pose[3:])), Rz, atol=1e-12)
    # the picture: one 320 x 240 JPEG with its caption
    assert len(seen["images"]) == 1
    image = seen["images"][0]
    with Image.open(io.BytesIO(image.data)) as pic:  # type: ignore[attr-defined]
        assert pic.format == "JPEG" and pic.size == (image.width, image.height) == (320, 240)  # type: ignore[attr-defined]
    assert image.caption.startswith("Trial 1: ") and "detected" in image.caption  # type: ignore[attr-defined]
    # the object carried: its last pose sent is where the trial scored it, inside the tray
    from modman.pickplace.world import DEFAULT_SCENE, Workcell

    final = [p for p in seen["poses"] if p]
    assert len(final) > 50  # moved while carried, at up to the stream's rate
    cell = Workcell.of(DEFAULT_SCENE)
    assert any(cell.in_tray(np.array(pose[:3])) for pose in final[-1].values())  # type: ignore[attr-defined]
    # paced to the wall clock: the step lasts at least the trial's simulated time
    assert took >= trial.sim_time_s and notes and notes[0].startswith("pick-and-place: done")
