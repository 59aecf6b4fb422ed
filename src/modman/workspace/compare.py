"""Side-by-side comparison of candidate assemblies: DOF, mass, reach, volume, dexterity."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from modman.assembly import Assembly
from modman.errors import ConfigurationError
from modman.inertia import DEFAULT_MODULE_MASS
from modman.model import Model, as_model
from modman.workspace.analysis import DEFAULT_SAMPLES, DEFAULT_VOXEL, analyze
from modman.workspace.result import Workspace

__all__ = ["compare", "mass_kg"]


def mass_kg(model: Model | Assembly | str) -> tuple[float, bool]:
    """Total module mass of the assembly, kg, and whether every module's mass is known.

    Modules without a catalog mass count as :data:`modman.inertia.DEFAULT_MODULE_MASS`.

    Raises:
        ConfigurationError: ``model`` is not a Model, an Assembly or connection codes.
    """
    asm = as_model(model).assembly
    masses = [asm.module(i).mass for i in range(len(asm.instances))]
    total = sum(DEFAULT_MODULE_MASS if m is None else m for m in masses)
    return float(total), all(m is not None for m in masses)


def compare(
    models: Sequence[Model | Assembly | str],
    *,
    samples: int = DEFAULT_SAMPLES,
    voxel: float = DEFAULT_VOXEL,
    seed: int = 0,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """One row per model (its first end effector): ``codes``, ``dof``, ``mass_kg``,
    ``mass_known``, ``max_reach_m``, ``volume_m3``, ``area_m2``, ``manipulability_median``, and the
    :class:`Workspace` itself under ``workspace``.

    Args:
        models: The candidates, each a :class:`Model`, or an :class:`Assembly` or connection codes
            (built with the built-in catalog, base at the world origin).
        samples: Samples per candidate (see :func:`analyze`).
        voxel: Voxel edge, m.
        seed: Seed of the samples (the same for every candidate).
        progress: Show a progress bar per candidate.

    Raises:
        ConfigurationError: ``models`` is not a sequence of those, or bad analysis options.
        CodeError: Malformed connection codes.
    """
    # a bare code string is a sequence too: its characters would each be a "model"
    if isinstance(models, str | Assembly | Model) or not isinstance(models, Sequence):
        raise ConfigurationError(
            "models must be a sequence of Models, Assemblies or connection codes,"
            f" got {type(models).__name__}"
        )
    # all candidates are built (and checked) before the first, possibly long, analysis
    built = [as_model(m) for m in models]
    rows = []
    for model in built:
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
