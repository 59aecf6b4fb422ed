"""Workspace characterisation: volume, reach, convergence, dexterity, plots, comparison."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

import modman
from modman.workspace import analyze, compare, plot

model = modman.build_model(modman.PAPER_6DOF)
# The defaults (2^21 samples, 10 cm voxels) converge to < 2%; fewer samples keep this example quick.
ws = analyze(model, samples=200_000, seed=0)
print(f"volume {ws.volume_m3:.3f} m^3, reach {ws.min_reach_m:.3f} .. {ws.max_reach_m:.3f} m")
print("bounding box (m):", np.round(ws.bbox, 3).tolist())
print("volume after each doubling of the samples:", [(n, round(v, 3)) for n, v in ws.convergence])
print(f"the last doubling changed it by {ws.volume_change:.1%} (more samples converge it)")

grid = ws.grid
print(
    f"{len(grid)} voxels, {int(grid.boundary().sum())} on the boundary; best manipulability per voxel, "
    f"median {np.median(grid.manipulability_max):.3g}; median share of approach directions "
    f"{np.median(grid.orientation_share()):.0%}"
)

with tempfile.TemporaryDirectory() as tmp:
    path = plot(ws, Path(tmp) / "workspace.png")
    print("plot:", path.name, path.stat().st_size, "bytes")

rows = compare([model, modman.build_model(modman.PAPER_7DOF)], samples=50_000)
for r in rows:
    print(
        f"{r['dof']} DOF, {r['mass_kg']:.1f} kg, reach {r['max_reach_m']:.3f} m, "
        f"volume {r['volume_m3']:.2f} m^3, manipulability {r['manipulability_median']:.3g}"
    )
