"""The pick-and-place world: a table, a tray, 1-3 random objects and the wrist camera.

The fixtures are a :class:`modman.scene.Scene` (``modman-scene/1``, the same obstacles the
planners and the simulation use): it must hold a box named ``table`` (the objects stand on its
top) and a box named ``tray`` (the tray's floor: objects are placed on its top, inside its
footprint); any other obstacle (the tray's walls, posts) is added as it is. :data:`DEFAULT_SCENE`
is OUR CHOICE of layout for the paper's 6-DOF arm with its base at the world origin on the table.

Objects are free MuJoCo bodies added through ``mujoco.MjSpec``: rigid boxes and cylinders, and
soft boxes (:func:`modman.sim.gripper.add_soft_box`, a compliant body). Their sizes, masses,
colours and poses are drawn by :func:`random_objects` (all OUR CHOICE: sizes the gripper's 80 mm
opening takes with 12 mm of clearance each side, a density of 500 kg/m^3 like wood or packed
plastic, at least 5 cm between objects so the open jaws pass between them). "Within reach" means
here that a top-down grasp of the true pose has an IK solution: the generator redraws a pose
that has none (the default arm's wrist cannot turn its jaws to every yaw at every point).

The camera (``wrist``, :data:`CAMERA_MOUNT`) is fixed to the body carrying the TCP site, looking
along the tool axis from 12 cm behind the TCP and 7 cm to its side (OUR ESTIMATE of a mount): the
palm and the jaws' roots cover the image's top edge, nearer than the camera's 0.2 m minimum range
(no depth there). Its pose in the world is ``FK(q) @ CAMERA_MOUNT``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from modman import so3, validate
from modman.errors import ConfigurationError
from modman.perception.camera import SR300, CameraIntrinsics, add_camera
from modman.scene import Box, Scene
from modman.typing import Array
from modman.validate import frozen

__all__ = [
    "CAMERA_MOUNT",
    "CAMERA_NAME",
    "DEFAULT_SCENE",
    "SOFT_CRUSH_FORCE_N",
    "ObjectSpec",
    "Workcell",
    "add_objects",
    "random_objects",
]

Kind = Literal["box", "cylinder"]

CAMERA_NAME = "wrist"
CAMERA_MOUNT = np.array(
    [[0.0, 1.0, 0.0, 0.07], [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, -0.12], [0.0, 0.0, 0.0, 1.0]]
)
"""``(4, 4)`` the camera's optical frame in the TCP frame (OUR ESTIMATE): 7 cm along the tool's x
(across the jaws' closing direction), 12 cm behind the TCP, looking along the tool's z; the image's
y (down) is the tool's x, so the gripper is at the image's top edge."""
CAMERA_MOUNT.setflags(write=False)

SOFT_STIFFNESS = 800.0
"""N/m: the soft boxes' compression stiffness (OUR ESTIMATE: a sponge-like object)."""
SOFT_CRUSH_FORCE_N = 8.0
"""N: the force a soft box is rated to take (OUR ESTIMATE); beyond it, it counts as crushed."""
DENSITY = 500.0  # kg/m^3, OUR ESTIMATE (wood, packed plastic)
TABLE_RGBA = (0.62, 0.55, 0.45, 1.0)
TRAY_RGBA = (0.25, 0.35, 0.30, 1.0)

DEFAULT_SCENE = Scene(
    (
        Box("table", np.array([0.25, -0.75, -0.05]), np.array([1.0, 0.45, 0.0])),
        Box("tray", np.array([0.57, -0.53, 0.0]), np.array([0.73, -0.37, 0.01])),
        Box("tray_wall_n", np.array([0.57, -0.37, 0.0]), np.array([0.73, -0.365, 0.04])),
        Box("tray_wall_s", np.array([0.57, -0.535, 0.0]), np.array([0.73, -0.53, 0.04])),
        Box("tray_wall_e", np.array([0.73, -0.535, 0.0]), np.array([0.735, -0.365, 0.04])),
        Box("tray_wall_w", np.array([0.565, -0.535, 0.0]), np.array([0.57, -0.365, 0.04])),
    ),
    source="the default pick-and-place cell",
)
"""OUR CHOICE: a table top at z = 0 in front of the base (x 0.25-1.0 m), a 16 x 16 cm tray with
4 cm walls to the right of the pick area at (0.65, -0.45), outside the camera's view from the
viewing pose (its footprint reaches y = -0.30 m)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ObjectSpec:
    """One object on the table.

    Attributes:
        name: Its MuJoCo body name.
        kind: ``"box"`` or ``"cylinder"``.
        size: ``(3,)`` full extents (m): a box's along its yaw axis, across it, and its height; a
            cylinder's diameter, diameter, height.
        xy: ``(2,)`` its centre on the table (m, world).
        yaw: Rotation about world z (rad).
        rgba: ``(4,)`` colour.
        soft: A compliant body (boxes only).
        mass: kg.
    """

    name: str
    kind: Kind
    size: Array
    xy: Array
    yaw: float
    rgba: Array
    soft: bool = False
    mass: float = 0.05

    def __post_init__(self) -> None:
        validate.choice(self.kind, "object kind", ("box", "cylinder"))
        object.__setattr__(self, "size", frozen(validate.array(self.size, "object size", (3,))))
        object.__setattr__(self, "xy", frozen(validate.array(self.xy, "object xy", (2,))))
        object.__setattr__(self, "rgba", frozen(validate.array(self.rgba, "object rgba", (4,))))
        if np.any(self.size <= 0.0):
            raise ConfigurationError(f"object {self.name!r}: size must be positive, got {self.size.tolist()}")
        if self.soft and self.kind != "box":
            raise ConfigurationError(f"object {self.name!r}: only boxes can be soft")


@dataclass(frozen=True, slots=True)
class Workcell:
    """The fixtures of a scene, checked: its table top and the tray's floor.

    Attributes:
        scene: The obstacles.
        table: The ``table`` box.
        tray: The ``tray`` box (its top is the floor objects are placed on).
    """

    scene: Scene
    table: Box
    tray: Box

    @classmethod
    def of(cls, scene: Scene) -> Workcell:
        """Check that ``scene`` has the ``table`` and ``tray`` boxes.

        Raises:
            ConfigurationError: One is missing or not a box, or the tray is not over the table.
        """
        if not isinstance(scene, Scene):
            raise ConfigurationError(f"scene must be a modman.scene.Scene, got {type(scene).__name__}")
        parts: dict[str, Box] = {}
        for name in ("table", "tray"):
            if name not in scene.names:
                raise ConfigurationError(f"{scene.source}: a pick-and-place scene needs a box named {name!r}")
            ob = scene.by_name(name)
            if not isinstance(ob, Box):
                raise ConfigurationError(
                    f"{scene.source}: obstacle {name!r} must be a box, is a {type(ob).__name__}"
                )
            parts[name] = ob
        return cls(scene, parts["table"], parts["tray"])

    @property
    def table_height(self) -> float:
        """World height of the table top (m)."""
        return float(self.table.upper[2])

    @property
    def tray_floor(self) -> float:
        """World height of the tray's floor (m)."""
        return float(self.tray.upper[2])

    @property
    def tray_center(self) -> Array:
        """``(2,)`` the tray floor's centre (m)."""
        return frozen(0.5 * (self.tray.lower[:2] + self.tray.upper[:2]))

    def in_tray(self, xy: ArrayLike) -> bool:
        """Whether a point's ``(x, y)`` is over the tray's floor."""
        p = np.asarray(xy, dtype=np.float64)[:2]
        return bool(np.all(p > self.tray.lower[:2]) and np.all(p < self.tray.upper[:2]))


def random_objects(
    rng: np.random.Generator,
    *,
    center: ArrayLike,
    half: ArrayLike,
    count: int,
    soft_fraction: float = 0.3,
    min_gap: float = 0.05,
    feasible: Any = None,
    max_draws: int = 500,
) -> tuple[ObjectSpec, ...]:
    """Draw ``count`` objects in the rectangle ``center +- half`` (world xy).

    Sizes (OUR CHOICE): boxes 40-70 mm long, 24-44 mm wide, 30-70 mm tall; cylinders 26-44 mm
    across, 30-70 mm tall; a share ``soft_fraction`` of the boxes soft. ``feasible(obj)``, when
    given, must accept an object (e.g. a grasp of it has an IK solution); its pose is redrawn
    until it does (at most ``max_draws`` draws in all).

    Raises:
        ConfigurationError: No placement found within ``max_draws`` draws.
    """
    c = validate.array(center, "pick center", (2,))
    h = validate.array(half, "pick half-size", (2,))
    out: list[ObjectSpec] = []
    draws = 0
    while len(out) < count:
        draws += 1
        if draws > max_draws:
            raise ConfigurationError(
                f"could not place {count} objects within reach in the pick area around"
                f" ({c[0]:.2f}, {c[1]:.2f}) m"
                f" after {max_draws} draws"
            )
        kind: Kind = "box" if rng.random() < 0.6 else "cylinder"
        height = rng.uniform(0.03, 0.07)
        if kind == "box":
            size = np.array([rng.uniform(0.04, 0.07), rng.uniform(0.024, 0.044), height])
            size[:2] = np.sort(size[:2])[::-1]
        else:
            d = rng.uniform(0.026, 0.044)
            size = np.array([d, d, height])
        xy = c + rng.uniform(-1.0, 1.0, 2) * h
        yaw = rng.uniform(-math.pi, math.pi) if kind == "box" else 0.0
        radius = 0.5 * float(np.hypot(size[0], size[1]))
        if any(
            np.linalg.norm(xy - o.xy) < radius + 0.5 * float(np.hypot(*o.size[:2])) + min_gap for o in out
        ):
            continue
        hue = rng.uniform(0.0, 1.0)
        rgba = np.array([*_hsv(hue, 0.8, 0.9), 1.0])
        soft = kind == "box" and rng.random() < soft_fraction
        obj = ObjectSpec(
            name=f"object{len(out)}",
            kind=kind,
            size=size,
            xy=xy,
            yaw=yaw,
            rgba=rgba,
            soft=soft,
            mass=DENSITY * float(np.prod(size)) * (math.pi / 4 if kind == "cylinder" else 1.0),
        )
        if feasible is not None and not feasible(obj):
            continue
        out.append(obj)
    return tuple(out)


def _hsv(h: float, s: float, v: float) -> tuple[float, float, float]:
    import colorsys

    return colorsys.hsv_to_rgb(h, s, v)


def add_objects(
    spec: Any,
    workcell: Workcell,
    objects: Sequence[ObjectSpec],
    *,
    intrinsics: CameraIntrinsics = SR300,
    tcp_site: str = "ee0",
) -> None:
    """Add the fixtures, the objects, a light and the wrist camera to a robot's ``mujoco.MjSpec``.

    Args:
        spec: The spec of the robot (``SimulatedHardware(edit_spec=...)`` passes it).
        workcell: The fixtures.
        objects: The objects (free bodies on the table top).
        intrinsics: The camera's.
        tcp_site: The TCP site the camera is mounted relative to.
    """
    import mujoco

    from modman.sim.scene import add_scene_to_spec

    fixtures = workcell.scene
    tray_names = {n for n in fixtures.names if n != "table"}
    add_scene_to_spec(spec, Scene((workcell.table,), source=fixtures.source), rgba=TABLE_RGBA)
    others = tuple(ob for ob in fixtures.obstacles if ob.name in tray_names)
    if others:
        add_scene_to_spec(spec, Scene(others, source=fixtures.source), rgba=TRAY_RGBA)
    world = spec.worldbody
    world.add_light(name="overhead", pos=[0.5, -0.2, 2.5], dir=[0.0, 0.0, -1.0], castshadow=False)
    z0 = workcell.table_height
    for o in objects:
        pos = [float(o.xy[0]), float(o.xy[1]), z0 + 0.5 * float(o.size[2])]
        quat = [math.cos(0.5 * o.yaw), 0.0, 0.0, math.sin(0.5 * o.yaw)]
        if o.soft:
            from modman.sim.gripper import add_soft_box

            sx, sy, sz = (float(v) for v in o.size)
            add_soft_box(
                spec,
                o.name,
                size=(sx, sy, sz),
                pos=(pos[0], pos[1], pos[2]),
                quat=(quat[0], quat[1], quat[2], quat[3]),
                rgba=(float(o.rgba[0]), float(o.rgba[1]), float(o.rgba[2]), float(o.rgba[3])),
                mass=o.mass,
                stiffness=SOFT_STIFFNESS,
                crush_force_n=SOFT_CRUSH_FORCE_N,
            )
            continue
        body = world.add_body(name=o.name, pos=pos, quat=quat)
        body.add_freejoint(name=f"{o.name}_free")
        geom = body.add_geom(name=f"{o.name}_geom", mass=o.mass, rgba=o.rgba)
        if o.kind == "box":
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = [0.5 * float(o.size[0]), 0.5 * float(o.size[1]), 0.5 * float(o.size[2])]
        else:
            geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            geom.size = [0.5 * float(o.size[0]), 0.5 * float(o.size[2]), 0.0]
        geom.condim = 4  # torsional friction: a held object does not spin about the jaws' axis
    site = spec.site(tcp_site)
    if site is None:
        raise ConfigurationError(f"the robot has no TCP site {tcp_site!r}")
    T_body_site = np.eye(4)
    T_body_site[:3, :3] = so3.from_quaternion(np.asarray(site.quat, dtype=np.float64))
    T_body_site[:3, 3] = site.pos
    add_camera(spec, site.parent, CAMERA_NAME, T_body_site @ CAMERA_MOUNT, intrinsics)
