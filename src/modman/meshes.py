"""Procedural meshes of link elements, built from the catalog geometry (cylinders and spheres).

Each link element gets its own mesh in its link frame, which is the module frame at zero
configuration (paper Fig. 6: a module's mesh separated into its link elements), so placing it at
:func:`modman.link_poses` draws the robot. Meshes are coloured by module kind; the link elements
of one module alternate in shade so their boundaries (the joints) stay visible. trimesh is
imported on first use: it is only needed by the viewer and the mesh exports.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING

from modman.catalog import ModuleSpec
from modman.catalog.geometry import Cylinder, Sphere

if TYPE_CHECKING:
    import trimesh

    from modman.model import Model  # annotations only: this module sits next to the catalog

__all__ = ["KIND_COLORS", "link_color", "link_mesh", "model_meshes", "module_meshes"]

RGB = tuple[int, int, int]

KIND_COLORS: Mapping[str, RGB] = MappingProxyType(
    {
        "base": (70, 74, 84),
        "link": (188, 192, 200),
        "joint": (38, 108, 196),
        "end_effector": (234, 138, 38),
    }
)
"""Colour of each module kind (sRGB, 0..255)."""

_SHADES = (1.0, 0.78)


def link_color(spec: ModuleSpec, link: int) -> RGB:
    """Colour of link element ``link`` of a module: its kind's colour, alternately darkened."""
    base = KIND_COLORS.get(spec.kind, (150, 150, 150))
    shade = _SHADES[link % len(_SHADES)]
    r, g, b = (min(255, round(c * shade)) for c in base)
    return (r, g, b)


def link_mesh(
    spec: ModuleSpec, link: int | str, *, sections: int = 32, subdivisions: int = 2
) -> trimesh.Trimesh | None:
    """The mesh of one link element, in its link frame; ``None`` when the catalog gives no geometry.

    Args:
        spec: The module.
        link: Link index or name.
        sections: Facets around each cylinder.
        subdivisions: Icosphere subdivisions of each sphere.
    """
    import trimesh

    index = spec.link_index(link) if isinstance(link, str) else link
    name = spec.links[index]
    parts = []
    for shape in spec.geometry.get(name, ()):
        if isinstance(shape, Cylinder):
            parts.append(
                trimesh.creation.cylinder(
                    radius=shape.radius, segment=[shape.start, shape.end], sections=sections
                )
            )
        elif isinstance(shape, Sphere):
            ball = trimesh.creation.icosphere(subdivisions=subdivisions, radius=shape.radius)
            ball.apply_translation(shape.center)
            parts.append(ball)
    if not parts:
        return None
    mesh: trimesh.Trimesh = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)  # type: ignore[assignment]
    mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=(*link_color(spec, index), 255))
    mesh.metadata["name"] = f"{spec.id}_{name}"
    return mesh


def module_meshes(spec: ModuleSpec, **kwargs: int) -> dict[str, trimesh.Trimesh]:
    """The meshes of a module's link elements that have geometry, by link name."""
    out = {}
    for index, name in enumerate(spec.links):
        mesh = link_mesh(spec, index, **kwargs)
        if mesh is not None:
            out[name] = mesh
    return out


def model_meshes(model: Model, **kwargs: int) -> tuple[trimesh.Trimesh | None, ...]:
    """One mesh (or ``None``) per link element of a model, in ``model.links`` order."""
    asm = model.assembly
    cache: dict[tuple[str, int], trimesh.Trimesh | None] = {}
    out = []
    for link in model.links:
        key = (asm.instances[link.instance].module_id, link.module_link)
        if key not in cache:
            cache[key] = link_mesh(asm.module(link.instance), link.module_link, **kwargs)
        mesh = cache[key]
        out.append(None if mesh is None else mesh.copy())
    return tuple(out)
