"""A fixed-rate schedule on the monotonic clock: tick ``k`` is due at ``t0 + k * period``.

Sleeping a fixed ``period`` after each piece of work drifts by the work's duration and by every
late wake-up; sleeping until an absolute deadline does not. When the caller falls more than a
whole period behind (the machine was busy), the missed ticks are skipped and counted rather than
run back to back: a burst of stale readings is worse than a reported gap.
"""

from __future__ import annotations

import math
import threading
import time

from modman.errors import ConfigurationError

__all__ = ["Ticker"]


class Ticker:
    """Deadline schedule at ``rate_hz``.

    Example::

        ticker = Ticker(100.0)
        while ticker.wait(stop_event):
            publish(ticker.tick)
    """

    def __init__(self, rate_hz: float) -> None:
        if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and 0 < rate_hz <= 10_000):
            raise ConfigurationError(f"rate must be a number of Hz in (0, 10000], got {rate_hz!r}")
        self._period = 1.0 / float(rate_hz)
        self._t0: float | None = None
        self._tick = -1
        self._skipped = 0

    @property
    def period(self) -> float:
        """Seconds between ticks."""
        return self._period

    @property
    def tick(self) -> int:
        """Index of the current tick (``-1`` before the first :meth:`wait`)."""
        return self._tick

    @property
    def skipped(self) -> int:
        """Ticks skipped so far because the caller was more than a period late."""
        return self._skipped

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
