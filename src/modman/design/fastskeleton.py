"""Skeletons and joint trees of a batch of assemblies, in one compiled kernel call.

The same placement as :func:`~modman.design.skeleton.build_steps` and
:func:`~modman.design.skeleton.skeleton_of` (each piece's screws, mass centres and capsules moved
by its module frame ``W = attach @ connection(phi) @ X_in``, eqs. 7-8) and the same packed tree as
:func:`~modman.design.chain.chain_of`, for every assembly of a batch at once into padded arrays:
the numpy versions cost a few hundred microseconds per assembly in small-array overhead, this
kernel a few. :meth:`Placed.skeleton` and :meth:`Placed.chain` hand out one assembly's views
(read-only, C-contiguous). The tests compare both versions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modman.design.chain import Chain
from modman.design.packed import gene_arrays, packed
from modman.design.skeleton import _CONNECTION, Gene, Skeleton
from modman.design.task import Task

__all__ = ["Placed", "place"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


_A = TypeVar("_A", bound=np.ndarray)  # type: ignore[type-arg]


def _view(a: _A) -> _A:
    v: _A = a.view()
    v.setflags(write=False)
    return v


@dataclass(frozen=True, eq=False)
class Placed:
    """A batch of placed assemblies, padded (``N`` joints, ``L`` link elements, ``K`` capsules,
    ``W`` modules at most); entry ``b`` uses the first ``n[b]``, ``L[b]``, ... rows."""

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
    _place(
        piece,
        offset,
        length,
        np.ascontiguousarray(task.T_world_base),
        _CONNECTION,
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
        pk.node_com,
        pk.nc,
        pk.cap_seg,
        pk.cap_a,
        pk.cap_b,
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


@njit(cache=True, boundscheck=False)
def _matmul(A: Array, B: Array, out: Array) -> None:  # pragma: no cover - compiled
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += A[i, k] * B[k, j]
            out[i, j] = s


@njit(cache=True, boundscheck=False)
def _rigid_inverse(T: Array, out: Array) -> None:  # pragma: no cover - compiled
    for i in range(3):
        for j in range(3):
            out[i, j] = T[j, i]
        out[i, 3] = -(T[0, i] * T[0, 3] + T[1, i] * T[1, 3] + T[2, i] * T[2, 3])
        out[3, i] = 0.0
    out[3, 3] = 1.0


@njit(cache=True, boundscheck=False)
def _axis_frame(s: Array, F: Array) -> bool:  # pragma: no cover - compiled
    """The frame of :func:`modman.model.axis_frames` for screw ``s``; True if revolute."""
    wx, wy, wz, vx, vy, vz = s[0], s[1], s[2], s[3], s[4], s[5]
    rev = wx * wx + wy * wy + wz * wz > 1e-24
    zx, zy, zz = (wx, wy, wz) if rev else (vx, vy, vz)
    nz = np.sqrt(zx * zx + zy * zy + zz * zz)
    zx, zy, zz = zx / nz, zy / nz, zz / nz
    ax, ay, az = (1.0, 0.0, 0.0) if abs(zx) < 0.9 else (0.0, 1.0, 0.0)
    d = ax * zx + ay * zy + az * zz
    xx, xy, xz = ax - d * zx, ay - d * zy, az - d * zz
    nx = np.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / nx, xy / nx, xz / nx
    F[0, 0], F[1, 0], F[2, 0] = xx, xy, xz
    F[0, 1], F[1, 1], F[2, 1] = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    F[0, 2], F[1, 2], F[2, 2] = zx, zy, zz
    if rev:
        F[0, 3], F[1, 3], F[2, 3] = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
    else:
        F[0, 3], F[1, 3], F[2, 3] = 0.0, 0.0, 0.0
    F[3, 0], F[3, 1], F[3, 2], F[3, 3] = 0.0, 0.0, 0.0, 1.0
    return rev


@njit(cache=True, boundscheck=False)
def _place(
    piece: IntArray,
    offset: IntArray,
    length: IntArray,
    base: Array,
    conn: Array,
    X_in: Array,
    T_out: Array,
    nj: IntArray,
    screws: Array,
    lower: Array,
    upper: Array,
    rated: Array,
    nn: IntArray,
    node_seg: IntArray,
    node_mass: Array,
    node_com: Array,
    nc: IntArray,
    cap_seg: IntArray,
    cap_a: Array,
    cap_b: Array,
    cap_r: Array,
    o_counts: IntArray,
    o_screws: Array,
    o_M: Array,
    o_limits: Array,
    o_node_seg: IntArray,
    o_node_mass: Array,
    o_node_com: Array,
    o_cap_seg: IntArray,
    o_cap_a: Array,
    o_cap_b: Array,
    o_cap_r: Array,
    o_conn_seg: IntArray,
    o_conn_node: IntArray,
    o_conn_T: Array,
    o_idx: IntArray,
    o_Cs: Array,
    o_seg_C: Array,
    o_joint: Array,
) -> None:  # pragma: no cover - compiled; mirrored by skeleton_of and chain_of, compared in the tests
    Wm = np.empty((4, 4))
    tmp = np.empty((4, 4))
    attach = np.empty((4, 4))
    N = o_screws.shape[1]
    F = np.empty((N, 4, 4))
    Fi = np.empty((N, 4, 4))
    C = np.empty((4, 4))
    for b in range(piece.shape[0]):
        attach[:, :] = base
        dof = nodes = caps = conns = 0
        for m in range(length[b]):
            p = piece[b, m]
            d = offset[b, m]
            if d == 0:
                Wm[:, :] = attach
            else:
                _matmul(attach, conn[d - 1], tmp)
                _matmul(tmp, X_in[p], Wm)
                o_conn_seg[b, conns] = dof
                o_conn_node[b, conns] = nodes
                o_conn_T[b, conns] = attach
                conns += 1
            tx, ty, tz = Wm[0, 3], Wm[1, 3], Wm[2, 3]
            for k in range(nj[p]):
                s = screws[p, k]
                o = o_screws[b, dof + k]
                for r in range(3):
                    o[r] = Wm[r, 0] * s[0] + Wm[r, 1] * s[1] + Wm[r, 2] * s[2]
                    o[3 + r] = Wm[r, 0] * s[3] + Wm[r, 1] * s[4] + Wm[r, 2] * s[5]
                # v += t x w
                o[3] += ty * o[2] - tz * o[1]
                o[4] += tz * o[0] - tx * o[2]
                o[5] += tx * o[1] - ty * o[0]
                o_limits[b, 0, dof + k] = lower[p, k]
                o_limits[b, 1, dof + k] = upper[p, k]
                o_limits[b, 2, dof + k] = rated[p, k]
            for i in range(nn[p]):
                o_node_seg[b, nodes + i] = dof + node_seg[p, i]
                o_node_mass[b, nodes + i] = node_mass[p, i]
                c = node_com[p, i]
                for r in range(3):
                    o_node_com[b, nodes + i, r] = (
                        Wm[r, 0] * c[0] + Wm[r, 1] * c[1] + Wm[r, 2] * c[2] + Wm[r, 3]
                    )
            for i in range(nc[p]):
                o_cap_seg[b, caps + i] = dof + cap_seg[p, i]
                o_cap_r[b, caps + i] = cap_r[p, i]
                a = cap_a[p, i]
                z = cap_b[p, i]
                for r in range(3):
                    o_cap_a[b, caps + i, r] = Wm[r, 0] * a[0] + Wm[r, 1] * a[1] + Wm[r, 2] * a[2] + Wm[r, 3]
                    o_cap_b[b, caps + i, r] = Wm[r, 0] * z[0] + Wm[r, 1] * z[1] + Wm[r, 2] * z[2] + Wm[r, 3]
            if m == 0:
                o_counts[b, 4] = nn[p]
                o_counts[b, 5] = nc[p]
            dof += nj[p]
            nodes += nn[p]
            caps += nc[p]
            _matmul(Wm, T_out[p], attach)
        o_M[b] = attach
        o_counts[b, 0], o_counts[b, 1], o_counts[b, 2], o_counts[b, 3] = dof, nodes, caps, conns
        # the packed joint tree (chain_of): C_0 = F_0, C_j = F_{j-1}^-1 F_j, C_ee = F_{n-1}^-1 M
        n = dof
        for j in range(n):
            rev = _axis_frame(o_screws[b, j], F[j])
            _rigid_inverse(F[j], Fi[j])
            o_idx[b, j] = j - 1
            o_idx[b, n + j] = 0 if rev else 1
            o_joint[b, j] = o_limits[b, 0, j]
            o_joint[b, n + j] = o_limits[b, 1, j]
            o_joint[b, 2 * n + j] = 0.0
            o_joint[b, 3 * n + j] = 1.0 if rev else 0.0
        o_idx[b, 2 * n] = n - 1
        for j in range(n + 1):
            if n == 0:
                C[:, :] = attach
            elif j == 0:
                C[:, :] = F[0]
            elif j < n:
                _matmul(Fi[j - 1], F[j], C)
            else:
                _matmul(Fi[n - 1], attach, C)
            for r in range(4):
                for c in range(4):
                    o_Cs[b, j, 4 * r + c] = C[r, c]
                    if j == 0:
                        o_seg_C[b, 0, 4 * r + c] = 1.0 if r == c else 0.0
                    else:
                        o_seg_C[b, j, 4 * r + c] = Fi[j - 1, r, c]
