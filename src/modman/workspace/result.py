"""The workspace of an end effector: what :func:`modman.workspace.analyze` returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from modman.typing import Array
from modman.workspace.grid import VoxelGrid

__all__ = ["ReachProfile", "Workspace"]


@dataclass(frozen=True, eq=False)
class ReachProfile:
    """Reach against height: per height band, the nearest and farthest horizontal distance.

    Heights are along the base's z axis and distances from that axis, both from the base origin.

    Attributes:
        height: ``(H,)`` band centres, m.
        r_min: ``(H,)`` smallest horizontal distance reached in the band, m.
        r_max: ``(H,)`` largest, m.
    """

    height: Array
    r_min: Array
    r_max: Array

    def __post_init__(self) -> None:
        for a in (self.height, self.r_min, self.r_max):
            a.setflags(write=False)


@dataclass(frozen=True, eq=False)
class Workspace:
    """Monte-Carlo characterisation of an end effector's workspace (immutable).

    Attributes:
        codes: Connection codes of the robot.
        ee: End-effector name.
        samples: Joint-space samples drawn (uniform within the joint limits).
        seed: Seed of the samples.
        voxel_m: Voxel edge, m.
        dimension: Dimension of the space the end effector moves in: 3, or 2 (a plane), 1, 0.
        volume_m3: Occupied voxel volume, m^3 (0 unless ``dimension`` is 3).
        area_m2: Occupied area of a planar workspace, m^2 (0 unless ``dimension`` is 2).
        max_reach_m: Largest distance from the base origin reached, m.
        min_reach_m: Smallest distance from the base origin reached, m.
        bbox: ``(2, 3)`` world bounding box of the reached positions (min row, max row), m.
        convergence: ``((samples, measure), ...)`` the occupied volume (or area) after the first
            ``samples`` samples, doubling up to all of them.
        grid: Occupied voxels with per-voxel dexterity.
        profile: Reach against height.
        manipulability_median: Median manipulability over the samples (the first 131,072: they
            are uniform draws, and a bounded buffer keeps the memory bounded).
        condition_median: Median condition number over the same samples.
        axes: Jacobian rows the dexterity uses (``all``, ``translation``, ``rotation``).
        elapsed_s: Wall time of the analysis, s.
    """

    codes: str
    ee: str
    samples: int
    seed: int
    voxel_m: float
    dimension: int
    volume_m3: float
    area_m2: float
    max_reach_m: float
    min_reach_m: float
    bbox: Array
    convergence: tuple[tuple[int, float], ...]
    grid: VoxelGrid
    profile: ReachProfile
    manipulability_median: float
    condition_median: float
    axes: str
    elapsed_s: float

    def __post_init__(self) -> None:
        self.bbox.setflags(write=False)

    @property
    def measure(self) -> float:
        """The volume, area or length of the workspace in its own dimension."""
        return self.grid.measure if self.dimension else 0.0

    @property
    def volume_change(self) -> float:
        """Relative change of the measure over the last doubling of the samples (``nan`` if none)."""
        if len(self.convergence) < 2 or self.convergence[-1][1] == 0.0:
            return float("nan")
        return abs(self.convergence[-1][1] - self.convergence[-2][1]) / self.convergence[-1][1]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (no per-voxel arrays)."""
        share = self.grid.orientation_share()
        return {
            "codes": self.codes,
            "ee": self.ee,
            "samples": self.samples,
            "seed": self.seed,
            "voxel_m": self.voxel_m,
            "dimension": self.dimension,
            "volume_m3": self.volume_m3,
            "area_m2": self.area_m2,
            "max_reach_m": self.max_reach_m,
            "min_reach_m": self.min_reach_m,
            "bbox": self.bbox.tolist(),
            "voxels": len(self.grid),
            "boundary_voxels": int(self.grid.boundary().sum()),
            "convergence": [{"samples": n, "measure": v} for n, v in self.convergence],
            "volume_change_last_doubling": None if np.isnan(self.volume_change) else self.volume_change,
            "manipulability_median": self.manipulability_median,
            "condition_median": self.condition_median,
            "orientation_share_median": float(np.median(share)) if len(share) else 0.0,
            "axes": self.axes,
            "elapsed_s": self.elapsed_s,
        }
