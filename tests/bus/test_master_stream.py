"""The master as a live stream source: a client receives joint readings and the reference (q_ref)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from modman import PAPER_6DOF
from modman.bus import Master, SimulatedBus
from modman.planning import plan_joint_move
from modman.stream import StreamClient, StreamServer
from modman.stream.client import StreamState

pytest.importorskip("mujoco")
Q_GOAL = np.array([0.4, 0.7, -0.3, 1.1, 0.2, 0.6])


def test_a_stream_client_receives_the_masters_reference() -> None:
    bus = SimulatedBus.from_codes(PAPER_6DOF, seed=0)
    master = Master(bus)
    start = np.clip(master.q, master.model.lower, master.model.upper)  # where move_to starts
    move = plan_joint_move(start, Q_GOAL, model=master.model)
    states: list[StreamState] = []
    with StreamServer(master, port=0) as server, StreamClient(server.address) as client:
        client.on_state(states.append)
        assert client.wait_for_state(timeout=5.0) is not None
        runner = threading.Thread(target=lambda: master.move_to(Q_GOAL, settle=0.1, realtime=True))
        t_start = master.time()
        runner.start()
        runner.join(timeout=30.0)
        assert not runner.is_alive()
        deadline = time.monotonic() + 2.0  # the frames of the last cycles
        while time.monotonic() < deadline and (not states or states[-1].t < master.time() - 0.02):
            time.sleep(0.01)
    assert not [t.name for t in threading.enumerate() if t.name.startswith("modman-stream")]
    moving = [s for s in states if s.q_ref is not None and 0.0 < s.t - t_start < move.duration]
    assert len(moving) > 0.5 * move.duration * 100  # most of the 100 Hz frames of the move
    for s in moving:
        assert s.q_ref is not None
        q_plan = move.sample(np.array([s.t - t_start]))[0][0]
        if s.t - t_start < 0.05:
            # the fresh controller's reference starts at its first reading, which differs from the
            # one the move was planned from by the encoder noise; it joins the plan within cycles
            np.testing.assert_allclose(s.q_ref, q_plan, rtol=0.0, atol=1e-4)
        else:  # then the reference of a planned move is the plan, bit for bit (JSON round-trips)
            np.testing.assert_array_equal(s.q_ref, q_plan)
    error = np.array([s.q_ref - s.q for s in moving])  # type: ignore[operator]
    assert 1e-3 < np.abs(error).max() < 0.1  # the PID's lag while moving (61 mrad), what the viewer plots
    last = states[-1]
    assert last.q_ref is not None and np.abs(last.q_ref - Q_GOAL).max() < 1e-12
