"""Side-by-side comparison of candidate assemblies: DOF, mass, reach, volume, dexterity."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from modman.inertia import DEFAULT_MODULE_MASS
from modman.model import Model
from modman.workspace.analysis import DEFAULT_SAMPLES, DEFAULT_VOXEL, analyze
from modman.workspace.result import Workspace

__all__ = ["compare", "mass_kg"]


def mass_kg(model: Model) -> tuple[float, bool]:
    """Total module mass of the assembly, kg, and whether every module's mass is known.

    Modules without a catalog mass count as :data:`modman.inertia.DEFAULT_MODULE_MASS`.
    """
    asm = model.assembly
    masses = [asm.module(i).mass for i in range(len(asm.instances))]
    total = sum(DEFAULT_MODULE_MASS if m is None else m for m in masses)
    return float(total), all(m is not None for m in masses)


def compare(
    models: Sequence[Model],
    *,
    samples: int = DEFAULT_SAMPLES,
    voxel: float = DEFAULT_VOXEL,
    seed: int = 0,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """One row per model (its first end effector): ``codes``, ``dof``, ``mass_kg``,
    ``mass_known``, ``max_reach_m``, ``volume_m3``, ``area_m2``, ``manipulability_median``, and the
    :class:`Workspace` itself under ``workspace``."""
    rows = []
    for model in models:
        ws: Workspace = analyze(model, samples=samples, voxel=voxel, seed=seed, progress=progress)
        mass, known = mass_kg(model)
        rows.append(
            {
                "codes": model.codes,
                "dof": model.dof,
                "mass_kg": mass,
                "mass_known": known,
                "max_reach_m": ws.max_reach_m,
                "volume_m3": ws.volume_m3,
                "area_m2": ws.area_m2,
                "manipulability_median": ws.manipulability_median,
                "volume_change_last_doubling": ws.volume_change,
                "workspace": ws,
            }
        )
    return rows
