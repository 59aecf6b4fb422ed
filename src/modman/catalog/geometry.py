"""Simple solid primitives per link element, read from a module's optional ``geometry`` key.

The primitives serve three users: procedural meshes for the viewer and exports, collision capsules
for self-collision checks, and mass-property estimates. Coordinates are in the module frame at
zero configuration, which is also every link element's frame there.

Format::

    geometry:
      l1:
        - {type: cylinder, from: [0, 0, 0.07], to: [0, 0, 0.15], radius: 0.065}
        - {type: sphere, center: [0, 0, 0.15], radius: 0.05}
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.validate import is_finite_real, shown
from modman.errors import CatalogError, one_of

__all__ = ["Cylinder", "Shape", "Sphere", "parse_geometry"]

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
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = helper - (helper @ z) * z
        x /= np.linalg.norm(x)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, (a + b) / 2.0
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


def _vec(entry: Mapping[str, Any], key: str, where: str) -> Vec3:
    v = entry.get(key)
    if not isinstance(v, list | tuple) or len(v) != 3 or not all(is_finite_real(x) for x in v):
        raise CatalogError(f"{where}: {key!r} must be a list of 3 finite numbers, got {shown(v, 80)}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _radius(entry: Mapping[str, Any], where: str) -> float:
    r = entry.get("radius")
    if not is_finite_real(r) or not r > 0:
        raise CatalogError(f"{where}: 'radius' must be a positive number, got {shown(r, 40)}")
    return float(r)


def parse_geometry(raw: Any, links: tuple[str, ...], where: str) -> dict[str, tuple[Shape, ...]]:
    """Validate a module's ``geometry`` entry: ``{link: [shape, ...]}``."""
    if not isinstance(raw, Mapping):
        raise CatalogError(f"{where}: 'geometry' must map link names to lists of shapes")
    out: dict[str, tuple[Shape, ...]] = {}
    for link, shapes in raw.items():
        if link not in links:
            raise CatalogError(f"{where}, geometry: unknown link {link!r}, {one_of(links)}")
        if not isinstance(shapes, list):
            raise CatalogError(f"{where}, geometry {link!r}: must be a list of shapes")
        parsed: list[Shape] = []
        for k, entry in enumerate(shapes):
            at = f"{where}, geometry {link!r} shape {k}"
            if not isinstance(entry, Mapping):
                raise CatalogError(f"{at}: must be a mapping with a 'type'")
            kind = entry.get("type")
            if kind == "cylinder":
                allowed = {"type", "from", "to", "radius"}
                cyl = Cylinder(_vec(entry, "from", at), _vec(entry, "to", at), _radius(entry, at))
                if cyl.length <= 0:
                    raise CatalogError(f"{at}: 'from' and 'to' must differ")
                parsed.append(cyl)
            elif kind == "sphere":
                allowed = {"type", "center", "radius"}
                parsed.append(Sphere(_vec(entry, "center", at), _radius(entry, at)))
            else:
                raise CatalogError(f"{at}: 'type' {kind!r} is not {one_of(('cylinder', 'sphere'))}")
            for key in entry:
                if key not in allowed:
                    raise CatalogError(f"{at}: unknown key {key!r}, {one_of(sorted(allowed))}")
        out[link] = tuple(parsed)
    return out
