"""A hostile server: fuzzed frames never crash the client, which keeps its last good state."""

from __future__ import annotations

import json
import socket
import struct
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF
from modman.stream import StreamClient
from modman.stream.wire import Hello, Joints, Topology, encode

TIMEOUT = 5.0
LAST = 2**63 - 1  # the largest seq on the wire: the closing frames always come after the fuzz


def framed(payload: bytes) -> bytes:
    return struct.pack("!I", len(payload)) + payload


small_ints = st.integers(0, 2**62)
numbers = st.floats(allow_nan=False, allow_infinity=False) | st.integers(-(2**70), 2**70)
plausible = st.fixed_dictionaries(
    {
        "v": st.sampled_from([1, 1, 1, 2, 0, "1"]),
        "type": st.sampled_from(["joints", "joints", "topology", "hello", "bogus"]),
        "seq": small_ints,
        "stamp": numbers,
    },
    optional={
        "topology": small_ints | st.just(-1) | st.text(max_size=3),
        "tick": small_ints,
        "t": numbers | st.none(),
        "q": st.lists(numbers | st.text(max_size=2) | st.none(), max_size=9),
        "q_ref": st.lists(numbers, max_size=9),
        "codes": st.sampled_from(["00010", "00010-99914-00101", "garbage", "", PAPER_6DOF, "00010-21114"])
        | st.text(max_size=40),
        "dof": st.integers(-3, 300),
        "server": st.text(max_size=10) | st.integers(),
        "rate_hz": numbers,
    },
)
# (bytes, keeps framing intact)
items = st.one_of(
    plausible.map(lambda d: (framed(json.dumps(d).encode()), True)),
    st.binary(min_size=1, max_size=200).map(lambda b: (framed(b), True)),
    st.recursive(st.integers() | st.text(max_size=5), lambda x: st.lists(x, max_size=4), max_leaves=10).map(
        lambda d: (framed(json.dumps(d).encode()), True)
    ),
    st.binary(max_size=50).map(lambda b: (b, False)),
    st.sampled_from([0, 65537, 2**32 - 1]).map(lambda n: (struct.pack("!I", n), False)),
)


class HostileServer:
    """A listening socket whose connections the test writes raw bytes to."""

    def __init__(self) -> None:
        self.listener = socket.socket()
        self.listener.bind(("127.0.0.1", 0))
        self.listener.listen(4)
        self.listener.settimeout(TIMEOUT)
        self.port = self.listener.getsockname()[1]

    def accept(self) -> socket.socket:
        conn, _ = self.listener.accept()
        conn.settimeout(TIMEOUT)
        return conn


@pytest.fixture(scope="module")
def hostile() -> Iterator[tuple[HostileServer, StreamClient]]:
    server = HostileServer()
    client = StreamClient(
        ("127.0.0.1", server.port), reconnect_min_s=0.01, reconnect_max_s=0.05, stale_after_s=60.0
    ).start()
    try:
        yield server, client
    finally:
        client.close()
        server.listener.close()


def _good(seq: int, topology: int, marker: float) -> bytes:
    return encode(Topology(seq, 0.0, topology, PAPER_6DOF, 6)) + encode(
        Joints(seq + 1, 0.0, topology, 0, 0.0, (marker, 0, 0, 0, 0, 0))
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(fuzz=st.lists(items, min_size=1, max_size=12), marker=st.floats(-3, 3))
def test_fuzzed_frames_never_crash_the_client(
    hostile: tuple[HostileServer, StreamClient], fuzz: list[tuple[bytes, bool]], marker: float
) -> None:
    server, client = hostile
    conn = server.accept()  # the client (re)connects: it is alive
    try:
        conn.sendall(encode(Hello(0, 0.0, "hostile", 100.0)) + _good(1, 2**62 + 1, -99.0))
        assert client.wait_for_state(TIMEOUT, lambda s: s.q[0] == -99.0) is not None
        data = b"".join(chunk for chunk, _ in fuzz)
        intact = all(ok for _, ok in fuzz)
        try:
            conn.sendall(data + _good(LAST - 1, 2**62 + 2, marker))
        except OSError:
            assert not intact  # only a corrupt length prefix makes the client hang up
        state = client.wait_for_state(TIMEOUT if intact else 0.05, lambda s: s.q[0] == marker)
        if intact:
            assert state is not None, client.stats.last_error  # everything in between was dropped
        current: Any = client.state
        assert current is not None and current.model.dof == len(current.q) == 6
        assert np.isfinite(current.q).all()
    finally:
        conn.close()


def test_the_client_survived_the_fuzzing(hostile: tuple[HostileServer, StreamClient]) -> None:
    server, client = hostile
    conn = server.accept()
    try:
        conn.sendall(_good(0, 5, 1.25))
        assert client.wait_for_state(TIMEOUT, lambda s: s.q[0] == 1.25) is not None
        assert client.stats.dropped > 0 and client.stats.connections > 40
    finally:
        conn.close()
