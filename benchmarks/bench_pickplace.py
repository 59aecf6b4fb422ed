"""Pick-and-place: 50 randomized trials (success rate, detection/place error, slip, wall time).

The rows' ``modman_us`` is the wall time per trial (rendering, perception, planning and the
1 kHz simulation included) and the peer is real time: ``ratio`` = simulated time / wall time,
the simulated-to-real ratio. The accuracy figures are in each row's extra keys.

Run alone: .venv/bin/python benchmarks/run.py --only pickplace [--quick]   (quick: 5 trials)
"""

from __future__ import annotations

import statistics
from typing import Any

from common import row


def run(quick: bool = False) -> list[dict[str, Any]]:
    import os

    from modman import build_model
    from modman.pickplace.task import DEFAULT_CODES, run_trials

    n = 5 if quick else 50
    model = build_model(DEFAULT_CODES)
    report = run_trials(model, trials=n, seed=0)
    trials = report.trials
    ok = [t for t in trials if t.success]
    det = [t.detection_error_mm for t in trials if t.detection_error_mm is not None]
    place = [t.place_error_mm for t in trials if t.place_error_mm is not None]
    slip = [t.slip_mm for t in trials if t.slip_mm is not None]
    wall = [t.wall_time_s for t in trials]
    sim = [t.sim_time_s for t in trials]
    failures = sorted({t.failure for t in trials if t.failure is not None})
    extra = {
        "success": f"{len(ok)}/{n} succeeded",
        "success_rate": report.success_rate,
        "median_detection_error_mm": statistics.median(det) if det else None,
        "max_detection_error_mm": max(det) if det else None,
        "median_place_error_mm": statistics.median(place) if place else None,
        "max_place_error_mm": max(place) if place else None,
        "max_slip_mm": max(slip) if slip else None,
        "crushed": sum(t.crushed for t in trials),
        "max_wall_time_s": max(wall),
        "first_trial_wall_s": wall[0],  # includes loading the compiled kernels and the first EGL context
        "max_wall_after_first_s": max(wall[1:]) if len(wall) > 1 else None,
        "median_sim_time_s": statistics.median(sim),
        "failures": failures,
        "loadavg": os.getloadavg()[0],
    }
    wall_us = statistics.median(wall) * 1e6
    sim_us = statistics.median(sim) * 1e6
    return [
        row(
            f"pick-and-place trial, {n} randomized (wall per trial)",
            n,
            wall_us,
            "simulated time",
            sim_us,
            **extra,
        )
    ]


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=1, default=str))
