"""The stream's wire format, version 1: length-prefixed JSON frames.

A frame is a 4-byte big-endian unsigned payload length ``L`` followed by ``L`` bytes of UTF-8
JSON holding one object (``1 <= L <= MAX_FRAME_BYTES``). Every object carries::

    v      protocol version (this module speaks PROTOCOL_VERSION = 1)
    type   "hello" | "topology" | "joints"
    seq    frame number on this connection, 0, 1, 2, ... (a gap is a frame the server dropped)
    stamp  sender wall clock at send, seconds since the Unix epoch (end-to-end latency)

and per type::

    hello     server (str), rate_hz (float > 0)              first frame of every connection
    topology  topology (int version), codes (str), dof (int)  on connect and on every change
    joints    topology (int), tick (int), t (float, source time in s), q (dof floats),
              optional q_ref (dof floats: the commanded positions, for tracking error)

Integers are JSON integers in ``0 .. 2**63 - 1`` (``v`` too: ``1.0`` is not a version), floats are
finite JSON numbers; ``codes`` is 1..MAX_CODES_CHARS characters, ``server`` at most
MAX_SERVER_CHARS, ``dof`` and the length of ``q`` at most MAX_DOF. :func:`encode` applies the same
rules as :func:`decode`, so what one end writes the other reads.

``tick`` is the publisher's schedule index (``t0 + tick * period``): a gap in ticks is a
publication the server skipped because it fell more than a period behind, a gap in ``seq`` a frame
it dropped for a slow client. JSON rather than msgpack: the standard library reads it, a frame is
about 200 bytes, and at 100 Hz encoding costs well under a percent of a core.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from modman.errors import ModmanError
from modman.validate import shown

__all__ = [
    "MAX_CODES_CHARS",
    "MAX_DOF",
    "MAX_FRAME_BYTES",
    "MAX_SERVER_CHARS",
    "PROTOCOL_VERSION",
    "FrameReader",
    "FrameTooLargeError",
    "Hello",
    "Joints",
    "Message",
    "Topology",
    "UnsupportedVersionError",
    "WireError",
    "decode",
    "encode",
    "encode_seqs",
]

PROTOCOL_VERSION = 1
MAX_FRAME_BYTES = 64 * 1024
"""Largest payload accepted; a 100-joint frame is under 4 KiB."""
MAX_CODES_CHARS = 4096
"""Longest ``codes`` string of a topology frame."""
MAX_DOF = 256
"""Most values in ``q`` (and ``q_ref``) of a joints frame, and the largest ``dof`` of a topology frame."""
MAX_SERVER_CHARS = 200
"""Longest ``server`` name of a hello frame."""
_HEADER = struct.Struct("!I")


class WireError(ModmanError):
    """A frame that is not a valid version-1 message (it is dropped)."""


class UnsupportedVersionError(WireError):
    """A well-formed frame of a protocol version this module does not speak."""


class FrameTooLargeError(WireError):
    """A length prefix beyond :data:`MAX_FRAME_BYTES` (or zero): the byte stream cannot be trusted."""


@dataclass(frozen=True, slots=True)
class Hello:
    """First frame of a connection."""

    seq: int
    stamp: float
    server: str
    rate_hz: float


@dataclass(frozen=True, slots=True)
class Topology:
    """The connection codes of the robot, with a version that increments on every change."""

    seq: int
    stamp: float
    topology: int
    codes: str
    dof: int


@dataclass(frozen=True, slots=True)
class Joints:
    """Joint readings ``q`` (and optionally the commanded ``q_ref``) at source time ``t``."""

    seq: int
    stamp: float
    topology: int
    tick: int
    t: float
    q: tuple[float, ...]
    q_ref: tuple[float, ...] | None = None


Message = Hello | Topology | Joints


def encode(msg: Message) -> bytes:
    """The frame (length prefix included) of a message.

    The message is checked with the same rules (and limits) as :func:`decode`, so every frame
    this writes decodes back to an equal message. Numpy scalars (``np.float32``, ``np.int64``,
    ...) are written as the Python numbers of the same value.

    Raises:
        WireError: ``msg`` is not a :data:`Message`, or a field breaks a rule of the wire format
            (mistyped or non-finite value, a limit such as :data:`MAX_DOF` exceeded).
    """
    if not isinstance(msg, Hello | Topology | Joints):
        raise WireError(f"cannot encode a {type(msg).__name__}: expected a Hello, Topology or Joints frame")
    doc: dict[str, Any] = {"v": PROTOCOL_VERSION, "seq": _plain(msg.seq), "stamp": _number(msg.stamp)}
    if isinstance(msg, Joints):
        doc.update(
            type="joints",
            topology=_plain(msg.topology),
            tick=_plain(msg.tick),
            t=_number(msg.t),
            q=_numbers(msg.q),
        )
        if msg.q_ref is not None:
            doc["q_ref"] = _numbers(msg.q_ref)
    elif isinstance(msg, Topology):
        doc.update(type="topology", topology=_plain(msg.topology), codes=msg.codes, dof=_plain(msg.dof))
    else:
        doc.update(type="hello", server=msg.server, rate_hz=_number(msg.rate_hz))
    # The decoder's own checks: one set of rules and limits, so encode never writes a frame that
    # decode (on the other end) drops.
    _message(doc)
    payload = json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()
    # Unreachable with the current limits (the largest valid frame is under 64 KiB even with every
    # character of the codes escaped); kept so that raising a limit cannot produce an unreadable frame.
    if len(payload) > MAX_FRAME_BYTES:
        raise WireError(f"{doc['type']} frame {msg.seq} is {len(payload)} bytes, over {MAX_FRAME_BYTES}")
    return _HEADER.pack(len(payload)) + payload


def encode_seqs(msg: Message, seqs: Sequence[int]) -> list[bytes]:
    """The frames of ``msg`` numbered with each of ``seqs`` (``encode`` of ``msg`` with that
    ``seq``),
    checked and serialised once.

    The server sends one joints frame per tick to every client, each with that client's own
    ``seq``; encoding it once and writing only the number per client keeps a tick's work nearly
    independent of the number of clients (and the frames identical to :func:`encode`'s).

    Raises:
        WireError: As :func:`encode`, or a ``seq`` that is not an integer in ``0 .. 2**63 - 1``.
    """
    frame = encode(dataclasses.replace(msg, seq=0))
    payload = frame[_HEADER.size :]
    head = b'{"v":%d,"seq":' % PROTOCOL_VERSION
    assert payload.startswith(head + b"0,")  # the first two keys, as encode writes them
    tail = payload[len(head) + 1 :]
    out = []
    for seq in seqs:
        if isinstance(seq, bool) or not isinstance(seq, int) or not 0 <= seq < 2**63:
            raise WireError(f"seq must be an integer in 0 .. 2**63 - 1, got {shown(seq, 40)}")
        number = b"%d" % seq
        out.append(_HEADER.pack(len(head) + len(number) + len(tail)) + head + number + tail)
    return out


def _plain(x: object) -> object:
    """``x`` with a numpy scalar replaced by the Python scalar of the same value.

    ``json`` cannot write numpy scalars, and the checks of :func:`decode` (which encode reuses)
    take only Python ``int`` and ``float``; anything else is left for those checks to reject.
    """
    return x.item() if isinstance(x, np.generic) else x


def _number(x: object) -> object:
    """A float field's value as a Python float when it is a real number; else unchanged (to be rejected).

    An integer is written as a float because decode reads the field as one: ``10**300`` would
    otherwise take 301 digits on the wire and not compare equal to what comes back.
    """
    x = _plain(x)
    if isinstance(x, int) and not isinstance(x, bool):
        try:
            return float(x)
        except OverflowError:  # beyond any float: left for the finiteness check to reject
            return x
    return x


def _numbers(v: object) -> object:
    """A tuple, list or array of numbers as a list of Python floats; anything else unchanged."""
    if isinstance(v, np.ndarray):
        v = v.tolist()  # Python scalars (nested lists for N-D arrays, which the checks reject)
    if isinstance(v, tuple | list):
        return [_number(x) for x in v]
    return v


def _as_bytes(data: object, what: str) -> bytes | bytearray:
    """``data`` when it is bytes or bytearray, a memoryview's bytes; else a WireError."""
    if isinstance(data, bytes | bytearray):
        return data
    if isinstance(data, memoryview):
        return data.tobytes()  # also right for a non-contiguous or non-byte view
    raise WireError(f"{what} must be bytes, bytearray or memoryview, got {type(data).__name__}")


class FrameReader:
    """Splits a TCP byte stream into frame payloads.

    Raises :class:`FrameTooLargeError` on a zero or oversized length prefix; the reader is then
    unusable, because the next frame boundary is unknown (close the connection).
    """

    __slots__ = ("_buffer",)

    def __init__(self) -> None:
        self._buffer = bytearray()

    @property
    def pending(self) -> int:
        """Bytes received but not yet returned as a payload."""
        return len(self._buffer)

    def feed(self, data: bytes | bytearray | memoryview) -> list[bytes]:
        """Append received bytes and return the payloads now complete, in order.

        Raises:
            FrameTooLargeError: A zero or oversized length prefix.
            WireError: ``data`` is not bytes, bytearray or memoryview (nothing is appended).
        """
        self._buffer += _as_bytes(data, "FrameReader.feed: data")
        out: list[bytes] = []
        buf = self._buffer
        start = 0
        while len(buf) - start >= _HEADER.size:
            (length,) = _HEADER.unpack_from(buf, start)
            if length == 0 or length > MAX_FRAME_BYTES:
                raise FrameTooLargeError(
                    f"frame length prefix {length} is not within 1..{MAX_FRAME_BYTES} bytes"
                )
            end = start + _HEADER.size + length
            if end > len(buf):
                break
            out.append(bytes(buf[start + _HEADER.size : end]))
            start = end
        del buf[:start]
        return out


def decode(payload: bytes | bytearray | memoryview) -> Message:
    """The message of a frame payload.

    Raises:
        UnsupportedVersionError: A JSON object whose integer ``v`` is not :data:`PROTOCOL_VERSION`.
        WireError: Anything else that is not a valid version-1 message (including a ``payload``
            that is not bytes, bytearray or memoryview).
    """
    data = _as_bytes(payload, "decode: payload")
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, ValueError, RecursionError):
        raise WireError(f"frame of {len(data)} bytes is not UTF-8 JSON") from None
    if not isinstance(doc, dict):
        raise WireError(f"frame holds a JSON {type(doc).__name__}, not an object")
    return _message(doc)


def _message(doc: dict[str, Any]) -> Message:
    """The message of a decoded JSON object; the rules of the wire format, shared by encode and decode."""
    version = doc.get("v")
    # 1.0 == 1 and True == 1 in Python, but neither is the integer version the format specifies.
    if isinstance(version, bool) or not isinstance(version, int):
        raise WireError(
            f"protocol version {shown(version, 40)} is not an integer, expected {PROTOCOL_VERSION}"
        )
    if version != PROTOCOL_VERSION:
        raise UnsupportedVersionError(f"protocol version {shown(version, 40)} is not {PROTOCOL_VERSION}")
    kind = doc.get("type")
    seq = _int(doc, "seq", 0)
    stamp = _float(doc, "stamp")
    if kind == "joints":
        q = _floats(doc, "q")
        q_ref = _floats(doc, "q_ref") if doc.get("q_ref") is not None else None
        if q_ref is not None and len(q_ref) != len(q):
            raise WireError(f"joints frame {seq}: q_ref has {len(q_ref)} values, q has {len(q)}")
        return Joints(seq, stamp, _int(doc, "topology", 0), _int(doc, "tick", 0), _float(doc, "t"), q, q_ref)
    if kind == "topology":
        codes = doc.get("codes")
        if not isinstance(codes, str) or not 0 < len(codes) <= MAX_CODES_CHARS:
            raise WireError(f"topology frame {seq}: 'codes' must be a string of 1..{MAX_CODES_CHARS} chars")
        dof = _int(doc, "dof", 0)
        if dof > MAX_DOF:
            raise WireError(f"topology frame {seq}: 'dof' {dof} is over {MAX_DOF}")
        return Topology(seq, stamp, _int(doc, "topology", 0), codes, dof)
    if kind == "hello":
        server = doc.get("server")
        if not isinstance(server, str) or len(server) > MAX_SERVER_CHARS:
            raise WireError(f"hello frame {seq}: 'server' must be a string of <= {MAX_SERVER_CHARS} chars")
        rate_hz = _float(doc, "rate_hz")
        if rate_hz <= 0:
            raise WireError(f"hello frame {seq}: 'rate_hz' must be positive, got {shown(rate_hz, 40)}")
        return Hello(seq, stamp, server, rate_hz)
    raise WireError(f"unknown frame type {shown(kind, 40)}, one of: hello, topology, joints")


def _int(doc: dict[str, Any], key: str, low: int) -> int:
    v = doc.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v < 2**63:
        raise WireError(
            f"{doc.get('type')!s:.20} frame: {key!r} must be an integer >= {low}, got {shown(v, 40)}"
        )
    return v


def _finite(x: object) -> bool:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:  # an integer too large for a float
        return False


def _float(doc: dict[str, Any], key: str) -> float:
    v = doc.get(key)
    if not _finite(v):
        raise WireError(f"{doc.get('type')!s:.20} frame: {key!r} must be a finite number, got {shown(v, 40)}")
    return float(v)  # type: ignore[arg-type]


def _floats(doc: dict[str, Any], key: str) -> tuple[float, ...]:
    v = doc.get(key)
    if not isinstance(v, list):
        raise WireError(
            f"joints frame: {key!r} must be a list of at most {MAX_DOF} numbers, got {type(v).__name__}"
        )
    if len(v) > MAX_DOF:
        raise WireError(f"joints frame: {key!r} has {len(v)} values, over {MAX_DOF}")
    for x in v:
        if not _finite(x):
            raise WireError(f"joints frame: {key!r} holds {shown(x, 40)}, not a finite number")
    return tuple(float(x) for x in v)
