"""Server and client over localhost: round trip, no loss or reordering, reconnects, bad sources."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.errors import ConfigurationError, ModmanError
from modman.stream import ManualSource, ScriptedSource, Snapshot, StreamClient, StreamServer, parse_address
from modman.stream.client import format_address

TIMEOUT = 5.0


def test_frames_round_trip_exactly() -> None:
    source = ManualSource(PAPER_6DOF)
    q = np.array([0.1, -0.2, 1.0 / 3.0, 1e-17, -3.0, 2.0**-40])
    source.set_q(q, q_ref=q + 0.01)
    with StreamServer(source, port=0) as server, StreamClient(server.address) as client:
        state = client.wait_for_state(TIMEOUT)
        assert state is not None
        np.testing.assert_array_equal(state.q, q)  # JSON floats are exact (repr round trip)
        assert state.q_ref is not None
        np.testing.assert_array_equal(state.q_ref, q + 0.01)
        assert state.codes == PAPER_6DOF and state.model.dof == 6
        assert 0 <= state.received - state.stamp < 1.0
        assert not state.q.flags.writeable
        assert client.stats.server is not None and client.stats.server.startswith("modman ")
        assert server.stats.clients == 1


def test_no_frame_lost_or_reordered_across_topology_changes() -> None:
    source = ScriptedSource([PAPER_6DOF, PAPER_7DOF], switch_every_s=0.3)
    seqs: list[int] = []
    ticks: list[int] = []
    dofs: list[int] = []
    with StreamServer(source, port=0) as server, StreamClient(server.address) as client:

        @client.on_state
        def record(state: object) -> None:
            seqs.append(state.seq)  # type: ignore[attr-defined]
            ticks.append(state.tick)  # type: ignore[attr-defined]
            dofs.append(state.model.dof)  # type: ignore[attr-defined]

        assert client.wait_for_state(TIMEOUT, lambda s: s.seq > 150) is not None
        stats = client.stats
    assert stats.lost == 0 and stats.dropped == 0 and stats.connections == 1
    assert np.all(np.diff(seqs) >= 1) and np.all(np.diff(ticks) >= 1)
    # seq gaps between joints frames are exactly the topology frames sent in between
    gaps = np.diff(seqs) - 1
    changes = np.diff(dofs) != 0
    assert np.all(gaps[changes] == 1) and np.all(gaps[~changes] == 0)
    assert changes.sum() >= 2 and set(dofs) == {6, 7}
    assert stats.models == changes.sum() + 1
    assert stats.skipped_ticks == sum(np.diff(ticks) - 1)


def test_client_reconnects_after_the_server_restarts() -> None:
    first = StreamServer(ManualSource(PAPER_6DOF), port=0).start()
    port = first.port
    models: list[int] = []
    with StreamClient(("127.0.0.1", port), reconnect_max_s=0.2) as client:
        client.on_model(lambda m: models.append(m.dof))
        assert client.wait_for_state(TIMEOUT) is not None
        first.stop()
        deadline = time.monotonic() + TIMEOUT
        while client.connected and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not client.connected
        assert client.state is not None and client.state.model.dof == 6  # last good state kept
        second = StreamServer(ManualSource(PAPER_7DOF), port=port).start()
        try:
            state = client.wait_for_state(TIMEOUT, lambda s: s.model.dof == 7)
        finally:
            second.stop()
        assert state is not None and state.codes == PAPER_7DOF
        assert client.stats.connections == 2 and models == [6, 7]


def test_invalid_codes_keep_the_last_good_model() -> None:
    class Source:
        def __init__(self) -> None:
            self.codes, self.topology, self.q = PAPER_6DOF, 0, np.zeros(6)

        def snapshot(self) -> tuple[int, str, float, np.ndarray]:
            return self.topology, self.codes, 0.0, self.q

    source = Source()
    with StreamServer(source, port=0) as server, StreamClient(server.address) as client:
        assert client.wait_for_state(TIMEOUT) is not None
        source.codes, source.topology, source.q = "00010-99914-00101", 1, np.ones(2)
        deadline = time.monotonic() + TIMEOUT
        while client.stats.dropped < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        stats = client.stats
        assert stats.dropped >= 5 and "rejected" in (stats.last_error or "")
        assert client.model is not None and client.model.dof == 6
        state = client.state
        assert state is not None and state.model.dof == 6 and np.all(state.q == 0)
        source.codes, source.topology, source.q = PAPER_7DOF, 2, np.full(7, 0.5)
        state = client.wait_for_state(TIMEOUT, lambda s: s.topology == 2)
        assert state is not None and state.model.dof == 7 and np.all(state.q == 0.5)


def test_a_failing_source_skips_ticks_without_stopping_the_server() -> None:
    class Flaky:
        calls = 0

        def snapshot(self) -> Snapshot:
            self.calls += 1
            if self.calls % 3 == 0:
                raise RuntimeError("bus timeout")
            if self.calls % 3 == 1:
                return Snapshot(0, PAPER_6DOF, 0.0, np.full(6, np.nan))
            return Snapshot(0, PAPER_6DOF, 0.0, np.zeros(6))

    with StreamServer(Flaky(), port=0) as server, StreamClient(server.address) as client:
        assert client.wait_for_state(TIMEOUT, lambda s: s.seq > 10) is not None
        assert server.running and server.stats.source_errors >= 10
        assert client.stats.lost == 0  # a skipped snapshot is no frame, not a lost one


def test_a_client_that_never_reads_is_dropped_and_the_others_keep_going() -> None:
    source = ScriptedSource(PAPER_6DOF)
    with StreamServer(source, port=0, rate_hz=1000.0, max_pending_bytes=4096, send_timeout_s=0.3) as server:
        lazy = socket.socket()
        lazy.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        lazy.connect(("127.0.0.1", server.port))
        try:
            with StreamClient(server.address) as client:
                assert client.wait_for_state(TIMEOUT) is not None
                assert server.stats.clients == 2
                deadline = time.monotonic() + 20.0
                while server.stats.clients > 1 and time.monotonic() < deadline:
                    time.sleep(0.05)
                assert server.stats.frames_dropped > 0 and server.stats.clients == 1
                assert client.wait_for_state(TIMEOUT) is not None and client.stats.lost == 0
        finally:
            lazy.close()


def test_server_binds_localhost_by_default_and_reports_a_taken_port() -> None:
    with StreamServer(ManualSource(PAPER_6DOF), port=0) as server:
        assert server.host == "127.0.0.1" and server.address == f"127.0.0.1:{server.port}"
        with pytest.raises(ModmanError, match=r"cannot listen on 127\.0\.0\.1"):
            taken = socket.socket()
            try:
                taken.bind(("127.0.0.1", 0))
                taken.listen(1)
                StreamServer(ManualSource(PAPER_6DOF), port=taken.getsockname()[1]).start()
            finally:
                taken.close()
    with pytest.raises(ConfigurationError, match="snapshot"):
        StreamServer(object(), port=0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("text", "expected"),
    [("127.0.0.1:5800", ("127.0.0.1", 5800)), ("localhost:1", ("localhost", 1)), ("[::1]:80", ("::1", 80))],
)
def test_parse_address(text: str, expected: tuple[str, int]) -> None:
    assert parse_address(text) == expected


@pytest.mark.parametrize(
    "text",
    [
        "5800",
        ":5800",
        "host:",
        "host:0",
        "host:70000",
        "host:x",
        "host: 80",
        "host:+80",
        "host:8_0",
        "[]:80",
        "[::1]",
        "[::1]5800",
        "[::1:5800",
        "[[::1]]:80",
    ],
)
def test_parse_address_rejects(text: str) -> None:
    with pytest.raises(ConfigurationError, match="HOST:PORT"):
        parse_address(text)


@pytest.mark.parametrize("text", ["::1", "::1:5800", "fe80::1:80", "2001:db8::7:5800"])
def test_parse_address_refuses_an_unbracketed_ipv6_host(text: str) -> None:
    with pytest.raises(ConfigurationError, match=r"IPv6 host in brackets \(e\.g\. \[::1\]:5800\)"):
        parse_address(text)


@pytest.mark.parametrize(
    ("address", "expected"),
    [
        (("127.0.0.1", 5800), ("127.0.0.1", 5800)),
        (("::1", 80), ("::1", 80)),
        (("localhost", "80"), ("localhost", 80)),
        (("localhost", np.int64(80)), ("localhost", 80)),
        ("[2001:db8::7]:5800", ("2001:db8::7", 5800)),
    ],
)
def test_parse_address_forms(address: tuple[str, int] | str, expected: tuple[str, int]) -> None:
    assert parse_address(address) == expected


@pytest.mark.parametrize(
    ("address", "match"),
    [
        (None, "a HOST:PORT string or a \\(host, port\\) tuple, got NoneType"),
        (123, "got int"),
        (b"host:80", "got bytes"),
        (["host", 80], "got list"),
        (("h",), "HOST:PORT or a \\(host, port\\) tuple, got \\('h',\\)"),
        (("h", 80, 1), "got \\('h', 80, 1\\)"),
        ((80, "h"), "the host of \\(host, port\\) must be a str, got 80"),
        ((None, 80), "must be a str, got None"),
        (("h", True), "port in 1..65535"),
        (("h", 80.0), "port in 1..65535"),
        (("h", 0), "port in 1..65535"),
        (("h", None), "port in 1..65535"),
        (("", 80), "port in 1..65535"),
    ],
)
def test_parse_address_rejects_other_types(address: object, match: str) -> None:
    with pytest.raises(ConfigurationError, match="^--connect: .*" + match):
        parse_address(address, option="--connect")  # type: ignore[arg-type]


@given(
    st.one_of(st.ip_addresses().map(str), st.from_regex(r"[a-z][a-z0-9.-]{0,20}", fullmatch=True)),
    st.integers(1, 65535),
)
def test_format_address_is_read_back_by_parse_address(host: str, port: int) -> None:
    text = format_address(host, port)
    assert parse_address(text) == (host, port)
    assert text.startswith("[") == (":" in host)


def test_client_and_server_addresses_bracket_an_ipv6_host() -> None:
    assert StreamClient(("::1", 5800)).address == "[::1]:5800"
    assert StreamClient("[::1]:5800").address == "[::1]:5800"
    assert StreamServer(ManualSource(PAPER_6DOF), host="::1", port=5800).address == "[::1]:5800"
    assert StreamServer(ManualSource(PAPER_6DOF), port=5800).address == "127.0.0.1:5800"


def test_manual_source_validates() -> None:
    source = ManualSource(PAPER_6DOF)
    with pytest.raises(ConfigurationError):
        source.set_q(np.zeros(5))
    with pytest.raises(ModmanError):
        source.set_codes("00010-99914")
    assert source.snapshot().topology == 0
    assert source.set_codes(PAPER_7DOF).dof == 7 and source.snapshot().topology == 1
    assert build_model(source.snapshot().codes).dof == 7


def test_realtime_priority_is_granted_or_explained(monkeypatch: pytest.MonkeyPatch) -> None:
    from modman.stream import _realtime

    with (
        StreamServer(ManualSource(PAPER_6DOF), port=0, realtime=True) as server,
        StreamClient(server.address, realtime=True) as client,
    ):
        assert client.wait_for_state(TIMEOUT) is not None
        for refused in (server.realtime_refused, client.realtime_refused):
            assert refused is None or refused.startswith("SCHED_FIFO")

    def deny(*args: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(_realtime.os, "sched_setscheduler", deny)
    assert _realtime.make_current_thread_realtime() == "SCHED_FIFO refused: Operation not permitted"
    assert StreamServer(ManualSource(PAPER_6DOF), port=0).realtime_refused == "not requested"
