"""Where the stream server reads the robot from: anything with a ``snapshot()`` method.

The master of the (simulated) bus is the real source. :class:`ManualSource` (set from code or the
viewer's sliders) and :class:`ScriptedSource` (a smooth joint motion, optionally cycling through
several topologies) are small real sources for tests, ``modman stream-serve`` and
``modman stream-check``.

A source may also publish a **world** beside the robot (fixtures, objects, their poses and a
camera picture: the ``world``, ``objects`` and ``image`` frames of :mod:`modman.stream.wire`) by
having a ``world_snapshot()`` method returning a :class:`WorldSnapshot`; :class:`WorldChannel`
holds one (thread-safe), and :class:`ManualSource` and :class:`OverlaySource` carry one as their
``world``. :class:`OverlaySource` publishes another source's robot, or for a while a robot of its
own (the demo shows its pick-and-place arm so while the bus arm holds).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from modman import so3, validate
from modman.catalog import Catalog
from modman.errors import ConfigurationError
from modman.model import Model, build_model
from modman.stream.wire import Image, Objects, Shape, World, encode
from modman.typing import Array

__all__ = [
    "ManualSource",
    "OverlaySource",
    "ScriptedSource",
    "Snapshot",
    "StreamSource",
    "WorldChannel",
    "WorldSnapshot",
    "pose7",
]


class Snapshot(NamedTuple):
    """The robot's state at one instant.

    Attributes:
        topology: Version of the topology; it increments on every topology change.
        codes: Connection codes of the current topology.
        t: Source time in seconds (the hardware's clock).
        q: ``(n,)`` joint readings in model order.
        q_ref: ``(n,)`` commanded joint positions, or ``None`` when the source has none.
    """

    topology: int
    codes: str
    t: float
    q: Array
    q_ref: Array | None = None


@runtime_checkable
class StreamSource(Protocol):
    """A data source for :class:`~modman.stream.server.StreamServer`.

    ``snapshot()`` returns ``(topology, codes, t, q)`` or ``(topology, codes, t, q, q_ref)``
    (a :class:`Snapshot` is both); it is called from the server's publisher thread, so it must be
    thread-safe and fast (well under a millisecond).
    """

    def snapshot(self) -> tuple[Any, ...]:
        """The current state."""
        ...


class WorldSnapshot(NamedTuple):
    """What a source's world is now (the server sends each part to a client that has not seen it).

    Attributes:
        world: The world frame's content (``seq`` and ``stamp`` 0); its ``world`` is the version,
            0 while nothing was ever shown (then nothing is sent).
        objects: The latest object poses of this world, or ``None``.
        objects_version: Increments with every :meth:`WorldChannel.set_poses`.
        image: The latest picture of this world, or ``None``.
        image_version: Increments with every :meth:`WorldChannel.set_image`.
    """

    world: World
    objects: Objects | None
    objects_version: int
    image: Image | None
    image_version: int


def pose7(pose: ArrayLike, name: str = "pose") -> tuple[float, ...]:
    """``(x, y, z, qw, qx, qy, qz)`` of a ``(4, 4)`` homogeneous pose, or of 7 such numbers
    (the quaternion normalised).

    Raises:
        ConfigurationError: Neither shape, non-finite numbers, or a quaternion far from unit length.
    """
    a = np.asarray(pose, dtype=np.float64) if not isinstance(pose, np.ndarray) else pose
    if a.shape == (4, 4):
        T = validate.array(a, name, (4, 4))
        return (*T[:3, 3].tolist(), *so3.to_quaternion(T[:3, :3]).tolist())
    v = validate.array(a, name, (7,))
    return (*v[:3].tolist(), *validate.unit_quaternion(v[3:], name).tolist())


class WorldChannel:
    """The world a source publishes beside the robot (thread-safe; see the module docstring).

    Every part is checked with the wire format's rules when it is set (a :class:`WireError
    <modman.stream.wire.WireError>` names what is wrong), so the server never meets a world it
    cannot send.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._snap = WorldSnapshot(World(0, 0.0, 0), None, 0, None, 0)

    def snapshot(self) -> WorldSnapshot:
        """The world now."""
        return self._snap

    @property
    def version(self) -> int:
        """The world's version (0: none was ever shown)."""
        return self._snap.world.world

    def set_world(self, fixtures: Sequence[Shape], objects: Sequence[Shape]) -> int:
        """Show fixtures and objects (a new world: its poses and picture start empty); returns its
        version.

        Raises:
            WireError: Shapes that break the wire format's rules (see :mod:`modman.stream.wire`).
        """
        with self._lock:
            return self._set_world(tuple(fixtures), tuple(objects))

    def _set_world(self, fixtures: tuple[Shape, ...], objects: tuple[Shape, ...]) -> int:
        # with the lock held
        world = World(0, 0.0, self._snap.world.world + 1, fixtures, objects)
        encode(world)
        s = self._snap
        self._snap = WorldSnapshot(world, None, s.objects_version, None, s.image_version)
        return world.world

    def clear(self) -> None:
        """Show no world (the viewer removes what it drew); nothing to do when none is shown."""
        with self._lock:
            if not self._snap.world.empty:
                self._set_world((), ())

    def set_poses(self, poses: Mapping[str, ArrayLike]) -> None:
        """Move objects of the current world: ``{name: (4, 4) pose or (x, y, z, qw, qx, qy, qz)}``.

        Raises:
            ConfigurationError: A pose that is neither.
            WireError: A name that breaks the wire format's rules, or too many poses.
        """
        pairs = tuple((name, pose7(T, f"pose of {name!r}")) for name, T in poses.items())
        with self._lock:
            msg = Objects(0, 0.0, self._snap.world.world, pairs)
            encode(msg)
            s = self._snap
            self._snap = s._replace(objects=msg, objects_version=s.objects_version + 1)

    def set_image(
        self, data: bytes, *, width: int, height: int, format: str = "jpeg", caption: str = ""
    ) -> None:
        """Show an encoded picture (JPEG or PNG bytes of ``width`` x ``height`` pixels).

        Raises:
            WireError: A picture that breaks the wire format's rules (format, size, signature).
        """
        with self._lock:
            msg = Image(0, 0.0, self._snap.world.world, width, height, format, bytes(data), caption)
            encode(msg)
            s = self._snap
            self._snap = s._replace(image=msg, image_version=s.image_version + 1)


class ManualSource:
    """A source whose joints and topology are set by the caller (thread-safe).

    Args:
        codes: Initial connection codes.
        catalog: Catalog to validate codes against (built-in by default).

    Attributes:
        world: The world it publishes beside the robot (empty until something is shown).
    """

    def __init__(self, codes: str, *, catalog: Catalog | None = None) -> None:
        self.world = WorldChannel()
        self._catalog = catalog
        self._lock = threading.Lock()
        self._t0 = time.monotonic()
        self._topology = 0
        self._model = build_model(codes, catalog=catalog)
        self._codes = self._model.codes
        self._q = self._model.zero()
        self._q_ref: Array | None = None

    @property
    def model(self) -> Model:
        """Model of the current topology."""
        return self._model

    def set_codes(self, codes: str) -> Model:
        """Change the topology (joints reset to zero); returns the new model.

        Raises:
            ModmanError: Invalid codes; the source is unchanged.
        """
        model = build_model(codes, catalog=self._catalog)
        with self._lock:
            self._model, self._codes, self._q, self._q_ref = model, model.codes, model.zero(), None
            self._topology += 1
        return model

    def set_q(self, q: ArrayLike, q_ref: ArrayLike | None = None) -> None:
        """Set the joint readings (and optionally the commanded positions).

        Raises:
            ConfigurationError: Wrong number of values or non-finite values.
        """
        with self._lock:
            qq = self._model.check_q(q).copy()
            ref = None if q_ref is None else self._model.check_q(q_ref).copy()
            if qq.shape != (self._model.dof,) or (ref is not None and ref.shape != qq.shape):
                raise ConfigurationError(f"expected one configuration of {self._model.dof} values")
            self._q, self._q_ref = qq, ref

    def snapshot(self) -> Snapshot:
        """The current state."""
        with self._lock:
            return Snapshot(self._topology, self._codes, time.monotonic() - self._t0, self._q, self._q_ref)

    def world_snapshot(self) -> WorldSnapshot:
        """The world now (see :class:`WorldChannel`)."""
        return self.world.snapshot()


class OverlaySource:
    """Publishes a base source's robot, or, between :meth:`show` and :meth:`release`, a robot of
    its own (thread-safe).

    The topology version it publishes increments whenever what it shows changes (the base's
    topology changes, or the overlay starts or ends), so a client rebuilds the model each time;
    the source time ``t`` is the base's throughout.

    Args:
        base: The source shown when no overlay is.
        catalog: Catalog of the overlay's codes (built-in by default).

    Attributes:
        world: The world it publishes beside the robot (empty until something is shown).
    """

    def __init__(self, base: StreamSource, *, catalog: Catalog | None = None) -> None:
        if not callable(getattr(base, "snapshot", None)):
            raise ConfigurationError(f"a stream source needs a snapshot() method, got {type(base).__name__}")
        self.world = WorldChannel()
        self._base = base
        self._catalog = catalog
        self._lock = threading.Lock()
        self._overlay: tuple[int, Model, Array] | None = None  # (serial, model, q)
        self._serial = 0
        self._key: tuple[object, ...] | None = None
        self._version = -1

    @property
    def model(self) -> Model | None:
        """The overlay's model, or ``None`` while the base is shown."""
        overlay = self._overlay
        return None if overlay is None else overlay[1]

    def show(self, codes: str, q: ArrayLike | None = None) -> Model:
        """Publish the robot of ``codes`` at ``q`` (zero by default) instead of the base's.

        Raises:
            ModmanError: Invalid codes, or a ``q`` that does not fit them; nothing changes.
        """
        model = build_model(codes, catalog=self._catalog)
        qq = model.zero() if q is None else self._checked(model, q)
        with self._lock:
            self._serial += 1
            self._overlay = (self._serial, model, qq)
        return model

    def set_q(self, q: ArrayLike) -> None:
        """Set the overlay robot's joints.

        Raises:
            ConfigurationError: No overlay is shown, or ``q`` does not fit its model.
        """
        overlay = self._overlay
        if overlay is None:
            raise ConfigurationError("OverlaySource.set_q: no overlay robot is shown (call show() first)")
        qq = self._checked(overlay[1], q)
        with self._lock:
            if self._overlay is not None and self._overlay[0] == overlay[0]:
                self._overlay = (overlay[0], overlay[1], qq)

    def release(self) -> None:
        """Publish the base's robot again."""
        with self._lock:
            self._overlay = None

    @staticmethod
    def _checked(model: Model, q: ArrayLike) -> Array:
        qq = model.check_q(q).copy()
        if qq.shape != (model.dof,):
            raise ConfigurationError(
                f"expected one configuration of {model.dof} values, got shape {qq.shape}"
            )
        qq.setflags(write=False)
        return qq

    def snapshot(self) -> Snapshot:
        """The base's state, or the overlay robot's (with the base's time)."""
        base = Snapshot(*self._base.snapshot())
        with self._lock:
            overlay = self._overlay
            if overlay is None:
                key: tuple[object, ...] = ("base", base.topology)
                snap = base
            else:
                serial, model, q = overlay
                key = ("overlay", serial)
                snap = Snapshot(0, model.codes, base.t, q, None)
            if key != self._key:
                self._key, self._version = key, self._version + 1
            return snap._replace(topology=self._version)

    def world_snapshot(self) -> WorldSnapshot:
        """The world now (see :class:`WorldChannel`)."""
        return self.world.snapshot()


class ScriptedSource:
    """A smooth scripted joint motion, cycling through topologies.

    Joint ``j`` moves as ``mid_j + amplitude * half_range_j * sin(2 pi t / period_s + phase_j)``
    within its limits. With ``lag_s > 0`` the readings lag the commanded motion by a pure delay,
    and the snapshot carries the commanded positions as ``q_ref`` (something for the viewer's
    tracking-error plot before the simulator exists).

    Args:
        codes: One or more connection-code strings, used in turn.
        switch_every_s: Seconds between topology changes (``None``: never change).
        amplitude: Fraction of each joint's half range, in [0, 1].
        period_s: Period of the motion.
        lag_s: Delay of the readings behind the commanded motion.
        catalog: Catalog of the codes.
    """

    def __init__(
        self,
        codes: str | Sequence[str],
        *,
        switch_every_s: float | None = None,
        amplitude: float = 0.5,
        period_s: float = 6.0,
        lag_s: float = 0.0,
        catalog: Catalog | None = None,
    ) -> None:
        names = [codes] if isinstance(codes, str) else list(codes)
        if not names:
            raise ConfigurationError("ScriptedSource needs at least one connection-code string")
        if not 0.0 <= amplitude <= 1.0:
            raise ConfigurationError(f"amplitude must be in [0, 1], got {amplitude}")
        if not (period_s > 0 and lag_s >= 0 and (switch_every_s is None or switch_every_s > 0)):
            raise ConfigurationError("period_s and switch_every_s must be positive, lag_s >= 0")
        self._models = [build_model(c, catalog=catalog) for c in names]
        self._codes = [m.codes for m in self._models]
        self._switch = switch_every_s
        self._amplitude = amplitude
        self._omega = 2.0 * math.pi / period_s
        self._lag = lag_s
        self._t0 = time.monotonic()

    @property
    def models(self) -> tuple[Model, ...]:
        """The models the source cycles through."""
        return tuple(self._models)

    def _q(self, model: Model, t: float) -> Array:
        lo = np.maximum(model.lower, -math.pi)
        hi = np.minimum(model.upper, math.pi)
        phase = 0.7 * np.arange(model.dof)
        return (lo + hi) / 2 + self._amplitude * (hi - lo) / 2 * np.sin(self._omega * t + phase)

    def snapshot(self) -> Snapshot:
        """The state now."""
        t = time.monotonic() - self._t0
        topology = 0 if self._switch is None else int(t // self._switch)
        k = topology % len(self._models)
        model, codes = self._models[k], self._codes[k]
        if self._lag > 0:
            return Snapshot(topology, codes, t, self._q(model, t - self._lag), self._q(model, t))
        return Snapshot(topology, codes, t, self._q(model, t))
