"""Cheap necessary conditions, from a skeleton alone (no model, no IK): reach and wrist torque.

Both only reject assemblies that certainly fail the task, so they never change the result of the
search, only its speed.

- **Reach bound.** Let ``o_k`` be a point on joint ``k``'s axis. It is fixed in the bodies on both
  sides of the joint, so ``|o_{k+1} - o_k|`` does not depend on ``q``, and the tool point stays
  within ``R = sum_k |o_{k+1} - o_k| + |p_tool - o_n|`` of ``o_1``, which is fixed in the world
  (a prismatic joint adds its stroke). A goal farther than ``R + tol`` from ``o_1`` is out of reach.
- **Wrist torque.** At a full-pose goal the tool frame is known, so the last joint's axis and every
  mass it carries (its body and the payload) are known in the world: the static torque it needs
  there is exact, without IK, and must not exceed its rated torque.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from modman import se3
from modman.design.skeleton import Skeleton
from modman.design.task import Task

__all__ = ["GRAVITY", "reach_bound", "reach_ok", "wrist_torque_ok", "wrist_torques"]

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
