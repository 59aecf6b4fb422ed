"""Mass-property estimates per link element, from catalog masses and geometry.

The paper gives module masses, not their distribution, so each module's mass is split over its
link elements in proportion to the volume of their geometry primitives, each treated as a
uniform solid. These are estimates (documented as such); exporters need them because physics
engines reject massless moving bodies.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modman.catalog import ModuleSpec
from modman.catalog.geometry import Shape, Sphere

__all__ = ["DEFAULT_MODULE_MASS", "MassProperties", "link_mass_properties"]

DEFAULT_MODULE_MASS = 0.5
"""kg, used for modules whose catalog entry has no ``mass``."""

_PLACEHOLDER = Sphere((0.0, 0.0, 0.0), 0.02)  # stands in for a link element without geometry


@dataclass(frozen=True, slots=True)
class MassProperties:
    """Mass (kg), centre of mass ``(3,)`` and inertia about it ``(3, 3)``, in the link frame."""

    mass: float
    com: NDArray[np.float64]
    inertia: NDArray[np.float64]


def link_mass_properties(spec: ModuleSpec) -> tuple[MassProperties, ...]:
    """Estimated mass properties of each link element of a module, in ``spec.links`` order."""
    total = spec.mass if spec.mass is not None else DEFAULT_MODULE_MASS
    shapes: list[tuple[Shape, ...]] = [spec.geometry.get(link) or (_PLACEHOLDER,) for link in spec.links]
    volumes = [sum(s.volume for s in group) for group in shapes]
    V = sum(volumes)
    out = []
    for group, vol in zip(shapes, volumes, strict=True):
        m = total * vol / V
        masses = [m * s.volume / vol for s in group]
        com = sum((mk * s.center for mk, s in zip(masses, group, strict=True)), np.zeros(3)) / m
        inertia = np.zeros((3, 3))
        for mk, s in zip(masses, group, strict=True):
            d = s.center - com
            inertia += s.inertia(mk) + mk * ((d @ d) * np.eye(3) - np.outer(d, d))
        out.append(MassProperties(mass=m, com=com, inertia=inertia))
    return tuple(out)
