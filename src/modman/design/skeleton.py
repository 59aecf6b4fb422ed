"""Kinematic skeletons: what a serial assembly is at zero configuration, built module by module.

A serial assembly's forward kinematics is the product of exponentials
``T(q) = exp([S_1] q_1) ... exp([S_n] q_n) M`` (Modern Robotics, eq. 4.14), so its world screws
``S_j`` at ``q = 0`` and its end frame ``M`` determine the map ``q -> T`` completely. A
:class:`Skeleton` holds those, the joint limits and ratings, and every mass, capsule and connector
at ``q = 0`` tagged with the number of joints above it (its *segment*: the body it moves with).
Everything the evaluation computes (IK, manipulability, gravity torques, connector loads, keep-out
distances) is a function of a skeleton, so two assemblies with equal skeletons are the same robot
for the search; :func:`signature` quantises it into a hashable key.

Every placement is :func:`modman.placement.place_piece` (the connection transform of eqs. 7-8 on
the one offset table, as :func:`modman.build_model` mounts modules): the enumeration extends and
deduplicates prefixes one :class:`Step` at a time (:func:`apply_piece`), and the evaluation places
a whole batch into a padded batch of joint trees in one call (:func:`place`, a :class:`Placed`);
the tests check both against :func:`modman.build_model`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import TypeVar

import numpy as np

from modman.catalog import Catalog
from modman.design.task import Task
from modman.ik.layout import KernelTree
from modman.placement import CONNECTIONS, Gene, Piece, gene_arrays, packed, pieces_of, place_batch, place_step
from modman.typing import Array, IntArray
from modman.validate import frozen

__all__ = ["Chain", "Gene", "Placed", "Skeleton", "Step", "apply_piece", "place", "signature", "skeleton_of"]


QUANTUM = 1e-8
"""Grid (m, rad, kg) on which skeletons are compared: far above rounding, far below any real size."""


@dataclass(frozen=True, eq=False)
class Step:
    """One module placed in the world: its piece's data transformed by its module frame ``W``.

    ``attach`` is the ``(4, 4)`` world frame of the parent's child port it hangs from (``None``
    for the base) and ``out`` the world frame of its own child port (or tool frame);
    ``out_keys`` is ``out[:3]`` quantised on :data:`QUANTUM` (the prefix and signature keys).
    """

    gene: Gene
    seg0: int
    W: Array
    attach: Array | None
    out: Array
    screws: Array
    node_com: Array
    cap_a: Array
    cap_b: Array
    digest: bytes
    out_keys: IntArray


def _q(a: Array) -> IntArray:
    out: IntArray = np.rint(np.asarray(a) / QUANTUM).astype(np.int64)
    return out


@lru_cache(maxsize=1024)
def constant_bytes(piece: Piece) -> bytes:
    """What a piece adds to a digest that no placement changes: ID, limits, masses, radii."""
    parts = [piece.lower, piece.upper, piece.rated, piece.node_mass, piece.cap_r]
    return (
        piece.module_id.encode()
        + piece.node_seg.tobytes()
        + piece.cap_seg.tobytes()
        + _q(np.concatenate(parts)).tobytes()
    )


def apply_piece(
    piece: Piece, gene: Gene, attach: Array, seg0: int, prev_digest: bytes, *, digest: bool = True
) -> Step:
    """Place ``piece`` with offset digit ``gene[2]`` on the world port frame ``attach``.

    ``W = attach @ connection(phi) @ M_pa^-1`` (eqs. 7-8); ``attach`` is the base pose for a base
    (offset digit 0). The step's digest chains the previous one with everything the step adds, in
    world coordinates, quantised on :data:`QUANTUM` (skipped, empty, without ``digest``): the
    screws and mass centres; a capsule is the same solid whichever end comes first, so it enters
    by its midpoint and ``d d^T``; a connector is rated axially and radially, so its point and
    axis matter, not its x axis. The arithmetic is one compiled call
    (:func:`modman.placement.place_step`).
    """
    connected = gene[2] != 0
    L, c, k = len(piece.node_mass), len(piece.cap_r), len(piece.screws)
    W, out = np.empty((4, 4)), np.empty((4, 4))
    screws, pts = np.empty((k, 6)), np.empty((L + 2 * c, 3))
    keys = np.empty(6 * k + 3 * L + 9 * c + (6 if connected else 0), dtype=np.int64)
    out_keys = np.empty((3, 4), dtype=np.int64)
    place_step(attach, CONNECTIONS, gene[2], piece.X_in, piece.T_out, piece.screws, piece.points, L, c,
               W, out, screws, pts, QUANTUM, keys, out_keys)  # fmt: skip
    attach_port = attach if connected else None
    node_com, cap_a, cap_b = pts[:L], pts[L : L + c], pts[L + c :]
    if not digest:
        return Step(gene, seg0, W, attach_port, out, screws, node_com, cap_a, cap_b, b"", out_keys)
    h = hashlib.blake2b(prev_digest, digest_size=16)
    h.update(constant_bytes(piece))
    h.update(seg0.to_bytes(2, "little"))
    h.update(keys.tobytes())
    return Step(gene, seg0, W, attach_port, out, screws, node_com, cap_a, cap_b, h.digest(), out_keys)


def state_key(step: Step) -> bytes:
    """Key of a prefix: equal keys give identical sets of completions (same digest, same port)."""
    return step.digest + step.out_keys.tobytes()


def signature(steps: tuple[Step, ...], *, position_only: bool = False) -> bytes:
    """Hashable key of a complete assembly: equal keys mean identical skeletons.

    With ``position_only`` the tool frame's orientation is left out (a task of position-only
    goals cannot tell tool frames that differ only by a rotation about the tool point).
    """
    end = steps[-1].out_keys
    return steps[-1].digest + (end[:, 3] if position_only else end).tobytes()


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A serial assembly at zero configuration, in world coordinates.

    Attributes:
        genes: The modules, base first, as ``(ID, branch, offset)``.
        screws: ``(n, 6)`` world screws ``(w, v)`` at ``q = 0`` (model joint order).
        M: ``(4, 4)`` tool frame at ``q = 0``.
        lower, upper, rated: ``(n,)`` joint limits and rated torques (see :class:`~modman.placement.Piece`).
        node_seg, node_mass, node_com: link elements: segment, mass ``(L,)``, centre ``(L, 3)``.
        cap_seg, cap_a, cap_b, cap_r: capsules of every link element, end points ``(c, 3)``.
        conn_seg, conn_T: connectors: segment ``(m,)`` and world frame ``(m, 4, 4)`` at ``q = 0``
            (z along the connector axis, parent side).
        conn_node: ``(m,)`` the first link element beyond each connector: it carries that one
            and every later one (and the payload).
        base_nodes: Number of leading link elements that belong to the base module.
        base_caps: Number of leading capsules that belong to the base module.
    """

    genes: tuple[Gene, ...]
    screws: Array
    M: Array
    lower: Array
    upper: Array
    rated: Array
    node_seg: IntArray
    node_mass: Array
    node_com: Array
    cap_seg: IntArray
    cap_a: Array
    cap_b: Array
    cap_r: Array
    conn_seg: IntArray
    conn_T: Array
    conn_node: IntArray
    base_nodes: int
    base_caps: int

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.screws)

    @property
    def mass(self) -> float:
        """Total mass of the modules (kg)."""
        return float(self.node_mass.sum())

    @property
    def codes(self) -> str:
        """Connection codes, e.g. ``00010-21114-00101``."""
        return "-".join(f"{m}{s}{d}" for m, s, d in self.genes)


def build_steps(
    genes: tuple[Gene, ...], catalog: Catalog, T_world_base: Array, *, digest: bool = True
) -> tuple[Step, ...]:
    """The steps of a serial assembly given by its genes (base first); ``digest=False`` skips
    the signature digests (an evaluation does not need them)."""
    pieces = pieces_of(catalog)
    steps: list[Step] = []
    attach: Array = T_world_base
    seg0, prev = 0, b""
    for gene in genes:
        piece = pieces[(gene[0], gene[1])]
        step = apply_piece(piece, gene, attach, seg0, prev, digest=digest)
        steps.append(step)
        attach, seg0, prev = step.out, seg0 + piece.dof, step.digest
    return tuple(steps)


def skeleton_of(steps: tuple[Step, ...], catalog: Catalog) -> Skeleton:
    """Gather the steps of a complete assembly into a :class:`Skeleton`."""
    pieces = pieces_of(catalog)
    ps = [pieces[(s.gene[0], s.gene[1])] for s in steps]

    def cat(arrs: list[Array], width: int | None = None) -> Array:
        if not arrs:
            return np.zeros((0,) if width is None else (0, width))
        return frozen(np.concatenate(arrs))

    first_node = np.cumsum([0] + [len(p.node_mass) for p in ps])
    conns = [(s.seg0, s.attach, first_node[i]) for i, s in enumerate(steps) if s.attach is not None]
    return Skeleton(
        genes=tuple(s.gene for s in steps),
        screws=cat([s.screws for s in steps], 6),
        M=frozen(steps[-1].out),
        lower=cat([p.lower for p in ps]),
        upper=cat([p.upper for p in ps]),
        rated=cat([p.rated for p in ps]),
        node_seg=np.concatenate([p.node_seg + s.seg0 for p, s in zip(ps, steps, strict=True)]),
        node_mass=cat([p.node_mass for p in ps]),
        node_com=cat([s.node_com for s in steps], 3),
        cap_seg=np.concatenate([p.cap_seg + s.seg0 for p, s in zip(ps, steps, strict=True)]),
        cap_a=cat([s.cap_a for s in steps], 3),
        cap_b=cat([s.cap_b for s in steps], 3),
        cap_r=cat([p.cap_r for p in ps]),
        conn_seg=np.array([c[0] for c in conns], dtype=np.int64),
        conn_T=frozen(np.array([c[1] for c in conns]).reshape(-1, 4, 4)),
        conn_node=np.array([c[2] for c in conns], dtype=np.int64),
        base_nodes=len(ps[0].node_mass),
        base_caps=len(ps[0].cap_r),
    )


@dataclass(frozen=True, eq=False)
class Chain:
    """One assembly's joint tree, packed as :class:`modman.model.JointTree` packs it for the
    kernels (one z-aligned frame per joint, ``exp([S_j] t) = F_j Z(t) F_j^-1``).

    Attributes:
        idx: ``(2 n + 1,)`` ``[parent | prismatic | ee_parent]``.
        Cs: ``(n + 1, 16)`` row-major ``[C | C_ee]``.
        seg_C: ``(n + 1, 16)`` for each segment ``s`` (the body moved by joints ``1..s``), the
            constant that ``attach(moved_frames, s - 1, seg_C[s])`` turns into the motion of that
            body relative to ``q = 0``: ``F_{s-1}^-1`` (identity for ``s = 0``). A point ``p`` of
            the skeleton (world, ``q = 0``) on segment ``s`` is at that motion times ``p``.
        joint: ``(4, n)`` the IK kernels' joint table: lower, upper, rest (0), revolute flag.
    """

    idx: IntArray
    Cs: Array
    seg_C: Array
    joint: Array

    @property
    def dof(self) -> int:
        """Number of joints."""
        return (len(self.idx) - 1) // 2


_A = TypeVar("_A", bound=np.ndarray)  # type: ignore[type-arg]


def _view(a: _A) -> _A:
    v: _A = a.view()
    v.setflags(write=False)
    return v


@dataclass(frozen=True, eq=False)
class Placed:
    """A padded batch of placed assemblies and their joint trees (``N`` joints, ``L`` link
    elements, ``K`` capsules, ``W`` modules at most); entry ``b`` uses the first ``n[b]``, ``L[b]``,
    ... rows (:func:`modman.placement.place_batch`)."""

    genes: tuple[tuple[Gene, ...], ...]
    counts: IntArray  # (B, 6): joints, link elements, capsules, connectors, base elements, base capsules
    screws: Array  # (B, N, 6)
    M: Array  # (B, 4, 4)
    limits: Array  # (B, 3, N): lower, upper, rated
    node_seg: IntArray  # (B, L)
    node_mass: Array  # (B, L)
    node_com: Array  # (B, L, 3)
    cap_seg: IntArray  # (B, K)
    cap_a: Array  # (B, K, 3)
    cap_b: Array  # (B, K, 3)
    cap_r: Array  # (B, K)
    conn_seg: IntArray  # (B, W)
    conn_node: IntArray  # (B, W)
    conn_T: Array  # (B, W, 4, 4)
    idx: IntArray  # (B, 2 N + 1): the first 2 n + 1 entries are the chain's idx
    Cs: Array  # (B, N + 1, 16)
    seg_C: Array  # (B, N + 1, 16)
    joint: Array  # (B, 4 N): the first 4 n entries are the chain's (4, n) joint table

    def skeleton(self, b: int) -> Skeleton:
        """Assembly ``b``'s skeleton (views into the batch arrays)."""
        n, L, K, C, bn, bc = (int(x) for x in self.counts[b])
        lim = self.limits[b]
        return Skeleton(
            genes=self.genes[b],
            screws=_view(self.screws[b, :n]),
            M=_view(self.M[b]),
            lower=_view(np.ascontiguousarray(lim[0, :n])),
            upper=_view(np.ascontiguousarray(lim[1, :n])),
            rated=_view(np.ascontiguousarray(lim[2, :n])),
            node_seg=_view(self.node_seg[b, :L]),
            node_mass=_view(self.node_mass[b, :L]),
            node_com=_view(self.node_com[b, :L]),
            cap_seg=_view(self.cap_seg[b, :K]),
            cap_a=_view(self.cap_a[b, :K]),
            cap_b=_view(self.cap_b[b, :K]),
            cap_r=_view(self.cap_r[b, :K]),
            conn_seg=_view(self.conn_seg[b, :C]),
            conn_T=_view(self.conn_T[b, :C]),
            conn_node=_view(self.conn_node[b, :C]),
            base_nodes=bn,
            base_caps=bc,
        )

    def kernel_tree(self) -> KernelTree:
        """The batch's joint trees as the IK kernels take a padded batch (views, no copy)."""
        n = self.counts[:, 0]
        N = self.screws.shape[1]
        dep = (np.arange(N)[None, :] < n[:, None])[:, None, :]  # a serial chain: every joint
        return KernelTree(
            idx=_view(self.idx),
            Cs=_view(self.Cs),
            joint=_view(self.joint),
            dep=_view(np.ascontiguousarray(dep)),
            counts=_view(np.ascontiguousarray(np.stack([n, np.ones_like(n)], axis=1))),
            batch=True,
        )

    def chain(self, b: int) -> Chain:
        """Assembly ``b``'s packed joint tree (views into the batch arrays)."""
        n = int(self.counts[b, 0])
        return Chain(
            idx=_view(self.idx[b, : 2 * n + 1]),
            Cs=_view(self.Cs[b, : n + 1]),
            seg_C=_view(self.seg_C[b, : n + 1]),
            joint=_view(self.joint[b, : 4 * n].reshape(4, n)),
        )


def place(genes: Sequence[tuple[Gene, ...]], task: Task) -> Placed:
    """Skeletons and chains of a batch of serial assemblies on the task's base pose."""
    pk = packed(task.catalog)
    piece, offset, length = gene_arrays(genes, pk)
    used = np.arange(piece.shape[1])[None, :] < length[:, None]
    B = len(genes)
    N = max(1, int((pk.nj[piece] * used).sum(axis=1).max(initial=0)))
    L = max(1, int((pk.nn[piece] * used).sum(axis=1).max(initial=0)))
    K = max(1, int((pk.nc[piece] * used).sum(axis=1).max(initial=0)))
    W = piece.shape[1]
    out = Placed(
        genes=tuple(genes),
        counts=np.zeros((B, 6), dtype=np.int64),
        screws=np.zeros((B, N, 6)),
        M=np.zeros((B, 4, 4)),
        limits=np.zeros((B, 3, N)),
        node_seg=np.zeros((B, L), dtype=np.int64),
        node_mass=np.zeros((B, L)),
        node_com=np.zeros((B, L, 3)),
        cap_seg=np.zeros((B, K), dtype=np.int64),
        cap_a=np.zeros((B, K, 3)),
        cap_b=np.zeros((B, K, 3)),
        cap_r=np.zeros((B, K)),
        conn_seg=np.zeros((B, W), dtype=np.int64),
        conn_node=np.zeros((B, W), dtype=np.int64),
        conn_T=np.zeros((B, W, 4, 4)),
        idx=np.zeros((B, 2 * N + 1), dtype=np.int64),
        Cs=np.zeros((B, N + 1, 16)),
        seg_C=np.zeros((B, N + 1, 16)),
        joint=np.zeros((B, 4 * N)),
    )
    place_batch(
        piece,
        offset,
        length,
        np.ascontiguousarray(task.T_world_base),
        CONNECTIONS,
        pk.X_in,
        pk.T_out,
        pk.nj,
        pk.screws,
        pk.lower,
        pk.upper,
        pk.rated,
        pk.nn,
        pk.node_seg,
        pk.node_mass,
        pk.nc,
        pk.points,
        pk.cap_seg,
        pk.cap_r,
        out.counts,
        out.screws,
        out.M,
        out.limits,
        out.node_seg,
        out.node_mass,
        out.node_com,
        out.cap_seg,
        out.cap_a,
        out.cap_b,
        out.cap_r,
        out.conn_seg,
        out.conn_node,
        out.conn_T,
        out.idx,
        out.Cs,
        out.seg_C,
        out.joint,
    )
    return out
