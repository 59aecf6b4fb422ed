"""Path shortcutting: fewer waypoints and a shorter joint-space path, every new edge certified.

Three passes over a path of straight joint-space segments (each already free):

1. **corners**: a waypoint is dropped when the kept one before it sees the next one directly
   (one pass of short motions);
2. **random shortcuts** (Geraerts and Overmars, "Creating high-quality paths for motion planning",
   IJRR 2007): per round, ``_BATCH`` random pairs of points on the path (by arc length) are
   candidates, and the one that saves the most length among those whose straight motion is free
   replaces the stretch between its points (checked best first, so that one free motion, the
   costly case of the check, is certified per round); it stops after ``rounds`` rounds, or
   after ``_PATIENCE`` rounds in a row without a shortcut;
3. **vertex reduction**: from each kept waypoint, jump to the farthest later waypoint that a
   free straight motion reaches (farthest first; on the few waypoints left, so the long motions
   this tries stay few).

Every point on a free segment is free, so the new waypoints (points on old segments) are too.
"""

from __future__ import annotations

import numpy as np

from modman.planning.scene_collision import SceneCollision
from modman.typing import Array

__all__ = ["drop_corners", "reduce_vertices", "shortcut"]

_BATCH = 16  # shortcut candidates per round (OUR CHOICE: one kernel call's worth of work)
_MIN_GAIN = 1e-9  # rad: a shortcut must save more than this
_PATIENCE = 5  # rounds without a shortcut after which the path counts as short enough (OUR CHOICE)


def reduce_vertices(checker: SceneCollision, path: Array) -> Array:
    """Drop waypoints: from each kept one, the farthest later waypoint reachable directly."""
    if len(path) <= 2:
        return path.copy()
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = i + 1
        for k in range(len(path) - 1, i + 1, -1):  # farthest first: a free motion is the costly case
            if checker.motion_free(path[i], path[k]):
                j = k
                break
        out.append(path[j])
        i = j
    return np.array(out)


def drop_corners(checker: SceneCollision, path: Array) -> Array:
    """Drop each waypoint whose neighbours see each other directly (one pass, short motions:
    cheap where :func:`reduce_vertices`' long ones are not)."""
    out = [path[0]]
    for k in range(1, len(path) - 1):
        if not checker.motion_free(out[-1], path[k + 1]):
            out.append(path[k])
    out.append(path[-1])
    return np.array(out)


def _point(path: Array, cum: Array, s: float) -> tuple[Array, int]:
    """The point at arc length ``s`` and the index of the segment it lies on."""
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(path) - 2))
    seg = cum[k + 1] - cum[k]
    t = 0.0 if seg <= 0 else (s - cum[k]) / seg
    return path[k] + t * (path[k + 1] - path[k]), k


def shortcut(checker: SceneCollision, path: Array, *, rounds: int, rng: np.random.Generator) -> Array:
    """The passes of the module docstring: a path with the same end points, never longer.

    Args:
        checker: The checks the path was planned with.
        path: ``(k, n)`` waypoints of a free path.
        rounds: Random shortcut rounds (0: vertex reduction only).
        rng: The random source (seeded by the caller).
    """
    out = drop_corners(checker, np.asarray(path, dtype=np.float64))
    fruitless = 0
    for _ in range(rounds):
        if len(out) <= 2 or fruitless >= _PATIENCE:
            break
        fruitless += 1  # until a shortcut is taken below
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(out, axis=0), axis=1))])
        s = np.sort(rng.uniform(0.0, cum[-1], size=(_BATCH, 2)), axis=1)
        cands = [(_point(out, cum, a), _point(out, cum, b)) for a, b in s]
        keep = [(pa, ka, pb, kb) for (pa, ka), (pb, kb) in cands if kb > ka]  # on different segments
        if not keep:
            continue
        A = np.array([c[0] for c in keep])
        B = np.array([c[2] for c in keep])
        # length saved: the path's length between the two points minus the straight one
        along = np.array(
            [
                np.linalg.norm(out[ka + 1] - pa) + (cum[kb] - cum[ka + 1]) + np.linalg.norm(pb - out[kb])
                for pa, ka, pb, kb in keep
            ]
        )
        gain = along - np.linalg.norm(B - A, axis=1)
        order = np.argsort(-gain)
        order = order[gain[order] > _MIN_GAIN]
        if not len(order):
            continue
        # best gain first, one at a time: a blocked motion fails early, a free one is the costly case
        best = next((int(c) for c in order if checker.motion_free(A[c], B[c])), -1)
        if best < 0:
            continue
        pa, ka, pb, kb = keep[best]
        fruitless = 0
        out = np.concatenate([out[: ka + 1], pa[None], pb[None], out[kb + 1 :]])
        # drop points that coincide with their neighbours (a shortcut from a waypoint itself)
        step = np.linalg.norm(np.diff(out, axis=0), axis=1)
        out = np.concatenate([out[:1], out[1:][step > 1e-12]])
        if np.linalg.norm(out[-1] - path[-1]) > 0:  # the end point dropped as a duplicate
            out[-1] = path[-1]
    return reduce_vertices(checker, out)
