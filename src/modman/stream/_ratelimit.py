"""Warnings that a flood of bad frames cannot turn into a flood of log lines."""

from __future__ import annotations

import logging
import threading
import time

__all__ = ["RateLimitedLog"]


class RateLimitedLog:
    """Logs each kind of problem at most once per ``interval_s``, with a count of the suppressed."""

    def __init__(self, logger: logging.Logger, interval_s: float = 1.0) -> None:
        self._logger = logger
        self._interval = interval_s
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._lock = threading.Lock()

    def warning(self, kind: str, message: str) -> None:
        """Log ``message`` unless a ``kind`` warning was logged less than ``interval_s`` ago."""
        now = time.monotonic()
        with self._lock:
            if now - self._last.get(kind, -1e9) < self._interval:
                self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
                return
            self._last[kind] = now
            more = self._suppressed.pop(kind, 0)
        suffix = f" ({more} more like it suppressed)" if more else ""
        self._logger.warning("%s%s", message, suffix)
