"""What an IK solve must reach: end-effector targets and the task mask of each.

A :class:`TaskMask` says which components of a target pose count:

- ``pose``: position and full orientation (6 task rows);
- ``position``: position only (3 rows), the orientation is free;
- ``axis``: position and the direction of one tool axis, by default the approach axis ``z``
  (5 rows), free to roll about it.

A :class:`Task` is the validated, packed form of the targets of one solve: ``B`` target poses for
each of ``k`` end effectors, with one mask per end effector. End effectors of a tree that have no
target are free.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import so3
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.model import Model
from modman.typing import Array
from modman.validate import shown

__all__ = ["MaskKind", "Task", "TaskMask", "TaskSpec", "build_task", "task_parts"]

MaskKind = Literal["pose", "position", "axis"]
_KINDS: dict[str, int] = {"pose": 0, "position": 1, "axis": 2}
_ALIASES: dict[str, str] = {"pose": "pose", "full": "pose", "position": "position", "axis": "axis"}
_ALIASES.update({"position+axis": "axis", "approach": "axis"})
_ROWS = {"pose": 6, "position": 3, "axis": 5}
RIGID_TOL = 1e-6
"""How far a target rotation may be from orthonormal (max entry of ``R^T R - I``)."""
_EYE3 = np.eye(3)
_BOTTOM = np.array([0.0, 0.0, 0.0, 1.0])


@dataclass(frozen=True, slots=True)
class TaskMask:
    """Which parts of a target pose an end effector must reach.

    Attributes:
        kind: ``pose``, ``position`` or ``axis`` (position + the direction of ``axis``).
        axis: ``(3,)`` unit tool-frame axis that must point along the target's same axis
            (``kind="axis"`` only); the approach axis ``z`` by default.
    """

    kind: MaskKind = "pose"
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    _frame: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.kind, str) or self.kind not in _KINDS:
            raise UnknownNameError(f"unknown task mask kind {self.kind!r}, {one_of(_KINDS)}")
        try:
            a = tuple(float(x) for x in self.axis)
        except (TypeError, ValueError):
            raise ConfigurationError(f"task mask axis must be 3 numbers, got {self.axis!r}") from None
        if len(a) != 3 or not all(math.isfinite(x) for x in a):
            raise ConfigurationError(f"task mask axis must be 3 finite numbers, got {self.axis!r}")
        norm = math.sqrt(sum(x * x for x in a))
        if abs(norm - 1.0) > 1e-6:
            raise ConfigurationError(f"task mask axis must be a unit vector, has length {norm:.6g}")
        a = (a[0] / norm, a[1] / norm, a[2] / norm)
        object.__setattr__(self, "axis", a)
        # u, v: the axis completed to a frame by the one rule (so3.complete_z: its x and y columns)
        R = so3.complete_z(a)
        object.__setattr__(self, "_frame", (*a, *R[:, 0].tolist(), *R[:, 1].tolist()))

    @classmethod
    def pose(cls) -> TaskMask:
        """Position and full orientation."""
        return cls("pose")

    @classmethod
    def position(cls) -> TaskMask:
        """Position only."""
        return cls("position")

    @classmethod
    def approach(cls, axis: Sequence[float] = (0.0, 0.0, 1.0)) -> TaskMask:
        """Position and the direction of a tool axis (the approach axis ``z`` by default)."""
        return cls("axis", tuple(axis))  # type: ignore[arg-type]  # __post_init__ checks the length

    @classmethod
    def parse(cls, spec: str | TaskMask) -> TaskMask:
        """A mask from a name: ``pose`` (or ``full``), ``position``, ``axis`` (or
        ``position+axis``, ``approach``)."""
        if isinstance(spec, TaskMask):
            return spec
        if not isinstance(spec, str) or spec.strip().lower() not in _ALIASES:
            raise UnknownNameError(f"unknown task mask {spec!r}, {one_of(_ALIASES)}")
        return _NAMED[_ALIASES[spec.strip().lower()]]

    @property
    def rows(self) -> int:
        """Number of task rows: 6, 3 or 5."""
        return _ROWS[self.kind]

    def frame(self) -> Array:
        """``(3, 3)``: rows ``a, u, v``, the axis and two unit vectors completing it (right-handed)."""
        return np.array(self._frame).reshape(3, 3)


_NAMED = {kind: TaskMask(kind) for kind in ("pose", "position", "axis")}  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class Task:
    """Packed targets of one solve.

    Attributes:
        ee: ``(k,)`` end-effector indices in the model, in the order given.
        ee_names: Their names.
        masks: One :class:`TaskMask` per end effector.
        T_world_target: ``(B, k, 4, 4)`` target poses, C-contiguous and read-only.
        lead: Leading batch shape of the targets as given (``()`` for a single target).
        dep: ``(k, n)`` True where target ``i``'s end effector depends on joint ``j``.
        kinds: ``(k,)`` mask kinds as integers (0 pose, 1 position, 2 axis).
        frames: ``(k, 3, 3)`` axis frames of the masks (see :meth:`TaskMask.frame`).
    """

    ee: NDArray[np.int64]
    ee_names: tuple[str, ...]
    masks: tuple[TaskMask, ...]
    T_world_target: Array
    lead: tuple[int, ...]
    dep: NDArray[np.bool_] = field(repr=False)
    kinds: NDArray[np.int64] = field(repr=False)
    frames: Array = field(repr=False)

    @property
    def batch(self) -> int:
        """Number of targets ``B`` (per end effector)."""
        return int(self.T_world_target.shape[0])

    @property
    def rows(self) -> int:
        """Task rows ``m`` per target."""
        return sum(mask.rows for mask in self.masks)


@dataclass(frozen=True, eq=False)
class TaskSpec:
    """What a task takes from its end effectors and masks alone (the fields of :class:`Task`
    of the same names), resolved once per model and (hashable) ``ee`` and ``mask`` arguments:
    single solves repeat them. Compared and hashed by identity."""

    ee: NDArray[np.int64]
    ee_names: tuple[str, ...]
    masks: tuple[TaskMask, ...]
    dep: NDArray[np.bool_]
    kinds: NDArray[np.int64]
    frames: Array


def _ro(a: Any, dtype: Any) -> Any:
    out = np.ascontiguousarray(a, dtype=dtype)
    out.setflags(write=False)
    return out


def _spec(model: Model, names: list[Any], mask: Any) -> TaskSpec:
    idx = [model.ee_index(_ee_name(name)) for name in names]
    ee_names = tuple(model.end_effectors[i] for i in idx)
    if len(set(idx)) != len(idx):
        raise ConfigurationError(f"an end effector is targeted twice: {', '.join(ee_names)}")
    masks = _masks(model, mask, ee_names)
    return TaskSpec(
        ee=_ro(idx, np.int64),
        ee_names=ee_names,
        masks=masks,
        dep=_ro(model.ee_mask[idx], np.bool_),
        kinds=_ro([_KINDS[m.kind] for m in masks], np.int64),
        frames=_ro(np.array([m.frame() for m in masks]).reshape(-1, 3, 3), np.float64),
    )


_SPECS: weakref.WeakKeyDictionary[Model, dict[Any, TaskSpec]] = weakref.WeakKeyDictionary()
_SPECS_MAX = 64  # distinct (ee, mask) arguments kept per model


_ONLY: list[Any] = [0]  # the names of the only end effector's targets
_ONLY_KEY = ((int, 0),)


def _cached_spec(model: Model, names: list[Any], mask: Any) -> TaskSpec:
    # typed key: 1 and True (and 1.0) hash alike, but True is no end-effector index
    try:
        key = (_ONLY_KEY if names is _ONLY else tuple([(type(n), n) for n in names]), type(mask), mask)
        hash(key)
    except TypeError:  # a mapping of masks, or an array name: resolved without the cache
        return _spec(model, names, mask)
    specs = _SPECS.get(model)
    if specs is None:
        specs = _SPECS[model] = {}
    spec = specs.get(key)
    if spec is None:
        spec = _spec(model, names, mask)
        if len(specs) >= _SPECS_MAX:
            specs.clear()
        specs[key] = spec
    return spec


def build_task(
    model: Model,
    targets: ArrayLike | Mapping[Any, ArrayLike] | Sequence[ArrayLike],
    *,
    ee: str | int | Sequence[str | int] | None = None,
    mask: str | TaskMask | Mapping[Any, str | TaskMask] | None = None,
) -> Task:
    """Validate and pack IK targets.

    Args:
        model: The model to solve for.
        targets: ``(..., 4, 4)`` poses for one end effector (``ee``, or the only one); a mapping
            ``{ee_name: (..., 4, 4)}``; or a sequence of such arrays matching the sequence ``ee``.
            All arrays share the leading shape (a ``(4, 4)`` pose is repeated over it).
        ee: End-effector name or index, or a sequence of them for a sequence of targets.
        mask: One mask (name or :class:`TaskMask`) for every end effector, or a mapping per end
            effector (unlisted ones: ``pose``); ``None`` is ``pose``.

    Raises:
        UnknownNameError: An unknown end effector or mask.
        ConfigurationError: Shapes that do not fit, non-finite values, or a pose that is not a
            rigid transform.
    """
    spec, stacked, lead = task_parts(model, targets, ee=ee, mask=mask)
    return Task(
        ee=spec.ee,
        ee_names=spec.ee_names,
        masks=spec.masks,
        T_world_target=stacked,
        lead=lead,
        dep=spec.dep,
        kinds=spec.kinds,
        frames=spec.frames,
    )


def task_parts(
    model: Model,
    targets: ArrayLike | Mapping[Any, ArrayLike] | Sequence[ArrayLike],
    *,
    ee: str | int | Sequence[str | int] | None = None,
    mask: str | TaskMask | Mapping[Any, str | TaskMask] | None = None,
) -> tuple[TaskSpec, Array, tuple[int, ...]]:
    """:func:`build_task` without the :class:`Task`: ``(spec, T_world_target, lead)``.

    ``spec`` holds what depends on the end effectors and masks only; for the same (hashable)
    ``ee`` and ``mask`` arguments it is the same object, so that a repeated solve can key its
    packed call on it. Raises as :func:`build_task`.
    """
    if ee is None and mask is None and type(targets) is np.ndarray and len(model.end_effectors) == 1:
        # the common call (one end effector, an array of poses), without the general pairing
        names, arrays = _ONLY, [targets]
    else:
        names, arrays = _pair(model, targets, ee)
    spec = _cached_spec(model, names, mask)
    ee_names = spec.ee_names
    if len(arrays) == 1:
        T = _poses(arrays[0], ee_names[0])
        lead = T.shape[:-2]
        stacked = T.reshape(-1, 1, 4, 4)  # a new view (or a copy): its flags are ours to set
        if not stacked.flags.c_contiguous:
            stacked = np.ascontiguousarray(stacked)
    else:
        poses = [_poses(a, ee_names[k]) for k, a in enumerate(arrays)]
        lead = _common_lead(poses, ee_names)
        B = math.prod(lead)
        stacked = np.empty((B, len(poses), 4, 4))
        for k, T in enumerate(poses):
            stacked[:, k] = np.broadcast_to(T, (*lead, 4, 4)).reshape(B, 4, 4)
    stacked.setflags(write=False)  # a view: the caller's array keeps its flags
    return spec, stacked, lead


def _pair(
    model: Model, targets: Any, ee: str | int | Sequence[str | int] | None
) -> tuple[list[str | int], list[Any]]:
    """End-effector names and their target arrays, as the caller gave them."""
    if isinstance(ee, np.ndarray):
        # a numpy array of names or indices is a sequence of them (0-d: one of them); it is no
        # collections.abc.Sequence, and `array in list` is ambiguous
        if ee.ndim > 1:
            raise ConfigurationError(
                f"ee must be a name, an index or a 1-D sequence of them, got shape {ee.shape}"
            )
        ee = ee.item() if ee.ndim == 0 else ee.tolist()
    if isinstance(targets, Mapping):
        if ee is not None:
            raise ConfigurationError("pass either a mapping of targets or ee=, not both")
        if not targets:
            raise ConfigurationError("the mapping of targets is empty")
        return list(targets.keys()), list(targets.values())
    if isinstance(ee, Sequence) and not isinstance(ee, str):
        if isinstance(targets, np.ndarray) and targets.ndim >= 3:
            targets = list(targets)  # (k, ..., 4, 4): one array per end effector
        if not isinstance(targets, list | tuple):
            raise ConfigurationError("with a sequence ee=, targets must be a sequence of pose arrays")
        if len(ee) != len(targets) or not ee:
            raise ConfigurationError(
                f"ee names {len(ee)} end effectors but targets holds {len(targets)} pose arrays"
            )
        return list(ee), list(targets)
    if ee is None:
        if len(model.end_effectors) != 1:
            raise ConfigurationError(
                f"the model has {len(model.end_effectors)} end effectors "
                f"({', '.join(model.end_effectors)}): name the one to solve for with ee=, or pass "
                "a mapping {name: targets}"
            )
        ee = 0
    return [ee], [targets]


def _ee_name(name: Any) -> Any:
    """``name`` as :meth:`Model.ee_index` takes it: numpy scalars and 0-d arrays unwrapped."""
    if isinstance(name, np.ndarray):
        if name.ndim != 0:
            raise UnknownNameError(f"unknown end effector {shown(name)}: expected a name or an index")
        return name.item()
    return name


def _poses(a: Any, name: str) -> Array:
    if type(a) is np.ndarray and a.dtype == np.float64 and a.shape == (4, 4):
        _check_one(a.ravel().tolist(), name)  # the common single target, without conversions
        return a
    try:
        T = np.asarray(a)
        if T.dtype.kind == "c":  # a cast to float64 would drop the imaginary part with a warning
            raise ConfigurationError(f"target of {name}: poses must be real, got complex values")
        T = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigurationError(f"target of {name}: poses must be numeric 4x4 arrays") from None
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise ConfigurationError(f"target of {name}: expected shape (4, 4) or (B, 4, 4), got {T.shape}")
    flat = T.reshape(-1, 4, 4)
    if len(flat) == 1:
        _check_one(flat[0].ravel().tolist(), name)
        return T
    if not np.isfinite(flat).all():
        raise ConfigurationError(f"target of {name}: poses must be finite (no NaN or inf)")
    if len(flat) == 0:
        return T
    R = flat[:, :3, :3]
    # one pass over the batch; the offending pose is looked up only when there is one
    dev = np.abs(np.swapaxes(R, 1, 2) @ R - _EYE3).max(axis=(1, 2))
    bottom = flat[:, 3] != _BOTTOM
    if dev.max() > RIGID_TOL or bottom.any() or np.linalg.det(R).min() < 0.0:
        bad = (dev > RIGID_TOL) | bottom.any(axis=1) | (np.linalg.det(R) < 0.0)
        b = int(np.flatnonzero(bad)[0])
        where = f"pose {b}" if T.ndim > 2 else "the pose"
        why = "its last row is not [0, 0, 0, 1]" if bottom[b].any() else "its rotation is not orthonormal"
        raise ConfigurationError(f"target of {name}: {where} is not a rigid transform ({why})")
    return T


def _check_one(t: list[float], name: str) -> None:
    """The checks of :func:`_poses` for one row-major pose, in plain Python (numpy calls cost
    more than the solve itself for a single target)."""
    if not math.isfinite(sum(t)):  # NaN or inf anywhere makes the sum non-finite
        raise ConfigurationError(f"target of {name}: poses must be finite (no NaN or inf)")
    if t[12:] != [0.0, 0.0, 0.0, 1.0]:
        raise ConfigurationError(
            f"target of {name}: the pose is not a rigid transform (its last row is not [0, 0, 0, 1])"
        )
    a0, b0, c0, _, a1, b1, c1, _, a2, b2, c2, _ = t[:12]  # columns a, b, c of R
    dev = max(
        abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0),
        abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0),
        abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0),
        abs(a0 * b0 + a1 * b1 + a2 * b2),
        abs(a0 * c0 + a1 * c1 + a2 * c2),
        abs(b0 * c0 + b1 * c1 + b2 * c2),
    )
    det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
    if not dev <= RIGID_TOL or det < 0.0:
        raise ConfigurationError(
            f"target of {name}: the pose is not a rigid transform (its rotation is not orthonormal)"
        )


def _common_lead(poses: list[Array], names: tuple[str, ...]) -> tuple[int, ...]:
    try:
        return tuple(np.broadcast_shapes(*(T.shape[:-2] for T in poses)))
    except ValueError:
        shapes = ", ".join(f"{n}: {T.shape}" for n, T in zip(names, poses, strict=True))
        raise ConfigurationError(
            f"targets of different end effectors have different batch shapes ({shapes})"
        ) from None


def _masks(model: Model, mask: Any, ee_names: tuple[str, ...]) -> tuple[TaskMask, ...]:
    if mask is None:
        return tuple(_NAMED["pose"] for _ in ee_names)
    if isinstance(mask, Mapping):
        by_name = {model.end_effectors[model.ee_index(k)]: TaskMask.parse(v) for k, v in mask.items()}
        extra = sorted(set(by_name) - set(ee_names))
        if extra:
            raise ConfigurationError(f"mask given for {', '.join(extra)}, which has no target")
        return tuple(by_name.get(name, _NAMED["pose"]) for name in ee_names)
    one = TaskMask.parse(mask)
    return tuple(one for _ in ee_names)
