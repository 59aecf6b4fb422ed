"""Timing helpers shared by the benchmarks."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def per_call_us(fn: Callable[[], Any], *, calls: int, repeats: int) -> list[float]:
    """Microseconds per call of ``fn`` over ``repeats`` timed batches of ``calls`` calls."""
    fn()  # warm up (compilation, caches)
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        out.append((time.perf_counter() - t0) / calls * 1e6)
    return out


def side_by_side(
    ours: Callable[[], Any], peer: Callable[[], Any], *, calls: int, repeats: int, per: int = 1
) -> tuple[float, float]:
    """Median microseconds (per item when ``per`` > 1) of two functions, timed interleaved."""
    a: list[float] = []
    b: list[float] = []
    ours()
    peer()
    for _ in range(repeats):
        a += per_call_us(ours, calls=calls, repeats=1)
        b += per_call_us(peer, calls=calls, repeats=1)
    return statistics.median(a) / per, statistics.median(b) / per


def row(
    operation: str, n: int, modman_us: float, peer: str, peer_us: float | None, **extra: Any
) -> dict[str, Any]:
    """One result row; ``ratio`` is peer time / modman time."""
    return {
        "operation": operation,
        "n": n,
        "modman_us": modman_us,
        "peer": peer,
        "peer_us": peer_us,
        "ratio": None if peer_us is None else peer_us / modman_us,
        **extra,
    }
