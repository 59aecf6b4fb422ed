"""Where the stream server reads the robot from: anything with a ``snapshot()`` method.

The master of the (simulated) bus is the real source. :class:`ManualSource` (set from code or the
viewer's sliders) and :class:`ScriptedSource` (a smooth joint motion, optionally cycling through
several topologies) are small real sources for tests, ``modman stream-serve`` and
``modman stream-check``.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.catalog import Catalog
from modman.errors import ConfigurationError
from modman.model import Model, build_model

__all__ = ["ManualSource", "ScriptedSource", "Snapshot", "StreamSource"]

Array = NDArray[np.float64]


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


class ManualSource:
    """A source whose joints and topology are set by the caller (thread-safe).

    Args:
        codes: Initial connection codes.
        catalog: Catalog to validate codes against (built-in by default).
    """

    def __init__(self, codes: str, *, catalog: Catalog | None = None) -> None:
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
