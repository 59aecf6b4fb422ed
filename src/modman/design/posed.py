"""The checks at the goal configurations, compiled: manipulability, static loads, keep-out boxes.

The same quantities as the readable reference (:mod:`modman.design.checks` on the model, with
:mod:`modman.statics`, and :mod:`modman.design.keepout`), computed from a :class:`Skeleton` and
its :class:`~modman.design.chain.Chain` for all goal configurations in one kernel call each:
every body is posed by the compiled moved frames (:func:`modman.kinematics.compiled.moved_frames`)
and the skeleton's points at ``q = 0``, so no model is built. The tests compare every output with
the reference on random assemblies and configurations.

- **Manipulability**: Yoshikawa's ``prod(s)`` of the singular values of the body Jacobian rows a
  goal constrains (one-sided Jacobi rotations of their columns); values whose square is below
  ``RANK_TOL`` of the largest count as zero, and an arm with fewer joints than constrained rows
  reads exactly 0.
- **Loads**: ``tau_j = -sum_k m_k g . (w_j x p_k + v_j)`` over the link elements and the payload
  joint ``j`` carries (the torque the actuator must apply), and at each connector the force and
  moment (about its origin) that hold everything beyond it, in its frame: ratios to the paper's FEM
  loads (total force / 1000 N, bending / 160 Nm, torsion / 160 Nm).
- **Keep-out**: capsule-box distance minus radius by golden-section search of the convex
  segment-box distance (40 steps, as the reference), the base module's capsules excepted.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modman.design.chain import Chain
from modman.design.checks import RANK_TOL, ROWS
from modman.design.skeleton import Skeleton
from modman.kinematics.compiled import attach, moved_frames, one_config
from modman.statics import CONNECTOR_BENDING_NM, CONNECTOR_TENSILE_N, CONNECTOR_TORSION_NM, GRAVITY_ARRAY
from modman.statics._kernel import joint_torque

__all__ = ["connector_frames", "keep_out", "loads", "manipulability", "rows_of"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
_INV_PHI = (math.sqrt(5.0) - 1.0) / 2.0
_RATINGS = np.array([CONNECTOR_TENSILE_N, CONNECTOR_BENDING_NM, CONNECTOR_TORSION_NM])
_RATINGS.setflags(write=False)


def rows_of(kinds: tuple[str, ...]) -> tuple[IntArray, IntArray]:
    """Packed rows per goal: ``(rows (G, 6), count (G,))``."""
    rows = np.zeros((len(kinds), 6), dtype=np.int64)
    count = np.zeros(len(kinds), dtype=np.int64)
    for i, k in enumerate(kinds):
        r = ROWS[k]
        rows[i, : len(r)] = r
        count[i] = len(r)
    return rows, count


def manipulability(chain: Chain, q: Array, rows: IntArray, count: IntArray) -> Array:
    """``(G,)`` manipulability of the constrained rows at each goal configuration ``q (G, n)``."""
    out = np.empty(len(q))
    _manipulability(np.ascontiguousarray(q), chain.idx, chain.Cs, rows, count, RANK_TOL, out)
    return out


def connector_frames(sk: Skeleton, chain: Chain) -> Array:
    """``(C, 16)`` each connector frame in its segment's ``seg_C`` coordinates (see :class:`Chain`)."""
    if not len(sk.conn_seg):
        return np.zeros((0, 16))
    seg = chain.seg_C.reshape(-1, 4, 4)[sk.conn_seg]
    return np.ascontiguousarray((seg @ sk.conn_T).reshape(-1, 16))


def loads(sk: Skeleton, chain: Chain, q: Array, payload_kg: float) -> tuple[Array, Array]:
    """Holding torques ``(G, n)`` and connector load ratios ``(G, C, 3)`` (force, bending,
    torsion over the validated loads) at the goal configurations ``q (G, n)``."""
    G, n, C = len(q), sk.dof, len(sk.conn_seg)
    tau, ratios = np.empty((G, n)), np.empty((G, C, 3))
    _loads(
        np.ascontiguousarray(q),
        chain.idx,
        chain.Cs,
        chain.seg_C,
        sk.node_seg,
        sk.node_com,
        sk.node_mass,
        sk.conn_seg,
        connector_frames(sk, chain),
        sk.conn_node,
        float(payload_kg),
        GRAVITY_ARRAY,
        _RATINGS,
        tau,
        ratios,
    )
    return tau, ratios


def keep_out(sk: Skeleton, chain: Chain, q: Array, lower: Array, upper: Array) -> tuple[float, int, int, int]:
    """Smallest clearance (m, negative inside) of any capsule but the base's to any box
    ``lower, upper (m, 3)`` at the goal configurations, and where: ``(box, goal, capsule)``."""
    where = np.zeros(3, dtype=np.int64)
    value = _keep_out(
        np.ascontiguousarray(q),
        chain.idx,
        chain.Cs,
        chain.seg_C,
        sk.cap_seg,
        sk.cap_a,
        sk.cap_b,
        sk.cap_r,
        sk.base_caps,
        lower,
        upper,
        where,
    )
    return float(value), int(where[0]), int(where[1]), int(where[2])


@njit(cache=True, boundscheck=False)
def singular_values(B: Array, r: int, out: Array) -> None:  # pragma: no cover - compiled
    """Singular values ``out[:r]`` of ``B[:, :r]`` (``n x r``, ``r <= n``; overwritten) by one-sided
    Jacobi rotations of its columns, which keeps small singular values to high relative accuracy
    (the Gram matrix's eigenvalues would lose them: its rounding is ~1e-16 of the largest)."""
    n = B.shape[0]
    for _ in range(60):
        rotated = False
        for i in range(r - 1):
            for k in range(i + 1, r):
                a = b = g = 0.0
                for c in range(n):
                    a += B[c, i] * B[c, i]
                    b += B[c, k] * B[c, k]
                    g += B[c, i] * B[c, k]
                if abs(g) <= 1e-15 * math.sqrt(a * b) or g == 0.0:
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = cs * t
                for c in range(n):
                    x, y = B[c, i], B[c, k]
                    B[c, i] = cs * x - sn * y
                    B[c, k] = sn * x + cs * y
        if not rotated:
            break
    for i in range(r):
        s = 0.0
        for c in range(n):
            s += B[c, i] * B[c, i]
        out[i] = math.sqrt(s)


@njit(cache=True, boundscheck=False)
def _manipulability(
    q: Array, idx: IntArray, Cs: Array, rows: IntArray, count: IntArray, rank_tol: float, out: Array
) -> None:  # pragma: no cover - compiled
    B, n = q.shape
    M = np.empty((max(n, 1), 12))
    T = np.empty((1, 16))
    J = np.empty((1, 6, n))
    At = np.empty((n, 6))
    s = np.empty(6)
    for b in range(B):
        d = count[b]
        if d > n or d == 0:  # fewer joints than constrained rows: a lost direction
            out[b] = 0.0
            continue
        one_config(q[b], idx, Cs, 2, M, T, J)
        for i in range(d):
            for c in range(n):
                At[c, i] = J[0, rows[b, i], c]
        singular_values(At, d, s)
        top = 0.0
        for i in range(d):
            top = max(top, s[i])
        m = 1.0
        for i in range(d):
            m *= s[i] if s[i] * s[i] > rank_tol * top * top else 0.0
        out[b] = m


@njit(cache=True, boundscheck=False)
def _loads(
    q: Array,
    idx: IntArray,
    Cs: Array,
    seg_C: Array,
    node_seg: IntArray,
    node_com: Array,
    node_mass: Array,
    conn_seg: IntArray,
    conn_C: Array,
    conn_node: IntArray,
    payload: float,
    g: Array,
    ratings: Array,
    tau: Array,
    ratios: Array,
) -> None:  # pragma: no cover - compiled
    B, n = q.shape
    L = node_mass.shape[0]
    C = conn_seg.shape[0]
    M = np.empty((max(n, 1), 12))
    T = np.empty(16)
    P = np.empty((L, 3))
    gx, gy, gz = g[0], g[1], g[2]
    for b in range(B):
        moved_frames(q[b], idx, Cs, M)
        for k in range(L):
            s = node_seg[k]
            attach(M, s - 1, seg_C[s], T)
            cx, cy, cz = node_com[k, 0], node_com[k, 1], node_com[k, 2]
            P[k, 0] = T[0] * cx + T[1] * cy + T[2] * cz + T[3]
            P[k, 1] = T[4] * cx + T[5] * cy + T[6] * cz + T[7]
            P[k, 2] = T[8] * cx + T[9] * cy + T[10] * cz + T[11]
        attach(M, idx[2 * n], Cs[n], T)  # the tool frame: the payload sits at its origin
        tx, ty, tz = T[3], T[7], T[11]
        for j in range(n):
            m_sum = payload
            sx, sy, sz = payload * tx, payload * ty, payload * tz
            for k in range(L):
                if node_seg[k] > j:
                    m_sum += node_mass[k]
                    sx += node_mass[k] * P[k, 0]
                    sy += node_mass[k] * P[k, 1]
                    sz += node_mass[k] * P[k, 2]
            tau[b, j] = joint_torque(M[j], idx[n + j], m_sum, sx, sy, sz, gx, gy, gz)
        for c in range(C):
            m_sum = payload
            sx, sy, sz = payload * tx, payload * ty, payload * tz
            for k in range(conn_node[c], L):
                m_sum += node_mass[k]
                sx += node_mass[k] * P[k, 0]
                sy += node_mass[k] * P[k, 1]
                sz += node_mass[k] * P[k, 2]
            s = conn_seg[c]
            attach(M, s - 1, conn_C[c], T)
            ox, oy, oz = T[3], T[7], T[11]
            # the support holds the weight beyond the connector: F = -m g, moment about its origin
            fx, fy, fz = -m_sum * gx, -m_sum * gy, -m_sum * gz
            rx, ry, rz = sx - m_sum * ox, sy - m_sum * oy, sz - m_sum * oz
            wx, wy, wz = -(ry * gz - rz * gy), -(rz * gx - rx * gz), -(rx * gy - ry * gx)
            # in the connector frame (columns of R): the axial part is along z
            mx = T[0] * wx + T[4] * wy + T[8] * wz
            my = T[1] * wx + T[5] * wy + T[9] * wz
            mz = T[2] * wx + T[6] * wy + T[10] * wz
            ratios[b, c, 0] = math.sqrt(fx * fx + fy * fy + fz * fz) / ratings[0]
            ratios[b, c, 1] = math.hypot(mx, my) / ratings[1]
            ratios[b, c, 2] = abs(mz) / ratings[2]


@njit(cache=True, boundscheck=False, inline="always")
def _point_box(px: float, py: float, pz: float, lo: Array, hi: Array) -> float:  # pragma: no cover
    dx = max(max(lo[0] - px, 0.0), px - hi[0])
    dy = max(max(lo[1] - py, 0.0), py - hi[1])
    dz = max(max(lo[2] - pz, 0.0), pz - hi[2])
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, boundscheck=False)
def _segment_box(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float, lo: Array, hi: Array, iterations: int
) -> float:  # pragma: no cover - compiled
    """Distance between a segment and a box: the golden-section search of the reference."""
    dx, dy, dz = bx - ax, by - ay, bz - az
    x0, x1 = 0.0, 1.0
    for _ in range(iterations):
        c = x1 - _INV_PHI * (x1 - x0)
        e = x0 + _INV_PHI * (x1 - x0)
        fc = _point_box(ax + c * dx, ay + c * dy, az + c * dz, lo, hi)
        fe = _point_box(ax + e * dx, ay + e * dy, az + e * dz, lo, hi)
        if fc < fe:
            x1 = e
        else:
            x0 = c
    t = (x0 + x1) / 2.0
    best = _point_box(ax + t * dx, ay + t * dy, az + t * dz, lo, hi)
    return min(best, min(_point_box(ax, ay, az, lo, hi), _point_box(bx, by, bz, lo, hi)))


@njit(cache=True, boundscheck=False)
def _keep_out(
    q: Array,
    idx: IntArray,
    Cs: Array,
    seg_C: Array,
    cap_seg: IntArray,
    cap_a: Array,
    cap_b: Array,
    cap_r: Array,
    first: int,
    lower: Array,
    upper: Array,
    where: IntArray,
) -> float:  # pragma: no cover - compiled
    B, n = q.shape
    K = cap_r.shape[0]
    M = np.empty((max(n, 1), 12))
    T = np.empty(16)
    A = np.empty((B, K, 3))
    Z = np.empty((B, K, 3))
    for b in range(B):
        moved_frames(q[b], idx, Cs, M)
        for k in range(first, K):
            s = cap_seg[k]
            attach(M, s - 1, seg_C[s], T)
            for r in range(3):
                A[b, k, r] = (
                    T[4 * r] * cap_a[k, 0]
                    + T[4 * r + 1] * cap_a[k, 1]
                    + T[4 * r + 2] * cap_a[k, 2]
                    + T[4 * r + 3]
                )
                Z[b, k, r] = (
                    T[4 * r] * cap_b[k, 0]
                    + T[4 * r + 1] * cap_b[k, 1]
                    + T[4 * r + 2] * cap_b[k, 2]
                    + T[4 * r + 3]
                )
    worst = np.inf
    # box, goal, capsule: the reference's order, so that ties name the same contact
    for m in range(lower.shape[0]):
        for b in range(B):
            for k in range(first, K):
                d = _segment_box(
                    A[b, k, 0],
                    A[b, k, 1],
                    A[b, k, 2],
                    Z[b, k, 0],
                    Z[b, k, 1],
                    Z[b, k, 2],
                    lower[m],
                    upper[m],
                    40,
                )
                d -= cap_r[k]
                if d < worst:
                    worst = d
                    where[0], where[1], where[2] = m, b, k
    return worst
