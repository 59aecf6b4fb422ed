"""The cheap filters of :mod:`modman.design.bounds` for a whole batch, in one compiled kernel.

The readable functions in :mod:`modman.design.bounds` cost a few hundred microseconds per
candidate in Python; the search runs them on every candidate, so this module takes the catalog's
pieces packed into arrays (:mod:`modman.design.packed`) and evaluates the same reach bound and
wrist torque for a batch of candidates in a numba kernel (the tests compare both on thousands of
candidates).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modman.design.bounds import GRAVITY
from modman.design.packed import gene_arrays, packed
from modman.design.skeleton import _CONNECTION, Gene
from modman.design.task import Task

__all__ = ["CheapBounds", "cheap_bounds"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class CheapBounds:
    """Cheap-filter results for a batch (see :mod:`modman.design.bounds`).

    Attributes:
        reach_excess: ``(B,)`` largest ``distance - reach - tol`` over the goals (> 0: rejected).
        reach_goal: ``(B,)`` the goal where it is largest.
        radius: ``(B,)`` the reach bound (m).
        wrist_torque: ``(B,)`` largest last-joint torque over the full-pose goals (0 if none).
        wrist_goal: ``(B,)`` where (-1 if none).
        wrist_rated: ``(B,)`` the last joint's rated torque.
        mass: ``(B,)`` kg. dof: ``(B,)``.
    """

    reach_excess: Array
    reach_goal: IntArray
    radius: Array
    wrist_torque: Array
    wrist_goal: IntArray
    wrist_rated: Array
    mass: Array
    dof: IntArray


def cheap_bounds(genes: Sequence[tuple[Gene, ...]], task: Task) -> CheapBounds:
    """Reach bound and wrist torque of every candidate of a batch."""
    pk = packed(task.catalog)
    B = len(genes)
    piece, offset, length = gene_arrays(genes, pk)
    targets = np.ascontiguousarray(task.targets())
    kind = np.array([{"pose": 0, "position": 1, "axis": 2}[g.kind] for g in task.goals], dtype=np.int64)
    tol = np.array([g.tol_position for g in task.goals])
    out_f = np.zeros((B, 6))
    out_i = np.zeros((B, 3), dtype=np.int64)
    _kernel(
        piece,
        offset,
        length,
        np.ascontiguousarray(task.T_world_base),
        _CONNECTION,
        pk.X_in,
        pk.T_out,
        pk.nj,
        pk.screws,
        pk.stroke,
        pk.rated,
        pk.nn,
        pk.node_seg,
        pk.node_mass,
        pk.node_com,
        targets,
        kind,
        tol,
        float(task.payload_kg),
        GRAVITY,
        out_f,
        out_i,
    )
    return CheapBounds(
        reach_excess=out_f[:, 0],
        reach_goal=out_i[:, 0],
        radius=out_f[:, 1],
        wrist_torque=out_f[:, 2],
        wrist_goal=out_i[:, 1],
        wrist_rated=out_f[:, 3],
        mass=out_f[:, 4],
        dof=out_i[:, 2],
    )


@njit(cache=True)
def _matmul(A: Array, B: Array, out: Array) -> None:  # pragma: no cover - compiled
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += A[i, k] * B[k, j]
            out[i, j] = s


@njit(cache=True)
def _mv(A: Array, x: Array) -> Array:  # pragma: no cover - compiled
    """``A[:3, :3] @ x``."""
    out = np.empty(3)
    for i in range(3):
        out[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
    return out


@njit(cache=True)
def _mtv(A: Array, x: Array) -> Array:  # pragma: no cover - compiled
    """``A[:3, :3].T @ x``."""
    out = np.empty(3)
    for i in range(3):
        out[i] = A[0, i] * x[0] + A[1, i] * x[1] + A[2, i] * x[2]
    return out


@njit(cache=True)
def _kernel(
    piece: IntArray,
    offset: IntArray,
    length: IntArray,
    base: Array,
    conn: Array,
    X_in: Array,
    T_out: Array,
    nj: IntArray,
    screws: Array,
    stroke: Array,
    rated: Array,
    nn: IntArray,
    node_seg: IntArray,
    node_mass: Array,
    node_com: Array,
    targets: Array,
    kind: IntArray,
    tol: Array,
    payload: float,
    gravity: Array,
    out_f: Array,
    out_i: IntArray,
) -> None:  # pragma: no cover - compiled; mirrored by modman.design.bounds, compared in the tests
    B = piece.shape[0]
    G = targets.shape[0]
    L = node_mass.shape[1]
    W = np.empty((4, 4))
    tmp = np.empty((4, 4))
    attach = np.empty((4, 4))
    cap = piece.shape[1] * L
    cm = np.empty(cap)
    cc = np.empty((cap, 3))
    cs = np.empty(cap, dtype=np.int64)
    for b in range(B):
        attach[:, :] = base
        dof = 0
        radius = 0.0
        have_prev = False
        # start from the base's child port at q = 0 (as modman.design.bounds.reach_bound)
        _matmul(base, T_out[piece[b, 0]], tmp)
        px, py, pz = tmp[0, 3], tmp[1, 3], tmp[2, 3]
        fx, fy, fz = 0.0, 0.0, 0.0
        lw = np.zeros(3)
        lv = np.zeros(3)
        last_rated = np.inf
        mass = 0.0
        nodes = 0
        for m in range(length[b]):
            p = piece[b, m]
            d = offset[b, m]
            if d == 0:
                W[:, :] = attach
            else:
                _matmul(attach, conn[d - 1], tmp)
                _matmul(tmp, X_in[p], W)
            for k in range(nj[p]):
                w = _mv(W, screws[p, k, :3])
                t = W[:3, 3]
                v = _mv(W, screws[p, k, 3:])
                v[0] += t[1] * w[2] - t[2] * w[1]
                v[1] += t[2] * w[0] - t[0] * w[2]
                v[2] += t[0] * w[1] - t[1] * w[0]
                ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
                if ww > 1e-24:
                    ax = (w[1] * v[2] - w[2] * v[1]) / ww
                    ay = (w[2] * v[0] - w[0] * v[2]) / ww
                    az = (w[0] * v[1] - w[1] * v[0]) / ww
                    s = ((px - ax) * w[0] + (py - ay) * w[1] + (pz - az) * w[2]) / ww
                    nx, ny, nz = ax + s * w[0], ay + s * w[1], az + s * w[2]
                else:
                    radius += stroke[p, k]
                    nx, ny, nz = px, py, pz
                if have_prev:
                    radius += math.sqrt((nx - px) ** 2 + (ny - py) ** 2 + (nz - pz) ** 2)
                else:
                    fx, fy, fz = nx, ny, nz
                    have_prev = True
                px, py, pz = nx, ny, nz
                lw[:] = w
                lv[:] = v
                last_rated = rated[p, k]
            for i in range(nn[p]):
                cm[nodes] = node_mass[p, i]
                c = _mv(W, node_com[p, i]) + W[:3, 3]
                cc[nodes, 0], cc[nodes, 1], cc[nodes, 2] = c[0], c[1], c[2]
                cs[nodes] = dof + node_seg[p, i]
                mass += node_mass[p, i]
                nodes += 1
            _matmul(W, T_out[p], attach)
            dof += nj[p]
        # attach is now the tool frame M
        mx, my, mz = attach[0, 3], attach[1, 3], attach[2, 3]
        if dof == 0:
            fx, fy, fz = mx, my, mz
        else:
            radius += math.sqrt((mx - px) ** 2 + (my - py) ** 2 + (mz - pz) ** 2)
        worst, wg = -np.inf, 0
        for g in range(G):
            dist = math.sqrt(
                (targets[g, 0, 3] - fx) ** 2 + (targets[g, 1, 3] - fy) ** 2 + (targets[g, 2, 3] - fz) ** 2
            )
            e = dist - radius - tol[g]
            if e > worst:
                worst, wg = e, g
        tau_worst, tg = 0.0, -1
        if dof > 0:
            # last axis and carried masses in tool coordinates, then at each full-pose goal
            o = attach[:3, 3].copy()
            ww = lw[0] * lw[0] + lw[1] * lw[1] + lw[2] * lw[2]
            revolute = ww > 1e-24
            w_t = _mtv(attach, lw if revolute else lv)  # the axis direction (a prismatic joint's in v)
            p_axis = np.empty(3)
            p_axis[0] = lw[1] * lv[2] - lw[2] * lv[1]
            p_axis[1] = lw[2] * lv[0] - lw[0] * lv[2]
            p_axis[2] = lw[0] * lv[1] - lw[1] * lv[0]
            p_t = _mtv(attach, p_axis / (ww if revolute else 1.0) - o)
            for g in range(G):
                if kind[g] != 0:
                    continue
                Tg = targets[g]
                og = Tg[:3, 3]
                wg_ = _mv(Tg, w_t)
                pg = _mv(Tg, p_t) + og
                # payload at the tool point
                fz_ = payload * gravity[2]
                if revolute:
                    rx, ry = og[0] - pg[0], og[1] - pg[1]
                    tau = wg_[0] * (ry * fz_) + wg_[1] * (-rx * fz_)
                else:
                    tau = wg_[2] * fz_
                for i in range(nodes):
                    if cs[i] != dof:
                        continue
                    c = _mv(Tg, _mtv(attach, cc[i] - o)) + og
                    f = cm[i] * gravity[2]
                    if revolute:
                        rx, ry = c[0] - pg[0], c[1] - pg[1]
                        tau += wg_[0] * (ry * f) + wg_[1] * (-rx * f)
                    else:
                        tau += wg_[2] * f
                if abs(tau) > tau_worst:
                    tau_worst, tg = abs(tau), g
        out_f[b, 0] = worst
        out_f[b, 1] = radius
        out_f[b, 2] = tau_worst
        out_f[b, 3] = last_rated
        out_f[b, 4] = mass
        out_i[b, 0] = wg
        out_i[b, 1] = tg
        out_i[b, 2] = dof
