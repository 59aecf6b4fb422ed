"""Cheap necessary conditions, from a skeleton alone (no model, no IK): reach and wrist torque.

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
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from modman import se3
from modman.design.skeleton import Piece, Skeleton, pieces_of
from modman.design.task import Task

__all__ = [
    "GRAVITY",
    "dof_needed",
    "piece_reach",
    "reach_bound",
    "reach_by_dof",
    "reach_ok",
    "wrist_torque_ok",
    "wrist_torques",
]

GRAVITY = np.array([0.0, 0.0, -9.81])
"""World gravity (m/s^2): z is up."""

Array = NDArray[np.float64]


def reach_bound(sk: Skeleton) -> tuple[Array, float]:
    """Centre ``(3,)`` (a world-fixed point on the first joint axis) and radius of a ball that
    contains the tool point in every configuration."""
    if sk.dof == 0:
        return sk.M[:3, 3].copy(), 0.0
    # plain floats: a handful of 3-vectors, where numpy's per-call cost would dominate
    px, py, pz = (float(v) for v in (sk.conn_T[0][:3, 3] if len(sk.conn_T) else sk.M[:3, 3]))
    radius, first = 0.0, None
    prev = None
    for k, (wx, wy, wz, vx, vy, vz) in enumerate(sk.screws.tolist()):
        ww = wx * wx + wy * wy + wz * wz
        if ww > 1e-24:
            # the axis point closest to the origin, then the one closest to the previous point
            ax, ay, az = (wy * vz - wz * vy) / ww, (wz * vx - wx * vz) / ww, (wx * vy - wy * vx) / ww
            s = ((px - ax) * wx + (py - ay) * wy + (pz - az) * wz) / ww
            nx, ny, nz = ax + s * wx, ay + s * wy, az + s * wz
        else:
            radius += max(abs(float(sk.lower[k])), abs(float(sk.upper[k])))
            nx, ny, nz = px, py, pz
        if prev is not None:
            radius += math.dist(prev, (nx, ny, nz))
        else:
            first = (nx, ny, nz)
        prev = (nx, ny, nz)
        px, py, pz = nx, ny, nz
    assert prev is not None and first is not None
    radius += math.dist(prev, tuple(float(v) for v in sk.M[:3, 3]))
    return np.array(first), radius


def reach_ok(sk: Skeleton, task: Task) -> tuple[bool, str]:
    """False (and the goal farthest beyond it) when a goal lies beyond the reach bound."""
    centre, radius = reach_bound(sk)
    c = tuple(centre.tolist())
    excess = [math.dist(c, g.position.tolist()) - radius - g.tol_position for g in task.goals]
    i = max(range(len(excess)), key=excess.__getitem__)
    if excess[i] > 0.0:
        g = task.goals[i]
        dist = excess[i] + radius + g.tol_position
        return False, f"goal {g.name!r} is {dist:.3f} m from the first axis, reach is at most {radius:.3f} m"
    return True, ""


def wrist_torques(sk: Skeleton, task: Task) -> Array:
    """``(n_goals,)`` static torque (Nm; force, N, if prismatic) of the last joint at each full-pose
    goal, payload included; NaN for position and axis goals (the tool frame is not known there)."""
    out = np.full(len(task.goals), np.nan)
    if sk.dof == 0:
        return out
    n = sk.dof - 1
    M_inv = se3.inverse(sk.M)
    S_tool = se3.adjoint(M_inv) @ sk.screws[n]  # the last axis in tool coordinates
    carried = sk.node_seg == sk.dof
    com_tool = sk.node_com[carried] @ M_inv[:3, :3].T + M_inv[:3, 3]
    masses = np.append(sk.node_mass[carried], task.payload_kg)
    com_tool = np.concatenate([com_tool, np.zeros((1, 3))])
    for i, g in enumerate(task.goals):
        if g.kind != "pose":
            continue
        T = g.T
        S = se3.adjoint(T) @ S_tool
        w, v = S[:3], S[3:]
        c = com_tool @ T[:3, :3].T + T[:3, 3]
        forces = masses[:, None] * GRAVITY
        if w @ w > 1e-24:
            p = np.cross(w, v)  # a point on the axis (|w| = 1)
            out[i] = float(w @ np.cross(c - p, forces).sum(axis=0))
        else:
            out[i] = float(v @ forces.sum(axis=0))
    return out


def wrist_torque_ok(sk: Skeleton, task: Task) -> tuple[bool, str]:
    """False (and the goal where it is largest) when the last joint cannot hold the payload at a
    full-pose goal."""
    if sk.dof == 0:
        return True, ""
    tau = np.abs(wrist_torques(sk, task))
    rated = sk.rated[-1]
    if np.isfinite(tau).any():
        i = int(np.nanargmax(tau))
        if tau[i] > rated:
            g = task.goals[i]
            return False, f"last joint needs {tau[i]:.1f} Nm at goal {g.name!r}, rated {rated:g} Nm"
    return True, ""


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
