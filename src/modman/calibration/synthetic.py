"""A synthetic "real" robot and tracker, built independently of the error model under test.

The truth is not made with :mod:`modman.calibration.errormodel`: the **catalog itself** is
perturbed (every port frame's ``xyz`` and ``rpy``, every joint's axis direction and point), the
"real" model is built from it by the ordinary :func:`modman.build_model`, its joints read with a
zero offset (``q_true = q_reading + offset``), and a tracker in an unknown frame measures a point
(or a frame) at an unknown offset from the end frame, with Gaussian noise. The sizes are the
issue's (every one OUR CHOICE of a distribution: each component Gaussian, so that the vector's
RMS size is the stated value):

=======================  ===========================================
port frame xyz           0.3 mm
port frame rpy           0.1 deg
joint axis direction     0.1 deg
joint axis point         0.3 mm
joint zero offsets       0.2 deg
tracker frame            OUR CHOICE: 2 m away, any rotation
tool point               OUR CHOICE: about 5 cm from the end frame
=======================  ===========================================
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from modman.calibration.files import Measurements
from modman.catalog import Catalog
from modman.model import Model, build_model
from modman.typing import Array

__all__ = ["Perturbation", "SyntheticRobot", "builtin_catalog_data", "perturbed_catalog", "synthetic_robot"]


@dataclass(frozen=True, kw_only=True)
class Perturbation:
    """RMS sizes of the hidden errors (the issue's; metres and radians).

    Attributes:
        port_xyz: Port frame position (m).
        port_rpy: Port frame orientation (rad).
        axis_direction: Joint axis direction (rad).
        axis_point: Joint axis point (m).
        zero_offset: Joint zero offset (rad).
        tracker_distance: OUR CHOICE: the tracker's distance from the base (m).
        tool_offset: OUR CHOICE: RMS size of the measured point's offset from the end frame (m).
    """

    port_xyz: float = 3e-4
    port_rpy: float = math.radians(0.1)
    axis_direction: float = math.radians(0.1)
    axis_point: float = 3e-4
    zero_offset: float = math.radians(0.2)
    tracker_distance: float = 2.0
    tool_offset: float = 0.05


def builtin_catalog_data() -> Any:
    """The built-in catalog as parsed YAML (mappings and lists), to perturb."""
    from importlib import resources

    from modman.catalog.loader import read_yaml

    text = resources.files("modman.catalog").joinpath("modman.yaml").read_text(encoding="utf-8")
    return read_yaml(text, "modman.yaml")


def _vec(rng: np.random.Generator, rms: float) -> Array:
    return rng.normal(0.0, rms / math.sqrt(3.0), 3)


def perturbed_catalog(
    data: Mapping[str, Any], *, perturbation: Perturbation | None = None, seed: int = 0
) -> Catalog:
    """A copy of a parsed catalog with every port frame and joint axis perturbed.

    New mappings are made for every entry changed (YAML anchors may share them).
    """
    from modman.catalog.loader import catalog_from_dict

    pert = perturbation or Perturbation()
    rng = np.random.default_rng(seed)
    modules = {}
    for key, mod in data["modules"].items():
        mod = dict(mod)
        ports = []
        for port in mod.get("ports", []):
            xyz = np.asarray(port.get("xyz", [0, 0, 0]), float) + _vec(rng, pert.port_xyz)
            rpy = np.asarray(port.get("rpy", [0, 0, 0]), float) + _vec(rng, pert.port_rpy)
            ports.append({**port, "xyz": xyz.tolist(), "rpy": rpy.tolist()})
        mod["ports"] = ports
        joints = []
        for joint in mod.get("joints", []):
            axis = np.asarray(joint["axis"], float)
            tilt = _vec(rng, pert.axis_direction)
            tilt -= (tilt @ axis) * axis  # a tilt of the direction, not a turn about it
            axis = Rotation.from_rotvec(tilt).apply(axis)
            point = np.asarray(joint.get("point", [0, 0, 0]), float) + _vec(rng, pert.axis_point)
            joints.append({**joint, "axis": (axis / np.linalg.norm(axis)).tolist(), "point": point.tolist()})
        mod["joints"] = joints
        modules[key] = mod
    return catalog_from_dict({**data, "modules": modules}, source="perturbed catalog")


@dataclass(frozen=True, eq=False)
class SyntheticRobot:
    """A hidden "real" robot and a tracker measuring it.

    Attributes:
        model: The real model (perturbed catalog, base upright at the world origin, its tool the
            measured point or frame), the geometry a simulator moves.
        T_tracker: ``(4, 4)`` the world in the tracker's frame.
        zero_offset: ``(n,)`` real joint angle minus reading (rad, m).
        noise: Tracker position noise (m): the RMS length of the 3-D error, ``noise / sqrt(3)`` per
            axis (a tracker's accuracy is stated as a distance).
        rotation_noise: Orientation noise (rad, RMS angle) of full-pose measurements.
        full_pose: Measure frames (``True``) or points.
    """

    model: Model
    T_tracker: Array
    zero_offset: Array
    noise: float = 1e-5
    rotation_noise: float = 1e-4
    full_pose: bool = False
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(1), repr=False)

    def pose_at(self, q_physical: Array) -> Array:
        """``(B, 4, 4)`` the measured frames in the tracker frame at the physical joint angles."""
        from modman.kinematics import forward_kinematics

        return self.T_tracker @ forward_kinematics(self.model, np.asarray(q_physical, float))[:, 0]

    def true_poses(self, q: Array) -> Array:
        """``(B, 4, 4)`` the real measured frames at joint readings ``q (B, n)`` (no noise)."""
        return self.pose_at(np.asarray(q, float) + self.zero_offset)

    def measure(self, q: Array, *, q_physical: Array | None = None) -> Measurements:
        """What the tracker measures at joint readings ``q (B, n)`` (the joints at
        ``q + zero_offset``, or at ``q_physical`` when a simulator says where they are)."""
        q = np.asarray(q, dtype=np.float64)
        T = self.true_poses(q) if q_physical is None else self.pose_at(q_physical)
        # noise is the RMS length of the 3-D error: noise / sqrt(3) per axis
        p = T[:, :3, 3] + self.rng.normal(0.0, self.noise / math.sqrt(3.0), (len(q), 3))
        R = None
        if self.full_pose:
            w = self.rng.normal(0.0, self.rotation_noise / math.sqrt(3.0), (len(q), 3))
            R = np.einsum("bij,bjk->bik", T[:, :3, :3], Rotation.from_rotvec(w).as_matrix())
        return Measurements(q, p, R, source="simulated tracker")


def synthetic_robot(
    codes: str,
    *,
    perturbation: Perturbation | None = None,
    noise: float = 1e-5,
    full_pose: bool = False,
    seed: int = 0,
) -> SyntheticRobot:
    """The real robot of ``codes`` over a perturbed built-in catalog, with a tracker in a random frame.

    Args:
        codes: Connection codes (one chain).
        perturbation: The hidden errors' sizes.
        noise: Tracker noise (m), the RMS length of the 3-D error: 1e-5 is 0.01 mm.
        full_pose: Measure frames instead of points.
        seed: Seeds the hidden errors, the tracker frame and the noise.
    """
    pert = perturbation or Perturbation()
    rng = np.random.default_rng(seed)
    catalog = perturbed_catalog(builtin_catalog_data(), perturbation=pert, seed=seed)
    T_tracker = np.eye(4)
    T_tracker[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    direction = rng.normal(size=3)
    T_tracker[:3, 3] = pert.tracker_distance * direction / np.linalg.norm(direction)
    tool = np.eye(4)
    tool[:3, 3] = _vec(rng, pert.tool_offset)
    if full_pose:
        tool[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    model = build_model(codes, catalog=catalog, T_ee_tool=tool)
    offset = np.where(
        [j.type == "revolute" for j in model.joints],
        rng.normal(0.0, pert.zero_offset, model.dof),
        0.0,
    )
    return SyntheticRobot(
        model=model,
        T_tracker=T_tracker,
        zero_offset=offset,
        noise=noise,
        full_pose=full_pose,
        rng=np.random.default_rng(seed + 1),
    )
