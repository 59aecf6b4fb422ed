"""Cheap necessary conditions, from the placed modules alone (no model, no IK): reach and wrist torque.

Both only reject assemblies that certainly fail the task, so they never change the result of the
search, only its speed.

- **Reach bound.** Let ``o_k`` be a point on joint ``k``'s axis. It is fixed in the bodies on both
  sides of the joint, so ``|o_{k+1} - o_k|`` does not depend on ``q``, and the tool point stays
  within ``R = sum_k |o_{k+1} - o_k| + |p_tool - o_n|`` of ``o_1``, which is fixed in the world
  (a prismatic joint adds its stroke). A goal farther than ``R + tol`` from ``o_1`` is out of reach.
- **Inventory reach.** Summing a bound per module (:func:`piece_reach`) instead, the best sum
  within a DOF budget bounds every assembly with that many joints (:func:`reach_by_dof`): the
  fewest joints any assembly needs for the farthest goal (:func:`dof_needed`).
- **Wrist torque.** At a full-pose goal the tool frame is known, so the last joint's axis and every
  mass it carries (its body and the payload) are known in the world: the static torque it needs
  there is exact, without IK, and must not exceed its rated torque.

The search runs the reach bound and the wrist torque on every candidate, so they are one compiled
kernel over a batch (:func:`cheap_bounds`), on the pieces placed by :func:`modman.placement.place_piece`;
the tests check it against a numpy computation of the same bounds and against the model.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from modman import se3
from modman.design.task import Task
from modman.placement import CONNECTIONS, Gene, Piece, gene_arrays, matmul4, packed, pieces_of, place_piece
from modman.typing import Array, IntArray

__all__ = ["GRAVITY", "CheapBounds", "cheap_bounds", "dof_needed", "piece_reach", "reach_by_dof"]

GRAVITY = np.array([0.0, 0.0, -9.81])
"""World gravity (m/s^2): z is up."""


def piece_reach(piece: Piece) -> float:
    """A bound on the distance between a module's parent-port origin (a base's frame origin) and
    its child-port (or tool) origin over every configuration of its joints: the reach bound's
    chain of axis points within the module (placement does not change it)."""
    p_in = se3.inverse(piece.X_in)[:3, 3]
    total, prev = 0.0, p_in
    for k, S in enumerate(piece.screws):
        w, v = S[:3], S[3:]
        ww = float(w @ w)
        if ww > 1e-24:
            a = np.cross(w, v) / ww  # the axis point closest to the module origin
            o = a + ((prev - a) @ w) / ww * w
        else:
            total += max(abs(float(piece.lower[k])), abs(float(piece.upper[k])))
            o = prev
        total += float(np.linalg.norm(o - prev))
        prev = o
    return total + float(np.linalg.norm(piece.T_out[:3, 3] - prev))


def reach_by_dof(task: Task) -> dict[int, float]:
    """``dof -> R``: no serial assembly of the inventory (within ``max_modules``) with at most
    ``dof`` joints takes its tool point farther than ``R`` from the base frame origin.

    Every module adds at most :func:`piece_reach` between its ports, whose origins coincide where
    modules connect, so a sum over the modules bounds the tool's distance (triangle inequality);
    the largest sum within a DOF budget is a small knapsack over the inventory.
    """
    pieces = pieces_of(task.catalog)
    by_kind: dict[str, list[str]] = {}
    options: dict[str, list[tuple[int, float]]] = {}
    for (mid, _s), p in pieces.items():
        if mid in task.inventory:
            options.setdefault(mid, []).append((p.dof, piece_reach(p)))
    for mid in task.inventory:
        by_kind.setdefault(task.catalog[mid].kind, []).append(mid)
    slots = task.search.max_modules
    # no assembly holds more than max_modules of one module: larger counts (a task may own any
    # number) would only grow the tables, whose size is quadratic in the count
    count = {m: min(task.inventory[m], slots) for m in options}
    top = sum(max(d for d, _ in options[m]) * count[m] for m in options)
    NONE = -math.inf
    # best[k][d]: the largest sum with k middle modules and d joints (no base or end effector yet)
    best = [[NONE] * (top + 1) for _ in range(slots + 1)]
    best[0][0] = 0.0
    middle = [m for m in options if task.catalog[m].kind in ("link", "joint")]
    for mid in middle:
        for _ in range(count[mid]):
            new = [row[:] for row in best]
            for k in range(slots):
                for d in range(top + 1):
                    if best[k][d] == NONE:
                        continue
                    for dof, r in options[mid]:
                        if d + dof <= top and best[k][d] + r > new[k + 1][d + dof]:
                            new[k + 1][d + dof] = best[k][d] + r
            best = new
    out = dict.fromkeys(range(top + 1), NONE)
    for base in by_kind.get("base", []):
        for end in by_kind.get("end_effector", []):
            for bd, br in options[base]:
                for ed, er in options[end]:
                    for k in range(slots - 1):
                        for d in range(top + 1):
                            total = bd + d + ed
                            if best[k][d] != NONE and total <= top:
                                out[total] = max(out[total], br + best[k][d] + er)
    running, result = NONE, {}
    for d in range(top + 1):
        running = max(running, out[d])
        result[d] = running
    return result


def dof_needed(task: Task) -> tuple[int | None, str]:
    """The fewest joints with which the inventory could reach every goal by :func:`reach_by_dof`
    (``None``: no assembly can), and the goal that sets it."""
    bound = reach_by_dof(task)
    base = task.T_world_base[:3, 3]
    need, which = 0, ""
    for g in task.goals:
        dist = float(np.linalg.norm(g.position - base))
        d = next((d for d in sorted(bound) if dist <= bound[d] + g.tol_position), None)
        if d is None:
            return None, g.name
        if d > need:
            need, which = d, g.name
    return need, which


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
        CONNECTIONS,
        pk.X_in,
        pk.T_out,
        pk.nj,
        pk.screws,
        pk.stroke,
        pk.rated,
        pk.nn,
        pk.nc,
        pk.node_seg,
        pk.node_mass,
        pk.points,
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
    nc: IntArray,
    node_seg: IntArray,
    node_mass: Array,
    points: Array,
    targets: Array,
    kind: IntArray,
    tol: Array,
    payload: float,
    gravity: Array,
    out_f: Array,
    out_i: IntArray,
) -> None:  # pragma: no cover - compiled; the tests compare it with numpy and the model
    B = piece.shape[0]
    G = targets.shape[0]
    L = node_mass.shape[1]
    W = np.empty((4, 4))
    tmp = np.empty((4, 4))
    attach = np.empty((4, 4))
    nxt = np.empty((4, 4))
    ws = np.empty((screws.shape[1], 6))
    pts = np.empty((points.shape[1], 3))
    cap = piece.shape[1] * L
    cm = np.empty(cap)
    cc = np.empty((cap, 3))
    cs = np.empty(cap, dtype=np.int64)
    for b in range(B):
        attach[:, :] = base
        dof = 0
        radius = 0.0
        have_prev = False
        # start from the base's child port at q = 0 (a world-fixed point: the first connector)
        matmul4(base, T_out[piece[b, 0]], tmp)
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
            nk, nl, ncap = nj[p], nn[p], nc[p]
            place_piece(attach, conn, d, X_in[p], T_out[p], screws[p, :nk], points[p, : nl + 2 * ncap],
                        W, nxt, ws[:nk], pts[: nl + 2 * ncap])  # fmt: skip
            for k in range(nk):
                w = ws[k, :3]
                v = ws[k, 3:]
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
                cc[nodes] = pts[i]
                cs[nodes] = dof + node_seg[p, i]
                mass += node_mass[p, i]
                nodes += 1
            attach[:, :] = nxt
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
