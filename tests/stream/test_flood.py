"""A server that floods topology changes cannot pin the client: model builds are rate limited."""

from __future__ import annotations

import resource
import socket
import time

from modman import PAPER_6DOF, build_model
from modman.stream import StreamClient
from modman.stream.client import REBUILD_DUTY
from modman.stream.wire import Joints, Topology, encode

CHAIN = "00010-" + "-".join(["00211"] * 80) + "-00101"  # 80 link modules
REDRAW_S = 0.03  # what a viewer spends redrawing a new robot (its on_model callback)


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def test_a_topology_every_10_ms_costs_a_fraction_of_a_core_and_the_newest_wins() -> None:
    assert build_model(CHAIN).dof == 0
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    listener.settimeout(10.0)
    with StreamClient(("127.0.0.1", listener.getsockname()[1]), stale_after_s=60.0) as client:

        @client.on_model
        def redraw(_model: object) -> None:  # busy, as a scene rebuild is
            end = time.thread_time() + REDRAW_S
            while time.thread_time() < end:
                pass

        conn, _ = listener.accept()
        try:
            seq, start_cpu, start = 0, _cpu(), time.monotonic()
            version = 0
            while time.monotonic() - start < 2.0:  # a new (large) topology every 10 ms
                version += 1
                codes = CHAIN if version % 2 else CHAIN.replace("-00101", "-00211-00101")
                conn.sendall(encode(Topology(seq, 0.0, version, codes, 0)))
                seq += 1
                time.sleep(0.01)
            cpu = (_cpu() - start_cpu) / (time.monotonic() - start)
            built = client.stats.models
            # then the flood stops: the newest topology gets its model, and its joints go through
            conn.sendall(encode(Topology(seq, 0.0, version + 1, PAPER_6DOF, 6)))
            deadline = time.monotonic() + 10.0
            state = None
            while time.monotonic() < deadline:
                conn.sendall(encode(Joints(seq + 1, 0.0, version + 1, 0, 0.0, (0.1, 0, 0, 0, 0, 0))))
                seq += 1
                state = client.wait_for_state(0.05)
                if state is not None and state.topology == version + 1:
                    break
            assert state is not None and state.topology == version + 1 and state.codes == PAPER_6DOF
        finally:
            conn.close()
            listener.close()
    # unlimited, every change would be built and redrawn (3 s of work in 2 s: a core pinned)
    assert version > 50 and built <= 2.0 * REBUILD_DUTY / REDRAW_S + 3, (version, built)
    assert cpu < REBUILD_DUTY + 0.25, cpu  # the builds' share, plus decoding and the sender's own work
