"""The world frames of the stream (world, objects, image): the wire, the server and the client."""

from __future__ import annotations

import base64
import json
import math
import struct
import time
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_6DOF, so3
from modman.errors import ConfigurationError
from modman.stream import ManualSource, OverlaySource, StreamClient, StreamServer
from modman.stream.wire import (
    MAX_FRAME_BYTES,
    MAX_IMAGE_BYTES,
    MAX_NAME_CHARS,
    MAX_SHAPES,
    FrameReader,
    Image,
    Objects,
    Shape,
    WireError,
    World,
    decode,
    encode,
)
from tests.waiting import wait_until as _wait

JPEG = b"\xff\xd8\xff\xe0" + bytes(range(256)) * 4  # a JPEG signature: the wire checks no more
PNG = b"\x89PNG\r\n\x1a\n" + b"\x00" * 40
TABLE = Shape(
    "table", "box", (0.75, 1.2, 0.05), (0.6, -0.15, -0.025, 1.0, 0.0, 0.0, 0.0), (0.6, 0.5, 0.4, 1.0)
)
CAN = Shape(
    "object0", "cylinder", (0.04, 0.04, 0.06), (0.6, 0.0, 0.03, 0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 1.0)
)


def wait_until(condition: Callable[[], bool], timeout: float = 5.0) -> bool:
    return _wait(condition, timeout, poll=0.01)


def payload(doc: object) -> bytes:
    return json.dumps(doc).encode()


def roundtrip(msg: object) -> object:
    frame = encode(msg)  # type: ignore[arg-type]
    (length,) = struct.unpack("!I", frame[:4])
    assert length == len(frame) - 4 <= MAX_FRAME_BYTES
    [p] = FrameReader().feed(frame)
    return decode(p)


# --- the wire ---------------------------------------------------------------------------------

unit = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1)
finite = st.floats(-1e6, 1e6, allow_nan=False)
poses = st.tuples(finite, finite, finite, unit).map(
    lambda t: (t[0], t[1], t[2], *(np.array(t[3]) / np.linalg.norm(t[3])).tolist())
)
# str.isprintable(): no control, format, surrogate, private, unassigned or separator characters
# but the space
_printable = st.characters(
    exclude_categories=("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp", "Zs"), exclude_characters="/"
) | st.just(" ")
names = st.text(_printable, min_size=1, max_size=MAX_NAME_CHARS)
shapes = st.builds(
    Shape,
    name=names,
    kind=st.sampled_from(["box", "cylinder"]),
    size=st.tuples(*[st.floats(1e-6, 10.0)] * 3),
    pose=poses,
    rgba=st.tuples(*[st.floats(0.0, 1.0)] * 4),
)


def _unique(items: list[Shape]) -> tuple[Shape, ...]:
    return tuple({s.name: s for s in items}.values())


@settings(max_examples=60, deadline=None)
@given(
    fixtures=st.lists(shapes, max_size=6).map(_unique),
    objects=st.lists(shapes, max_size=4).map(_unique),
    world=st.integers(0, 2**63 - 1),
    moved=st.lists(st.tuples(names, poses), max_size=5, unique_by=lambda p: p[0]),
    data=st.binary(max_size=300),
    fmt=st.sampled_from(["jpeg", "png"]),
    caption=st.text(_printable | st.just("/"), max_size=200),
)
def test_world_objects_and_image_round_trip_exactly(
    fixtures: tuple[Shape, ...],
    objects: tuple[Shape, ...],
    world: int,
    moved: list[tuple[str, tuple[float, ...]]],
    data: bytes,
    fmt: str,
    caption: str,
) -> None:
    sig = JPEG[:3] if fmt == "jpeg" else PNG[:8]
    for msg in (
        World(3, 1.5, world, fixtures, objects),
        Objects(4, 2.5, world, tuple(moved)),
        Image(5, 3.5, world, 320, 240, fmt, sig + data, caption),
    ):
        assert roundtrip(msg) == msg


def test_the_image_is_base64_in_the_json_and_an_empty_world_is_empty() -> None:
    doc = json.loads(encode(Image(0, 0.0, 1, 2, 1, "png", PNG, "c"))[4:])
    assert doc["type"] == "image" and base64.b64decode(doc["data"], validate=True) == PNG
    doc = json.loads(encode(World(0, 0.0, 2))[4:])
    assert doc == {"v": 1, "seq": 0, "stamp": 0.0, "type": "world", "world": 2, "fixtures": [], "objects": []}
    assert World(0, 0.0, 2).empty and not World(0, 0.0, 2, (TABLE,)).empty


def test_the_largest_world_objects_and_image_frames_fit() -> None:
    # every name as long as allowed and every character escaped by JSON (\uXXXX: 6 bytes each;
    # a printable non-ASCII character is escaped as a control character was)
    worst = [
        Shape(
            "\u00e9" * (MAX_NAME_CHARS - 2) + f"{k:02d}",
            "cylinder",
            (1e-300,) * 3,
            (-1e300,) * 3 + (1.0, 0, 0, 0),
            (1 / 3,) * 4,
        )
        for k in range(MAX_SHAPES)
    ]
    assert roundtrip(World(2**63 - 1, -1e300, 2**63 - 1, (), tuple(worst)))
    assert roundtrip(Objects(2**63 - 1, -1e300, 2**63 - 1, tuple((s.name, s.pose) for s in worst)))
    data = JPEG[:3] + b"\xff" * (MAX_IMAGE_BYTES - 3)
    assert roundtrip(Image(2**63 - 1, -1e300, 2**63 - 1, 1024, 1024, "jpeg", data, "\u00e9" * 200))


def _world(**over: object) -> dict[str, object]:
    shape = {
        "name": "a",
        "kind": "box",
        "size": [1, 1, 1],
        "pose": [0, 0, 0, 1, 0, 0, 0],
        "rgba": [1, 1, 1, 1],
    }
    shape.update(over.pop("shape", {}))  # type: ignore[call-overload]
    doc: dict[str, object] = {
        "v": 1,
        "type": "world",
        "seq": 0,
        "stamp": 0,
        "world": 1,
        "fixtures": [shape],
        "objects": [],
    }
    doc.update(over)
    return doc


def _image(**over: object) -> dict[str, object]:
    doc: dict[str, object] = {
        "v": 1, "type": "image", "seq": 0, "stamp": 0, "world": 1, "width": 4, "height": 3,
        "format": "jpeg", "data": base64.b64encode(JPEG).decode(), "caption": "",
    }  # fmt: skip
    doc.update(over)
    return doc


def _objects(poses: object) -> dict[str, object]:
    return {"v": 1, "type": "objects", "seq": 0, "stamp": 0, "world": 1, "poses": poses}


@pytest.mark.parametrize(
    ("doc", "match"),
    [
        (_world(world=-1), "'world'"),
        (_world(fixtures={}), "'fixtures' must be a list"),
        (_world(objects=None), "'objects' must be a list"),
        (_world(fixtures=[7]), "a shape must be a JSON object"),
        (_world(shape={"name": ""}), "a name must be"),
        (_world(shape={"name": "n" * (MAX_NAME_CHARS + 1)}), "a name must be"),
        (_world(shape={"kind": "sphere"}), "'kind' 'sphere' is not one of: box, cylinder"),
        (_world(shape={"size": [1, 1]}), "'size' must be a list of 3"),
        (_world(shape={"size": [1, 0, 1]}), "'size' must be positive"),
        (_world(shape={"size": [1, float("inf"), 1]}), "'size'"),
        (_world(shape={"pose": [0, 0, 0, 1, 0, 0]}), "'pose' must be a list of 7"),
        (_world(shape={"pose": [0, 0, 0, 2, 0, 0, 0]}), "unit length within 1e-06, has length 2"),
        (_world(shape={"pose": [0, 0, 0, 0, 0, 0, 0]}), "unit length"),
        (_world(shape={"pose": [0, 0, "x", 1, 0, 0, 0]}), "'pose'"),
        (_world(shape={"rgba": [1, 1, 1, 1.5]}), "'rgba' must be four numbers in"),
        (_world(shape={"rgba": [1, 1, True, 1]}), "'rgba'"),
        (_world(fixtures=[_world()["fixtures"][0]] * 2), "used twice"),  # type: ignore[index]
        (
            _world(objects=[{**_world()["fixtures"][0], "name": f"o{k}"} for k in range(MAX_SHAPES)]),  # type: ignore[index]
            f"over {MAX_SHAPES}",
        ),
        (_objects([]), "'poses' must be an object"),
        (_objects({f"o{k}": [0, 0, 0, 1, 0, 0, 0] for k in range(MAX_SHAPES + 1)}), "at most 64"),
        (_objects({"o": [0, 0, 0, 1, 0, 0]}), "object 'o': 'pose'"),
        (_objects({"o": [0, 0, 0, 0.5, 0, 0, 0]}), "unit length"),
        (_objects({"": [0, 0, 0, 1, 0, 0, 0]}), "a name must be"),
        (_objects({"a/b": [0, 0, 0, 1, 0, 0, 0]}), "without '/'"),  # would nest in the scene tree
        (_objects({"a\x00": [0, 0, 0, 1, 0, 0, 0]}), "printable"),
        (_world(shape={"name": "../table"}), "without '/'"),
        (_image(caption="two\nlines"), "printable"),
        (_image(width=0), "'width'"),
        (_image(height=1025), "over 1024 a side"),
        (_image(format="gif"), "'format' 'gif' is not one of: jpeg, png"),
        (_image(data=7), "'data' must be base64"),
        (_image(data="not base64!"), "not standard padded base64"),
        (_image(data="QUJD\n"), "not standard padded base64"),
        (_image(data="QUI"), "not standard padded base64"),
        (_image(data=base64.b64encode(PNG).decode()), "must be a jpeg picture"),
        (_image(data="A" * (4 * (MAX_IMAGE_BYTES // 3 + 2))), "at most"),
        (_image(caption=None), "'caption'"),
        (_image(caption="c" * 201), "'caption'"),
        (
            {"v": 1, "type": "images", "seq": 0, "stamp": 0},
            "one of: hello, topology, joints, world, objects, image",
        ),
    ],
)
def test_decode_rejects_bad_world_objects_and_image_frames(doc: object, match: str) -> None:
    with pytest.raises(WireError, match=match):
        decode(payload(doc))


anything = st.none() | st.integers() | st.text(max_size=3) | st.lists(st.floats(), max_size=8)
shape_docs = st.dictionaries(st.sampled_from(["name", "kind", "size", "pose", "rgba"]), anything)
pose_docs = st.dictionaries(
    st.text(max_size=3), st.lists(st.floats() | st.integers(), max_size=8), max_size=3
)
plausible = st.fixed_dictionaries(
    {
        "v": st.just(1),
        "type": st.sampled_from(["world", "objects", "image"]),
        "seq": st.integers(0, 10),
        "stamp": st.just(0),
        "world": st.integers(-1, 3) | st.text(max_size=2),
    },
    optional={
        "fixtures": st.lists(shape_docs, max_size=3),
        "objects": st.lists(st.integers() | st.text(max_size=3), max_size=2),
        "poses": pose_docs | st.integers(),
        "width": st.integers(-2, 2000),
        "height": st.integers(-2, 2000),
        "format": st.sampled_from(["jpeg", "png", "", "JPEG"]),
        "data": st.binary(max_size=40).map(lambda b: base64.b64encode(b).decode()) | st.text(max_size=20),
        "caption": st.text(max_size=5) | st.integers(),
    },
)


@settings(max_examples=300, deadline=None)
@given(doc=plausible)
def test_decode_of_a_hostile_world_frame_returns_a_message_or_raises_wire_error(
    doc: dict[str, object],
) -> None:
    try:
        msg = decode(json.dumps(doc).encode())
    except WireError:
        return
    assert roundtrip(msg) == msg  # what decode takes, encode writes back the same


@pytest.mark.parametrize(
    ("msg", "match"),
    [
        (World(0, 0.0, 1, (TABLE, TABLE)), "used twice"),
        (World(0, 0.0, 1, (Shape("a", "cone", (1, 1, 1), TABLE.pose, TABLE.rgba),)), "'kind'"),
        (World(0, 0.0, 1, ("table",)), "a shape must be a Shape, got str"),  # type: ignore[arg-type]
        (World(0, 0.0, 1, (Shape("a", "box", (1, 1, 1), (0, 0, 0, 1, 1, 0, 0), TABLE.rgba),)), "unit length"),
        (Objects(0, 0.0, 1, {"a": TABLE.pose}), "'poses' must be \\(name, pose\\) pairs"),  # type: ignore[arg-type]
        (Objects(0, 0.0, 1, (("a", TABLE.pose), ("a", CAN.pose))), "names an object twice"),
        (Objects(0, 0.0, 1, (("a", (math.nan,) * 7),)), "'pose'"),
        (Image(0, 0.0, 1, 4, 3, "jpeg", "not bytes", ""), "'data' must be bytes"),  # type: ignore[arg-type]
        (Image(0, 0.0, 1, 4, 3, "png", JPEG, ""), "must be a png picture"),
        (Image(0, 0.0, 1, 4, 3, "jpeg", JPEG[:3] + bytes(MAX_IMAGE_BYTES), ""), "at most"),
    ],
)
def test_encode_refuses_what_decode_would_drop(msg: object, match: str) -> None:
    with pytest.raises(WireError, match=match):
        encode(msg)  # type: ignore[arg-type]


def test_a_world_holds_shapes_not_look_alike_dicts() -> None:
    doc = {"name": "t", "kind": "box", "size": [1, 1, 1], "pose": [0, 0, 0, 1, 0, 0, 0], "rgba": [1] * 4}
    with pytest.raises(WireError, match="a shape must be a Shape, got dict"):
        ManualSource(PAPER_6DOF).world.set_world([doc], [])  # type: ignore[list-item]


def test_a_caption_is_shown_as_plain_text() -> None:
    from modman.viz.pickplace import plain_markdown

    assert plain_markdown("Trial 1: 3 object(s) detected") == "Trial 1: 3 object(s) detected"
    shown = plain_markdown("![x](http://evil.example/x.png) <img src=x> [link](y)")
    assert "![" not in shown and "<img" not in shown and "](" not in shown.replace("\\](", "")


# --- the server and the client -----------------------------------------------------------------


def test_a_client_receives_the_world_its_poses_and_the_picture_and_a_late_client_all_of_them() -> None:
    source = ManualSource(PAPER_6DOF)
    with StreamServer(source, port=0) as server, StreamClient(server.address) as client:
        assert client.wait_for_state(5.0) is not None
        time.sleep(0.05)
        assert client.world is None and client.stats.world_frames == 0  # nothing shown: nothing sent
        version = source.world.set_world([TABLE], [CAN])
        T = np.eye(4)
        T[:3, :3] = so3.from_quaternion(np.array([0.5, 0.5, -0.5, 0.5]))
        T[:3, 3] = (0.65, -0.45, 0.07)
        source.world.set_poses({"object0": T})
        source.world.set_image(JPEG, width=320, height=240, caption="trial 1")
        assert wait_until(lambda: client.world is not None and client.world.image is not None)
        for c in (client, StreamClient(server.address).start()):
            try:
                assert wait_until(lambda c=c: c.world is not None and c.world.image is not None)
                w = c.world
                assert w is not None and w.image is not None
                assert w.world.world == version and w.world.fixtures == (TABLE,) and w.world.objects == (CAN,)
                np.testing.assert_allclose(
                    w.poses["object0"], (0.65, -0.45, 0.07, 0.5, 0.5, -0.5, 0.5), atol=1e-12
                )
                assert (w.image.data, w.image.width, w.image.height, w.image.caption) == (
                    JPEG,
                    320,
                    240,
                    "trial 1",
                )
                assert c.stats.dropped == 0 and c.stats.lost == 0
            finally:
                if c is not client:
                    c.close()
        # the world cleared: an empty world frame, and its picture gone with it
        source.world.clear()
        assert wait_until(lambda: client.world is not None and client.world.world.empty)
        assert client.world is not None and client.world.image is None and not client.world.poses
        assert client.stats.world_frames == 4 and client.stats.dropped == 0


def test_a_picture_larger_than_a_clients_queue_is_given_up_once_not_every_tick() -> None:
    source = ManualSource(PAPER_6DOF)
    big = b"\xff\xd8\xff\xe0" + bytes(range(256)) * 40  # about 10 KiB, 14 KiB in base64
    with (
        StreamServer(source, port=0, rate_hz=200.0, max_pending_bytes=8192) as server,
        StreamClient(server.address) as client,
    ):
        assert client.wait_for_state(5.0) is not None
        source.world.set_world([TABLE], [CAN])
        source.world.set_image(big, width=320, height=240, caption="too big for this queue")
        assert wait_until(lambda: client.world is not None and client.world.world.fixtures == (TABLE,))
        time.sleep(0.5)  # 100 ticks: before the fix, 100 encodings, drops and seq gaps
        assert client.world is not None and client.world.image is None
        assert server.stats.frames_dropped == 0 and client.stats.lost <= 1  # its one seq number


def test_world_checks_name_what_is_wrong() -> None:
    source = ManualSource(PAPER_6DOF)
    with pytest.raises(WireError, match="'kind'"):
        source.world.set_world([Shape("a", "cone", (1, 1, 1), TABLE.pose, TABLE.rgba)], [])
    with pytest.raises(ConfigurationError, match="pose of 'object0'"):
        source.world.set_poses({"object0": np.ones(5)})
    with pytest.raises(ConfigurationError, match="unit length"):
        source.world.set_poses({"object0": (0, 0, 0, 3, 0, 0, 0)})
    with pytest.raises(WireError, match="png picture"):
        source.world.set_image(JPEG, width=4, height=3, format="png")
    assert source.world.version == 0  # nothing was shown


def test_an_overlay_switches_the_topology_to_its_robot_and_back() -> None:
    from modman.pickplace.task import DEFAULT_CODES

    base = ManualSource(PAPER_6DOF)
    base.set_q(np.full(6, 0.1))
    overlay = OverlaySource(base)
    first = overlay.snapshot()
    assert (first.codes, first.topology) == (PAPER_6DOF, 0) and np.allclose(first.q, 0.1)
    model = overlay.show(DEFAULT_CODES)
    overlay.set_q(np.full(6, -0.3))
    during = overlay.snapshot()
    assert (during.codes, during.topology) == (model.codes, 1) and np.allclose(during.q, -0.3)
    assert during.q_ref is None and during.t >= first.t
    with pytest.raises(ConfigurationError, match="expected 6 joint values"):
        overlay.set_q(np.zeros(7))
    base.set_codes(PAPER_6DOF)  # a change underneath does not show while the overlay does
    assert overlay.snapshot().topology == 1
    overlay.release()
    after = overlay.snapshot()
    assert (after.codes, after.topology) == (PAPER_6DOF, 2)
    with pytest.raises(ConfigurationError, match="no overlay"):
        overlay.set_q(np.zeros(6))
    with StreamServer(overlay, port=0) as server, StreamClient(server.address) as client:
        assert client.wait_for_state(5.0) is not None
        overlay.show(DEFAULT_CODES, np.full(6, 0.2))
        state = client.wait_for_state(5.0, lambda s: s.codes == model.codes)
        assert state is not None and np.allclose(state.q, 0.2)
        overlay.release()
        assert client.wait_for_state(5.0, lambda s: s.codes == PAPER_6DOF) is not None


def test_objects_and_images_of_another_world_are_dropped() -> None:
    import socket

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    with StreamClient(f"127.0.0.1:{listener.getsockname()[1]}") as client:
        conn, _ = listener.accept()
        with conn:
            conn.sendall(encode(Objects(0, 0.0, 1, (("object0", CAN.pose),))))  # before any world
            conn.sendall(encode(World(1, 0.0, 5, (TABLE,), (CAN,))))
            conn.sendall(encode(Image(2, 0.0, 4, 4, 3, "jpeg", JPEG, "old")))  # of world 4
            conn.sendall(encode(Objects(3, 0.0, 5, (("object0", TABLE.pose), ("nobody", CAN.pose)))))
            assert wait_until(lambda: client.stats.world_frames == 2 and client.stats.dropped == 2)
            w = client.world
            assert w is not None and w.image is None and dict(w.poses) == {"object0": TABLE.pose}
            assert client.connected
        listener.close()
