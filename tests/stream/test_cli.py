"""`modman stream-serve` and `modman stream-check` (a smoke run: timing is not asserted here)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys

from modman import PAPER_6DOF, PAPER_7DOF

MODMAN = [sys.executable, "-c", "from modman.cli import main; main()"]


def test_stream_serve_serves_then_stops_by_itself() -> None:
    out = subprocess.run(
        [
            *MODMAN,
            "stream-serve",
            PAPER_6DOF,
            PAPER_7DOF,
            "--port",
            "0",
            "--switch-every",
            "0.2",
            "--duration",
            "0.5",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    first, last = out.stdout.strip().splitlines()
    assert first.startswith(f"modman stream: serving {PAPER_6DOF} on 127.0.0.1:") and " at 100 Hz" in first
    # Real-time priority is tried by default; the line says whether it was granted, or why not.
    assert ", real-time priority granted" in first or ", real-time priority SCHED_FIFO" in first, first
    assert last.startswith("modman stream: stopped after ")


def test_stream_serve_no_realtime_does_not_ask_for_it() -> None:
    cmd = [*MODMAN, "stream-serve", PAPER_6DOF, "--port", "0", "--duration", "0.2", "--no-realtime"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "real-time" not in out.stdout.splitlines()[0]


def test_stream_check_reports_one_json_document() -> None:
    out = subprocess.run(
        [*MODMAN, "stream-check", "--duration", "1", "--json"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["server"].startswith("started") and report["address"].startswith("127.0.0.1:")
    assert report["frames"] > 50 and report["lost_frames"] == 0 and report["dropped_bad_frames"] == 0
    for key in ("period_ms", "send_period_ms", "latency_ms"):
        assert set(report[key]) == {"p50", "p99", "max", "min", "mean"}
        assert 0 < report[key]["p50"] <= report[key]["p99"] <= report[key]["max"]
    assert isinstance(report["within_target"], bool) and report["target_p99_period_ms"] == [8.0, 12.0]
    assert report["client_realtime"] == "granted" or report["client_realtime"].startswith("SCHED_FIFO")


def test_bad_input_is_one_error_line() -> None:
    for args in (
        ["stream-check", "--connect", "nowhere", "--duration", "1"],
        ["stream-check", "--connect", f"127.0.0.1:{_closed_port()}", "--duration", "1"],
        ["stream-serve", "00010-99914"],
    ):
        out = subprocess.run([*MODMAN, *args], capture_output=True, text=True, timeout=60)
        assert out.returncode == 2, out
        # nothing before the error line: no banner on stderr, nothing on stdout
        assert out.stdout == "" and out.stderr.startswith("error: "), out
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr


def _closed_port() -> int:
    """A local port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
