"""The independent check of the obstacle tests: MuJoCo's collision detection on the exported MJCF
with the scene added (:func:`modman.sim.scene.add_scene_to_spec`).

MuJoCo sees the robot through ``modman mjcf``'s collision geoms (capsules around the catalog
cylinders, spheres) and the obstacles as its own primitives; distances come from
``mujoco.mj_geomDistance`` (its own GJK/EPA and primitive colliders), not from modman's code.
Geoms welded to the world (the base) are left out, as modman's check leaves them out.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from modman.export.mjcf import joint_addresses, to_mjcf
from modman.model import Model
from modman.scene import Scene
from modman.sim.scene import add_scene_to_spec


class MujocoScene:
    """The model and scene compiled in MuJoCo, and robot-obstacle distances at configurations."""

    def __init__(self, model: Model, scene: Scene) -> None:
        spec = mujoco.MjSpec.from_string(to_mjcf(model, meshes=False, actuators=False))
        add_scene_to_spec(spec, scene)
        self.m = spec.compile()
        self.d = mujoco.MjData(self.m)
        self.qadr, _ = joint_addresses(model, self.m)
        names = set(scene.names)
        self.obstacles = [g for g in range(self.m.ngeom) if self.m.geom(g).name in names]
        self.robot = [
            g
            for g in range(self.m.ngeom)
            if self.m.geom_contype[g] == 1 and self.m.body_weldid[self.m.geom_bodyid[g]] != 0
        ]
        assert self.obstacles and self.robot

    def clearance(self, q: NDArray[np.float64], distmax: float = 1.0) -> NDArray[np.float64]:
        """``(B,)`` the smallest robot-obstacle distance at each of ``q (B, n)`` (capped at
        ``distmax``; negative: penetration)."""
        out = np.empty(len(q))
        for b, qb in enumerate(np.atleast_2d(q)):
            self.d.qpos[self.qadr] = qb
            mujoco.mj_kinematics(self.m, self.d)
            best = distmax
            for g1 in self.robot:
                for g2 in self.obstacles:
                    best = min(best, mujoco.mj_geomDistance(self.m, self.d, g1, g2, distmax, None))
            out[b] = best
        return out

    def contacts(self, q: NDArray[np.float64]) -> int:
        """How many robot-obstacle contacts MuJoCo's collision pipeline reports at ``q (n,)``."""
        self.d.qpos[self.qadr] = q
        mujoco.mj_forward(self.m, self.d)
        obstacles = set(self.obstacles)
        return sum(
            1
            for c in self.d.contact[: self.d.ncon]
            if (c.geom1 in obstacles) != (c.geom2 in obstacles) and c.dist < 0.0
        )
