"""Scenes: the static obstacles of a robot's cell (``modman-scene/1``).

Format (YAML or JSON; world frame, metres; every obstacle has a unique ``name``)::

    schema: modman-scene/1
    obstacles:
      - {name: table, type: box, min: [0.3, -0.6, -0.05], max: [1.0, 0.6, 0.0]}
      - {name: ball, type: sphere, center: [0.5, 0.0, 0.4], radius: 0.05}
      - {name: post, type: capsule, from: [0.4, 0.3, 0.0], to: [0.4, 0.3, 0.6], radius: 0.03}
      - {name: fixture, type: mesh, path: fixture.stl}        # relative to the scene file
      - {name: fixture2, type: mesh, path: fixture.stl, xyz: [0, 0, 0.1], rpy: [0, 0, 0]}

A box is axis-aligned, ``min < max`` on every axis. A capsule is the set of points within
``radius`` of the segment ``from``-``to`` (``from == to`` is a sphere). A mesh is an STL file read
with trimesh (binary or ASCII, at most :data:`MAX_MESH_FACES` triangles: our bound), optionally
placed by ``xyz`` and ``rpy`` (URDF's ``Rz Ry Rx``) or ``quat_wxyz``; collision checks treat each
triangle as a solid (a thin plate), so a mesh obstacle need not be closed or convex.

The design task's keep-out boxes (:mod:`modman.design.task`) are read by :func:`parse_box`, the
same rule, with ``type: box`` optional and ``name`` defaulting to ``box{i}`` there.

The dataclasses are frozen and their arrays read-only.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

import msgspec
import numpy as np
from numpy.typing import NDArray

from modman.errors import ModmanError, UnknownNameError, one_of
from modman.fileschema import Finite, Name, NonEmpty, Positive, Schema, Vec3, convert, open_file, read_text
from modman.typing import Array
from modman.validate import pose_from_mapping, shown

__all__ = [
    "MAX_MESH_FACES",
    "MAX_OBSTACLES",
    "SCENE_SCHEMA",
    "Box",
    "Capsule",
    "Mesh",
    "Obstacle",
    "Scene",
    "SceneError",
    "parse_box",
    "parse_scene",
    "read_scene",
]


SCENE_SCHEMA = "modman-scene/1"
"""The format's name and version: the ``schema`` key's one value."""
MAX_OBSTACLES = 10_000
"""Most obstacles in one scene (OUR CHOICE: a bound on the work of every collision query)."""
MAX_MESH_FACES = 200_000
"""Most triangles of one mesh obstacle (OUR CHOICE, same reason)."""


class SceneError(ModmanError):
    """A scene file or mapping is malformed (missing key, bad value, duplicate name, bad mesh)."""


def _ro(a: Any) -> Array:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned box ``{x : lower <= x <= upper}`` (world frame, m).

    Attributes:
        name: Unique within its scene.
        lower: ``(3,)`` the minimum corner.
        upper: ``(3,)`` the maximum corner, above ``lower`` on every axis.
    """

    name: str
    lower: Array
    upper: Array

    @property
    def center(self) -> Array:
        """``(3,)`` the box's centre."""
        return _ro((self.lower + self.upper) / 2)

    @property
    def half_extents(self) -> Array:
        """``(3,)`` half the edge lengths."""
        return _ro((self.upper - self.lower) / 2)


@dataclass(frozen=True, eq=False)
class Sphere:
    """A ball ``{x : |x - center| <= radius}``.

    Attributes:
        name: Unique within its scene.
        center: ``(3,)`` (m).
        radius: > 0 (m).
    """

    name: str
    center: Array
    radius: float


@dataclass(frozen=True, eq=False)
class Capsule:
    """The points within ``radius`` of the segment ``start``-``end`` (file keys ``from``/``to``).

    Attributes:
        name: Unique within its scene.
        start: ``(3,)`` one end of the axis (m).
        end: ``(3,)`` the other end (may equal ``start``: a sphere).
        radius: > 0 (m).
    """

    name: str
    start: Array
    end: Array
    radius: float


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh, placed in the world.

    Attributes:
        name: Unique within its scene.
        path: The STL file it was read from (as resolved: relative paths against the scene file).
        vertices: ``(V, 3)`` world-frame vertices (m), the file's placed by ``xyz``/``rpy``.
        faces: ``(F, 3)`` vertex indices per triangle (int64).
    """

    name: str
    path: str
    vertices: Array
    faces: NDArray[np.int64]

    @property
    def triangles(self) -> Array:
        """``(F, 3, 3)`` the corners of every triangle."""
        return _ro(self.vertices[self.faces])


Obstacle = Box | Sphere | Capsule | Mesh
"""One obstacle of a scene."""


@dataclass(frozen=True, eq=False)
class Scene:
    """The obstacles of a cell, in file order.

    Attributes:
        obstacles: The obstacles (names unique).
        source: Where the scene came from, for messages (``"scene 'cell.yaml'"``).
    """

    obstacles: tuple[Obstacle, ...] = ()
    source: str = "scene"
    _index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        index: dict[str, int] = {}
        for i, ob in enumerate(self.obstacles):
            if not isinstance(ob, Box | Sphere | Capsule | Mesh):
                raise SceneError(f"{self.source}, obstacle {i}: not an obstacle, got {type(ob).__name__}")
            if ob.name in index:
                raise SceneError(f"{self.source}, obstacle {i}: name {ob.name!r} is used twice")
            index[ob.name] = i
        object.__setattr__(self, "_index", index)

    @property
    def names(self) -> tuple[str, ...]:
        """The obstacles' names, in order."""
        return tuple(ob.name for ob in self.obstacles)

    def by_name(self, name: str) -> Obstacle:
        """The obstacle called ``name``.

        Raises:
            UnknownNameError: No obstacle has that name (the message lists the valid ones).
        """
        i = self._index.get(name) if isinstance(name, str) else None
        if i is None:
            raise UnknownNameError(f"{self.source}: no obstacle {shown(name)}, {one_of(self.names)}")
        return self.obstacles[i]

    def __len__(self) -> int:
        return len(self.obstacles)


# --- the file schema -------------------------------------------------------------------------

_LABEL = ("obstacle {name!r}", "obstacle {index}")


class _Box(Schema, frozen=True, tag_field="type", tag="box"):
    label: ClassVar[tuple[str, ...]] = _LABEL
    name: Name
    min: Vec3
    max: Vec3

    def __post_init__(self) -> None:
        if not all(lo < hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise ValueError(
                f"'min' must be below 'max' on every axis, got {list(self.min)} and {list(self.max)}"
            )


class _Sphere(Schema, frozen=True, tag_field="type", tag="sphere"):
    label: ClassVar[tuple[str, ...]] = _LABEL
    name: Name
    center: Vec3
    radius: Positive


class _Capsule(Schema, frozen=True, tag_field="type", tag="capsule"):
    label: ClassVar[tuple[str, ...]] = _LABEL
    name: Name
    start: Vec3 = msgspec.field(name="from")
    end: Vec3 = msgspec.field(name="to")
    radius: Positive


class _Mesh(Schema, frozen=True, tag_field="type", tag="mesh"):
    label: ClassVar[tuple[str, ...]] = _LABEL
    name: Name
    path: NonEmpty[str]
    xyz: Vec3 | None = None
    rpy: Vec3 | None = None
    quat_wxyz: tuple[Finite, Finite, Finite, Finite] | None = None

    def __post_init__(self) -> None:
        if self.rpy is not None and self.quat_wxyz is not None:
            raise ValueError("give 'rpy' or 'quat_wxyz', not both")


class _SceneFile(Schema, frozen=True):
    schema: Literal["modman-scene/1"]
    obstacles: list[_Box | _Sphere | _Capsule | _Mesh] = msgspec.field(default_factory=list)


def _box(entry: _Box) -> Box:
    return Box(name=entry.name, lower=_ro(entry.min), upper=_ro(entry.max))


def parse_box(
    data: Any,
    *,
    where: str,
    default_name: str | None = None,
    error: type[ModmanError] = SceneError,
) -> Box:
    """One box from a mapping ``{name, min, max}`` (``type: box`` optional).

    Args:
        data: The mapping, as read from a file.
        where: Its place, for messages (``"task.yaml, keep_out[2]"``).
        default_name: The name when the mapping has none (``None``: ``name`` is required).
        error: The exception class to raise (the design task passes its ``TaskError``).

    Raises:
        ModmanError: (``error``) one line naming ``where`` and the key: a missing or unknown key,
            a corner that is not three finite numbers, ``min`` not below ``max``.
    """
    if not isinstance(data, Mapping):
        raise error(
            f"{where}: a box is a mapping with 'name', 'min' and 'max' corners (m), got {shown(data)}"
        )
    entry = dict(data)
    entry.setdefault("type", "box")
    if default_name is not None:
        entry.setdefault("name", default_name)
    return _box(convert(entry, _Box, where, error=error))


def parse_scene(data: Mapping[str, Any], *, source: str, base: str | os.PathLike[str] | None = None) -> Scene:
    """A scene from a parsed ``modman-scene/1`` mapping.

    Args:
        data: The mapping (``schema`` and ``obstacles``).
        source: Where it came from, for messages (a file name).
        base: The directory that mesh paths are relative to (default: the working directory).

    Raises:
        SceneError: One line naming ``source``, the obstacle (name or index) and the key.
    """
    if not isinstance(data, Mapping):
        raise SceneError(f"{source}: a scene is a mapping with 'schema' and 'obstacles', got {shown(data)}")
    parsed = convert(data, _SceneFile, source, error=SceneError)
    if len(parsed.obstacles) > MAX_OBSTACLES:
        raise SceneError(
            f"{source}: {len(parsed.obstacles):,} obstacles, more than the {MAX_OBSTACLES:,} allowed"
        )
    out: list[Obstacle] = []
    seen: dict[str, int] = {}
    for i, entry in enumerate(parsed.obstacles):
        where = f"{source}, obstacle {entry.name!r}"
        if entry.name in seen:
            raise SceneError(f"{where}: the name is used twice (obstacles {seen[entry.name]} and {i})")
        seen[entry.name] = i
        if isinstance(entry, _Box):
            out.append(_box(entry))
        elif isinstance(entry, _Sphere):
            out.append(Sphere(name=entry.name, center=_ro(entry.center), radius=float(entry.radius)))
        elif isinstance(entry, _Capsule):
            out.append(Capsule(entry.name, _ro(entry.start), _ro(entry.end), float(entry.radius)))
        else:
            out.append(_mesh(entry, where, Path(base) if base is not None else Path.cwd()))
    return Scene(obstacles=tuple(out), source=source)


def _mesh(entry: _Mesh, where: str, base: Path) -> Mesh:
    import trimesh  # only scenes with meshes pay for it (about 0.2 s)

    path = Path(entry.path)
    path = path if path.is_absolute() else base / path
    with open_file(path, f"{where}: mesh file", error=SceneError) as f:
        try:
            loaded = trimesh.load_mesh(f, file_type="stl", process=False)
        except Exception as exc:  # trimesh raises many kinds on corrupt files
            raise SceneError(f"{where}: cannot read the STL file {str(path)!r}: {exc}") from None
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise SceneError(f"{where}: the STL file {str(path)!r} has no triangles")
    if len(faces) > MAX_MESH_FACES:
        raise SceneError(
            f"{where}: the STL file {str(path)!r} has {len(faces):,} triangles, more than the "
            f"{MAX_MESH_FACES:,} allowed"
        )
    if not np.all(np.isfinite(vertices)):
        raise SceneError(f"{where}: the STL file {str(path)!r} has non-finite vertices")
    pose: dict[str, Any] = {"xyz": list(entry.xyz or (0.0, 0.0, 0.0))}
    if entry.quat_wxyz is not None:
        pose["quat_wxyz"] = list(entry.quat_wxyz)
    else:
        pose["rpy"] = list(entry.rpy or (0.0, 0.0, 0.0))
    T, _ = pose_from_mapping(pose, where, error=SceneError)
    placed = vertices @ T[:3, :3].T + T[:3, 3]
    faces.setflags(write=False)
    return Mesh(name=entry.name, path=str(path), vertices=_ro(placed), faces=faces)


def read_scene(path: str | os.PathLike[str]) -> Scene:
    """Read a ``modman-scene/1`` file (``.yaml``, ``.yml`` or ``.json``).

    Raises:
        SceneError: The file cannot be read (missing, not a regular file, over
            :data:`modman.fileschema.MAX_FILE_BYTES`), is not valid YAML/JSON, or an obstacle is
            malformed: one line naming the file, the obstacle and the key.
    """
    if not isinstance(path, str | os.PathLike):
        raise SceneError(f"a scene path must be a str or a path, got {type(path).__name__}")
    p = Path(path)
    text = read_text(p, "scene file", error=SceneError)
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, RecursionError) as exc:
            raise SceneError(f"{p.name}: not valid JSON: {exc}") from None
    else:
        from modman.catalog.loader import read_yaml

        try:
            data = read_yaml(text, p.name)
        except ModmanError as exc:
            raise SceneError(str(exc)) from None
    return parse_scene(data, source=p.name, base=p.parent)
