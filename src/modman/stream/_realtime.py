"""Opt-in real-time scheduling for the stream's timing-critical threads (Linux SCHED_FIFO).

On a loaded machine a sleeping thread that wakes for its next frame waits behind every busy
process for a few milliseconds, which is what spreads the 10 ms period. SCHED_FIFO lets it run at
once. It needs CAP_SYS_NICE (root, or an rtprio limit); without it the thread keeps its normal
priority and the reason is returned. The threads it is used on sleep between frames, so they
cannot starve the machine.
"""

from __future__ import annotations

import os
import threading

__all__ = ["REALTIME_PRIORITY", "make_current_thread_realtime"]

REALTIME_PRIORITY = 10
"""A low SCHED_FIFO priority: above every normal process, below the kernel's own threads."""


def make_current_thread_realtime(priority: int = REALTIME_PRIORITY) -> str | None:
    """Put the calling thread under SCHED_FIFO; ``None`` on success, else why not."""
    setter = getattr(os, "sched_setscheduler", None)
    policy = getattr(os, "SCHED_FIFO", None)
    if setter is None or policy is None:
        return "SCHED_FIFO is not available on this platform"
    try:
        setter(threading.get_native_id(), policy, os.sched_param(priority))
    except OSError as exc:
        return f"SCHED_FIFO refused: {exc.strerror or exc}"
    return None
