"""The wrist RGB-D camera and perception from its images: ``modman.perception``.

Quick start (a MuJoCo model with a camera added by :func:`add_camera`)::

    from modman.perception import Camera, detect

    with Camera(mj_model, "wrist", seed=0) as cam:
        image = cam.capture(mj_data)                  # rgb (480, 640, 3) uint8, depth (480, 640) m
    scan = detect(image, T_world_cam)                 # table plane, one Detection per object

The camera renders offscreen on the CPU (``MUJOCO_GL=egl``, set here before MuJoCo is first
imported unless the environment already names a backend). Perception uses the images only:
``T_world_cam`` comes from the model's forward kinematics of the measured joints, never from the
simulator's state.
"""

from __future__ import annotations

import os

if not os.environ.get("DISPLAY"):  # before mujoco's first import: it picks its GL backend then
    os.environ.setdefault("MUJOCO_GL", "egl")

from modman.perception.camera import (
    SR300,
    Camera,
    CameraIntrinsics,
    DepthNoise,
    PerceptionError,
    RGBDImage,
    add_camera,
)
from modman.perception.segment import Detection, PerceptionOptions, Plane, Scan, detect

__all__ = [
    "SR300",
    "Camera",
    "CameraIntrinsics",
    "DepthNoise",
    "Detection",
    "PerceptionError",
    "PerceptionOptions",
    "Plane",
    "RGBDImage",
    "Scan",
    "add_camera",
    "detect",
]
