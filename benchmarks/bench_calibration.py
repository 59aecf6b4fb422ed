"""Calibration: identifying the paper's 7-DOF arm from 60 measured positions, and its accuracy.

No peer calibrates modular robots (timor-python, HEBI and CONCERT do not), so the time row's peer
is the same Levenberg-Marquardt problem solved by scipy with finite differences (MINPACK's
``lmdif``, ``jac="2-point"``) instead of modman's analytic Jacobian: both fit the same
parameters to the same residuals. Target (issue 12): under 1 s.

Accuracy rows (the issue's protocol): a synthetic truth built from a perturbed catalog (ports
0.3 mm / 0.1 deg, axes 0.1 deg / 0.3 mm, zero offsets 0.2 deg), a tracker in a random frame with
0.01 mm or 0.1 mm noise (RMS length of the 3-D error), 60 training and 200 held-out poses, over
several seeds: the held-out RMS before (catalog geometry, base and tool registered) and after,
against the true positions and against the noisy held-out measurements. Targets: at most
0.02 mm (and 100x better) with 0.01 mm noise, at most 0.06 mm with 0.1 mm.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from common import row, side_by_side
from modman import PAPER_7DOF, build_model, forward_kinematics
from modman.calibration import CalibrationOptions, identify, stats_of
from modman.calibration.poses import propose_poses, random_configurations
from modman.calibration.synthetic import synthetic_robot


def _truth_rms_mm(real: Any, model: Any, q: np.ndarray) -> float:
    d = real.true_poses(q)[:, :3, 3] - forward_kinematics(model, q)[:, 0, :3, 3]
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1)))) * 1e3


def run(quick: bool = False) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    nominal = build_model(PAPER_7DOF)
    q = random_configurations(nominal, 260, seed=5)
    real = synthetic_robot(PAPER_7DOF, noise=1e-5, seed=3)
    train = real.measure(q[:60])
    fd = CalibrationOptions(jacobian="2-point", max_nfev=20_000)
    res_fd = identify(nominal, train, options=fd)
    res = identify(nominal, train)
    assert np.allclose(res_fd.values, res.values, atol=1e-6)  # the same solution
    reps = 3 if quick else 7
    ours, peer = side_by_side(
        lambda: identify(nominal, train), lambda: identify(nominal, train, options=fd), calls=1, repeats=reps
    )
    rows.append(
        row(
            "calibrate 7-DOF from 60 positions (LM, analytic J)",
            60,
            ours,
            "scipy LM, finite-difference J",
            peer,
            parameters=len(res.parameters),
            nfev=res.nfev,
            nfev_peer=res_fd.nfev,
        )
    )
    t0 = time.perf_counter()
    prop = propose_poses(nominal, 60, seed=1)
    rows.append(
        row(
            "propose 60 poses (D-optimal O1, 600 candidates)",
            60,
            (time.perf_counter() - t0) * 1e6,
            "-",
            None,
            o1=prop.o1,
            o1_random=prop.o1_random,
        )
    )
    seeds = range(3) if quick else range(8)
    for noise in (1e-5, 1e-4):
        before, after, measured, took = [], [], [], []
        for seed in seeds:
            real = synthetic_robot(PAPER_7DOF, noise=noise, seed=seed)
            m = real.measure(q[:60])
            t0 = time.perf_counter()
            r = identify(nominal, m)
            took.append((time.perf_counter() - t0) * 1e6)
            before.append(_truth_rms_mm(real, r.before, q[60:]))
            after.append(_truth_rms_mm(real, r.model, q[60:]))
            measured.append(stats_of(r.model, real.measure(q[60:])).rms * 1e3)
        rows.append(
            row(
                f"held-out RMS over seeds, {noise * 1e3:g} mm noise (us: one calibration)",
                len(list(seeds)),
                statistics.median(took),
                "-",
                None,
                before_mm_median=statistics.median(before),
                after_mm_median=statistics.median(after),
                after_mm_max=max(after),
                after_vs_measured_mm_median=statistics.median(measured),
                improvement_min=min(b / a for b, a in zip(before, after, strict=True)),
            )
        )
    return rows
