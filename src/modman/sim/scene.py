"""A scene's obstacles as static MuJoCo geoms (through ``mujoco.MjSpec``).

:func:`add_scene_to_spec` adds one worldbody geom per obstacle of a :class:`modman.scene.Scene`,
named by the obstacle's name, to a spec (e.g. ``mujoco.MjSpec.from_string(to_mjcf(model))``).
The robot's collision geoms of :func:`modman.export.mjcf.to_mjcf` have ``contype=1,
conaffinity=0``; the obstacles get ``contype=0, conaffinity=1``, so MuJoCo detects every
robot-obstacle contact and no obstacle-obstacle contact (a table touching a post is not a fault).

A mesh obstacle becomes a MuJoCo mesh asset ``scene_{name}``; MuJoCo collides meshes by their
convex hull, so for a non-convex mesh its contacts are conservative (modman's own check uses the
triangles).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from modman.errors import ConfigurationError
from modman.scene import Box, Capsule, Mesh, Scene, Sphere
from modman.validate import array

if TYPE_CHECKING:
    import mujoco

__all__ = ["OBSTACLE_RGBA", "add_scene_to_spec", "scene_editor"]

OBSTACLE_RGBA = (0.55, 0.45, 0.35, 0.6)
"""The obstacles' default colour (OUR CHOICE: translucent brown, so the robot stays visible)."""


def add_scene_to_spec(spec: mujoco.MjSpec, scene: Scene, *, rgba: Sequence[float] = OBSTACLE_RGBA) -> None:
    """Add ``scene``'s obstacles to ``spec``'s worldbody as static geoms named as the obstacles.

    Args:
        spec: The spec to extend (modified in place; compile it afterwards).
        scene: The obstacles.
        rgba: ``(4,)`` their colour, each in [0, 1].

    Raises:
        ConfigurationError: ``scene`` is not a Scene, or a bad ``rgba``.
    """
    import mujoco

    if not isinstance(scene, Scene):
        raise ConfigurationError(f"scene must be a modman.scene.Scene, got {type(scene).__name__}")
    colour = array(rgba, "rgba", (4,))
    if np.any(colour < 0) or np.any(colour > 1):
        raise ConfigurationError(f"rgba must be four numbers in [0, 1], got {colour.tolist()}")
    world = spec.worldbody
    for ob in scene.obstacles:
        geom = world.add_geom()
        geom.name = ob.name
        geom.contype = 0
        geom.conaffinity = 1
        geom.rgba = colour
        if isinstance(ob, Box):
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.pos = ob.center
            geom.size = ob.half_extents
        elif isinstance(ob, Sphere):
            geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
            geom.pos = ob.center
            geom.size = [ob.radius, 0.0, 0.0]
        elif isinstance(ob, Capsule):
            if np.array_equal(ob.start, ob.end):  # fromto needs two distinct ends
                geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
                geom.pos = ob.start
                geom.size = [ob.radius, 0.0, 0.0]
            else:
                geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
                geom.fromto = np.concatenate([ob.start, ob.end])
                geom.size = [ob.radius, 0.0, 0.0]
        elif isinstance(ob, Mesh):
            mesh = spec.add_mesh()
            mesh.name = f"scene_{ob.name}"
            mesh.uservert = ob.vertices.ravel().tolist()
            mesh.userface = ob.faces.ravel().astype(int).tolist()
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = mesh.name


def scene_editor(path: str | None) -> Callable[[mujoco.MjSpec], None] | None:
    """The ``edit_spec`` hook of :class:`~modman.sim.simulated.SimulatedHardware` that adds the
    scene file ``path``'s obstacles (``None`` for no file; the file is read here, so a bad one is
    refused before the simulation starts).

    Raises:
        SceneError: The file cannot be read or is not a valid scene.
    """
    if path is None:
        return None
    from modman.scene import read_scene

    scene = read_scene(path)

    def edit(spec: mujoco.MjSpec) -> None:
        add_scene_to_spec(spec, scene)

    return edit
