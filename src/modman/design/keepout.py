"""Keep-out boxes: do the capsules of an assembly's link elements stay out of axis-aligned boxes?

The capsules are the skeleton's (the catalog cylinders, read as capsules), posed by the product
of exponentials of their body. The distance between a segment and a box is a convex function of
the segment parameter, so a golden-section search finds its minimum to any precision; a capsule
enters a box when that minimum is below its radius.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from modman import se3
from modman.design.skeleton import Skeleton
from modman.design.task import KeepOutBox

__all__ = ["body_poses", "keep_out_clearance", "segment_box_distance"]

Array = NDArray[np.float64]
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0


def body_poses(sk: Skeleton, q: Array) -> Array:
    """``(B, n + 1, 4, 4)``: the motion of body ``k`` (moved by joints ``1..k``) relative to
    ``q = 0``, i.e. ``exp([S_1] q_1) ... exp([S_k] q_k)``, for ``q (B, n)``."""
    q = np.atleast_2d(q)
    B, n = q.shape
    out = np.empty((B, n + 1, 4, 4))
    out[:, 0] = np.eye(4)
    for k in range(n):
        out[:, k + 1] = out[:, k] @ se3.exp(sk.screws[k], q[:, k])
    return out


def _point_box_distance(p: Array, lo: Array, hi: Array) -> Array:
    d = np.maximum(np.maximum(lo - p, 0.0), p - hi)
    out: Array = np.sqrt(np.einsum("...i,...i->...", d, d))
    return out


def segment_box_distance(a: Array, b: Array, lo: Array, hi: Array, *, iterations: int = 40) -> Array:
    """Distance ``(...)`` between segments ``a, b (..., 3)`` and boxes ``lo, hi (..., 3)``
    (broadcast), zero when they intersect. Golden-section search: exact to ``|b - a| * 0.618^iterations``."""
    shape = np.broadcast_shapes(a.shape[:-1], lo.shape[:-1])
    x0, x1 = np.zeros(shape), np.ones(shape)
    d = b - a

    def f(t: Array) -> Array:
        return _point_box_distance(a + t[..., None] * d, lo, hi)

    for _ in range(iterations):
        c = x1 - _INV_PHI * (x1 - x0)
        e = x0 + _INV_PHI * (x1 - x0)
        # convex: a minimiser stays in [x0, e] when f(c) < f(e), else in [c, x1]
        left = f(c) < f(e)
        x1 = np.where(left, e, x1)
        x0 = np.where(left, x0, c)
    best: Array = np.minimum(f((x0 + x1) / 2.0), np.minimum(f(np.zeros(shape)), f(np.ones(shape))))
    return best


def keep_out_clearance(sk: Skeleton, q: Array, boxes: tuple[KeepOutBox, ...]) -> tuple[float, str]:
    """Smallest clearance (m; negative inside) between any capsule but the base's and any box
    over the configurations ``q (B, n)``, and a description of the worst contact."""
    if not boxes or len(sk.cap_r) <= sk.base_caps:
        return math.inf, ""
    poses = body_poses(sk, q)  # (B, n+1, 4, 4)
    seg = sk.cap_seg[sk.base_caps :]
    T = poses[:, seg]  # (B, c, 4, 4)
    R, t = T[..., :3, :3], T[..., :3, 3]
    a = np.einsum("bcij,cj->bci", R, sk.cap_a[sk.base_caps :]) + t
    b = np.einsum("bcij,cj->bci", R, sk.cap_b[sk.base_caps :]) + t
    lo = np.stack([box.lower for box in boxes])[:, None, None, :]  # (m, 1, 1, 3)
    hi = np.stack([box.upper for box in boxes])[:, None, None, :]
    dist = segment_box_distance(a[None], b[None], lo, hi) - sk.cap_r[sk.base_caps :]  # (m, B, c)
    worst = np.unravel_index(int(np.argmin(dist)), dist.shape)
    value = float(dist[worst])
    return (
        value,
        f"box {boxes[worst[0]].name!r} at goal {int(worst[1])}, capsule {int(worst[2]) + sk.base_caps}",
    )
