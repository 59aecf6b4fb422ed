"""Workspace characterisation for any assembly: Monte-Carlo sampling, voxels, reach, dexterity.

::

    from modman.workspace import analyze
    ws = analyze(model)                       # 2^21 samples, 10 cm voxels by default
    ws.volume_m3, ws.max_reach_m, ws.bbox, ws.convergence

:func:`analyze` samples joint space uniformly within the limits in bounded-memory chunks, bins the
end-effector positions into a voxel grid (:class:`VoxelGrid`: occupancy, boundary, per-voxel
manipulability, condition number and share of approach directions) and records how the volume
converges with the sample count. :func:`plot` draws sections and the reach-vs-height profile;
:func:`compare` tabulates candidate assemblies.
"""

from modman.workspace.analysis import DEFAULT_SAMPLES, DEFAULT_VOXEL, analyze
from modman.workspace.compare import compare
from modman.workspace.grid import VoxelGrid
from modman.workspace.metrics import condition_number, manipulability, singular_values
from modman.workspace.plot import plot
from modman.workspace.result import ReachProfile, Workspace

__all__ = [
    "DEFAULT_SAMPLES",
    "DEFAULT_VOXEL",
    "ReachProfile",
    "VoxelGrid",
    "Workspace",
    "analyze",
    "compare",
    "condition_number",
    "manipulability",
    "plot",
    "singular_values",
]
