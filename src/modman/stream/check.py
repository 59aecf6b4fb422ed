"""``modman stream-check``: the stream's timing over a run, measured by a real client.

By default the server is a separate process (``modman stream-serve``, a scripted motion), as the
master is on the real system; the client runs here. Over the window (after a 0.5 s warm-up) it
records, per joints frame, the receive time (monotonic) and the latency ``received - stamp``
(both wall clocks of this host), and reports the period between received frames, the period
between send stamps, the latency, and every lost frame (``seq`` gaps) and skipped tick.
"""

from __future__ import annotations

import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from modman.errors import ModmanError
from modman.stream.client import StreamClient, StreamState, parse_address

__all__ = ["TARGET_PERIOD_MS", "measure", "spawn_server"]

TARGET_PERIOD_MS = (8.0, 12.0)
"""p99 of the received-frame period must be within 10 +/- 2 ms at 100 Hz."""
WARMUP_S = 0.5
_READY = re.compile(r" on (\S+):(\d+) at ")


def spawn_server(
    codes: str, *, rate_hz: float = 100.0, catalog_path: str | None = None, realtime: bool = False
) -> tuple[subprocess.Popen[str], str]:
    """Start ``modman stream-serve`` on a free local port; returns the process and ``host:port``.

    Raises:
        ModmanError: The server did not report its address within 30 s.
    """
    cmd = [sys.executable, "-c", "from modman.cli import main; main()", "stream-serve", codes, "--port", "0"]
    cmd += ["--rate", str(rate_hz), "--realtime" if realtime else "--no-realtime"]
    if catalog_path:
        cmd += ["--catalog", catalog_path]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    found: list[str] = []

    def read_first_line() -> None:
        assert proc.stdout is not None
        found.append(proc.stdout.readline())

    reader = threading.Thread(target=read_first_line, daemon=True)
    reader.start()
    reader.join(timeout=30.0)
    match = _READY.search(found[0]) if found else None
    if match is None:
        proc.kill()
        _, err = proc.communicate(timeout=5.0)
        last = (err or "").strip().splitlines()[-1:] or ["no output"]
        raise ModmanError(f"stream-check: the stream server did not start: {last[0]}")
    return proc, f"{match.group(1)}:{match.group(2)}"


def _percentiles(values: np.ndarray) -> dict[str, float | None]:
    if values.size == 0:
        return {"p50": None, "p99": None, "max": None, "min": None, "mean": None}
    p50, p99 = np.percentile(values, [50, 99])
    return {
        "p50": float(p50),
        "p99": float(p99),
        "max": float(values.max()),
        "min": float(values.min()),
        "mean": float(values.mean()),
    }


def probe(address: str, *, timeout_s: float = 2.0) -> None:
    """Check that a server accepts connections at ``address`` (before anything is printed).

    Raises:
        ModmanError: The address cannot be parsed, or nothing accepts a connection there.
    """
    host, port = parse_address(address)
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise ModmanError(f"stream-check: cannot connect to {address}: {exc.strerror or exc}") from None


def measure(
    address: str,
    *,
    duration_s: float = 60.0,
    rate_hz: float = 100.0,
    realtime: bool = False,
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Follow the server at ``address`` for ``duration_s`` seconds and report the timing.

    Returns:
        A JSON-serialisable report (see ``modman stream-check --help``).
    """
    received: list[float] = []
    stamps: list[float] = []
    latency: list[float] = []
    t_start = [0.0]

    client = StreamClient(address, realtime=realtime)

    @client.on_state
    def _record(state: StreamState) -> None:
        if t_start[0] and state.received_monotonic >= t_start[0]:
            received.append(state.received_monotonic)
            stamps.append(state.stamp)
            latency.append(state.received - state.stamp)

    with client:
        if client.wait_for_state(timeout=10.0) is None:
            raise ModmanError(
                f"stream-check: no joints frame from {address} within 10 s ({client.stats.last_error})"
            )
        time.sleep(WARMUP_S)
        before = client.stats
        t_start[0] = time.monotonic()
        end = t_start[0] + duration_s
        while (left := end - time.monotonic()) > 0:
            time.sleep(min(left, 1.0))
            if progress is not None:
                progress(min(1.0, 1.0 - left / duration_s))
        t_start[0] = float("inf")  # stop recording before reading the counters
        after = client.stats
    period = np.diff(np.array(received)) * 1e3
    send_period = np.diff(np.array(stamps)) * 1e3
    lat = np.array(latency) * 1e3
    p = _percentiles(period)
    within = p["p99"] is not None and TARGET_PERIOD_MS[0] <= p["p99"] <= TARGET_PERIOD_MS[1]
    return {
        "address": address,
        "duration_s": duration_s,
        "rate_hz": rate_hz,
        "frames": len(received),
        "expected_frames": round(duration_s * rate_hz),
        "period_ms": p,
        "send_period_ms": _percentiles(send_period),
        "latency_ms": _percentiles(lat),
        "lost_frames": after.lost - before.lost,
        "skipped_ticks": after.skipped_ticks - before.skipped_ticks,
        "dropped_bad_frames": after.dropped - before.dropped,
        "reconnects": after.connections - before.connections,
        "client_realtime": "granted" if client.realtime_refused is None else client.realtime_refused,
        "target_p99_period_ms": list(TARGET_PERIOD_MS),
        "within_target": bool(within),
    }
