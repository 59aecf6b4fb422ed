"""The stream client: follows a server, reconnecting, and rebuilds the model on topology frames.

The client thread connects, reads frames, and keeps the **last good state**: a frame that does
not decode, has an unknown version, arrives out of order, carries a joint count that does not
match the model, or names connection codes the catalog rejects is logged (rate-limited), counted
and dropped. A corrupt length prefix, a silent server (``stale_after_s``) or a dropped
connection closes the socket; the client then reconnects with a capped exponential back-off.

It also keeps the server's **world** (:attr:`StreamClient.world`, a :class:`WorldState`): the
last ``world`` frame, the poses of its objects (every ``objects`` frame of that world merged in)
and its last ``image``; frames of another world's version are dropped. A new connection starts
without a world (the server sends its own first).
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType, TracebackType

import numpy as np

from modman._attributes import Attribute
from modman.catalog import Catalog
from modman.errors import ConfigurationError, ModmanError
from modman.model import Model, build_model
from modman.stream._ratelimit import RateLimitedLog
from modman.stream._realtime import make_current_thread_realtime
from modman.stream.wire import (
    FrameReader,
    FrameTooLargeError,
    Hello,
    Image,
    Joints,
    Objects,
    Topology,
    WireError,
    World,
    decode,
)
from modman.typing import Array
from modman.validate import shown

__all__ = ["ClientStats", "StreamClient", "StreamState", "WorldState", "format_address", "parse_address"]

_log = logging.getLogger("modman.stream.client")
REBUILD_DUTY = 0.2
"""Most of the client thread's time that model builds may take (our choice): after a build that took
``d`` seconds the next waits ``4 d``, so a server that sends a large new topology every 10 ms costs
a fifth of a core, not all of it; in between, the newest topology waits, with its newest joints
frame (older ones are superseded unshown: they would be stale by then)."""


def parse_address(address: str | tuple[str, int], *, option: str = "address") -> tuple[str, int]:
    """``"host:port"`` (or ``(host, port)``) as ``(host, port)``.

    An IPv6 host goes in brackets, ``"[::1]:5800"`` (host ``::1``): unbracketed, ``"::1:5800"``
    could be the address ``::1:5800`` without a port, so it is refused rather than guessed at.
    In a tuple the host is taken as it is (``("::1", 5800)``).

    Args:
        address: ``"HOST:PORT"``, ``"[IPV6]:PORT"`` or ``(host, port)``.
        option: Name of the option or argument, for the error message.

    Raises:
        ConfigurationError: Not one of those forms, or a port outside 1..65535.
    """
    if isinstance(address, tuple):
        if len(address) != 2:
            raise ConfigurationError(
                f"{option}: expected HOST:PORT or a (host, port) tuple, got {shown(address, 80)}"
            )
        host, port_value = address
        if not isinstance(host, str):
            raise ConfigurationError(f"{option}: the host of (host, port) must be a str, got {shown(host)}")
        port = _port(port_value)
    elif isinstance(address, str):
        if address.startswith("["):
            close = address.find("]")
            if close < 0 or address[close + 1 : close + 2] != ":" or "[" in address[1:close]:
                raise ConfigurationError(
                    f"{option}: expected HOST:PORT or [IPV6]:PORT, got {shown(address, 80)}"
                )
            host, port_text = address[1:close], address[close + 2 :]
        else:
            host, sep, port_text = address.rpartition(":")
            if not sep:
                raise ConfigurationError(f"{option}: expected HOST:PORT, got {shown(address, 80)}")
            if ":" in host:
                raise ConfigurationError(
                    f"{option}: expected HOST:PORT with an IPv6 host in brackets (e.g. [::1]:5800), "
                    f"got {shown(address, 80)}"
                )
        port = _port(port_text)
    else:
        raise ConfigurationError(
            f"{option}: expected a HOST:PORT string or a (host, port) tuple, got {type(address).__name__}"
        )
    if not host or port is None:
        raise ConfigurationError(
            f"{option}: expected HOST:PORT with a port in 1..65535, got {shown(address, 80)}"
        )
    return host, port


def _port(value: object) -> int | None:
    """A TCP port 1..65535 from an int or a string of ASCII digits, else ``None``."""
    if isinstance(value, bool):  # True is an int, but not a port anyone meant
        return None
    if isinstance(value, int | np.integer):
        port = int(value)
    elif isinstance(value, str) and value.isascii() and value.isdigit():
        # int() alone would also take " 80", "+80" and "8_0".
        port = int(value)
    else:
        return None
    return port if 1 <= port <= 65535 else None


def format_address(host: str, port: int) -> str:
    """``host:port``, with an IPv6 host in brackets (``[::1]:5800``), as :func:`parse_address` reads it."""
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


@dataclass(frozen=True, slots=True)
class StreamState:
    """A good joints frame with the model it belongs to.

    Attributes:
        model: Model of the frame's topology.
        topology: Topology version.
        t: Source time (s).
        q: ``(n,)`` joint readings (read-only).
        q_ref: ``(n,)`` commanded positions, or ``None``.
        seq: Frame number on its connection.
        tick: Publisher tick.
        stamp: Server wall clock at send (s since the epoch).
        received: Client wall clock at receipt (``received - stamp`` is the latency).
        received_monotonic: Client monotonic clock at receipt (for periods).
    """

    model: Model
    topology: int
    t: float
    q: Array
    q_ref: Array | None
    seq: int
    tick: int
    stamp: float
    received: float
    received_monotonic: float

    @property
    def codes(self) -> str:
        """Connection codes of the topology."""
        return self.model.codes


@dataclass(frozen=True, slots=True)
class WorldState:
    """The server's world as the client has it (replaced whole on every change).

    Attributes:
        world: The last ``world`` frame (its ``fixtures`` and ``objects`` at their start poses;
            both empty: no world).
        poses: ``{name: (x, y, z, qw, qx, qy, qz)}`` the latest pose of every object moved since
            (read-only).
        image: The last ``image`` frame of this world, or ``None``.
        poses_changed: Counts the ``objects`` frames merged into ``poses``.
    """

    world: World
    poses: Mapping[str, tuple[float, ...]]
    image: Image | None
    poses_changed: int = 0


@dataclass(frozen=True, slots=True)
class ClientStats:
    """Counters of a client since it started.

    Attributes:
        connected: A connection is open now.
        connections: Connections made (1 + reconnects).
        frames: Good frames handled.
        joint_frames: Good joints frames.
        models: Models built from topology frames.
        lost: Frames missing from ``seq`` (dropped by the server for this client).
        skipped_ticks: Publisher ticks missing from ``tick`` (the server fell behind).
        dropped: Bad frames dropped (undecodable, wrong version, out of order, wrong joint count,
            rejected codes, joints of a topology without a model).
        closed_bad: Connections closed because of a corrupt length prefix or a silent server.
        server: The server's name from its hello frame.
        last_error: The last problem, one line.
        world_frames: Good world, objects and image frames.
    """

    connected: bool
    connections: int
    frames: int
    joint_frames: int
    models: int
    lost: int
    skipped_ticks: int
    dropped: int
    closed_bad: int
    server: str | None
    last_error: str | None
    world_frames: int = 0


@dataclass
class _Counters:
    connected: bool = False
    connections: int = 0
    frames: int = 0
    joint_frames: int = 0
    models: int = 0
    lost: int = 0
    skipped_ticks: int = 0
    dropped: int = 0
    closed_bad: int = 0
    server: str | None = None
    last_error: str | None = None
    world_frames: int = 0


@dataclass
class _Session:
    """Per-connection bookkeeping."""

    reader: FrameReader = field(default_factory=FrameReader)
    seq: int | None = None
    tick: int | None = None
    last_frame: float = field(default_factory=time.monotonic)


StateCallback = Callable[[StreamState], None]
ModelCallback = Callable[[Model], None]


class StreamClient:
    """Follows a :class:`~modman.stream.server.StreamServer`.

    Args:
        address: ``"host:port"`` or ``(host, port)``.
        catalog: Catalog to build models with (built-in by default).
        reconnect_min_s: First reconnect delay; doubles per failure up to ``reconnect_max_s``.
        reconnect_max_s: Longest reconnect delay.
        stale_after_s: Reconnect when no frame arrived for this long.
        connect_timeout_s: Timeout of one connection attempt.
        realtime: Run the client thread under SCHED_FIFO when permitted (see
            :attr:`realtime_refused`), so frames are read as they arrive on a busy machine.

    Example::

        with StreamClient("127.0.0.1:5800") as client:
            state = client.wait_for_state(timeout=2.0)
            print(state.codes, state.q)
    """

    def __init__(
        self,
        address: str | tuple[str, int],
        *,
        catalog: Catalog | None = None,
        reconnect_min_s: float = 0.05,
        reconnect_max_s: float = 1.0,
        stale_after_s: float = 1.0,
        connect_timeout_s: float = 1.0,
        realtime: bool = False,
    ) -> None:
        self._host, self._port = parse_address(address)
        self._catalog = catalog
        self._backoff = (reconnect_min_s, reconnect_max_s)
        self._stale = stale_after_s
        self._connect_timeout = connect_timeout_s
        self._realtime = realtime
        self._realtime_refused: str | None = None if realtime else "not requested"
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._cond = threading.Condition()
        self._state: StreamState | None = None
        self._model: Model | None = None
        self._topology: tuple[int, str] | None = None  # (version, codes) of _model
        self._rejected: int | None = None  # topology version whose codes were rejected
        self._deferred: Topology | None = None  # the newest topology waiting for a model build
        self._next_build = 0.0  # monotonic time before which no model is built (REBUILD_DUTY)
        self._held_joints: tuple[Joints, _Session, float, float] | None = None  # of _deferred
        self._world: WorldState | None = None
        self._n = _Counters()
        self._on_state: list[StateCallback] = []
        self._on_model: list[ModelCallback] = []
        self._warn = RateLimitedLog(_log)

    # --- lifecycle -------------------------------------------------------------------------

    def start(self) -> StreamClient:
        """Start the client thread (it connects in the background); returns ``self``."""
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="modman-stream-client", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Disconnect and join the client thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3.0)
            self._thread = None
        with self._cond:
            self._cond.notify_all()

    def __enter__(self) -> StreamClient:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # --- callbacks -------------------------------------------------------------------------

    def on_state(self, callback: StateCallback) -> StateCallback:
        """Call ``callback(state)`` on the client thread for every good joints frame (keep it short)."""
        self._on_state.append(callback)
        return callback

    def on_model(self, callback: ModelCallback) -> ModelCallback:
        """Call ``callback(model)`` on the client thread whenever a topology frame rebuilds the model."""
        self._on_model.append(callback)
        return callback

    # --- properties ------------------------------------------------------------------------

    address = Attribute[str](
        lambda self: format_address(self._host, self._port), "``host:port`` of the server."
    )
    state = Attribute[StreamState | None](
        lambda self: self._state, "The last good state, or ``None`` before the first one."
    )
    model = Attribute[Model | None](
        lambda self: self._model, "Model of the newest accepted topology (may be ahead of :attr:`state`)."
    )
    world = Attribute[WorldState | None](
        lambda self: self._world,
        "The server's world, or ``None`` before its first world frame on this connection.",
    )
    connected = Attribute[bool](lambda self: self._n.connected, "A connection is open.")
    realtime_refused = Attribute[str | None](
        lambda self: self._realtime_refused,
        "``None`` when the client thread runs under SCHED_FIFO, else why not.",
    )

    @property
    def stats(self) -> ClientStats:
        """Counters since start."""
        n = self._n
        return ClientStats(
            n.connected,
            n.connections,
            n.frames,
            n.joint_frames,
            n.models,
            n.lost,
            n.skipped_ticks,
            n.dropped,
            n.closed_bad,
            n.server,
            n.last_error,
            world_frames=n.world_frames,
        )

    def wait_for_state(
        self, timeout: float, predicate: Callable[[StreamState], bool] | None = None
    ) -> StreamState | None:
        """Block until a state satisfying ``predicate`` (any state by default) or the timeout."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                state = self._state
                if state is not None and (predicate is None or predicate(state)):
                    return state
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set():
                    return None
                self._cond.wait(left)

    # --- the client thread -----------------------------------------------------------------

    def _problem(self, kind: str, message: str, *, drop: bool = True) -> None:
        self._n.last_error = message
        if drop:
            self._n.dropped += 1
        self._warn.warning(kind, f"stream client {self.address}: {message}")

    def _run(self) -> None:
        if self._realtime:
            self._realtime_refused = make_current_thread_realtime()
            if self._realtime_refused:
                _log.info("stream client: %s; reading at normal priority", self._realtime_refused)
        delay = self._backoff[0]
        while not self._stop.is_set():
            got_frames = self._connect_and_read()
            if self._stop.is_set():
                break
            delay = self._backoff[0] if got_frames else min(2 * delay, self._backoff[1])
            self._stop.wait(delay)

    def _connect_and_read(self) -> bool:
        try:
            sock = socket.create_connection((self._host, self._port), timeout=self._connect_timeout)
        except OSError as exc:
            self._n.last_error = f"cannot connect: {exc.strerror or exc}"
            return False
        session = _Session()
        self._deferred = self._held_joints = None  # a new server sends its own topology first
        self._world = None  # and its own world
        frames_before = self._n.frames
        try:
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(0.1)
            self._n.connected = True
            self._n.connections += 1
            while not self._stop.is_set():
                try:
                    data = sock.recv(65536)
                except TimeoutError:
                    data = None
                except OSError as exc:
                    self._n.last_error = f"connection lost: {exc.strerror or exc}"
                    break
                now = time.monotonic()
                if self._deferred is not None and now >= self._next_build:
                    self._build(self._deferred)
                if data is None:
                    if now - session.last_frame > self._stale:
                        self._n.closed_bad += 1
                        self._problem("stale", f"no frame for {self._stale:.1f} s, reconnecting", drop=False)
                        break
                    continue
                if not data:
                    self._n.last_error = "server closed the connection"
                    break
                try:
                    payloads = session.reader.feed(data)
                except FrameTooLargeError as exc:
                    self._n.closed_bad += 1
                    self._problem("length", f"{exc}; closing the connection", drop=False)
                    break
                wall = time.time()
                for payload in payloads:
                    session.last_frame = now
                    self._handle(payload, session, wall, now)
        finally:
            self._n.connected = False
            sock.close()
        return self._n.frames > frames_before

    def _handle(self, payload: bytes, session: _Session, wall: float, mono: float) -> None:
        try:
            msg = decode(payload)
        except WireError as exc:
            self._problem("decode", f"dropped a frame: {exc}")
            return
        if session.seq is not None:
            if msg.seq <= session.seq:
                self._problem("order", f"dropped frame {msg.seq}: out of order after {session.seq}")
                return
            self._n.lost += msg.seq - session.seq - 1
        session.seq = msg.seq
        if self._deferred is not None and time.monotonic() >= self._next_build:
            self._build(self._deferred)
        if isinstance(msg, Joints):
            self._handle_joints(msg, session, wall, mono)
        elif isinstance(msg, Topology):
            self._handle_topology(msg)
        elif isinstance(msg, Hello):
            self._n.frames += 1
            self._n.server = msg.server
        else:
            self._handle_world(msg)

    def _handle_world(self, msg: World | Objects | Image) -> None:
        """Keep a world frame, or merge an objects or image frame into the current world."""
        current = self._world
        if isinstance(msg, World):
            self._world = WorldState(msg, MappingProxyType({}), None)
        elif current is None or msg.world != current.world.world:
            have = "no world" if current is None else f"world {current.world.world}"
            self._problem(
                "world", f"dropped a {type(msg).__name__.lower()} frame of world {msg.world}: {have}"
            )
            return
        elif isinstance(msg, Objects):
            names = {s.name for s in current.world.objects}
            poses = dict(current.poses)
            poses.update((name, pose) for name, pose in msg.poses if name in names)
            self._world = WorldState(
                current.world, MappingProxyType(poses), current.image, current.poses_changed + 1
            )
        else:
            self._world = WorldState(current.world, current.poses, msg, current.poses_changed)
        self._n.frames += 1
        self._n.world_frames += 1

    def _handle_topology(self, msg: Topology) -> None:
        if self._topology == (msg.topology, msg.codes):
            self._n.frames += 1
            return
        self._n.frames += 1
        if time.monotonic() < self._next_build:
            # a server changing topology faster than models can be built: the newest change wins
            # when the client thread has time again (see REBUILD_DUTY)
            self._deferred = msg
            return
        self._build(msg)

    def _build(self, msg: Topology) -> None:
        held, self._deferred, self._held_joints = self._held_joints, None, None
        start = time.monotonic()
        try:
            self._accept_model(msg)
        finally:
            spent = time.monotonic() - start
            self._next_build = time.monotonic() + spent * (1.0 / REBUILD_DUTY - 1.0)
        if held is not None and held[0].topology == msg.topology:
            self._handle_joints(*held)  # the newest reading of the topology that waited

    def _accept_model(self, msg: Topology) -> None:
        try:
            model = build_model(msg.codes, catalog=self._catalog)
        except ModmanError as exc:
            self._rejected = msg.topology
            self._problem("codes", f"topology {msg.topology} rejected, keeping the last model: {exc}")
            return
        except Exception as exc:  # a catalog bug must not kill the client either
            self._rejected = msg.topology
            self._problem("codes", f"topology {msg.topology}: building the model failed: {shown(exc, 200)}")
            return
        if model.dof != msg.dof:
            self._rejected = msg.topology
            self._problem(
                "dof", f"topology {msg.topology}: frame says {msg.dof} joints, the codes give {model.dof}"
            )
            return
        self._n.models += 1
        self._model, self._topology, self._rejected = model, (msg.topology, msg.codes), None
        for callback in self._on_model:
            self._call(callback, model)

    def _handle_joints(self, msg: Joints, session: _Session, wall: float, mono: float) -> None:
        if self._deferred is not None and msg.topology == self._deferred.topology:
            self._held_joints = (msg, session, wall, mono)  # shown once its model is built
            return
        model, topology = self._model, self._topology
        if model is None or topology is None or msg.topology != topology[0]:
            quiet = msg.topology == self._rejected
            self._n.dropped += 1
            if not quiet:
                self._problem(
                    "topology", f"dropped joints of topology {msg.topology}: no model for it", drop=False
                )
            return
        if len(msg.q) != model.dof:
            self._problem(
                "dof", f"dropped joints frame {msg.seq}: {len(msg.q)} values, the model has {model.dof}"
            )
            return
        if session.tick is not None and msg.tick > session.tick + 1:
            self._n.skipped_ticks += msg.tick - session.tick - 1
        session.tick = msg.tick
        q = np.array(msg.q)
        q.setflags(write=False)
        q_ref = None
        if msg.q_ref is not None:
            q_ref = np.array(msg.q_ref)
            q_ref.setflags(write=False)
        state = StreamState(model, msg.topology, msg.t, q, q_ref, msg.seq, msg.tick, msg.stamp, wall, mono)
        self._n.frames += 1
        self._n.joint_frames += 1
        with self._cond:
            self._state = state
            self._cond.notify_all()
        for callback in self._on_state:
            self._call(callback, state)

    def _call(self, callback: Callable[..., None], arg: object) -> None:
        try:
            callback(arg)
        except Exception as exc:
            self._warn.warning(
                "callback", f"stream client: callback {shown(callback, 80)} raised {shown(exc, 200)}"
            )
