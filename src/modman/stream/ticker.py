"""A fixed-rate schedule on the monotonic clock: tick ``k`` is due at ``t0 + k * period``.

Sleeping a fixed ``period`` after each piece of work drifts by the work's duration and by every
late wake-up; sleeping until an absolute deadline does not. When the caller falls more than a
whole period behind (the machine was busy), the missed ticks are skipped and counted rather than
run back to back: a burst of stale readings is worse than a reported gap.
"""

from __future__ import annotations

import threading
import time

from modman import validate
from modman._attributes import Attribute

__all__ = ["Ticker"]


class Ticker:
    """Deadline schedule at ``rate_hz``.

    Example::

        ticker = Ticker(100.0)
        while ticker.wait(stop_event):
            publish(ticker.tick)
    """

    def __init__(self, rate_hz: float) -> None:
        rate = validate.number(rate_hz, "rate (Hz)", low=0.0, low_open=True, high=10_000.0)
        self._period = 1.0 / rate
        self._t0: float | None = None
        self._tick = -1
        self._skipped = 0

    period = Attribute[float](lambda self: self._period, "Seconds between ticks.")
    tick = Attribute[int](
        lambda self: self._tick, "Index of the current tick (``-1`` before the first :meth:`wait`)."
    )
    skipped = Attribute[int](
        lambda self: self._skipped, "Ticks skipped so far because the caller was more than a period late."
    )

    def wait(self, stop: threading.Event | None = None) -> bool:
        """Sleep until the next tick is due; False when ``stop`` was set meanwhile.

        The first call starts the schedule and returns at once (tick 0).
        """
        now = time.monotonic()
        if self._t0 is None:
            self._t0, self._tick = now, 0
            return not (stop is not None and stop.is_set())
        nxt = self._tick + 1
        due = self._t0 + nxt * self._period
        if now > due + self._period:
            latest = int((now - self._t0) / self._period)  # the last tick already due: run it now
            self._skipped += latest - nxt
            nxt = latest
            due = self._t0 + nxt * self._period
        delay = due - now
        if stop is not None:
            if stop.wait(delay) if delay > 0 else stop.is_set():
                return False
        elif delay > 0:
            time.sleep(delay)
        self._tick = nxt
        return True
