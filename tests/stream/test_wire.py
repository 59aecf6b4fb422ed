"""The wire format: frames round trip, and bad bytes raise WireError (never anything else)."""

from __future__ import annotations

import dataclasses
import json
import struct
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modman.stream import wire
from modman.stream.wire import (
    MAX_CODES_CHARS,
    MAX_DOF,
    MAX_FRAME_BYTES,
    MAX_SERVER_CHARS,
    FrameReader,
    FrameTooLargeError,
    Hello,
    Joints,
    Message,
    Topology,
    UnsupportedVersionError,
    WireError,
    decode,
    encode,
)

MESSAGES: list[Message] = [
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
        ({"v": 1, "type": "hello", "seq": 0, "stamp": 0, "server": "s" * 201, "rate_hz": 100}, "'server'"),
        ({"v": 1, "type": "hello", "seq": 0, "stamp": 0, "server": "s", "rate_hz": 0}, "'rate_hz'"),
        ({"v": 1, "type": "hello", "seq": 0, "stamp": 0, "server": "s", "rate_hz": -0.0}, "'rate_hz'"),
        ({"v": 1, "type": "hello", "seq": 0, "stamp": 0, "server": "s", "rate_hz": -100}, "'rate_hz'"),
        ({"v": 1, "type": "hello", "seq": 0, "stamp": 0, "server": "s", "rate_hz": 10**400}, "'rate_hz'"),
        ({"v": 1.0, "type": "hello", "seq": 0, "stamp": 0, "server": "s", "rate_hz": 100}, "version 1.0"),
        ({"v": "1", "type": "hello", "seq": 0, "stamp": 0, "server": "s", "rate_hz": 100}, "version '1'"),
        (
            {
                "v": 1,
                "type": "joints",
                "seq": 0,
                "stamp": 0,
                "topology": 0,
                "tick": 0,
                "t": 0,
                "q": [0] * 257,
            },
            "'q' has 257 values, over 256",
        ),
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


def test_encode_refuses_non_finite_values_and_oversized_frames(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(WireError, match="finite"):
        encode(Joints(0, 0.0, 0, 0, 0.0, (float("nan"),)))
    # The field limits keep every valid frame under MAX_FRAME_BYTES, so the size guard is reached
    # only with a smaller cap.
    monkeypatch.setattr(wire, "MAX_FRAME_BYTES", 100)
    with pytest.raises(WireError, match="bytes, over 100"):
        encode(Joints(0, 0.0, 0, 0, 0.0, (0.1,) * 20))


def test_the_largest_valid_frames_fit_in_a_frame() -> None:
    worst = -2.2250738585072014e-308  # one of the longest float reprs (24 characters)
    widest = "\U0001f916"  # 12 bytes once JSON escapes it as a surrogate pair
    frames: list[Message] = [
        Joints(2**63 - 1, worst, 2**63 - 1, 2**63 - 1, worst, (worst,) * MAX_DOF, (worst,) * MAX_DOF),
        Topology(2**63 - 1, worst, 2**63 - 1, widest * MAX_CODES_CHARS, MAX_DOF),
        Hello(2**63 - 1, worst, widest * MAX_SERVER_CHARS, worst * -1),
    ]
    for msg in frames:
        frame = encode(msg)
        assert len(frame) - 4 <= MAX_FRAME_BYTES
        assert [decode(p) for p in FrameReader().feed(frame)] == [msg]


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


# --- what decode accepts as a payload, FrameReader as data, encode as a message ---------------

GOOD_PAYLOAD = encode(MESSAGES[2])[4:]


@pytest.mark.parametrize("convert", [bytes, bytearray, memoryview], ids=lambda c: c.__name__)
def test_decode_and_feed_take_any_bytes_like(convert: type) -> None:
    assert decode(convert(GOOD_PAYLOAD)) == MESSAGES[2]
    assert FrameReader().feed(convert(encode(MESSAGES[2]))) == [GOOD_PAYLOAD]


def test_decode_and_feed_take_a_non_contiguous_memoryview() -> None:
    spread = bytearray(2 * len(GOOD_PAYLOAD))
    spread[::2] = GOOD_PAYLOAD
    view = memoryview(spread)[::2]
    assert not view.contiguous
    assert decode(view) == MESSAGES[2]


@pytest.mark.parametrize("payload", [None, GOOD_PAYLOAD.decode(), 123, [1, 2], {"v": 1}])
def test_decode_rejects_a_payload_that_is_not_bytes(payload: object) -> None:
    with pytest.raises(
        WireError, match=f"payload must be bytes, bytearray or memoryview, got {type(payload).__name__}"
    ):
        decode(payload)  # type: ignore[arg-type]


@pytest.mark.parametrize("data", [None, "abcd", 4, [0, 0, 0, 2]])
def test_reader_rejects_data_that_is_not_bytes_and_keeps_its_buffer(data: object) -> None:
    reader = FrameReader()
    frame = encode(MESSAGES[0])
    assert reader.feed(frame[:5]) == []
    with pytest.raises(
        WireError, match=f"data must be bytes, bytearray or memoryview, got {type(data).__name__}"
    ):
        reader.feed(data)  # type: ignore[arg-type]
    assert reader.pending == 5
    assert reader.feed(frame[5:]) == [frame[4:]]


@pytest.mark.parametrize("msg", ["abc", None, {"v": 1}, b"\x00\x00\x00\x02{}", (0, 0.0, "s", 1.0)])
def test_encode_rejects_what_is_not_a_frame(msg: object) -> None:
    with pytest.raises(WireError, match=f"cannot encode a {type(msg).__name__}: expected a Hello"):
        encode(msg)  # type: ignore[arg-type]


def test_encode_writes_numpy_scalars_and_arrays_as_python_numbers() -> None:
    q32 = np.array([0.1, -2.5], dtype=np.float32)
    msg = Joints(np.int64(7), np.float64(1.7e9), np.uint8(3), np.int32(41), np.float32(0.25), tuple(q32))  # type: ignore[arg-type]
    back = decode(encode(msg)[4:])
    assert back == Joints(7, 1.7e9, 3, 41, 0.25, (float(q32[0]), -2.5))
    assert all(type(x) is float for x in back.q)
    assert decode(encode(Joints(0, 0.0, 0, 0, 0.0, np.array([1.0, 2.0]), np.arange(2)))[4:]) == Joints(  # type: ignore[arg-type]
        0, 0.0, 0, 0, 0.0, (1.0, 2.0), (0.0, 1.0)
    )
    assert decode(encode(Topology(0, 0.0, np.int16(2), np.str_("00010"), np.int64(0)))[4:]) == Topology(  # type: ignore[arg-type]
        0, 0.0, 2, "00010", 0
    )
    assert decode(encode(Hello(0, 0.0, "s", np.float32(100)))[4:]) == Hello(0, 0.0, "s", 100.0)  # type: ignore[arg-type]


def test_encode_writes_a_huge_integer_float_field_as_a_float() -> None:
    doc = json.loads(encode(Joints(0, 10**300, 0, 0, 0, (1,)))[4:])  # type: ignore[arg-type]
    assert doc["stamp"] == 1e300 and isinstance(doc["stamp"], float) and doc["q"] == [1.0]


BAD_FRAMES = [
    (Joints(0, 0.0, 0, 0, 0.0, (0.0,) * (MAX_DOF + 1)), "'q' has 257 values, over 256"),
    (Joints(0, 0.0, 0, 0, 0.0, (0.0,) * 10000), "'q' has 10000 values"),
    (Joints(0, 0.0, 0, 0, 0.0, (0.0,), (0.0,) * (MAX_DOF + 1)), "'q_ref' has 257 values"),
    (Joints(0, 0.0, 0, 0, 0.0, (0.0,), (0.0, 1.0)), "q_ref has 2 values, q has 1"),
    (Joints(0, 0.0, 0, 0, 0.0, (np.bool_(True),)), "'q' holds True"),  # type: ignore[arg-type]
    (Joints(0, 0.0, 0, 0, 0.0, (0.0, "1")), "'q' holds '1'"),  # type: ignore[arg-type]
    (Joints(0, 0.0, 0, 0, 0.0, np.zeros((2, 2))), "'q' holds"),  # type: ignore[arg-type]
    (Joints(0, 0.0, 0, 0, 0.0, "abc"), "'q' must be a list"),  # type: ignore[arg-type]
    (Joints(0, 0.0, 0, 0, np.float64("inf"), ()), "'t' must be a finite number"),
    (Joints(0, 10**400, 0, 0, 0.0, ()), "'stamp' must be a finite number"),  # type: ignore[arg-type]
    (Joints(-1, 0.0, 0, 0, 0.0, ()), "'seq' must be an integer >= 0"),
    (Joints(2**63, 0.0, 0, 0, 0.0, ()), "'seq' must be an integer"),
    (Joints(0, 0.0, 0, 1.5, 0.0, ()), "'tick' must be an integer"),  # type: ignore[arg-type]
    (Joints(0, 0.0, True, 0, 0.0, ()), "'topology' must be an integer"),
    (Topology(0, 0.0, 0, "", 0), "'codes' must be a string of 1..4096"),
    (Topology(0, 0.0, 0, "0" * (MAX_CODES_CHARS + 1), 0), "'codes' must be a string of 1..4096"),
    (Topology(0, 0.0, 0, "0" * (MAX_FRAME_BYTES + 1), 0), "'codes' must be a string of 1..4096"),
    (Topology(0, 0.0, 0, "00010", MAX_DOF + 1), "'dof' 257 is over 256"),
    (Topology(0, 0.0, 0, "00010", np.int64(-1)), "'dof' must be an integer >= 0"),  # type: ignore[arg-type]
    (Hello(0, 0.0, "s" * (MAX_SERVER_CHARS + 1), 100.0), "'server' must be a string of <= 200"),
    (Hello(0, 0.0, None, 100.0), "'server' must be a string"),  # type: ignore[arg-type]
    (Hello(0, 0.0, "s", 0.0), "'rate_hz' must be positive"),
    (Hello(0, 0.0, "s", -100.0), "'rate_hz' must be positive"),
    (Hello(0, 0.0, "s", float("nan")), "'rate_hz' must be a finite number"),
]


@pytest.mark.parametrize(("msg", "match"), BAD_FRAMES, ids=[m for _, m in BAD_FRAMES])
def test_encode_refuses_what_decode_would_drop(msg: object, match: str) -> None:
    with pytest.raises(WireError, match=match):
        encode(msg)  # type: ignore[arg-type]


# --- encode and decode agree ------------------------------------------------------------------

ints = st.integers(0, 2**63 - 1)
floats = st.floats(allow_nan=False, allow_infinity=False)
q_values = st.lists(floats, max_size=MAX_DOF).map(tuple)
valid_messages = st.one_of(
    st.builds(
        Hello,
        ints,
        floats,
        st.text(max_size=MAX_SERVER_CHARS),
        st.floats(min_value=0.0, exclude_min=True, allow_infinity=False),
    ),
    st.builds(
        Topology, ints, floats, ints, st.text(min_size=1, max_size=MAX_CODES_CHARS), st.integers(0, MAX_DOF)
    ),
    q_values.flatmap(
        lambda q: st.builds(
            Joints,
            ints,
            floats,
            ints,
            ints,
            floats,
            st.just(q),
            st.none() | st.lists(floats, min_size=len(q), max_size=len(q)).map(tuple),
        )
    ),
)


@given(valid_messages)
def test_every_valid_message_encodes_and_decodes_back_equal(msg: Hello | Topology | Joints) -> None:
    frame = encode(msg)
    assert [decode(p) for p in FrameReader().feed(frame)] == [msg]


# Anything at all in a field, numpy scalars included.
anything = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**64), 2**64),
    st.floats(),
    st.text(max_size=5),
    st.builds(np.float32, st.floats(width=32)),
    st.builds(np.int64, st.integers(-(2**63), 2**63 - 1)),
    st.builds(np.bool_, st.booleans()),
    st.lists(st.floats() | st.integers() | st.none(), max_size=3).map(tuple),
    st.integers(MAX_DOF - 1, MAX_DOF + 2).map(lambda n: (0.5,) * n),
    st.integers(MAX_CODES_CHARS - 1, MAX_CODES_CHARS + 1).map(lambda n: "0" * n),
)


def numpy_twin(value: object) -> st.SearchStrategy[object]:
    """The value, or the same value as numpy scalars (float32 rounds it, or overflows to inf)."""
    if isinstance(value, bool) or not isinstance(value, int | float | tuple):
        return st.just(value)
    if isinstance(value, int):
        return st.sampled_from([value, np.uint64(value)])
    with np.errstate(over="ignore"):
        if isinstance(value, float):
            return st.sampled_from([value, np.float64(value), np.float32(value)])
        twins = [tuple(np.float64(x) for x in value), tuple(np.float32(x) for x in value)]
    return st.sampled_from([value, *twins])


@st.composite
def any_messages(draw: st.DrawFn) -> Hello | Topology | Joints:
    """A valid message with up to two fields replaced by anything or by their numpy twin."""
    msg = draw(valid_messages)
    names = [f.name for f in dataclasses.fields(msg)]
    changes: dict[str, Any] = {
        name: draw(anything | numpy_twin(getattr(msg, name)))
        for name in draw(st.lists(st.sampled_from(names), max_size=2, unique=True))
    }
    return dataclasses.replace(msg, **changes)


@given(any_messages())
def test_everything_encode_accepts_decodes_back_equal(msg: Hello | Topology | Joints) -> None:
    try:
        frame = encode(msg)
    except WireError:
        return
    payloads = FrameReader().feed(frame)
    assert len(payloads) == 1
    assert decode(payloads[0]) == msg


@given(frame_like.map(lambda d: json.dumps(d).encode()))
def test_everything_decode_accepts_encodes_again(payload: bytes) -> None:
    try:
        msg = decode(payload)
    except WireError:
        return
    assert decode(encode(msg)[4:]) == msg


@given(
    seqs=st.lists(st.integers(0, 2**63 - 1), max_size=20),
    q=st.lists(st.floats(-1e6, 1e6), max_size=8),
    tick=st.integers(0, 2**63 - 1),
    with_ref=st.booleans(),
)
def test_encode_seqs_writes_exactly_what_encode_writes(
    seqs: list[int], q: list[float], tick: int, with_ref: bool
) -> None:
    from modman.stream.wire import encode_seqs

    msg = Joints(0, 1.5, 3, tick, 0.25, tuple(q), tuple(q) if with_ref else None)
    frames = encode_seqs(msg, seqs)
    assert frames == [
        encode(Joints(s, 1.5, 3, tick, 0.25, tuple(q), tuple(q) if with_ref else None)) for s in seqs
    ]
    for s, frame in zip(seqs, frames, strict=True):
        assert decode(frame[4:]).seq == s


def test_encode_seqs_refuses_bad_numbers() -> None:
    from modman.stream.wire import encode_seqs

    msg = Joints(0, 1.5, 3, 1, 0.25, (0.0,), None)
    for bad in (-1, 2**63, True, 1.0):
        with pytest.raises(WireError, match="seq must be an integer"):
            encode_seqs(msg, [bad])  # type: ignore[list-item]
