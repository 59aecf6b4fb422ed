"""The task file of the assembly search: goals, payload, keep-out boxes, base pose, inventory.

Format (``modman-design-task/1``, YAML; every key but ``inventory`` and ``goals`` is optional)::

    schema: modman-design-task/1
    name: table pick and place
    base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}      # base pose in the world (or quat_wxyz)
    payload_kg: 1.0                             # held at the tool point at every goal
    inventory: {"000": 1, "211": 1, "221": 1, "231": 1, "002": 1, "001": 1}
    goals:                                      # world frame; z up, gravity along -z
      - {name: pick, xyz: [0.45, 0.2, 0.1], quat_wxyz: [0, 1, 0, 0],
         tol_position: 0.001, tol_orientation: 0.01}
      - {name: over, xyz: [0.3, -0.3, 0.4]}     # no orientation: a position-only goal
      - {name: drop, xyz: [0.3, 0.3, 0.2], axis: [0, 0, -1]}   # tool z along axis, roll free
    keep_out:                                   # axis-aligned boxes no link element may enter
      - {name: table, min: [0.2, -0.6, -0.05], max: [0.9, 0.6, 0.0]}
    search: {max_modules: 7, method: auto, max_candidates: 20000, seed: 0,
             population: 48, generations: 25}
    ik: {restarts: 6, max_iterations: 150}

Module IDs are quoted strings (YAML reads ``002`` as the integer 2). Orientations are
``quat_wxyz`` (``w`` first, unit length within ``modman.validate.QUAT_TOL``, normalised: the
rule of every modman file, read by :func:`modman.validate.pose_from_mapping`) or ``rpy`` (URDF's
``Rz Ry Rx``, radians); ``axis`` asks only
that the tool's approach axis z point along a unit world direction (free to roll about it).
Tolerances are in metres and radians, default 1 mm and 0.01 rad; the IK of a kind of goal is
solved to the strictest tolerance of that kind, then each goal is checked against its own.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from modman import se3, so3
from modman.catalog import Catalog, load_catalog
from modman.catalog.loader import read_yaml
from modman.design.errors import TaskError
from modman.errors import CatalogError, one_of
from modman.fileschema import read_text
from modman.ik.options import MAX_ITERATIONS, MAX_RESTARTS
from modman.typing import Array
from modman.validate import frozen, is_finite_real, pose_from_mapping, shown

__all__ = [
    "SCHEMA",
    "Goal",
    "IKOptions",
    "KeepOutBox",
    "SearchOptions",
    "Task",
    "load_task",
    "task_from_dict",
]

SCHEMA = "modman-design-task/1"
Method = Literal["auto", "exhaustive", "genetic"]
METHODS: tuple[str, ...] = ("auto", "exhaustive", "genetic")
MIN_TOLERANCE = 1e-9
"""Smallest tolerance (m or rad) accepted: below it double-precision IK cannot certify a goal."""

_TOP_KEYS = ("schema", "name", "base", "payload_kg", "inventory", "goals", "keep_out", "search", "ik")
_GOAL_KEYS = ("name", "xyz", "quat_wxyz", "rpy", "axis", "tol_position", "tol_orientation")
MAX_SEARCH_MODULES = 16
"""Most modules of a searched assembly (our bound; the paper's arms have 7 to 8, and exhaustive
enumeration past 8 modules means billions of raw assemblies)."""
MAX_CANDIDATES = 10_000_000
"""Most candidates one search evaluates (about an hour at the measured rates on 2 cores)."""
MAX_POPULATION = 10_000
"""Largest genetic-search population (a billion asked for 6 GB)."""
MAX_GENERATIONS = 10_000
"""Most genetic-search generations."""
_SEARCH_KEYS = ("max_modules", "method", "max_candidates", "seed", "population", "generations")
_IK_KEYS = ("restarts", "max_iterations")
_ID = re.compile(r"^[0-9]{3}$")


@dataclass(frozen=True)
class Goal:
    """A required end-effector pose, or a position when ``rotation`` is ``None``.

    Attributes:
        name: Label used in reports.
        position: ``(3,)`` tool-point position in the world (m).
        rotation: ``(3, 3)`` tool orientation in the world, or ``None`` (position-only goal);
            for an axis goal any rotation whose z column is the axis.
        tol_position: Allowed position error (m).
        tol_orientation: Allowed orientation error (rad: angle of the rotation error, or between
            the tool z axis and the goal axis).
        axis_only: Only the tool z axis must match ``rotation[:, 2]`` (free roll about it).
    """

    name: str
    position: Array
    rotation: Array | None = None
    tol_position: float = 1e-3
    tol_orientation: float = 1e-2
    axis_only: bool = False

    @property
    def kind(self) -> Literal["pose", "position", "axis"]:
        """The IK task mask: ``pose``, ``position`` or ``axis``."""
        if self.rotation is None:
            return "position"
        return "axis" if self.axis_only else "pose"

    @property
    def position_only(self) -> bool:
        """True when only the position is required."""
        return self.rotation is None

    @property
    def T(self) -> Array:
        """``(4, 4)`` goal pose (identity rotation for a position-only goal)."""
        R = np.eye(3) if self.rotation is None else self.rotation
        return se3.from_rotation_translation(R, self.position)


@dataclass(frozen=True)
class KeepOutBox:
    """An axis-aligned box in the world that no link element may enter at a goal configuration."""

    name: str
    lower: Array
    upper: Array


@dataclass(frozen=True, slots=True, kw_only=True)
class SearchOptions:
    """How the search space is explored.

    Attributes:
        max_modules: Largest assembly, counting every module (base and end effector included).
        method: ``exhaustive`` (enumerate with symmetry pruning), ``genetic`` (seeded GA), or
            ``auto`` (exhaustive unless more than ``max_candidates`` distinct assemblies).
        max_candidates: Size limit of the exhaustive search under ``auto``.
        seed: Seed of every random choice (IK starts, the genetic search).
        population: Genetic search population.
        generations: Genetic search generations.
    """

    max_modules: int = 7
    method: Method = "auto"
    max_candidates: int = 20000
    seed: int = 0
    population: int = 48
    generations: int = 25


@dataclass(frozen=True, slots=True, kw_only=True)
class IKOptions:
    """Options of the batched IK that checks every goal.

    Attributes:
        restarts: Random restarts per goal kind, at most :data:`modman.ik.options.MAX_RESTARTS`.
        max_iterations: Steps per attempt, at most :data:`modman.ik.options.MAX_ITERATIONS`.
    """

    restarts: int = 6
    max_iterations: int = 150


@dataclass(frozen=True)
class Task:
    """A validated design task.

    Attributes:
        name: Label of the task.
        goals: Required poses or positions, at least one.
        T_world_base: ``(4, 4)`` base pose.
        payload_kg: Mass held at the tool point (kg).
        inventory: Module ID -> number of modules owned (all positive, as given: counts above
            ``search.max_modules`` are allowed, and the search uses at most that many).
        keep_out: Boxes no link element may enter (the base module excepted: it is mounted there).
        search: Search options.
        ik: IK options.
        catalog: The catalog the module IDs refer to.
        source: File name, for messages.
        data: The parsed task file (plain data): workers rebuild the task from it.
        catalog_path: The catalog file (``None``: the built-in catalog).
    """

    name: str
    goals: tuple[Goal, ...]
    T_world_base: Array
    inventory: Mapping[str, int]
    catalog: Catalog = field(repr=False, compare=False)
    payload_kg: float = 0.0
    keep_out: tuple[KeepOutBox, ...] = ()
    search: SearchOptions = field(default_factory=SearchOptions)
    ik: IKOptions = field(default_factory=IKOptions)
    source: str = "<task>"
    data: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)
    catalog_path: str | None = None
    _derived: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def position_only(self) -> bool:
        """True when every goal is position-only (the tool's orientation is then irrelevant)."""
        return all(g.position_only for g in self.goals)

    def targets(self) -> Array:
        """``(n_goals, 4, 4)`` goal poses (read-only)."""
        return self.derived("targets", lambda: frozen(np.stack([g.T for g in self.goals])))  # type: ignore[no-any-return]

    def derived(self, key: str, make: Callable[[], Any]) -> Any:
        """Data derived from the task alone (goal poses, packed solver inputs), made by ``make()``
        on first use and kept with the task: evaluations reuse it for every candidate."""
        if key not in self._derived:
            self._derived[key] = make()
        return self._derived[key]

    def with_search(self, **changes: Any) -> Task:
        """A copy with some search options replaced (``None`` values are ignored)."""
        current = {k: getattr(self.search, k) for k in _SEARCH_KEYS}
        current.update({k: v for k, v in changes.items() if v is not None})
        data = dict(self.data)
        data["search"] = current
        return task_from_dict(data, catalog_path=self.catalog_path, source=self.source, catalog=self.catalog)


def load_task(path: str | Path, *, catalog_path: str | Path | None = None) -> Task:
    """Read and validate a task file (module IDs against ``catalog_path``, default built-in).

    Raises:
        TaskError: The file is unreadable or any entry is invalid; the message names the file,
            the entry and the key; or ``path`` is not a path.
    """
    if not isinstance(path, str | os.PathLike):
        raise TaskError(f"load_task needs the path of a task file, got {type(path).__name__} {shown(path)}")
    p = Path(path)
    text = read_text(p, "task file", error=TaskError)
    try:
        data = read_yaml(text, p.name)
    except CatalogError as exc:
        raise TaskError(str(exc)) from None
    return task_from_dict(data, catalog_path=catalog_path, source=p.name)


def task_from_dict(
    data: Any,
    *,
    catalog_path: str | Path | None = None,
    source: str = "<task>",
    catalog: Catalog | None = None,
) -> Task:
    """Validate parsed task-file data (see the module docstring for the format).

    ``catalog`` (already loaded from ``catalog_path``) saves loading it again.
    """
    catalog = catalog or load_catalog(catalog_path)
    if not isinstance(data, Mapping):
        raise TaskError(f"{source}: a task file is a mapping with keys 'inventory' and 'goals'")
    _known_keys(data, _TOP_KEYS, source)
    if data.get("schema", SCHEMA) != SCHEMA:
        raise TaskError(f"{source}: unsupported 'schema' {data.get('schema')!r}, expected {SCHEMA!r}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise TaskError(f"{source}: 'name' must be a string, got {name!r}")
    base = np.eye(4)
    if data.get("base") is not None:
        base_data = data["base"]
        if isinstance(base_data, Mapping) and "xyz" not in base_data:  # a base may give only a rotation
            base_data = {**base_data, "xyz": [0.0, 0.0, 0.0]}
        base, _ = pose_from_mapping(base_data, f"{source}, base", error=TaskError)
    payload = _number(data.get("payload_kg", 0.0), f"{source}", "payload_kg")
    if payload < 0.0:
        raise TaskError(f"{source}: 'payload_kg' must be >= 0, got {payload:g}")
    inventory = _inventory(data.get("inventory"), catalog, source)
    goals = _goals(data.get("goals"), source)
    boxes = _boxes(data.get("keep_out"), source)
    search_data = data.get("search") or {}
    if not isinstance(search_data, Mapping):
        raise TaskError(f"{source}: 'search' must be a mapping, {one_of(_SEARCH_KEYS)}")
    search = _search_options(search_data, source)
    ik_data = data.get("ik") or {}
    if not isinstance(ik_data, Mapping):
        raise TaskError(f"{source}: 'ik' must be a mapping, {one_of(_IK_KEYS)}")
    _known_keys(ik_data, _IK_KEYS, f"{source}, ik")
    # the bounds of modman.ik, checked here so that the message names the task file (the
    # search would only fail when it first solves, naming modman.ik's arguments)
    ik = IKOptions(
        restarts=_count(
            ik_data.get("restarts", 6), f"{source}, ik", "restarts", minimum=0, maximum=MAX_RESTARTS
        ),
        max_iterations=_count(
            ik_data.get("max_iterations", 150), f"{source}, ik", "max_iterations", maximum=MAX_ITERATIONS
        ),
    )
    return Task(
        name=name,
        goals=goals,
        T_world_base=frozen(base),
        inventory=MappingProxyType(inventory),
        catalog=catalog,
        payload_kg=payload,
        keep_out=boxes,
        search=search,
        ik=ik,
        source=source,
        data=MappingProxyType(dict(data)),
        catalog_path=None if catalog_path is None else str(catalog_path),
    )


# --- parts ------------------------------------------------------------------------------------


def _known_keys(data: Mapping[Any, Any], allowed: tuple[str, ...], where: str) -> None:
    for key in data:
        if key not in allowed:
            raise TaskError(f"{where}: unknown key {key!r}, {one_of(allowed)}")


def _number(value: Any, where: str, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TaskError(f"{where}: {key!r} must be a number, got {shown(value, 40)}")
    if not is_finite_real(value):
        raise TaskError(f"{where}: {key!r} must be a finite number, got {shown(value, 40)}")
    return float(value)


def _count(value: Any, where: str, key: str, *, minimum: int = 1, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TaskError(f"{where}: {key!r} must be an integer, got {shown(value, 40)}")
    if value < minimum:
        what = "positive" if minimum == 1 else f">= {minimum}"
        raise TaskError(f"{where}: {key!r} must be {what}, got {value}")
    if maximum is not None and value > maximum:
        raise TaskError(f"{where}: {key!r} must be at most {maximum}, got {shown(value)}")
    return value


def _vector(value: Any, n: int, where: str, key: str) -> Array:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise TaskError(f"{where}: {key!r} must be a list of {n} numbers, got {value!r}")
    return np.array([_number(v, where, key) for v in value])


def _vec3(value: Any, where: str, key: str) -> Array:
    return _vector(value, 3, where, key)


def _inventory(data: Any, catalog: Catalog, source: str) -> dict[str, int]:
    where = f"{source}, inventory"
    if not isinstance(data, Mapping) or not data:
        raise TaskError(f"{source}: 'inventory' must be a non-empty mapping module ID -> count")
    out: dict[str, int] = {}
    for key, count in data.items():
        if not isinstance(key, str) or not _ID.match(key):
            raise TaskError(
                f'{where}: module ID {key!r} must be a quoted three-digit string such as "002" '
                "(YAML reads 002 unquoted as the integer 2)"
            )
        if key not in set(catalog):
            raise TaskError(
                f"{where}: unknown module ID {key!r} (catalog {catalog.source}), {one_of(catalog)}"
            )
        out[key] = _count(count, where, f"count of {key}")
    kinds = {catalog[k].kind for k in out}
    for needed, why in (("base", "to start from"), ("end_effector", "to end the arm with")):
        if needed not in kinds:
            have = [k for k in catalog if catalog[k].kind == needed]
            raise TaskError(f"{where}: holds no {needed.replace('_', ' ')} module {why}, add one of: {have}")
    return out


def _goals(data: Any, source: str) -> tuple[Goal, ...]:
    if not isinstance(data, list) or not data:
        raise TaskError(f"{source}: 'goals' must be a non-empty list of poses or positions")
    goals = []
    names: set[str] = set()
    for i, entry in enumerate(data):
        where = f"{source}, goals[{i}]"
        if not isinstance(entry, Mapping):
            raise TaskError(f"{where}: must be a mapping with 'xyz' (and optionally 'quat_wxyz' or 'rpy')")
        name = entry.get("name", f"goal{i}")
        where = f"{source}, goals[{i}] ({name!r})"
        _known_keys(entry, _GOAL_KEYS, where)
        if not isinstance(name, str) or name in names:
            raise TaskError(f"{where}: 'name' must be a string, unique among the goals")
        names.add(name)
        T, oriented = pose_from_mapping(entry, where, error=TaskError, extra_keys=_GOAL_KEYS)
        rotation = T[:3, :3] if oriented else None
        axis_only = entry.get("axis") is not None
        if axis_only:
            if rotation is not None:
                raise TaskError(f"{where}: give 'axis' or a full orientation ('quat_wxyz', 'rpy'), not both")
            rotation = _axis_frame(_vec3(entry["axis"], where, "axis"), where)
        tol_p = _tolerance(entry.get("tol_position", 1e-3), where, "tol_position", math.inf)
        tol_o = _tolerance(entry.get("tol_orientation", 1e-2), where, "tol_orientation", math.pi)
        if rotation is None and "tol_orientation" in entry:
            raise TaskError(f"{where}: 'tol_orientation' given for a position-only goal (no orientation)")
        goals.append(
            Goal(
                name=name,
                position=frozen(T[:3, 3]),
                rotation=None if rotation is None else frozen(rotation),
                tol_position=tol_p,
                tol_orientation=tol_o,
                axis_only=axis_only,
            )
        )
    return tuple(goals)


def _axis_frame(axis: Array, where: str) -> Array:
    """A rotation whose z column is the unit vector ``axis``."""
    norm = float(np.linalg.norm(axis))
    if abs(norm - 1.0) > 1e-6:
        raise TaskError(
            f"{where}: 'axis' must be a unit vector (length 1 within 1e-6), has length {norm:.9g}"
        )
    return so3.complete_z(axis / norm)


def _tolerance(value: Any, where: str, key: str, largest: float) -> float:
    tol = _number(value, where, key)
    if not MIN_TOLERANCE <= tol <= largest:
        unit = "m" if key == "tol_position" else "rad"
        top = "" if math.isinf(largest) else f" and at most {largest:.6g} {unit}"
        raise TaskError(
            f"{where}: {key!r} is {tol:g}, an impossible tolerance: it must be at least "
            f"{MIN_TOLERANCE:g} {unit}{top}"
        )
    return tol


def _boxes(data: Any, source: str) -> tuple[KeepOutBox, ...]:
    if data is None:
        return ()
    if not isinstance(data, list):
        raise TaskError(f"{source}: 'keep_out' must be a list of boxes with 'min' and 'max'")
    from modman.scene import parse_box  # the one box rule (modman-scene/1), `type: box` optional

    out = []
    for i, entry in enumerate(data):
        box = parse_box(entry, where=f"{source}, keep_out[{i}]", default_name=f"box{i}", error=TaskError)
        out.append(KeepOutBox(name=box.name, lower=box.lower, upper=box.upper))
    return tuple(out)


def _search_options(data: Mapping[str, Any], source: str) -> SearchOptions:
    where = f"{source}, search"
    _known_keys(data, _SEARCH_KEYS, where)
    method = data.get("method", "auto")
    if method not in METHODS:
        raise TaskError(f"{where}: unknown method {method!r}, {one_of(METHODS)}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise TaskError(f"{where}: 'seed' must be a non-negative integer, got {seed!r}")
    return SearchOptions(
        max_modules=_count(
            data.get("max_modules", 7), where, "max_modules", minimum=2, maximum=MAX_SEARCH_MODULES
        ),
        method=method,
        max_candidates=_count(
            data.get("max_candidates", 20000), where, "max_candidates", maximum=MAX_CANDIDATES
        ),
        seed=seed,
        population=_count(data.get("population", 48), where, "population", minimum=2, maximum=MAX_POPULATION),
        generations=_count(data.get("generations", 25), where, "generations", maximum=MAX_GENERATIONS),
    )
