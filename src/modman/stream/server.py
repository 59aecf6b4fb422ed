"""The stream server: publishes a source's joint readings at a fixed rate, and its topology.

One publisher thread runs a :class:`~modman.stream.ticker.Ticker` at ``rate_hz`` (100 Hz by
default): each tick it accepts the connections waiting (at most :data:`ACCEPTS_PER_TICK`), takes
one ``source.snapshot()``, sends a ``topology`` frame to every client that has not seen the current
topology version (so on connect and on every change), then a ``joints`` frame. It writes to
non-blocking sockets itself: handing frames to a sender thread per client cost a thread wake-up per
frame, which on a loaded 2-core machine put the p99 period at 14 ms instead of 10. It accepts
connections itself for the same reason: a separate accept thread, busy under connect churn, held
the GIL when the publisher woke and, running at normal priority, was preempted while holding it
(a priority inversion): 500 connects per second put a good client's p99 period at 12.8 ms, against
10.4 ms with the same churn aimed at another process. A client that does not keep up gets whole
frames dropped once ``max_pending_bytes`` are waiting for it (it sees a ``seq`` gap; they are
counted here), and is disconnected when it has accepted nothing for ``send_timeout_s``.

A source with a ``world_snapshot()`` method (:class:`~modman.stream.source.WorldSnapshot`) also
has its world published: each tick, after the topology, every client that has not seen the current
world version gets a ``world`` frame, then the latest ``objects`` and ``image`` frames it has not
seen (so a new client gets all three, and a change reaches everyone at the next tick). A world or
image frame dropped for a slow client is sent again at a later tick (it is state, not a reading).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import socket
import threading
import time
from dataclasses import dataclass
from types import TracebackType

import numpy as np

from modman import __version__
from modman._attributes import Attribute
from modman.errors import ConfigurationError, ModmanError
from modman.stream._ratelimit import RateLimitedLog
from modman.stream._realtime import make_current_thread_realtime
from modman.stream.client import format_address
from modman.stream.source import Snapshot, StreamSource, WorldSnapshot
from modman.stream.ticker import Ticker
from modman.stream.wire import (
    MAX_DOF,
    Hello,
    Joints,
    Message,
    Topology,
    WireError,
    World,
    encode,
    encode_seqs,
)
from modman.validate import boolean, integer, number, shown

__all__ = ["DEFAULT_MAX_CLIENTS", "DEFAULT_PORT", "MAX_CLIENTS", "ServerStats", "StreamServer"]

DEFAULT_PORT = 5800
DEFAULT_MAX_CLIENTS = 128
"""Clients served at once by default (our choice). Each costs the publisher one encode and one
non-blocking send per frame, about 20 us at 100 Hz: 128 of them use a quarter of the period."""
MAX_CLIENTS = 1024
"""Largest ``max_clients`` (the publisher's work per tick grows with it)."""
BACKLOG = 128
"""Connections the kernel queues between ticks (a burst of connects is not refused)."""
ACCEPTS_PER_TICK = 16
"""Connections the publisher accepts per tick at most (our choice: 1,600 per second at 100 Hz, about
1 ms of a tick); more wait in the kernel's backlog, so a connect flood cannot take the schedule."""
_log = logging.getLogger("modman.stream.server")


@dataclass(frozen=True, slots=True)
class ServerStats:
    """Counters of a server since it started.

    Attributes:
        ticks: Publisher ticks run.
        skipped_ticks: Ticks skipped because the publisher was more than a period late.
        frames_sent: Frames handed to client sockets.
        frames_dropped: Frames not sent because a client had ``max_pending_bytes`` waiting.
        source_errors: Ticks without frames because ``snapshot()`` raised or returned bad values.
        clients: Clients connected now.
        clients_total: Clients accepted since start.
    """

    ticks: int
    skipped_ticks: int
    frames_sent: int
    frames_dropped: int
    source_errors: int
    clients: int
    clients_total: int


def _hung_up(sock: socket.socket) -> bool:
    """True when the client closed its end (clients send nothing, so a readable EOF means gone)."""
    try:
        return sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT) == b""
    except (BlockingIOError, InterruptedError):
        return False
    except OSError:
        return True


class _Peer:
    """One connected client: its non-blocking socket, unsent bytes and sequence counter."""

    def __init__(self, sock: socket.socket, address: str) -> None:
        self.sock = sock
        self.address = address
        self.pending = bytearray()  # whole frames the kernel has not taken yet
        self.stalled_since: float | None = None
        self.seq = 0
        self.sent_topology: int | None = None
        self.sent_world = 0  # version 0: no world was ever shown, nothing to send
        self.sent_objects: int | None = None
        self.sent_image: int | None = None
        self.alive = True

    def next_seq(self) -> int:
        seq = self.seq
        self.seq += 1
        return seq


class StreamServer:
    """TCP server publishing a :class:`StreamSource`.

    Args:
        source: Object with ``snapshot() -> (topology, codes, t, q[, q_ref])``.
        host: Address to bind; ``127.0.0.1`` unless another is asked for explicitly.
        port: TCP port; 0 picks a free one (read it back from :attr:`port`).
        rate_hz: Publication rate.
        max_clients: Clients served at once; a new one beyond this takes the place of the
            client that has been stalled longest, or is closed at once when none is stalled.
        max_pending_bytes: Unsent bytes per client beyond which its frames are dropped.
        send_timeout_s: A client that accepts no data for this long is disconnected.
        realtime: Run the publisher thread under SCHED_FIFO when permitted (see
            :attr:`realtime_refused`); it keeps the period on a busy machine.

    Example::

        with StreamServer(source, port=0) as server:
            print(server.address)
    """

    def __init__(
        self,
        source: StreamSource,
        *,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        rate_hz: float = 100.0,
        max_clients: int = DEFAULT_MAX_CLIENTS,
        max_pending_bytes: int = 256 * 1024,
        send_timeout_s: float = 2.0,
        realtime: bool = False,
    ) -> None:
        if not callable(getattr(source, "snapshot", None)):
            raise ConfigurationError(
                f"a stream source needs a snapshot() method, got {type(source).__name__}"
            )
        self._source = source
        world_snapshot = getattr(source, "world_snapshot", None)
        self._world_snapshot = world_snapshot if callable(world_snapshot) else None
        self._host = host
        self._requested_port = integer(port, "port", low=0, high=65535)
        self._ticker = Ticker(rate_hz)
        self._rate_hz = float(rate_hz)
        self._max_clients = integer(max_clients, "max_clients", low=1, high=MAX_CLIENTS)
        self._max_pending = integer(max_pending_bytes, "max_pending_bytes", low=1024, high=64 << 20)
        self._send_timeout = number(send_timeout_s, "send_timeout_s", low=0.0, high=3600.0, low_open=True)
        self._realtime = boolean(realtime, "realtime")
        self._realtime_refused: str | None = None if realtime else "not requested"
        self._publishing = threading.Event()
        self._listener: socket.socket | None = None
        self._bound_port = port
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._peers: list[_Peer] = []  # the publisher's own; others read len() only
        self._peers_lock = threading.Lock()
        self._warn = RateLimitedLog(_log)
        self._ticks = self._sent = self._dropped = self._source_errors = self._clients_total = 0

    # --- lifecycle -------------------------------------------------------------------------

    def start(self) -> StreamServer:
        """Bind, listen and start publishing; returns ``self``.

        Raises:
            ModmanError: The address cannot be resolved or bound (in use, not local, ...).
        """
        if self._listener is not None:
            return self
        try:
            infos = socket.getaddrinfo(self._host, self._requested_port, type=socket.SOCK_STREAM)
            family, _, _, _, addr = infos[0]
            listener = socket.socket(family, socket.SOCK_STREAM)
        except (OSError, UnicodeError) as exc:
            raise ModmanError(f"stream server: cannot resolve {self._host!r}: {exc}") from None
        try:
            # Without it a restarted server cannot bind while old connections sit in TIME_WAIT.
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind(addr)
            listener.listen(BACKLOG)
            listener.setblocking(False)
        except OSError as exc:
            listener.close()
            raise ModmanError(
                f"stream server: cannot listen on {self._host}:{self._requested_port}: {exc.strerror or exc}"
            ) from None
        self._listener = listener
        self._bound_port = int(listener.getsockname()[1])
        self._stop.clear()
        self._publishing.clear()
        self._thread = threading.Thread(target=self._publish_loop, name="modman-stream-publish", daemon=True)
        self._thread.start()
        self._publishing.wait(2.0)  # so that realtime_refused is known when start() returns
        _log.info("stream server listening on %s at %g Hz", self.address, self._rate_hz)
        return self

    def stop(self) -> None:
        """Stop publishing, close every connection and join the threads."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        with self._peers_lock:
            peers, self._peers = self._peers, []
        for peer in peers:
            self._close(peer)
        if self._listener is not None:
            self._listener.close()
        self._listener = None

    def __enter__(self) -> StreamServer:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    # --- properties ------------------------------------------------------------------------

    host = Attribute[str](lambda self: self._host, "Bound address.")
    port = Attribute[int](
        lambda self: self._bound_port, "Bound port (the one the OS picked when asked for 0)."
    )
    address = Attribute[str](
        lambda self: format_address(self._host, self._bound_port),
        "``host:port``, as ``modman view --connect`` takes it.",
    )
    rate_hz = Attribute[float](lambda self: self._rate_hz, "Publication rate.")
    running = Attribute[bool](
        lambda self: self._listener is not None and not self._stop.is_set(),
        "True between :meth:`start` and :meth:`stop`.",
    )
    realtime_refused = Attribute[str | None](
        lambda self: self._realtime_refused,
        '``None`` when the publisher runs under SCHED_FIFO, else why not (or "not requested").',
    )

    @property
    def stats(self) -> ServerStats:
        """Counters since start."""
        with self._peers_lock:
            clients = sum(p.alive for p in self._peers)
        return ServerStats(
            self._ticks,
            self._ticker.skipped,
            self._sent,
            self._dropped,
            self._source_errors,
            clients,
            self._clients_total,
        )

    # --- threads ---------------------------------------------------------------------------

    def _accept_waiting(self) -> list[_Peer]:
        """Accept the connections the kernel has queued (at most :data:`ACCEPTS_PER_TICK`)."""
        assert self._listener is not None
        new: list[_Peer] = []
        swept = False
        for _ in range(ACCEPTS_PER_TICK):
            try:
                sock, addr = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. out of file descriptors: try again next tick
                self._warn.warning("accept", f"stream server: accept failed: {exc.strerror or exc}")
                break
            where = f"{addr[0]}:{addr[1]}"
            alive = [p for p in self._peers if p.alive] + new
            if len(alive) >= self._max_clients and not swept:
                swept = True  # clients that hung up are noticed here, not only when a send fails
                for p in alive:
                    if _hung_up(p.sock):
                        self._close(p)
                alive = [p for p in alive if p.alive]
            if len(alive) >= self._max_clients:
                # a client that has taken no data for a while makes room for a new one
                victim = min(
                    (p for p in alive if p.stalled_since is not None),
                    key=lambda p: p.stalled_since or 0.0,
                    default=None,
                )
                if victim is None:
                    full = f"stream server: refusing {where}, {self._max_clients} clients"
                    self._warn.warning("full", full)
                    sock.close()
                    continue
                self._warn.warning("evict", f"stream server: dropping stalled {victim.address} for {where}")
                self._close(victim)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            # A modest kernel buffer: seconds of stale readings queued for a stalled client help no one.
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 64 * 1024)
            sock.setblocking(False)
            new.append(_Peer(sock, where))
            self._clients_total += 1
            _log.info("stream client %s connected", where)
        return new

    def _close(self, peer: _Peer) -> None:
        peer.alive = False
        with contextlib.suppress(OSError):
            peer.sock.close()

    def _flush(self, peer: _Peer, now: float) -> None:
        """Hand the kernel as much of the peer's pending bytes as it takes without blocking."""
        try:
            n = peer.sock.send(peer.pending)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError as exc:  # reset or broken pipe: the client went away
            _log.info("stream client %s gone: %s", peer.address, exc.strerror or exc)
            self._close(peer)
            return
        del peer.pending[:n]
        if not peer.pending or n:
            peer.stalled_since = None if not peer.pending else now
        elif peer.stalled_since is None:
            peer.stalled_since = now
        elif now - peer.stalled_since > self._send_timeout:
            self._warn.warning("stalled", f"stream server: client {peer.address} stalled, disconnecting")
            self._close(peer)

    def _send(self, peer: _Peer, msg: Message) -> None:
        try:
            frame = encode(msg)
        except WireError as exc:
            self._warn.warning("encode", f"stream server: {exc}")
            return
        self._queue(peer, frame)

    def _queue(self, peer: _Peer, frame: bytes) -> bool:
        """Add a whole frame to the peer's unsent bytes, or drop it when too many are waiting;
        True when queued."""
        if len(peer.pending) + len(frame) > self._max_pending:
            self._dropped += 1
            self._warn.warning("slow", f"stream server: client {peer.address} is slow, dropping frames")
            return False
        peer.pending += frame
        self._sent += 1
        return True

    def _world(self) -> WorldSnapshot | None:
        """The source's world, or None (no world, or it failed: never let it kill the stream)."""
        if self._world_snapshot is None:
            return None
        try:
            snap = self._world_snapshot()
            if not isinstance(snap, WorldSnapshot) or not isinstance(snap.world, World):
                raise TypeError(f"world_snapshot() returned a {type(snap).__name__}, not a WorldSnapshot")
            return snap if snap.world.world > 0 else None
        except Exception as exc:
            self._warn.warning("world", f"stream server: bad world snapshot, skipped: {shown(exc, 200)}")
            return None

    def _send_world(self, peers: list[_Peer], snap: WorldSnapshot, stamp: float) -> None:
        """Send each peer the parts of the world it has not seen: world, then objects, then image."""
        version = snap.world.world
        for p in peers:
            if p.sent_world != version:
                p.sent_objects = p.sent_image = None  # a new world: its poses and picture too
        parts: list[tuple[Message, str, object]] = [(snap.world, "sent_world", version)]
        if snap.objects is not None and snap.objects.world == version:
            parts.append((snap.objects, "sent_objects", snap.objects_version))
        if snap.image is not None and snap.image.world == version:
            parts.append((snap.image, "sent_image", snap.image_version))
        for msg, attr, mark in parts:
            todo = [
                p
                for p in peers
                if getattr(p, attr) != mark and (attr == "sent_world" or p.sent_world == version)
            ]
            if not todo:
                continue
            msg = dataclasses.replace(msg, stamp=stamp)  # type: ignore[type-var]
            try:
                frames = encode_seqs(msg, [p.next_seq() for p in todo])
            except WireError as exc:
                self._warn.warning("encode", f"stream server: {exc}")
                continue
            for p, frame in zip(todo, frames, strict=True):
                if len(frame) > self._max_pending:
                    # it can never be queued (max_pending_bytes is below it): given up, once,
                    # rather than encoded, numbered and dropped again every tick
                    self._warn.warning(
                        "oversized",
                        f"stream server: a {len(frame)}-byte {type(msg).__name__.lower()} frame exceeds"
                        f" max_pending_bytes ({self._max_pending}): not sent",
                    )
                    setattr(p, attr, mark)
                elif self._queue(p, frame):
                    setattr(p, attr, mark)

    def _snapshot(self) -> Snapshot | None:
        try:
            snap = Snapshot(*self._source.snapshot())
            q = np.asarray(snap.q, dtype=np.float64)
            q_ref = None if snap.q_ref is None else np.asarray(snap.q_ref, dtype=np.float64)
            ok = (
                isinstance(snap.topology, int | np.integer)
                and snap.topology >= 0
                and isinstance(snap.codes, str)
                and q.ndim == 1
                and q.shape[0] <= MAX_DOF
                and bool(np.isfinite(q).all())
                and (q_ref is None or (q_ref.shape == q.shape and bool(np.isfinite(q_ref).all())))
            )
            if not ok:
                raise ValueError("expected (topology >= 0, codes str, t, finite q (n,), q_ref (n,) or None)")
            return Snapshot(int(snap.topology), snap.codes, float(snap.t), q, q_ref)
        except Exception as exc:  # the source is someone else's code: never let it kill the stream
            self._source_errors += 1
            self._warn.warning("source", f"stream server: bad snapshot, tick skipped: {shown(exc, 200)}")
            return None

    def _publish_loop(self) -> None:
        if self._realtime:
            self._realtime_refused = make_current_thread_realtime()
            if self._realtime_refused:
                _log.info("stream server: %s; publishing at normal priority", self._realtime_refused)
        self._publishing.set()
        ticker = self._ticker
        hello = f"modman {__version__}"
        while ticker.wait(self._stop):
            new = self._accept_waiting()
            snap = self._snapshot()
            self._ticks += 1
            peers = [p for p in self._peers if p.alive] + new
            with self._peers_lock:
                self._peers = peers
            stamp = time.time()
            for peer in new:
                self._send(peer, Hello(peer.next_seq(), stamp, hello, self._rate_hz))
            if snap is not None:
                q = tuple(snap.q.tolist())
                q_ref = None if snap.q_ref is None else tuple(snap.q_ref.tolist())
                for peer in peers:
                    if peer.sent_topology != snap.topology:
                        self._send(peer, Topology(peer.next_seq(), stamp, snap.topology, snap.codes, len(q)))
                        peer.sent_topology = snap.topology
                world = self._world()
                if world is not None:
                    self._send_world(peers, world, stamp)
                # one joints frame, serialised once and numbered per client: a tick's work does
                # not grow with the clients' encoding (64 of them took milliseconds)
                joints = Joints(0, stamp, snap.topology, ticker.tick, snap.t, q, q_ref)
                try:
                    frames = encode_seqs(joints, [peer.next_seq() for peer in peers])
                except WireError as exc:
                    self._warn.warning("encode", f"stream server: {exc}")
                    frames = []
                for peer, frame in zip(peers, frames, strict=False):
                    self._queue(peer, frame)
            now = time.monotonic()
            for peer in peers:
                if peer.pending:
                    self._flush(peer, now)
