"""Standalone MuJoCo scenes for the perception tests: a table, objects of known size and pose, a camera."""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

import modman.perception  # noqa: F401  (sets MUJOCO_GL before mujoco's import)
from modman import so3
from modman.perception import add_camera

TABLE_TOP = 0.4


def look_down(
    at: tuple[float, float, float], height: float, *, tilt: float = 0.0, roll: float = 0.0
) -> np.ndarray:
    """``(4, 4)`` optical-frame pose ``height`` above ``at`` looking straight down, then tilted about x."""
    T = np.eye(4)
    R = so3.exp([0.0, 0.0, roll]) @ np.diag([1.0, -1.0, -1.0]) @ so3.exp([tilt, 0.0, 0.0])
    T[:3, :3] = R
    z = R[:, 2]
    T[:3, 3] = np.asarray(at) - height * z
    return T


def scene(objects: list[dict[str, Any]], T_cam: np.ndarray, *, table: bool = True) -> tuple[Any, Any]:
    """Compile a scene: ``objects`` are dicts ``kind`` (box/cylinder), ``size`` (full extents;
    a cylinder's (diameter, diameter, height)), ``xy``, ``yaw``."""
    spec = mujoco.MjSpec()
    wb = spec.worldbody
    wb.add_light(pos=[0.5, 0.0, 3.0], dir=[0.0, 0.0, -1.0])
    if table:
        wb.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5, 0.5, 0.02],
            pos=[0.6, 0.0, TABLE_TOP - 0.02],
            rgba=[0.6, 0.5, 0.4, 1.0],
        )
    for o in objects:
        sx, sy, sz = o["size"]
        body = wb.add_body(
            pos=[o["xy"][0], o["xy"][1], TABLE_TOP + sz / 2],
            quat=[math.cos(o["yaw"] / 2), 0.0, 0.0, math.sin(o["yaw"] / 2)],
        )
        if o["kind"] == "box":
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx / 2, sy / 2, sz / 2], rgba=[0.9, 0.1, 0.1, 1.0]
            )
        else:
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[sx / 2, sz / 2], rgba=[0.1, 0.2, 0.9, 1.0]
            )
    add_camera(spec, wb, "cam", T_cam)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d
