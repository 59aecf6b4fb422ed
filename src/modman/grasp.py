"""Top-down grasps of detected boxes and cylinders for a parallel-jaw gripper: ``modman.grasp``.

A grasp puts the tool frame (the gripper's TCP: ``z`` out of the palm, the jaws closing along
``y``) above the object's centre pointing straight down (``z_tool = -z_world``), rotated about the
vertical by the grasp yaw ``psi``:

    R = [x, y, z] with x = (cos psi, sin psi, 0), z = (0, 0, -1), y = z x x = (sin psi, -cos psi, 0)

so the jaws close across the object along ``y``. The TCP sits at
``max(h / 2, min_tcp_height, h - max_depth)`` above the table: at half the object's height, but
with the pads' lower ends clear of the table and the object's top clear of the palm. The
pre-grasp is ``approach`` above that.

Candidates, cheapest first by the largest joint change from the current configuration ``q0``:

* a box, across its short side (``psi = yaw``, the jaws along the short side) and, when its long
  side also fits between the open jaws, across the long side (``psi = yaw + pi/2``); each also
  turned by a half turn (the same grasp for a parallel gripper, another wrist configuration);
* a cylinder, ``candidates_cylinder`` yaws evenly over a half turn (any is a grasp).

A candidate is kept when the pre-grasp and the grasp poses have IK solutions (:func:`modman.ik.solve`,
the grasp seeded from the pre-grasp so the straight descent between them stays on one branch)
that keep ``self_clearance`` between the arm's own link elements (``CollisionModel``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from modman import validate
from modman.errors import ModmanError
from modman.model import Model
from modman.perception.segment import Detection
from modman.typing import Array

__all__ = ["Grasp", "GraspError", "GraspOptions", "grasp_candidates", "solve_pair", "tool_down"]


class GraspError(ModmanError):
    """No feasible grasp: the object is too wide for the gripper or out of reach."""


@dataclass(frozen=True, slots=True, kw_only=True)
class GraspOptions:
    """How grasps are chosen (OUR CHOICE unless stated).

    Attributes:
        max_opening: The gripper's widest opening (m); the default is the catalog gripper's
            0.08 m (OUR ESTIMATE there).
        clearance: Free space on each side of the object as the open jaws come down (m).
        pad_half_height: Half the pads' height (m): the TCP sits at least this plus ``floor_gap``
            above the table.
        floor_gap: Gap between the pads' lower ends and the table (m).
        max_depth: How far below the TCP an object's top may be (m): the catalog's palm capsule
            (radius 50 mm, its cylinder ending 80 mm behind the TCP) reaches 30 mm from it; 5 mm
            of margin.
        approach: Height of the pre-grasp pose above the grasp pose (m).
        candidates_cylinder: Yaws tried for a cylinder.
        self_clearance: Least distance between the arm's own link elements at the pre-grasp and
            the grasp (m), so the moves there and the descent have room.
        ik_attempts: IK starts per candidate: the current configuration, the seed table's
            nearest, then random ones.
    """

    max_opening: float = validate.number_field(0.08, low=0.0, low_open=True, high=1.0)
    clearance: float = validate.number_field(0.012, low=0.0, high=0.5)
    pad_half_height: float = validate.number_field(0.025, low=0.0, high=0.5)
    floor_gap: float = validate.number_field(0.004, low=0.0, high=0.5)
    max_depth: float = validate.number_field(0.025, low=0.0, high=1.0)
    approach: float = validate.number_field(0.10, low=0.0, low_open=True, high=1.0)
    candidates_cylinder: int = validate.integer_field(8, low=1, high=360)
    self_clearance: float = validate.number_field(0.01, low=0.0, high=0.5)
    ik_attempts: int = validate.integer_field(4, low=1, high=100)

    def __post_init__(self) -> None:
        validate.check_fields(self, error=GraspError)

    @property
    def min_tcp_height(self) -> float:
        """Lowest TCP height above the table (m)."""
        return self.pad_half_height + self.floor_gap


@dataclass(frozen=True, slots=True)
class Grasp:
    """A feasible grasp.

    Attributes:
        T_grasp: ``(4, 4)`` TCP pose at the grasp (read-only).
        T_pregrasp: ``(4, 4)`` TCP pose ``approach`` above it (read-only).
        q_pregrasp: ``(n,)`` IK solution at the pre-grasp (read-only).
        q_grasp: ``(n,)`` IK solution at the grasp (read-only).
        yaw: The grasp yaw ``psi`` (rad).
        width: The object's width between the jaws (m).
        opening: The jaws' opening on the way down (m): ``width + 2 clearance``.
        cost: Largest joint change from ``q0`` to the pre-grasp (rad).
    """

    T_grasp: Array
    T_pregrasp: Array
    q_pregrasp: Array
    q_grasp: Array
    yaw: float
    width: float
    opening: float
    cost: float


def tool_down(position: ArrayLike, yaw: float) -> Array:
    """``(4, 4)`` a TCP pose at ``position`` pointing straight down, rotated ``yaw`` about world z."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, 0] = (c, s, 0.0)
    T[:3, 1] = (s, -c, 0.0)
    T[:3, 2] = (0.0, 0.0, -1.0)
    T[:3, 3] = validate.array(position, "position", (3,), error=GraspError)
    return T


def _ro(a: ArrayLike) -> Array:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


def solve_pair(
    model: Model, T_pre: Array, T: Array, q_start: Array, opts: GraspOptions
) -> tuple[Array, Array] | None:
    """IK of a pose ``T_pre`` and of ``T`` below it on one branch (within 1 rad of each other), both
    clear of self-collision by ``opts.self_clearance``: first from ``q_start``, then from the seed
    table and random starts (``opts.ik_attempts`` in all); None when no start gives both."""
    from modman.ik import SolverOptions, solve
    from modman.planning import CollisionModel

    padded = model.derived(
        f"grasp.collision.{opts.self_clearance!r}",
        lambda m: CollisionModel.for_model(m, clearance=opts.self_clearance),
    )
    attempts: list[tuple[Array | None, SolverOptions | None]] = [(q_start, None), (None, None)]
    attempts += [(None, SolverOptions(start="random", seed=k)) for k in range(1, opts.ik_attempts - 1)]
    for q0, ik_opts in attempts:
        pre = solve(model, T_pre, q0=q0, options=ik_opts)
        if not bool(pre.success):
            continue
        q_pre = np.array(pre.q)
        at = solve(model, T, q0=q_pre)
        if not bool(at.success):
            continue
        q_at = np.array(at.q)
        if np.max(np.abs(q_at - q_pre)) > 1.0:  # another branch: the straight descent would not stay on it
            continue
        if bool(np.any(padded.in_collision(np.stack([q_pre, q_at])))):
            continue
        return q_pre, q_at
    return None


def grasp_candidates(
    model: Model,
    detection: Detection,
    *,
    q0: ArrayLike,
    table_height: float,
    options: GraspOptions | None = None,
) -> tuple[Grasp, ...]:
    """The feasible top-down grasps of a detected object, cheapest first.

    Args:
        model: The arm (its end effector 0 is the gripper's TCP).
        detection: The object (world frame).
        q0: ``(n,)`` the current configuration (IK seed and cost reference).
        table_height: World height of the table top (m), from the detected plane.
        options: :class:`GraspOptions`.

    Returns:
        The grasps (non-empty).

    Raises:
        GraspError: The object is wider than the gripper opens, or no candidate is reachable.
    """

    opts = options if options is not None else GraspOptions()
    if not isinstance(opts, GraspOptions):
        raise GraspError(f"options must be GraspOptions, got {type(opts).__name__}")
    if not isinstance(detection, Detection):
        raise GraspError(f"detection must be a Detection, got {type(detection).__name__}")
    q_start = np.array(model.check_q(q0), dtype=np.float64)
    length, width, height = (float(v) for v in detection.size)
    fits = opts.max_opening - 2.0 * opts.clearance
    pairs: list[tuple[float, float]] = []  # (yaw, width between the jaws)
    if detection.kind == "cylinder":
        pairs = [(k * math.pi / opts.candidates_cylinder, width) for k in range(opts.candidates_cylinder)]
    else:
        pairs = [(detection.yaw, width), (detection.yaw + math.pi, width)]
        pairs += [(detection.yaw + math.pi / 2, length), (detection.yaw - math.pi / 2, length)]
    pairs = [p for p in pairs if p[1] <= fits]
    if not pairs:
        raise GraspError(
            f"the object is {width * 1e3:.0f} mm wide: the gripper takes at most {fits * 1e3:.0f} mm"
            f" ({opts.max_opening * 1e3:.0f} mm opening less {opts.clearance * 1e3:.0f} mm each side)"
        )
    z = table_height + max(0.5 * height, opts.min_tcp_height, height - opts.max_depth)
    c = detection.center_world
    out: list[Grasp] = []
    for yaw, w in pairs:
        T = tool_down((c[0], c[1], z), yaw)
        T_pre = T.copy()
        T_pre[2, 3] += opts.approach
        found = solve_pair(model, T_pre, T, q_start, opts)
        if found is None:
            continue
        q_pre, q_at = found
        out.append(
            Grasp(
                T_grasp=_ro(T),
                T_pregrasp=_ro(T_pre),
                q_pregrasp=_ro(q_pre),
                q_grasp=_ro(q_at),
                yaw=math.remainder(yaw, 2 * math.pi),
                width=w,
                opening=min(opts.max_opening, w + 2.0 * opts.clearance),
                cost=float(np.max(np.abs(q_pre - q_start))),
            )
        )
    if not out:
        x, y = float(c[0]), float(c[1])
        raise GraspError(
            f"out of reach: no top-down grasp of the object at ({x:.3f}, {y:.3f}) m has an IK solution"
        )
    return tuple(sorted(out, key=lambda g: g.cost))
