"""Self-collision checks on the catalog geometry, batched over configurations.

Every cylinder (and sphere) of a link element's catalog geometry is checked as the solid it is:
distances between solid cylinders come from a compiled GJK (:mod:`modman.planning._gjk`), exact
where the shapes are apart and 0 where they touch or overlap. (Capsules around the cylinders,
the usual shortcut, add a hemisphere of the housing's radius at each flat end; on the ModMan
modules, short and wide, that made the 7-DOF arm's shoulder housing "touch" its base link in 40 %
of random configurations, against 15 % for the solid cylinders.) As in an SRDF's disabled
collision pairs, a pair of link elements is never checked when they are:

- **rigidly connected**: no model joint between them (the same module link, or links joined by
  mounts and off-branch joints), so their distance never changes;
- **adjacent**: one model joint between them (MoveIt's "Adjacent" rule, after merging rigid links);
- **in the same module instance**: the module's design and joint limits keep its parts apart;
- **in contact at the zero configuration** (the "Default" rule): housings that touch at q = 0
  touch by design.

A configuration collides when a checked pair is closer than ``clearance`` (0: touching or
overlapping). Paths are checked at configurations no farther apart than ``resolution`` (rad or m)
on any joint; nothing between those samples is checked (no swept volumes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.catalog.geometry import Cylinder
from modman.errors import ConfigurationError
from modman.kinematics import link_poses
from modman.model import Model, node_ancestors
from modman.planning._checks import RealNumber, positive_number
from modman.planning.errors import CollisionError
from modman.typing import Array

__all__ = ["DEFAULT_RESOLUTION", "CollisionModel", "check_configurations", "collision_model"]

DEFAULT_RESOLUTION = math.radians(0.5)
"""Largest joint step between the configurations a path check looks at (rad, or m)."""
_PARALLEL_PAIRS = 20_000  # pair evaluations below which threads cost more than they save
_DEFAULT_CONTACT = 1e-9  # m: pairs this close at q = 0 count as touching by design


@dataclass(frozen=True, eq=False)
class CollisionModel:
    """Shapes of a model's link elements and the pairs that are checked.

    Attributes:
        model: The robot.
        node: ``(K,)`` link element (node) carrying each shape.
        start: ``(K, 3)`` axis start in the link frame (a sphere's centre).
        end: ``(K, 3)`` axis end in the link frame.
        radius: ``(K,)`` radius.
        kind: ``(K,)`` 0 for a solid cylinder, 1 for a sphere.
        pairs: ``(P, 2)`` shape pairs that are checked.
        clearance: Pairs closer than this collide (m).
    """

    model: Model
    node: NDArray[np.int64]
    start: Array
    end: Array
    radius: Array
    kind: NDArray[np.int64]
    pairs: NDArray[np.int64]
    clearance: float = 0.0

    @classmethod
    def for_model(cls, model: Model, *, clearance: RealNumber = 0.0) -> CollisionModel:
        """Shapes from the catalog geometry and the pair list (rules in the module docstring)."""
        clearance = positive_number(clearance, "clearance", allow_zero=True)
        node, start, end, radius, kind = [], [], [], [], []
        for k, link in enumerate(model.links):
            spec = model.assembly.module(link.instance)
            for shape in spec.geometry.get(spec.links[link.module_link], ()):
                node.append(k)
                if isinstance(shape, Cylinder):
                    start.append(shape.start)
                    end.append(shape.end)
                    kind.append(0)
                else:
                    start.append(shape.center_xyz)
                    end.append(shape.center_xyz)
                    kind.append(1)
                radius.append(shape.radius)
        nodes = np.array(node, dtype=np.int64)
        K = len(nodes)
        joints_between = _joints_between(model)
        candidates = []
        for i in range(K):
            for j in range(i + 1, K):
                a, b = nodes[i], nodes[j]
                if model.links[a].instance == model.links[b].instance or joints_between[a, b] <= 1:
                    continue
                candidates.append((i, j))
        out = cls(
            model=model,
            node=nodes,
            start=np.array(start, dtype=np.float64).reshape(K, 3),
            end=np.array(end, dtype=np.float64).reshape(K, 3),
            radius=np.array(radius, dtype=np.float64),
            kind=np.array(kind, dtype=np.int64),
            pairs=np.array(candidates, dtype=np.int64).reshape(-1, 2),
            clearance=float(clearance),
        )
        if len(candidates):
            apart = out.distances(model.zero()) > _DEFAULT_CONTACT
            out = replace(out, pairs=out.pairs[apart])
        return out

    @property
    def link_pairs(self) -> tuple[tuple[str, str], ...]:
        """Link element names of every checked pair."""
        names = [link.name for link in self.model.links]
        return tuple((names[self.node[i]], names[self.node[j]]) for i, j in self.pairs)

    def distances(self, q: ArrayLike) -> Array:
        """Distances ``(..., P)`` of the checked pairs at configurations ``q (..., n)`` (0: overlap)."""
        return self._distances(q, math.inf)

    def _distances(self, q: ArrayLike, stop: float) -> Array:
        arr = self.model.check_q(q)
        lead = arr.shape[:-1]
        P = len(self.pairs)
        if P == 0:
            return np.zeros((*lead, 0))
        from modman.planning import _gjk

        B = math.prod(lead)
        q2 = arr.reshape(B, self.model.dof)
        T = link_poses(self.model, q2)[:, self.node]  # (B, K, 4, 4)
        R, t = T[..., :3, :3], T[..., :3, 3]
        a = np.ascontiguousarray(np.einsum("bkij,kj->bki", R, self.start) + t)
        b = np.ascontiguousarray(np.einsum("bkij,kj->bki", R, self.end) + t)
        out = np.empty((B, P))
        kernel = _gjk.pair_distances_parallel if B * P >= _PARALLEL_PAIRS else _gjk.pair_distances
        kernel(a, b, self.radius, self.kind, self.pairs, float(stop), out)
        return out.reshape(*lead, P)

    def min_distance(self, q: ArrayLike) -> Array:
        """``(...)`` smallest distance over the checked pairs (``inf`` when none)."""
        d = self.distances(q)
        return d.min(axis=-1) if d.shape[-1] else np.full(d.shape[:-1], np.inf)  # type: ignore[no-any-return]

    def in_collision(self, q: ArrayLike) -> NDArray[np.bool_]:
        """``(...)`` True where a checked pair is closer than the clearance (or overlaps)."""
        # distances beyond the clearance need not be exact: the kernel stops at a lower bound
        d = self._distances(q, self.clearance)
        if d.shape[-1] == 0:
            return np.zeros(d.shape[:-1], dtype=bool)
        d = d.min(axis=-1)
        return (d <= 0.0) | (d < self.clearance)  # type: ignore[no-any-return]

    def colliding(self, q: ArrayLike) -> list[tuple[str, str, float]]:
        """Colliding pairs at one configuration ``q (n,)``: ``(link, link, distance m)``, closest first."""
        d = self.distances(q)
        if d.ndim != 1:
            raise ConfigurationError("colliding() takes one configuration of shape (n,)")
        names = self.link_pairs
        hit = (d <= 0.0) | (d < self.clearance)
        return [(names[k][0], names[k][1], float(d[k])) for k in np.argsort(d) if hit[k]]


def _joints_between(model: Model) -> NDArray[np.int64]:
    """``(L, L)`` number of model joints on the tree path between two link elements."""
    L = len(model.links)
    up = node_ancestors(model.node_parent)
    moving = model.node_joint >= 0
    # joints from the root down to each node
    depth = np.zeros(L, dtype=np.int64)
    for k in range(L):
        p = model.node_parent[k]
        depth[k] = (depth[p] if p >= 0 else 0) + int(moving[k])
    out = np.zeros((L, L), dtype=np.int64)
    for a in range(L):
        ancestors = set(up[a])
        for b in range(a + 1, L):
            common = next(x for x in up[b] if x in ancestors)  # lowest common ancestor
            out[a, b] = out[b, a] = depth[a] + depth[b] - 2 * depth[common]
    return out


def collision_model(model: Model) -> CollisionModel:
    """The :class:`CollisionModel` of a model without padding, kept with the model (it refers
    back to it: a weak-key cache of it would never be freed)."""
    return model.derived("planning.collision", CollisionModel.for_model)


def check_configurations(model: Model, q: ArrayLike, *, what: str = "path") -> None:
    """Raise :class:`CollisionError` at the first configuration of ``q (B, n)`` in collision.

    The message names the configuration's index along the path, the two link elements and the
    penetration depth.
    """
    cm = collision_model(model)
    qs = np.atleast_2d(model.check_q(q))
    hit = np.flatnonzero(cm.in_collision(qs))
    if len(hit):
        k = int(hit[0])
        a, b, _ = cm.colliding(qs[k])[0]
        where = f"sample {k} of {len(qs)}" if len(qs) > 1 else "the configuration"
        raise CollisionError(
            f"{what} collides at {where}: {a} and {b} touch (q = [{', '.join(f'{v:.4g}' for v in qs[k])}])"
        )
