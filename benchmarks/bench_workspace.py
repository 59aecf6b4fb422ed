"""Workspace analysis: 10^6 samples of the 7-DOF arm, against a pinocchio loop doing the same work.

modman's :func:`modman.workspace.analyze` samples, runs FK + body Jacobian + dexterity (compiled,
all cores), voxelises and records the convergence. The peer does the per-sample work one sample at
a time from Python: pinocchio FK + frame Jacobian, then numpy's ``eigvalsh`` for the singular
values; it is timed on 20,000 samples (per sample), its positions checked against modman's.
The convergence rows report how the 6- and 7-DOF volumes change over the last doubling of the
default sample count at the default voxel size.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from common import row
from modman import PAPER_6DOF, PAPER_7DOF, build_model
from modman.export import to_urdf
from modman.workspace import DEFAULT_SAMPLES, DEFAULT_VOXEL, analyze
from modman.workspace.metrics import sample_metrics

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover - a dev dependency
    pin = None


def _pinocchio_per_sample_us(model: Any, q: np.ndarray) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(to_urdf(model))
        pm = pin.buildModelFromUrdf(str(path))
    pd = pm.createData()
    fid = pm.getFrameId("ee0")
    order = [pm.joints[pm.getJointId(name)].idx_q for name in model.joint_names]
    qp = np.zeros((len(q), pm.nq))
    qp[:, order] = q
    out = np.empty((len(q), 4))
    t0 = time.perf_counter()
    for k in range(len(q)):
        pin.forwardKinematics(pm, pd, qp[k])
        p = pin.updateFramePlacement(pm, pd, fid).translation
        J = pin.computeFrameJacobian(pm, pd, qp[k], fid, pin.LOCAL)
        ev = np.linalg.eigvalsh(J @ J.T)
        out[k, :3] = p
        out[k, 3] = np.sqrt(np.prod(np.maximum(ev, 0.0)))
    us = (time.perf_counter() - t0) * 1e6 / len(q)
    ours = sample_metrics(model, q)
    assert np.allclose(out[:, :3], ours[:, :3], atol=1e-9)
    assert np.allclose(out[:, 3], ours[:, 6], rtol=1e-6, atol=1e-9)
    return us


def run(quick: bool = False) -> list[dict[str, Any]]:
    rows = []
    model = build_model(PAPER_7DOF)
    analyze(model, samples=10_000)  # compile or load the kernels
    n = 200_000 if quick else 1_000_000
    ws = analyze(model, samples=n)
    peer_us = None
    if pin is not None:
        q = np.random.default_rng(0).uniform(
            model.lower, model.upper, (5_000 if quick else 20_000, model.dof)
        )
        peer_us = _pinocchio_per_sample_us(model, q)
    rows.append(
        row(
            "workspace analysis, per sample (7-DOF)",
            n,
            ws.elapsed_s * 1e6 / n,
            "pinocchio FK + J loop + numpy eigvalsh" if peer_us is not None else "-",
            peer_us,
            total_s=ws.elapsed_s,
            volume_m3=ws.volume_m3,
        )
    )
    if not quick:
        for code, label in ((PAPER_6DOF, "6-DOF"), (PAPER_7DOF, "7-DOF")):
            ws = analyze(build_model(code))
            rows.append(
                row(
                    f"workspace at the defaults ({label}, {DEFAULT_VOXEL * 100:g} cm voxels)",
                    DEFAULT_SAMPLES,
                    ws.elapsed_s * 1e6 / DEFAULT_SAMPLES,
                    "-",
                    None,
                    total_s=ws.elapsed_s,
                    volume_m3=ws.volume_m3,
                    volume_change_last_doubling=ws.volume_change,
                    convergence=[list(c) for c in ws.convergence],
                )
            )
    return rows
