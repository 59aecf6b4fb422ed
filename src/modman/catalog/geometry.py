"""Simple solid primitives per link element, read from a module's optional ``geometry`` key.

The primitives serve three users: procedural meshes for the viewer and exports, collision capsules
for self-collision checks, and mass-property estimates. Coordinates are in the module frame at
zero configuration, which is also every link element's frame there. The catalog loader
(:mod:`modman.catalog.loader`) reads and checks the format below.

Format::

    geometry:
      l1:
        - {type: cylinder, from: [0, 0, 0.07], to: [0, 0, 0.15], radius: 0.065}
        - {type: sphere, center: [0, 0, 0.15], radius: 0.05}
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modman import so3

__all__ = ["Cylinder", "Shape", "Sphere"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Cylinder:
    """A solid cylinder between two points (also read as a capsule for collision checks)."""

    start: Vec3
    end: Vec3
    radius: float

    @property
    def length(self) -> float:
        """Distance between the end points (m)."""
        return math.dist(self.start, self.end)

    @property
    def volume(self) -> float:
        """Volume of the cylinder (m^3)."""
        return math.pi * self.radius**2 * self.length

    @property
    def center(self) -> NDArray[np.float64]:
        """Midpoint ``(3,)``."""
        return (np.asarray(self.start) + np.asarray(self.end)) / 2.0

    def frame(self) -> NDArray[np.float64]:
        """``(4, 4)`` frame at the midpoint with z along the axis (URDF/MJCF cylinder convention)."""
        a, b = np.asarray(self.start), np.asarray(self.end)
        z = b - a
        L = float(np.linalg.norm(z))
        z = z / L if L > 0 else np.array([0.0, 0.0, 1.0])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = so3.complete_z(z), (a + b) / 2.0
        return T

    def inertia(self, mass: float) -> NDArray[np.float64]:
        """Inertia ``(3, 3)`` about the midpoint, in module coordinates, for a given mass."""
        r, L = self.radius, self.length
        local = np.diag([mass * (3 * r**2 + L**2) / 12.0] * 2 + [mass * r**2 / 2.0])
        R = self.frame()[:3, :3]
        return R @ local @ R.T


@dataclass(frozen=True, slots=True)
class Sphere:
    """A solid sphere."""

    center_xyz: Vec3
    radius: float

    @property
    def volume(self) -> float:
        """Volume (m^3)."""
        return 4.0 / 3.0 * math.pi * self.radius**3

    @property
    def center(self) -> NDArray[np.float64]:
        """Centre ``(3,)``."""
        return np.asarray(self.center_xyz, dtype=np.float64)

    def frame(self) -> NDArray[np.float64]:
        """``(4, 4)`` frame at the centre."""
        T = np.eye(4)
        T[:3, 3] = self.center_xyz
        return T

    def inertia(self, mass: float) -> NDArray[np.float64]:
        """Inertia ``(3, 3)`` about the centre for a given mass."""
        return np.eye(3) * (2.0 / 5.0 * mass * self.radius**2)


Shape = Cylinder | Sphere
