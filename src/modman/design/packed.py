"""A catalog's pieces (:class:`~modman.design.skeleton.Piece`) packed into padded arrays, for the
compiled kernels of :mod:`modman.design.fastbounds` and :mod:`modman.design.fastskeleton`.

Piece ``p`` (index ``index[(module ID, branch)]``) has ``nj[p]`` joints, ``nn[p]`` link elements
and ``nc[p]`` capsules; rows beyond those are padding (zeros, ``inf`` ratings). Packed once per
catalog object and kept read-only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from modman.catalog import Catalog
from modman.design.skeleton import Gene, pieces_of

__all__ = ["Packed", "gene_arrays", "packed"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class Packed:
    """Every piece of a catalog as arrays (see the module docstring; shapes per piece ``P``)."""

    index: dict[tuple[str, int], int]
    X_in: Array  # (P, 4, 4)
    T_out: Array  # (P, 4, 4)
    nj: IntArray  # (P,)
    screws: Array  # (P, K, 6)
    lower: Array  # (P, K)
    upper: Array  # (P, K)
    stroke: Array  # (P, K) prismatic stroke, 0 for revolute
    rated: Array  # (P, K)
    nn: IntArray  # (P,)
    node_seg: IntArray  # (P, L)
    node_mass: Array  # (P, L)
    node_com: Array  # (P, L, 3)
    nc: IntArray  # (P,)
    cap_seg: IntArray  # (P, Cp)
    cap_a: Array  # (P, Cp, 3)
    cap_b: Array  # (P, Cp, 3)
    cap_r: Array  # (P, Cp)


@lru_cache(maxsize=16)
def packed(catalog: Catalog) -> Packed:
    """The packed pieces of a catalog (cached per catalog object)."""
    pieces = pieces_of(catalog)
    keys = sorted(pieces)
    P = len(keys)
    K = max(1, max(p.dof for p in pieces.values()))
    L = max(1, max(len(p.node_mass) for p in pieces.values()))
    Cp = max(1, max(len(p.cap_r) for p in pieces.values()))
    out = Packed(
        index={k: i for i, k in enumerate(keys)},
        X_in=np.zeros((P, 4, 4)),
        T_out=np.zeros((P, 4, 4)),
        nj=np.zeros(P, dtype=np.int64),
        screws=np.zeros((P, K, 6)),
        lower=np.zeros((P, K)),
        upper=np.zeros((P, K)),
        stroke=np.zeros((P, K)),
        rated=np.full((P, K), np.inf),
        nn=np.zeros(P, dtype=np.int64),
        node_seg=np.zeros((P, L), dtype=np.int64),
        node_mass=np.zeros((P, L)),
        node_com=np.zeros((P, L, 3)),
        nc=np.zeros(P, dtype=np.int64),
        cap_seg=np.zeros((P, Cp), dtype=np.int64),
        cap_a=np.zeros((P, Cp, 3)),
        cap_b=np.zeros((P, Cp, 3)),
        cap_r=np.zeros((P, Cp)),
    )
    for i, key in enumerate(keys):
        p = pieces[key]
        k, n, c = p.dof, len(p.node_mass), len(p.cap_r)
        out.X_in[i], out.T_out[i], out.nj[i], out.nn[i], out.nc[i] = p.X_in, p.T_out, k, n, c
        out.screws[i, :k], out.lower[i, :k], out.upper[i, :k], out.rated[i, :k] = (
            p.screws,
            p.lower,
            p.upper,
            p.rated,
        )
        prismatic = np.abs(p.screws[:, :3]).sum(axis=1) == 0.0
        out.stroke[i, :k] = np.where(prismatic, np.maximum(np.abs(p.lower), np.abs(p.upper)), 0.0)
        out.node_seg[i, :n], out.node_mass[i, :n], out.node_com[i, :n] = p.node_seg, p.node_mass, p.node_com
        out.cap_seg[i, :c], out.cap_a[i, :c], out.cap_b[i, :c], out.cap_r[i, :c] = (
            p.cap_seg,
            p.cap_a,
            p.cap_b,
            p.cap_r,
        )
    for name in ("X_in", "T_out", "nj", "screws", "lower", "upper", "stroke", "rated", "nn", "node_seg"):
        getattr(out, name).setflags(write=False)
    for name in ("node_mass", "node_com", "nc", "cap_seg", "cap_a", "cap_b", "cap_r"):
        getattr(out, name).setflags(write=False)
    return out


def gene_arrays(genes: Sequence[tuple[Gene, ...]], pk: Packed) -> tuple[IntArray, IntArray, IntArray]:
    """``piece (B, W)``, ``offset (B, W)`` and ``length (B,)`` of a batch of assemblies."""
    B = len(genes)
    width = max((len(g) for g in genes), default=1)
    piece = np.zeros((B, width), dtype=np.int64)
    offset = np.zeros((B, width), dtype=np.int64)
    length = np.zeros(B, dtype=np.int64)
    index = pk.index
    for b, g in enumerate(genes):
        length[b] = len(g)
        for m, (mid, s, d) in enumerate(g):
            piece[b, m] = index[(mid, s)]
            offset[b, m] = d
    return piece, offset, length
