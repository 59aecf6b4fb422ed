"""The stream's wire format, version 1: length-prefixed JSON frames.

A frame is a 4-byte big-endian unsigned payload length ``L`` followed by ``L`` bytes of UTF-8
JSON holding one object (``1 <= L <= MAX_FRAME_BYTES``). Every object carries::

    v      protocol version (this module speaks PROTOCOL_VERSION = 1)
    type   "hello" | "topology" | "joints" | "world" | "objects" | "image"
    seq    frame number on this connection, 0, 1, 2, ... (a gap is a frame the server dropped)
    stamp  sender wall clock at send, seconds since the Unix epoch (end-to-end latency)

and per type::

    hello     server (str), rate_hz (float > 0)              first frame of every connection
    topology  topology (int version), codes (str), dof (int)  on connect and on every change
    joints    topology (int), tick (int), t (float, source time in s), q (dof floats),
              optional q_ref (dof floats: the commanded positions, for tracking error)
    world     world (int version), fixtures (list of shapes), objects (list of shapes)
              on connect (when there is one) and on every change; both lists empty: no world
    objects   world (int), poses (object: name -> [x, y, z, qw, qx, qy, qz])
              the objects' latest poses, at most once per tick and only when they moved
    image     world (int), width, height (int), format ("jpeg" | "png"), data (base64 str),
              caption (str)                                on connect and whenever a picture is taken

A shape is ``{"name", "kind", "size", "pose", "rgba"}``: ``name`` 1..MAX_NAME_CHARS printable
characters without ``/`` (a node of the viewer's scene tree; unique within its list), ``kind``
``"box"`` or ``"cylinder"``, ``size`` three positive numbers (a box's full extents along its own
x, y, z; a cylinder's diameter, diameter and height, its axis its own z), ``pose`` the shape's
centre and orientation in the world frame, ``rgba`` four numbers in
``[0, 1]``. A pose is ``[x, y, z, qw, qx, qy, qz]`` (m; the project's one quaternion order, scalar
first) with a quaternion of unit length within QUAT_TOL. A world holds at most MAX_SHAPES shapes
in all, an objects frame at most MAX_SHAPES poses. ``objects`` and ``image`` frames name the
``world`` version they belong to (a receiver drops those of another world). The image's ``data``
is standard base64 (RFC 4648, padded) of at most MAX_IMAGE_BYTES bytes beginning with the
format's signature (JPEG ``FF D8 FF``, PNG ``89 50 4E 47 0D 0A 1A 0A``); ``width`` and
``height`` are 1..MAX_IMAGE_SIDE and ``caption`` at most MAX_CAPTION_CHARS printable characters
(shown as plain text). The wire
checks the encoding's framing, not the picture: a receiver decodes it and drops one whose size
differs from ``width`` x ``height``. The demo sends the wrist camera's picture downsampled to
320 x 240 as JPEG (:func:`modman.viz.pickplace.picture`: 4.6 KiB measured for its first trial,
and at a lower quality when a picture would exceed MAX_IMAGE_BYTES, which a 64 KiB frame holds
after base64's 4/3 with room for the other fields).

The three world types are additions to version 1 (``v`` stays 1): a server sends them only for a
source that has a world. A client of an older version of this module, which knows only the first
three types, drops each frame of the others as undecodable (it counts it as a bad frame, and the
``seq`` gap it leaves as a lost one, and logs a rate-limited warning) and keeps its connection,
its model and its joints.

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

import base64
import binascii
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
    "IMAGE_FORMATS",
    "MAX_CAPTION_CHARS",
    "MAX_CODES_CHARS",
    "MAX_DOF",
    "MAX_FRAME_BYTES",
    "MAX_IMAGE_BYTES",
    "MAX_IMAGE_SIDE",
    "MAX_NAME_CHARS",
    "MAX_SERVER_CHARS",
    "MAX_SHAPES",
    "PROTOCOL_VERSION",
    "QUAT_TOL",
    "SHAPE_KINDS",
    "FrameReader",
    "FrameTooLargeError",
    "Hello",
    "Image",
    "Joints",
    "Message",
    "Objects",
    "Shape",
    "Topology",
    "UnsupportedVersionError",
    "WireError",
    "World",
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
MAX_SHAPES = 64
"""Most shapes of a world frame (fixtures and objects together) and poses of an objects frame (our
choice: the pick-and-place cell has 6 fixtures and 1-3 objects; 64 shapes with the longest names,
every character escaped, still fit in a frame)."""
MAX_NAME_CHARS = 64
"""Longest shape name."""
MAX_IMAGE_BYTES = 45 * 1024
"""Largest encoded picture of an image frame (before base64): 60 KiB of base64, which leaves room
in a frame for the other fields and the longest caption with every character escaped."""
MAX_IMAGE_SIDE = 1024
"""Largest ``width`` and ``height`` of an image frame, pixels."""
MAX_CAPTION_CHARS = 200
"""Longest caption of an image frame."""
QUAT_TOL = 1e-6
"""How far from unit length a pose's quaternion may be (senders write normalised quaternions:
their length is 1 to float64 precision, and JSON carries floats exactly)."""
SHAPE_KINDS = ("box", "cylinder")
IMAGE_FORMATS = {"jpeg": b"\xff\xd8\xff", "png": b"\x89PNG\r\n\x1a\n"}
"""The formats of an image frame and the signature their data begins with."""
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


@dataclass(frozen=True, slots=True)
class Shape:
    """A box or a cylinder of a world frame (see the module docstring).

    Attributes:
        name: Its name, unique within its list (objects are moved by name).
        kind: ``"box"`` or ``"cylinder"``.
        size: A box's full extents along its x, y, z; a cylinder's diameter, diameter, height
            (its axis is its z), m.
        pose: ``(x, y, z, qw, qx, qy, qz)`` its centre and orientation in the world frame.
        rgba: Colour, four numbers in ``[0, 1]``.
    """

    name: str
    kind: str
    size: tuple[float, ...]
    pose: tuple[float, ...]
    rgba: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class World:
    """The fixtures and objects shown with the robot; version ``world`` (no shapes: no world)."""

    seq: int
    stamp: float
    world: int
    fixtures: tuple[Shape, ...] = ()
    objects: tuple[Shape, ...] = ()

    @property
    def empty(self) -> bool:
        """No fixtures and no objects: the receiver removes what it drew."""
        return not self.fixtures and not self.objects


@dataclass(frozen=True, slots=True)
class Objects:
    """The latest poses of objects of world ``world``: ``((name, (x, y, z, qw, qx, qy, qz)), ...)``."""

    seq: int
    stamp: float
    world: int
    poses: tuple[tuple[str, tuple[float, ...]], ...]


@dataclass(frozen=True, slots=True)
class Image:
    """An encoded colour picture (``format`` ``"jpeg"`` or ``"png"``) of world ``world``."""

    seq: int
    stamp: float
    world: int
    width: int
    height: int
    format: str
    data: bytes
    caption: str = ""


Message = Hello | Topology | Joints | World | Objects | Image


def encode(msg: Message) -> bytes:
    """The frame (length prefix included) of a message.

    The message is checked with the same rules (and limits) as :func:`decode`, so every frame
    this writes decodes back to an equal message. Numpy scalars (``np.float32``, ``np.int64``,
    ...) are written as the Python numbers of the same value.

    Raises:
        WireError: ``msg`` is not a :data:`Message`, or a field breaks a rule of the wire format
            (mistyped or non-finite value, a limit such as :data:`MAX_DOF` exceeded).
    """
    if not isinstance(msg, Hello | Topology | Joints | World | Objects | Image):
        raise WireError(
            f"cannot encode a {type(msg).__name__}: expected a Hello, Topology, Joints, World, Objects "
            "or Image frame"
        )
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
    elif isinstance(msg, World):
        doc.update(
            type="world",
            world=_plain(msg.world),
            fixtures=_shape_docs(msg.fixtures),
            objects=_shape_docs(msg.objects),
        )
    elif isinstance(msg, Objects):
        if not isinstance(msg.poses, tuple | list):
            raise WireError(
                f"objects frame: 'poses' must be (name, pose) pairs, got {type(msg.poses).__name__}"
            )
        try:
            poses = {name: _numbers(pose) for name, pose in msg.poses}
        except (TypeError, ValueError):
            raise WireError("objects frame: 'poses' must be (name, pose) pairs") from None
        if len(poses) != len(msg.poses):
            raise WireError("objects frame: 'poses' names an object twice")
        doc.update(type="objects", world=_plain(msg.world), poses=poses)
    elif isinstance(msg, Image):
        if not isinstance(msg.data, bytes | bytearray | memoryview):
            raise WireError(f"image frame: 'data' must be bytes, got {type(msg.data).__name__}")
        doc.update(
            type="image",
            world=_plain(msg.world),
            width=_plain(msg.width),
            height=_plain(msg.height),
            format=msg.format,
            data=base64.b64encode(bytes(msg.data)).decode("ascii"),
            caption=msg.caption,
        )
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


def _shape_docs(shapes: object) -> object:
    """Shapes as the JSON objects of a world frame; anything else unchanged (to be rejected)."""
    if not isinstance(shapes, tuple | list):
        return shapes
    return [
        {
            "name": s.name,
            "kind": s.kind,
            "size": _numbers(s.size),
            "pose": _numbers(s.pose),
            "rgba": _numbers(s.rgba),
        }
        if isinstance(s, Shape)
        else _not_a_shape(s)
        for s in shapes
    ]


def _not_a_shape(s: object) -> dict[str, Any]:
    raise WireError(f"world frame: a shape must be a Shape, got {type(s).__name__}")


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
    if kind == "world":
        world = _int(doc, "world", 0)
        fixtures = _shapes(doc, "fixtures", seq)
        objects = _shapes(doc, "objects", seq)
        if len(fixtures) + len(objects) > MAX_SHAPES:
            raise WireError(f"world frame {seq}: {len(fixtures) + len(objects)} shapes, over {MAX_SHAPES}")
        return World(seq, stamp, world, fixtures, objects)
    if kind == "objects":
        world = _int(doc, "world", 0)
        poses = doc.get("poses")
        if not isinstance(poses, dict) or len(poses) > MAX_SHAPES:
            raise WireError(
                f"objects frame {seq}: 'poses' must be an object of at most {MAX_SHAPES} name: pose entries"
            )
        out = []
        for name, pose in poses.items():
            _name(name, f"objects frame {seq}")
            out.append((name, _pose(pose, f"objects frame {seq}, object {name!r}")))
        return Objects(seq, stamp, world, tuple(out))
    if kind == "image":
        return _image(doc, seq, stamp)
    raise WireError(
        f"unknown frame type {shown(kind, 40)}, one of: hello, topology, joints, world, objects, image"
    )


def _name(name: object, where: str) -> str:
    if (
        not isinstance(name, str)
        or not 0 < len(name) <= MAX_NAME_CHARS
        or not name.isprintable()
        or "/" in name  # a name is a node of the viewer's scene tree: no nesting under another
    ):
        raise WireError(
            f"{where}: a name must be 1..{MAX_NAME_CHARS} printable characters without '/',"
            f" got {shown(name, 40)}"
        )
    return name


def _vector(v: object, n: int, where: str, key: str) -> tuple[float, ...]:
    if not isinstance(v, list) or len(v) != n or not all(_finite(x) for x in v):
        raise WireError(f"{where}: {key!r} must be a list of {n} finite numbers, got {shown(v, 60)}")
    return tuple(float(x) for x in v)


def _pose(v: object, where: str) -> tuple[float, ...]:
    pose = _vector(v, 7, where, "pose")
    norm = math.sqrt(sum(x * x for x in pose[3:]))
    if abs(norm - 1.0) > QUAT_TOL:
        raise WireError(
            f"{where}: the pose's quaternion (qw, qx, qy, qz) must be unit length within {QUAT_TOL:g}, "
            f"has length {norm:.6g}"
        )
    return pose


def _shapes(doc: dict[str, Any], key: str, seq: int) -> tuple[Shape, ...]:
    items = doc.get(key)
    if not isinstance(items, list) or len(items) > MAX_SHAPES:
        raise WireError(f"world frame {seq}: {key!r} must be a list of at most {MAX_SHAPES} shapes")
    out: list[Shape] = []
    names: set[str] = set()
    for k, item in enumerate(items):
        where = f"world frame {seq}, {key} {k}"
        if not isinstance(item, dict):
            raise WireError(f"{where}: a shape must be a JSON object, got {type(item).__name__}")
        name = _name(item.get("name"), where)
        if name in names:
            raise WireError(f"{where}: the name {name!r} is used twice")
        names.add(name)
        kind = item.get("kind")
        if kind not in SHAPE_KINDS:
            raise WireError(f"{where}: 'kind' {shown(kind, 40)} is not one of: {', '.join(SHAPE_KINDS)}")
        size = _vector(item.get("size"), 3, where, "size")
        if min(size) <= 0.0:
            raise WireError(f"{where}: 'size' must be positive, got {list(size)}")
        rgba = _vector(item.get("rgba"), 4, where, "rgba")
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise WireError(f"{where}: 'rgba' must be four numbers in [0, 1], got {list(rgba)}")
        out.append(Shape(name, str(kind), size, _pose(item.get("pose"), where), rgba))
    return tuple(out)


def _image(doc: dict[str, Any], seq: int, stamp: float) -> Image:
    where = f"image frame {seq}"
    world = _int(doc, "world", 0)
    width, height = _int(doc, "width", 1), _int(doc, "height", 1)
    if width > MAX_IMAGE_SIDE or height > MAX_IMAGE_SIDE:
        raise WireError(f"{where}: {width} x {height} pixels, over {MAX_IMAGE_SIDE} a side")
    fmt = doc.get("format")
    if not isinstance(fmt, str) or fmt not in IMAGE_FORMATS:
        raise WireError(f"{where}: 'format' {shown(fmt, 40)} is not one of: {', '.join(IMAGE_FORMATS)}")
    text = doc.get("data")
    # base64 of MAX_IMAGE_BYTES is 4 * ceil(MAX_IMAGE_BYTES / 3) characters: refuse longer text
    # before decoding it
    if not isinstance(text, str) or len(text) > 4 * -(-MAX_IMAGE_BYTES // 3):
        raise WireError(f"{where}: 'data' must be base64 of at most {MAX_IMAGE_BYTES} bytes")
    try:
        data = binascii.a2b_base64(text.encode("ascii"), strict_mode=True)
    except (UnicodeEncodeError, binascii.Error, ValueError):
        raise WireError(f"{where}: 'data' is not standard padded base64") from None
    if len(data) > MAX_IMAGE_BYTES or not data.startswith(IMAGE_FORMATS[fmt]):
        raise WireError(
            f"{where}: 'data' must be a {fmt} picture (its signature first) "
            f"of at most {MAX_IMAGE_BYTES} bytes"
        )
    caption = doc.get("caption")
    if not isinstance(caption, str) or len(caption) > MAX_CAPTION_CHARS or not caption.isprintable():
        raise WireError(f"{where}: 'caption' must be at most {MAX_CAPTION_CHARS} printable characters")
    return Image(seq, stamp, world, width, height, fmt, data, caption)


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
