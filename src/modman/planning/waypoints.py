"""Waypoint files (``modman-waypoints/1``): a Cartesian path to plan, as YAML or JSON.

::

    schema: modman-waypoints/1        # optional
    start: [0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0]   # optional start configuration (rad)
    end_effector: ee0                 # optional, name or index (default the first)
    orientation: slerp                # constant (default: no rpy/quat_wxyz) or slerp (one per waypoint)
    relative: true                    # xyz are offsets from the start position (default false)
    speed: 0.1                        # optional, m/s
    acceleration: 0.5                 # optional, m/s^2
    waypoints:                        # positions in the world frame (m)
      - {xyz: [0.1, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}     # roll, pitch, yaw (rad) ...
      - {xyz: [0.1, 0.1, 0.0], rpy: [0.0, 0.0, 0.3]}
      - {xyz: [0.0, 0.1, 0.0], quat_wxyz: [1.0, 0.0, 0.0, 0.0]}  # ... or a quaternion (w, x, y, z)

A waypoint is a pose mapping as in every modman file (:func:`modman.validate.pose_from_mapping`):
``xyz`` and at most one of ``rpy`` (URDF's ``Rz Ry Rx``) and ``quat_wxyz`` (unit length within
:data:`modman.validate.QUAT_TOL`, normalised). ``quat`` is read as an alias of ``quat_wxyz``, the
key of the first version of this format, so that files written for it keep working.

With ``relative: true`` an orientation rotates the start orientation about the world axes
(``R = R_rpy @ R_start``). ``speed`` and ``acceleration`` replace the defaults of
:class:`~modman.planning.CartesianOptions`; a caller's options replace the file's
(:meth:`WaypointFile.options`).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError, ModmanError
from modman.fileschema import read_text
from modman.kinematics import forward_kinematics
from modman.model import Model
from modman.planning.cartesian import CartesianOptions, CartesianPlan, OrientationMode, plan_cartesian
from modman.typing import Array
from modman.validate import array, boolean, choice, is_integer, mapping, number, pose_from_mapping, shown

__all__ = ["WAYPOINT_KEYS", "WAYPOINT_SCHEMA", "WaypointFile", "load_waypoints", "read_waypoints"]


WAYPOINT_SCHEMA = "modman-waypoints/1"
"""The format's name and version, the optional ``schema`` key's one value."""
WAYPOINT_KEYS = (
    "schema",
    "start",
    "end_effector",
    "orientation",
    "relative",
    "speed",
    "acceleration",
    "waypoints",
)
"""The keys of a waypoint file."""
_QUAT_ALIAS = "quat"


@dataclass(frozen=True, eq=False)
class WaypointFile:
    """A waypoint file, validated. Read it with :func:`load_waypoints`.

    Attributes:
        source: Where it came from (``"waypoint file 'path.yaml'"``), for messages.
        xyz: ``(k, 3)`` waypoint positions (m): world frame, or offsets when ``relative``.
        rotations: ``(k, 3, 3)`` waypoint orientations with ``orientation="slerp"``, else ``None``.
        orientation: ``"constant"`` or ``"slerp"``.
        relative: ``xyz`` (and ``rotations``) are relative to the start pose.
        start: ``(m,)`` start configuration, or ``None`` (its length is checked against the model
            when planning).
        end_effector: End effector name or index, or ``None`` (the options' default).
        speed: Tool speed limit (m/s), or ``None``.
        acceleration: Tool acceleration limit (m/s^2), or ``None``.
    """

    source: str
    xyz: Array
    rotations: Array | None
    orientation: OrientationMode
    relative: bool
    start: Array | None
    end_effector: str | int | None
    speed: float | None
    acceleration: float | None

    def options(self, base: CartesianOptions | None = None) -> CartesianOptions:
        """``base`` (the defaults when ``None``) with the file's end effector, speed and
        acceleration where the file gives them."""
        opts = CartesianOptions() if base is None else base
        given: dict[str, Any] = {
            "ee": self.end_effector,
            "speed": self.speed,
            "acceleration": self.acceleration,
        }
        return dataclasses.replace(opts, **{k: v for k, v in given.items() if v is not None})

    def start_for(self, model: Model) -> Array:
        """The file's start configuration, checked against ``model``.

        Raises:
            ConfigurationError: The file has none, or it has the wrong length.
        """
        if self.start is None:
            raise ConfigurationError(f"{self.source} has no 'start' configuration")
        if self.start.shape != (model.dof,):
            raise ConfigurationError(
                f"{self.source}, 'start' must have {model.dof} joint values (one per joint of "
                f"{model.codes}), got {len(self.start)}"
            )
        return self.start

    def plan(
        self, model: Model, q_start: ArrayLike | None = None, *, options: CartesianOptions | None = None
    ) -> CartesianPlan:
        """Plan the file's path with :func:`~modman.planning.plan_cartesian`.

        Args:
            model: The robot.
            q_start: Start configuration; default the file's ``start``.
            options: The options (default: :meth:`options` of the defaults). The file's end
                effector, speed and acceleration are applied by :meth:`options`, not here.

        Raises:
            ConfigurationError: No start configuration, or a bad one; as
                :func:`~modman.planning.plan_cartesian`.
            PlanningError: As :func:`~modman.planning.plan_cartesian`.
        """
        opts = self.options() if options is None else options
        start = self.start_for(model) if q_start is None else q_start
        xyz, rotations = self.xyz, self.rotations
        if self.relative:
            T0 = forward_kinematics(model, model.check_q(start))[model.ee_index(opts.ee)]
            xyz = xyz + T0[:3, 3]
            if rotations is not None:
                rotations = rotations @ T0[:3, :3]
        return plan_cartesian(model, start, xyz, rotations, options=opts)


def load_waypoints(path: str | Path) -> WaypointFile:
    """Read and validate a waypoint file (``.json``, else YAML; the format in the module docstring).

    Raises:
        ConfigurationError: The file is missing, unreadable, not valid YAML/JSON, or not a valid
            waypoint file; the message names the file, the waypoint and the key.
    """
    from modman.catalog.loader import read_yaml

    p = Path(path)
    where = f"waypoint file {str(p)!r}"
    text = read_text(p, "waypoint file", error=ConfigurationError)
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise ConfigurationError(f"{where} is not valid JSON ({exc})") from None
    else:
        try:
            data = read_yaml(text, where)
        except ModmanError as exc:
            raise ConfigurationError(str(exc)) from None
    return read_waypoints(data, where)


def read_waypoints(data: object, where: str = "waypoints") -> WaypointFile:
    """Validate a waypoint document already parsed (a mapping as in the module docstring).

    Raises:
        ConfigurationError: Not a valid waypoint document; the message starts with ``where``.
    """
    if not isinstance(data, Mapping) or "waypoints" not in data:
        raise ConfigurationError(f"{where} must be a mapping with a 'waypoints' list")
    doc = mapping(data, where, WAYPOINT_KEYS)
    if doc.get("schema", WAYPOINT_SCHEMA) != WAYPOINT_SCHEMA:
        raise ConfigurationError(f"{where}: schema must be {WAYPOINT_SCHEMA!r}, got {shown(doc['schema'])}")
    try:
        orientation = choice(doc.get("orientation", "constant"), "orientation", ("constant", "slerp"))
    except ModmanError as exc:
        raise ConfigurationError(f"{where}: {exc}") from None
    relative = boolean(doc.get("relative", False), f"{where}: 'relative'")
    entries = doc["waypoints"]
    if not isinstance(entries, list) or not entries:
        raise ConfigurationError(f"{where}: 'waypoints' must be a non-empty list")
    xyz, rotations = [], []
    for k, entry in enumerate(entries):
        at = f"{where}, waypoint {k + 1}"
        entry, at = _alias(entry, at)
        T, oriented = pose_from_mapping(entry, at)
        xyz.append(T[:3, 3])
        if oriented:
            rotations.append(T[:3, :3])
        elif orientation == "slerp":
            raise ConfigurationError(f"{at}: orientation slerp needs 'rpy' or 'quat_wxyz' on every waypoint")
    if orientation == "constant" and rotations:
        raise ConfigurationError(
            f"{where}: orientation constant takes no 'rpy'/'quat_wxyz' (use orientation: slerp)"
        )
    start = None
    if doc.get("start") is not None:
        start = array(doc["start"], f"{where}, 'start'", (None,))
        start.setflags(write=False)
    ee = doc.get("end_effector")
    if not (ee is None or isinstance(ee, str) or (is_integer(ee) and ee >= 0)):
        raise ConfigurationError(f"{where}: 'end_effector' must be a name or an index, got {shown(ee)}")
    limits = {}
    for key in ("speed", "acceleration"):
        value = doc.get(key)
        limits[key] = None if value is None else number(value, f"{where}, {key!r}", low=0.0, low_open=True)
    out_xyz = np.array(xyz)
    out_xyz.setflags(write=False)
    out_rot = np.array(rotations) if rotations else None
    if out_rot is not None:
        out_rot.setflags(write=False)
    return WaypointFile(
        source=where,
        xyz=out_xyz,
        rotations=out_rot,
        orientation=orientation,  # type: ignore[arg-type]  # checked by choice above
        relative=relative,
        start=start,
        end_effector=ee if ee is None or isinstance(ee, str) else int(ee),
        speed=limits["speed"],
        acceleration=limits["acceleration"],
    )


def _alias(entry: object, at: str) -> tuple[object, str]:
    """``(entry, at)`` with the old key ``quat`` renamed ``quat_wxyz`` (refused next to it), and
    ``at`` saying so for the messages."""
    if not isinstance(entry, Mapping) or _QUAT_ALIAS not in entry:
        return entry, at
    if "quat_wxyz" in entry:
        raise ConfigurationError(f"{at}: give 'quat_wxyz' or its alias 'quat', not both")
    renamed = {("quat_wxyz" if key == _QUAT_ALIAS else key): value for key, value in entry.items()}
    return renamed, f"{at} ('quat' read as 'quat_wxyz')"
