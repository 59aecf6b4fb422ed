"""The wire format: frames round trip, and bad bytes raise WireError (never anything else)."""

from __future__ import annotations

import json
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from modman.stream.wire import (
    MAX_FRAME_BYTES,
    FrameReader,
    FrameTooLargeError,
    Hello,
    Joints,
    Topology,
    UnsupportedVersionError,
    WireError,
    decode,
    encode,
)

MESSAGES = [
    Hello(0, 1.7e9, "modman 0.1.0", 100.0),
    Topology(1, 1.7e9 + 0.01, 3, "00010-21114-00212-22214-00512-23112-00101", 6),
    Joints(2, 1.7e9 + 0.02, 3, 41, 0.41, (0.1, -0.2, 1e-300, 3.0, -3.141592653589793, 0.0)),
    Joints(3, 1.7e9 + 0.03, 3, 42, 0.42, (0.1, 0.2), (0.15, 0.25)),
]


def _payload(doc: object) -> bytes:
    return json.dumps(doc).encode()


def _frame(payload: bytes) -> bytes:
    return struct.pack("!I", len(payload)) + payload


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_messages_round_trip_exactly(msg: object) -> None:
    frame = encode(msg)  # type: ignore[arg-type]
    (length,) = struct.unpack("!I", frame[:4])
    assert length == len(frame) - 4
    assert decode(frame[4:]) == msg


def test_payload_is_documented_json() -> None:
    doc = json.loads(encode(MESSAGES[3])[4:])
    assert doc == {
        "v": 1,
        "seq": 3,
        "stamp": 1.7e9 + 0.03,
        "type": "joints",
        "topology": 3,
        "tick": 42,
        "t": 0.42,
        "q": [0.1, 0.2],
        "q_ref": [0.15, 0.25],
    }


@given(st.lists(st.integers(1, 40), min_size=1, max_size=30))
def test_reader_reassembles_frames_split_anywhere(cuts: list[int]) -> None:
    stream = b"".join(encode(m) for m in MESSAGES * 3)
    reader, out, pos = FrameReader(), [], 0
    for n in cuts * 50:
        if pos >= len(stream):
            break
        out += reader.feed(stream[pos : pos + n])
        pos += n
    out += reader.feed(stream[pos:])
    assert [decode(p) for p in out] == MESSAGES * 3
    assert reader.pending == 0


@pytest.mark.parametrize("length", [0, MAX_FRAME_BYTES + 1, 2**32 - 1])
def test_reader_rejects_zero_or_oversized_prefix(length: int) -> None:
    with pytest.raises(FrameTooLargeError, match="length prefix"):
        FrameReader().feed(struct.pack("!I", length) + b"{}")


def test_reader_accepts_the_largest_frame() -> None:
    payload = b" " * (MAX_FRAME_BYTES - 2) + b"{}"
    assert FrameReader().feed(_frame(payload)) == [payload]


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        ([1, 2], "not an object"),
        ({"type": "joints"}, "version None"),
        ({"v": 2, "type": "joints"}, "version 2"),
        ({"v": True, "type": "hello"}, "version True"),
        ({"v": 1, "type": "nope", "seq": 0, "stamp": 0}, "unknown frame type"),
        ({"v": 1, "type": "joints", "seq": -1, "stamp": 0}, "'seq'"),
        ({"v": 1, "type": "joints", "seq": 0, "stamp": "x"}, "'stamp'"),
        (
            {"v": 1, "type": "joints", "seq": 0, "stamp": 0, "topology": 0, "tick": 0, "t": 0, "q": [1, "a"]},
            "'q'",
        ),
        (
            {
                "v": 1,
                "type": "joints",
                "seq": 0,
                "stamp": 0,
                "topology": 0,
                "tick": 0,
                "t": 0,
                "q": [1, True],
            },
            "'q'",
        ),
        (
            {"v": 1, "type": "joints", "seq": 0, "stamp": 0, "topology": 0, "tick": 0, "t": 0, "q": [1e400]},
            "'q'",
        ),
        (
            {
                "v": 1,
                "type": "joints",
                "seq": 0,
                "stamp": 0,
                "topology": 0,
                "tick": 0,
                "t": 0,
                "q": [10**400],
            },
            "'q'",
        ),
        (
            {
                "v": 1,
                "type": "joints",
                "seq": 0,
                "stamp": 0,
                "topology": 0,
                "tick": 0,
                "t": 0,
                "q": [1],
                "q_ref": [1, 2],
            },
            "q_ref",
        ),
        ({"v": 1, "type": "topology", "seq": 0, "stamp": 0, "topology": 0, "codes": "", "dof": 0}, "'codes'"),
        (
            {"v": 1, "type": "topology", "seq": 0, "stamp": 0, "topology": 0, "codes": "00010", "dof": 10**6},
            "'dof'",
        ),
        ({"v": 1, "type": "hello", "seq": 0, "stamp": 0, "server": 7, "rate_hz": 100}, "'server'"),
    ],
)
def test_decode_rejects_bad_messages(doc: object, match: str) -> None:
    with pytest.raises(WireError, match=match):
        decode(_payload(doc))


def test_unknown_version_is_its_own_error() -> None:
    with pytest.raises(UnsupportedVersionError):
        decode(_payload({"v": 99, "type": "joints"}))


@pytest.mark.parametrize("payload", [b"\xff\xfe", b"{", b"NaN", b"[" * 100000, b'{"v": NaN}'])
def test_decode_rejects_non_json(payload: bytes) -> None:
    with pytest.raises(WireError):
        decode(payload)


def test_encode_refuses_non_finite_values_and_oversized_frames() -> None:
    with pytest.raises(WireError, match="finite"):
        encode(Joints(0, 0.0, 0, 0, 0.0, (float("nan"),)))
    with pytest.raises(WireError, match="bytes, over"):
        encode(Topology(0, 0.0, 0, "0" * (MAX_FRAME_BYTES + 1), 0))


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=8) | st.dictionaries(st.text(max_size=8), inner, max_size=8),
    max_leaves=30,
)
frame_like = st.fixed_dictionaries(
    {"v": st.sampled_from([1, 1, 1, 0, 2, "1", None])},
    optional={
        "type": st.sampled_from(["hello", "topology", "joints", "other", 3]),
        "seq": json_values,
        "stamp": json_values,
        "topology": json_values,
        "tick": json_values,
        "t": json_values,
        "q": st.lists(st.floats() | st.integers(), max_size=10) | json_values,
        "q_ref": st.lists(st.floats(), max_size=10) | json_values,
        "codes": st.text(max_size=50) | json_values,
        "dof": json_values,
        "server": json_values,
        "rate_hz": json_values,
    },
)


@given(st.binary(max_size=300) | frame_like.map(lambda d: json.dumps(d).encode()))
def test_decode_of_anything_returns_a_message_or_raises_wire_error(payload: bytes) -> None:
    try:
        msg = decode(payload)
    except WireError:
        return
    assert isinstance(msg, Hello | Topology | Joints)


@given(st.binary(max_size=2000))
def test_reader_of_any_bytes_returns_payloads_or_raises_frame_too_large(data: bytes) -> None:
    try:
        payloads = FrameReader().feed(data)
    except FrameTooLargeError:
        return
    assert all(0 < len(p) <= MAX_FRAME_BYTES for p in payloads)
