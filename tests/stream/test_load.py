"""The stream under load: many idle clients and connect churn do not cost a good client a frame."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import time

import numpy as np

from modman import PAPER_6DOF
from modman.stream import ScriptedSource, StreamClient, StreamServer
from modman.stream.server import BACKLOG, DEFAULT_MAX_CLIENTS

IDLE = 64
RUN_S = 3.0


CHURN = """
import socket, sys, time
port, deadline, n = int(sys.argv[1]), time.monotonic() + float(sys.argv[2]), 0
while time.monotonic() < deadline and n < 3000:
    with socket.socket() as s:
        s.settimeout(1.0)
        try:
            s.connect(("127.0.0.1", port))
            n += 1
        except OSError:
            time.sleep(0.01)
print(n)
"""


def test_idle_and_garbage_sending_clients_and_churn_leave_a_good_client_every_frame() -> None:
    assert DEFAULT_MAX_CLIENTS >= 2 * IDLE and BACKLOG >= 64
    idle: list[socket.socket] = []
    with StreamServer(ScriptedSource(PAPER_6DOF), port=0, realtime=True) as server:
        try:
            garbage = np.random.default_rng(0).bytes(4096)
            for k in range(IDLE):  # connected, never reading; every eighth one sends garbage
                s = socket.socket()
                s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
                s.connect(("127.0.0.1", server.port))
                if k % 8 == 0:  # a huge length prefix, then noise: the server reads nothing of it
                    s.setblocking(False)
                    with contextlib.suppress(BlockingIOError):
                        s.send(b"\xff\xff\xff\xff" + garbage)
                idle.append(s)
            arrivals: list[float] = []
            with StreamClient(server.address, realtime=True) as client:
                assert client.wait_for_state(5.0) is not None
                client.on_state(lambda _state: arrivals.append(time.monotonic()))
                # connect churn from another process, as a misbehaving neighbour would
                churn = subprocess.run(
                    [sys.executable, "-c", CHURN, str(server.port), str(RUN_S)],
                    capture_output=True,
                    text=True,
                    timeout=RUN_S + 30,
                )
                stats = client.stats
            assert int(churn.stdout) > 50  # the churn really ran
            assert stats.lost == 0 and stats.connections == 1  # no frame dropped for it, no reconnect
            # the publisher runs under SCHED_FIFO as the stream commands ask (root here and in CI);
            # where that is refused, other processes may delay a tick past its period
            assert stats.skipped_ticks <= (0.01 if server.realtime_refused is None else 0.05) * len(arrivals)
            period_ms = np.diff(arrivals) * 1e3
            assert len(arrivals) >= 0.8 * RUN_S * 100, len(arrivals)
            # the strict 10 +/- 2 ms p99 is measured by `modman stream-check` (docs/demo.md); this
            # bound only says that nothing blocked the schedule for whole periods
            assert np.percentile(period_ms, 99) < 40.0, np.percentile(period_ms, 99)
        finally:
            for s in idle:
                s.close()


def test_a_full_server_makes_room_by_dropping_a_stalled_client() -> None:
    with StreamServer(
        ScriptedSource(PAPER_6DOF), port=0, rate_hz=500.0, max_clients=2, max_pending_bytes=2048
    ) as server:
        lazy = socket.socket()
        lazy.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
        lazy.connect(("127.0.0.1", server.port))
        try:
            with StreamClient(server.address) as first:
                assert first.wait_for_state(5.0) is not None
                deadline = time.monotonic() + 10.0
                while server.stats.frames_dropped == 0 and time.monotonic() < deadline:
                    time.sleep(0.02)  # until the lazy client has stalled
                assert server.stats.frames_dropped > 0
                time.sleep(0.1)
                with StreamClient(server.address) as second:  # the server is full: lazy makes room
                    assert second.wait_for_state(5.0) is not None
                    assert first.wait_for_state(5.0) is not None and first.stats.lost == 0
        finally:
            lazy.close()
