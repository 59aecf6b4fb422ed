"""The long-run soak of issue 15: the demo without viewer, its memory sampled once a second.

Run by hand (it takes the whole duration; `benchmarks/run.py` does not run it)::

    .venv/bin/python benchmarks/soak.py --seconds 200

It starts ``modman demo --no-viewer --quick`` (free ports, the story looping: hot plugs, moves,
Cartesian lines) as a separate process, reads its resident set size (``VmRSS`` of
``/proc/PID/status``) every second, and prints one JSON document: the RSS at ``--from`` seconds and
at the end, the growth between them, the lowest RSS of each half of that window and its change
(the trend: RSS swings within a loop of the story), and the demo's exit status. The target is less
than 3 MB of growth between 60 s and 200 s. Linux only (``/proc``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=200.0, help="length of the run (s)")
    parser.add_argument("--from", dest="start", type=float, default=60.0, help="first sample counted (s)")
    args = parser.parse_args()
    if not 0.0 < args.start < args.seconds:
        parser.error("--from must lie between 0 and --seconds")
    modman = Path(sys.executable).with_name("modman")
    cmd = [str(modman), "demo", "--no-viewer", "--quick", "--port", "0", "--stream-port", "0"]
    proc = subprocess.Popen(
        [*cmd, "--duration", str(args.seconds + 5.0)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    t0 = time.monotonic()
    samples: list[tuple[float, float]] = []
    try:
        while (t := time.monotonic() - t0) < args.seconds and proc.poll() is None:
            rss = _rss_mb(proc.pid)
            if rss is not None:
                samples.append((t, rss))
            time.sleep(1.0)
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    counted = [rss for t, rss in samples if t >= args.start]
    # The story's steps allocate and free (a pick-and-place trial builds and drops a MuJoCo world
    # with a renderer): RSS swings within a loop, so the trend is read from each half's floor.
    half = len(counted) // 2
    first, second = counted[:half], counted[half:]
    doc = {
        "seconds": args.seconds,
        "from_s": args.start,
        "rss_from_mb": counted[0] if counted else None,
        "rss_end_mb": counted[-1] if counted else None,
        "growth_mb": counted[-1] - counted[0] if counted else None,
        "rss_max_mb": max(counted) if counted else None,
        "floor_first_half_mb": min(first) if first else None,
        "floor_second_half_mb": min(second) if second else None,
        "floor_growth_mb": min(second) - min(first) if first and second else None,
        "samples": len(samples),
        "demo_exit": proc.returncode,
        "demo_stderr_tail": err.decode(errors="replace").strip().splitlines()[-1:],
    }
    print(json.dumps(doc, indent=2))
    return 0 if counted else 1


if __name__ == "__main__":
    raise SystemExit(main())
