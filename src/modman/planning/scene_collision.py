"""Collision checks of a robot against a scene's obstacles and against itself, compiled and batched.

:class:`SceneCollision` joins two sets of checked pairs:

- **the robot against the obstacles**: each shape of the catalog geometry as a **capsule** (the
  segment ``from``-``to`` grown by the radius: the issue's shapes, and exactly the collision geoms
  of the exported MJCF, so MuJoCo's check sees the same robot) against every obstacle (a box, a
  sphere, a capsule, or each triangle of a mesh as a thin plate). Shapes on link elements that no
  joint moves (the base) are not checked against obstacles: their distance never changes, and a
  base standing on a table touches it by design;
- **the robot against itself**: the pairs and solid cylinders of
  :class:`~modman.planning.collision.CollisionModel` (its rules for disabled pairs).

A configuration is free when every checked pair is at least ``padding`` apart (OUR CHOICE,
default 5 mm: a margin for the estimated geometry, and what bounds the work of the motion check
below). Distances come from the compiled GJK of :mod:`modman.planning._gjk`.

**Motions** (straight lines in joint space) are checked continuously, not at a fixed step: with
``L[p, j]`` a bound on the distance of pair ``p``'s moving points from joint ``j``'s axis (the
chain of joint origins from ``j`` to the shape plus the shape's extent, constant by the triangle
inequality, prismatic ranges added; for a self pair only the joints that move one shape and not
the other count), no pair's distance changes by more than ``lam_p = sum_j |dq_j| L[p, j]`` along
the motion. A piece ``[t0, t1]`` of the motion is certified for pair ``p`` when
``d_p(t0) + d_p(t1) >= lam_p (t1 - t0) + 2 keep``; otherwise it is bisected at a midpoint that
must itself keep the padding (Schwarzer, Saha and Latombe, "Exact collision checking of robot
paths", WAFR 2002). So a free motion keeps every pair at least ``padding`` apart at the
configurations evaluated and at least ``keep = padding / 2`` everywhere between, whatever the
obstacles' thickness: nothing passes through a thin plate. The resolution is adaptive and
bounded: pieces shrink until ``lam_p (t1 - t0) <= padding`` at worst (so at most
``lam_p / padding`` evaluations per pair), and in the open the end points certify a long motion
at once. (A fixed step would need ``max |dq| * sum_j L_j`` below the thinnest obstacle's
half-thickness plus the thinnest shape's radius merely to rule out tunnelling, and would still
let corners be clipped.)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.errors import ConfigurationError
from modman.model import Model
from modman.planning._checks import RealNumber, positive_number
from modman.planning.collision import collision_model
from modman.planning.errors import CollisionError
from modman.scene import Box, Capsule, Mesh, Scene, Sphere
from modman.typing import Array, IntArray
from modman.validate import frozen

__all__ = ["DEFAULT_PADDING", "SceneCollision", "scene_collision"]


DEFAULT_PADDING = 0.005
"""Smallest distance between checked shapes (m) of a free configuration (OUR CHOICE)."""
_CYLINDER, _CAPSULE, _BOX, _TRIANGLE = 0, 1, 2, 3  # the kinds of modman.planning._gjk


@dataclass(frozen=True, eq=False)
class SceneCollision:
    """The checked shapes and pairs of a model in a scene. Build it with :meth:`for_model`.

    Attributes:
        model: The robot.
        scene: The obstacles.
        padding: Pairs closer than this collide (m).
        node: ``(K,)`` link element of each robot shape.
        start: ``(K, 3)`` link-frame axis start of each robot shape.
        end: ``(K, 3)`` link-frame axis end.
        table_radius: ``(2K + M,)`` radius of every row of the shape table (robot shapes as
            cylinders/spheres, then as capsules, then the ``M`` obstacle shapes).
        table_kind: ``(2K + M,)`` GJK kind of every row.
        obstacle_points: ``(M, 3, 3)`` the obstacle rows' points ``a, b, c``.
        obstacle_of: ``(M,)`` the scene obstacle of each obstacle row.
        pairs: ``(P, 2)`` the checked pairs (rows of the table): self pairs first.
        n_self: How many of ``pairs`` are self pairs.
        lever: ``(P, n)`` the displacement bound of each pair per unit motion of each joint.
    """

    model: Model
    scene: Scene
    padding: float
    node: IntArray
    start: Array
    end: Array
    table_radius: Array
    table_kind: IntArray
    obstacle_points: Array
    obstacle_of: IntArray
    pairs: IntArray
    n_self: int
    lever: Array
    _link_parent: IntArray = field(repr=False)
    _C_link: Array = field(repr=False)

    @classmethod
    def for_model(
        cls, model: Model, scene: Scene, *, padding: RealNumber = DEFAULT_PADDING, self_collision: bool = True
    ) -> SceneCollision:
        """The checks of ``model`` in ``scene`` (the rules in the module docstring).

        Args:
            model: The robot.
            scene: The obstacles (an empty scene checks self-collision only).
            padding: Smallest distance of a free configuration (m, >= 0).
            self_collision: Check the robot against itself too.

        Raises:
            ConfigurationError: A bad padding, or ``scene`` is not a :class:`~modman.scene.Scene`.
        """
        if not isinstance(model, Model):
            raise ConfigurationError(f"model must be a modman Model, got {type(model).__name__}")
        if not isinstance(scene, Scene):
            raise ConfigurationError(f"scene must be a modman.scene.Scene, got {type(scene).__name__}")
        pad = positive_number(padding, "padding", allow_zero=True)
        cm = collision_model(model)
        K = len(cm.node)
        t = model.tree
        points, radius, kind, owner = _obstacle_rows(scene)
        M = len(points)
        moving = t.link_parent[cm.node] >= 0
        self_pairs = cm.pairs if self_collision else np.zeros((0, 2), dtype=np.int64)
        robot = np.flatnonzero(moving)
        obstacle_pairs = np.stack(
            [np.repeat(K + robot, M), np.tile(2 * K + np.arange(M), len(robot))], axis=1
        ).reshape(-1, 2)
        pairs = np.concatenate([self_pairs, obstacle_pairs]).astype(np.int64)
        L = _levers(model, cm.node, cm.start, cm.end, cm.radius)  # (n, K)
        anc = _joint_ancestry(model)  # (n, n) anc[j, i]: joint j moves joint i's frame
        shape_joints = np.zeros((K, model.dof), dtype=bool)
        for k in range(K):
            jm = int(t.link_parent[cm.node[k]])
            if jm >= 0:
                shape_joints[k] = anc[:, jm]
        lever = np.zeros((len(pairs), model.dof))
        for p, (i, j) in enumerate(self_pairs):
            private_i = shape_joints[i] & ~shape_joints[j]
            private_j = shape_joints[j] & ~shape_joints[i]
            lever[p] = np.where(private_i, L[:, i], 0.0) + np.where(private_j, L[:, j], 0.0)
        for p in range(len(self_pairs), len(pairs)):
            k = int(pairs[p, 0]) - K
            lever[p] = np.where(shape_joints[k], L[:, k], 0.0)
        table_radius = np.concatenate([cm.radius, cm.radius, radius])
        table_kind = np.concatenate([cm.kind, np.full(K, _CAPSULE), kind]).astype(np.int64)
        return cls(
            model=model,
            scene=scene,
            padding=float(pad),
            node=frozen(cm.node, np.int64),
            start=frozen(cm.start),
            end=frozen(cm.end),
            table_radius=frozen(table_radius),
            table_kind=frozen(table_kind, np.int64),
            obstacle_points=frozen(points.reshape(M, 3, 3)),
            obstacle_of=frozen(owner, np.int64),
            pairs=frozen(pairs, np.int64),
            n_self=len(self_pairs),
            lever=frozen(lever),
            _link_parent=frozen(t.link_parent, np.int64),
            _C_link=frozen(np.ascontiguousarray(t.C_link.reshape(-1, 16))),
        )

    # --- the kernels' arguments ------------------------------------------------------------

    def _table(self) -> tuple[Array, Array, Array]:
        """Fresh ``(2K + M, 3)`` point arrays ``a, b, c`` with the obstacle rows filled."""
        K, M = len(self.node), len(self.obstacle_points)
        SA, SB, SC = (np.zeros((2 * K + M, 3)) for _ in range(3))
        if M:
            SA[2 * K :], SB[2 * K :], SC[2 * K :] = (self.obstacle_points[:, i] for i in range(3))
        return SA, SB, SC

    def _args(self) -> tuple[object, ...]:
        t = self.model.tree
        SA, SB, SC = self._table()
        return (
            t.idx,
            t.Cs,
            self._link_parent,
            self._C_link,
            self.node,
            self.start,
            self.end,
            2 * len(self.node),
            SA,
            SB,
            SC,
            self.table_radius,
            self.table_kind,
        )

    def _q(self, q: ArrayLike) -> tuple[Array, tuple[int, ...]]:
        arr = self.model.check_q(q)
        if not np.all(np.isfinite(arr)):
            raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")
        lead = arr.shape[:-1]
        # a writeable C-contiguous copy: numba compiles a kernel once per array layout and
        # writeability, so read-only inputs (a PathPlan's waypoints) would each cost a compile
        return np.array(arr.reshape(math.prod(lead), self.model.dof), dtype=np.float64, order="C"), lead

    # --- queries -----------------------------------------------------------------------------

    @property
    def pair_names(self) -> tuple[tuple[str, str], ...]:
        """``(link, link)`` or ``(link, obstacle)`` of every checked pair."""
        links = [link.name for link in self.model.links]
        K = len(self.node)
        names = []
        for i, j in self.pairs:
            a = links[self.node[i % K]]
            b = links[self.node[j]] if j < K else self.scene.obstacles[self.obstacle_of[j - 2 * K]].name
            names.append((a, b))
        return tuple(names)

    def distances(self, q: ArrayLike) -> Array:
        """``(..., P)`` exact distances of every checked pair at ``q (..., n)`` (0: overlap)."""
        _scene_kernel = _kernels()

        Q, lead = self._q(q)
        out = np.empty((len(Q), len(self.pairs)))
        if len(self.pairs):
            _scene_kernel.pair_distances(Q, *self._args(), self.pairs, math.inf, out)
        return out.reshape(*lead, len(self.pairs))

    def min_distance(self, q: ArrayLike, *, obstacles_only: bool = False) -> tuple[Array, IntArray]:
        """``(...)`` the smallest distance over the checked pairs (exact) and its pair index
        (``inf`` and -1 when there are none).

        Args:
            q: ``(..., n)`` configurations.
            obstacles_only: Only the robot-obstacle pairs: the clearance to the scene.
        """
        _scene_kernel = _kernels()

        Q, lead = self._q(q)
        first = self.n_self if obstacles_only else 0
        pairs = np.ascontiguousarray(self.pairs[first:])
        d = np.full(len(Q), math.inf)
        at = np.full(len(Q), -1, dtype=np.int64)
        if len(pairs):
            _scene_kernel.min_distances(Q, *self._args(), pairs, d, at)
            at = np.where(at >= 0, at + first, -1)
        return d.reshape(lead), at.reshape(lead)

    def clearance(self, q: ArrayLike) -> Array:
        """``(...)`` the distance from the robot to the nearest obstacle (m, exact; ``inf``
        without obstacles)."""
        return self.min_distance(q, obstacles_only=True)[0]

    def first_collision(self, q: ArrayLike) -> IntArray:
        """``(...)`` the first checked pair closer than the padding at each configuration, -1
        where free."""
        _scene_kernel = _kernels()

        Q, lead = self._q(q)
        hit = np.full(len(Q), -1, dtype=np.int64)
        if len(self.pairs):
            _scene_kernel.first_hits(Q, *self._args(), self.pairs, self.padding, hit)
        return hit.reshape(lead)

    def in_collision(self, q: ArrayLike) -> NDArray[np.bool_]:
        """``(...)`` True where a checked pair is closer than the padding."""
        return self.first_collision(q) >= 0  # type: ignore[no-any-return]

    def motion_collision(self, qa: ArrayLike, qb: ArrayLike) -> tuple[IntArray, Array]:
        """Certify the straight joint-space motions ``qa -> qb`` (``(..., n)`` each).

        Returns:
            ``(pair (...), t (...))``: -1 where every configuration of the motion is free (the
            interval test of the module docstring), else a pair closer than the padding at the
            motion parameter ``t`` in [0, 1].
        """
        _scene_kernel = _kernels()

        A, lead = self._q(qa)
        B, lead_b = self._q(qb)
        if lead != lead_b:
            raise ConfigurationError(f"qa and qb must have the same shape, got {lead} and {lead_b}")
        hit = np.full(len(A), -1, dtype=np.int64)
        where = np.zeros(len(A))
        if len(self.pairs):
            _scene_kernel.motion_check(
                A, B, *self._args(), self.pairs, self.lever, self.padding, self.keep, hit, where
            )
        return hit.reshape(lead), where.reshape(lead)

    def motion_free(self, qa: ArrayLike, qb: ArrayLike) -> NDArray[np.bool_]:
        """``(...)`` True where the whole motion ``qa -> qb`` is free."""
        return self.motion_collision(qa, qb)[0] < 0  # type: ignore[no-any-return]

    def predicates(self) -> tuple[Callable[[Array], bool], Callable[[Array, Array], bool]]:
        """``(valid(q), motion_free(qa, qb))`` for one configuration each, without argument
        checks (for planners' inner loops: the caller passes ``(n,)`` float64 arrays within
        the limits). The two share scratch arrays: not for concurrent use from threads."""
        _scene_kernel = _kernels()

        args = self._args()
        pairs, lever, pad, keep = self.pairs, self.lever, self.padding, self.keep
        n = self.model.dof
        QA, QB = np.empty((1, n)), np.empty((1, n))
        hit = np.empty(1, dtype=np.int64)
        where = np.empty(1)
        first_hits, motion_check = _scene_kernel.first_hits, _scene_kernel.motion_check

        def valid(q: Array) -> bool:
            QA[0] = q
            first_hits(QA, *args, pairs, pad, hit)
            return bool(hit[0] < 0)

        def motion(qa: Array, qb: Array) -> bool:
            QA[0] = qa
            QB[0] = qb
            motion_check(QA, QB, *args, pairs, lever, pad, keep, hit, where)
            return bool(hit[0] < 0)

        return valid, motion

    @property
    def keep(self) -> float:
        """The clearance certified between the configurations a motion check evaluates: half
        the padding (m)."""
        return 0.5 * self.padding

    def describe(self, pair: int, q: ArrayLike) -> str:
        """``"m3_l1 and obstacle 'table' are 2.1 mm apart"`` for pair ``pair`` at ``q (n,)``."""
        a, b = self.pair_names[pair]
        d = float(self.distances(q)[pair])
        what = f"obstacle {b!r}" if pair >= self.n_self else b
        gap = "touch" if d <= 0.0 else f"are {d * 1e3:.1f} mm apart (padding {self.padding * 1e3:g} mm)"
        return f"{a} and {what} {gap}"

    def check_configuration(self, q: ArrayLike, what: str = "the configuration") -> None:
        """Raise :class:`CollisionError` when ``q (n,)`` is not free, naming the link and the
        obstacle (or the two links)."""
        qq = self.model.check_q(q)
        if qq.ndim != 1:
            raise ConfigurationError("check_configuration() takes one configuration of shape (n,)")
        hit = int(self.first_collision(qq))
        if hit >= 0:
            raise CollisionError(f"{what} is in collision: {self.describe(hit, qq)}")


def _kernels() -> Any:
    """:mod:`modman.planning._scene_kernel`, imported on first use (numba's ``Dispatcher`` stub
    types no arguments, hence ``Any``)."""
    from modman.planning import _scene_kernel

    return _scene_kernel


def scene_collision(model: Model, scene: Scene, *, padding: RealNumber = DEFAULT_PADDING) -> SceneCollision:
    """:meth:`SceneCollision.for_model` (self-collision included)."""
    return SceneCollision.for_model(model, scene, padding=padding)


def _obstacle_rows(scene: Scene) -> tuple[Array, Array, IntArray, IntArray]:
    """``points (M, 3, 3)``, ``radius (M,)``, ``kind (M,)``, ``owner (M,)`` of the obstacles."""
    points: list[Array] = []
    radius: list[float] = []
    kind: list[int] = []
    owner: list[int] = []
    for i, ob in enumerate(scene.obstacles):
        if isinstance(ob, Box):
            points.append(np.stack([ob.lower, ob.upper, ob.lower])[None])
            radius.append(0.0)
            kind.append(_BOX)
            owner.append(i)
        elif isinstance(ob, Sphere):
            points.append(np.stack([ob.center] * 3)[None])
            radius.append(ob.radius)
            kind.append(_CAPSULE)
            owner.append(i)
        elif isinstance(ob, Capsule):
            points.append(np.stack([ob.start, ob.end, ob.start])[None])
            radius.append(ob.radius)
            kind.append(_CAPSULE)
            owner.append(i)
        elif isinstance(ob, Mesh):
            tri = ob.vertices[ob.faces]
            points.append(tri)
            radius.extend([0.0] * len(tri))
            kind.extend([_TRIANGLE] * len(tri))
            owner.extend([i] * len(tri))
    if not points:
        return np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return (
        np.ascontiguousarray(np.concatenate(points)),
        np.array(radius),
        np.array(kind, dtype=np.int64),
        np.array(owner, dtype=np.int64),
    )


def _joint_ancestry(model: Model) -> NDArray[np.bool_]:
    """``(n, n)``: ``[j, i]`` True when joint ``j`` is joint ``i`` or one of its ancestors."""
    parent = model.tree.parent
    n = model.dof
    out = np.zeros((n, n), dtype=bool)
    for i in range(n):
        j = i
        while j >= 0:
            out[j, i] = True
            j = int(parent[j])
    return out


def _levers(model: Model, node: IntArray, start: Array, end: Array, radius: Array) -> Array:
    """``(n, K)``: for each joint and robot shape distal to it, a bound on the distance of the
    shape's points from the joint's axis over every configuration (1 for a prismatic joint: its
    motion moves every distal point by as much). 0 where the joint does not move the shape.

    For a revolute joint ``j`` and the chain of joints ``j = k_0, k_1, ..., k_m`` down to the
    shape's link: ``sum_i |o_{k_i+1} - o_{k_i}| + max_x |x - o_{k_m}|`` (joint origins ``o`` at
    q = 0; each distance is fixed in the moving frame of ``k_i``), plus the largest extension of
    each prismatic joint on the chain; 0 for ``k_m`` itself when the shape's axis lies on its
    axis (a body of revolution about it: rotating it leaves the set unchanged).
    """
    from modman.kinematics import compiled, link_poses

    t = model.tree
    n = model.dof
    K = len(node)
    Mz = np.zeros((max(n, 1), 12))
    if n:
        compiled.moved_frames(np.zeros(n), t.idx, t.Cs, Mz)
    origin = Mz[:n, [3, 7, 11]]
    axis = Mz[:n, [2, 6, 10]]  # each joint's z axis (its axis of motion) at q = 0
    # shape points at q = 0, in the world
    T = link_poses(model, model.zero())[node]
    a = np.einsum("kij,kj->ki", T[:, :3, :3], start) + T[:, :3, 3]
    b = np.einsum("kij,kj->ki", T[:, :3, :3], end) + T[:, :3, 3]
    reach = [max(abs(j.limits.lower), abs(j.limits.upper)) for j in model.joints]
    out = np.zeros((n, K))
    for k in range(K):
        jm = int(t.link_parent[node[k]])
        if jm < 0:
            continue
        o = origin[jm]
        dist = max(np.linalg.norm(a[k] - o), np.linalg.norm(b[k] - o)) + radius[k]
        # a shape round about its own joint's axis (a housing on a roll joint) is the same set at
        # every angle of that joint: its distances do not depend on it
        z = axis[jm]
        on_axis = max(np.linalg.norm(np.cross(a[k] - o, z)), np.linalg.norm(np.cross(b[k] - o, z))) < 1e-9
        round_about = on_axis and not t.prismatic[jm]
        child = jm
        j = jm
        while j >= 0:
            if j != child:
                dist += np.linalg.norm(origin[child] - origin[j])
            out[j, k] = 1.0 if t.prismatic[j] else (0.0 if j == jm and round_about else dist)
            if t.prismatic[j]:  # its motion moves everything distal away from the joints above
                dist += reach[j]
            child = j
            j = int(t.parent[j])
    return out
