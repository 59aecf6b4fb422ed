"""Compiled (numba) kernels of the scene collision checks (:mod:`modman.planning.scene_collision`).

One shape table holds every shape as ``(a, b, c, radius, kind)`` rows (kinds of
:mod:`modman.planning._gjk`): first the robot's ``K`` shapes as placed by the kinematics (their
link-frame end points ``start``, ``end`` on link element ``node``), written per configuration,
then the static obstacle shapes. A pair list ``(P, 2)`` indexes the table. Per configuration
the robot's shapes are placed with the kinematics' own helpers (``moved_frames``, ``attach``: the
same equations as :func:`modman.kinematics.link_poses`), then the pairs' GJK distances follow.

Motions are checked by the interval test of Schwarzer, Saha and Latombe ("Exact collision
checking of robot paths", WAFR 2002): along ``q(t) = qa + t (qb - qa)``, ``t in [0, 1]``, no
point of pair ``p``'s shapes moves relative to the other by more than ``lam_p |t1 - t0|``, with
``lam_p = sum_j |qb_j - qa_j| lever[p, j]``; distance is 1-Lipschitz in that displacement, so

    d_p(t0) + d_p(t1) >= lam_p (t1 - t0) + 2 keep   =>   d_p(t) >= keep for every t in [t0, t1].

An interval a pair fails is bisected (for that pair only), until every piece passes, or a sample
closer than ``pad`` is found (the motion collides). Samples must keep ``pad``, the stretches
between them ``keep < pad`` (the caller's choice: ``pad / 2``), so a piece whose end points are
free passes once ``lam_p (t1 - t0) <= 2 (pad - keep)``: the bisection depth is bounded by
``log2(lam_p / (2 (pad - keep)))`` even for a motion that grazes an obstacle. (With
``keep == pad``, a piece whose ends are exactly ``pad`` away could never pass: then a piece
shorter than ``_MIN_SWEEP``, 1 um, our choice, is accepted.)
"""

from __future__ import annotations

import numpy as np
from numba import njit

from modman.kinematics.compiled import attach, moved_frames
from modman.planning._gjk import _distance3, _scratch

__all__ = ["first_hits", "min_distances", "motion_check", "pair_distances", "place"]

_MIN_SWEEP = 1e-6  # m
_STACK = 256


@njit(cache=True, boundscheck=False)
def _place_shape(M, link_parent, C_link, node, start, end, K2, o, SA, SB, SC, k):  # type: ignore[no-untyped-def]
    """Write robot shape ``k`` (and its capsule copy) from the moved joint frames ``M``."""
    K = node.shape[0]
    lk = node[k]
    attach(M, link_parent[lk], C_link[lk], o)
    for r in range(3):
        ta = o[4 * r] * start[k, 0] + o[4 * r + 1] * start[k, 1] + o[4 * r + 2] * start[k, 2] + o[4 * r + 3]
        tb = o[4 * r] * end[k, 0] + o[4 * r + 1] * end[k, 1] + o[4 * r + 2] * end[k, 2] + o[4 * r + 3]
        SA[k, r] = ta
        SB[k, r] = tb
        SC[k, r] = ta
        if K2 > K:
            SA[K + k, r] = ta
            SB[K + k, r] = tb
            SC[K + k, r] = ta


@njit(cache=True, boundscheck=False)
def place(q, idx, Cs, link_parent, C_link, node, start, end, K2, M, o, SA, SB, SC):  # type: ignore[no-untyped-def]
    """Write the robot's shapes at ``q (n,)`` into rows ``0 .. K-1`` of the table (and again
    into rows ``K .. K2-1`` when ``K2 == 2 K``: the same shapes as capsules)."""
    moved_frames(q, idx, Cs, M)
    for k in range(node.shape[0]):
        _place_shape(M, link_parent, C_link, node, start, end, K2, o, SA, SB, SC, k)


@njit(cache=True, inline="always")
def _pair(SA, SB, SC, SR, SK, i, j, stop, W, v, p, q, tmp, keep, tkeep):  # type: ignore[no-untyped-def]
    return _distance3(
        SA[i],
        SB[i],
        SC[i],
        SR[i],
        SK[i],
        SA[j],
        SB[j],
        SC[j],
        SR[j],
        SK[j],
        stop,
        W,
        v,
        p,
        q,
        tmp,
        keep,
        tkeep,
    )


@njit(cache=True, boundscheck=False)
def pair_distances(  # type: ignore[no-untyped-def]
    Q, idx, Cs, link_parent, C_link, node, start, end, K2, SA, SB, SC, SR, SK, pairs, stop, out
):
    """``out (B, P)``: every pair's distance at each configuration of ``Q (B, n)`` (beyond
    ``stop`` possibly a lower bound; ``inf``: exact). The table arrays are scratch per call."""
    W, v, p, q, tmp, keep, tkeep = _scratch()
    M = np.empty((max(Q.shape[1], 1), 12))
    o = np.empty(16)
    for b in range(Q.shape[0]):
        place(Q[b], idx, Cs, link_parent, C_link, node, start, end, K2, M, o, SA, SB, SC)
        for k in range(pairs.shape[0]):
            out[b, k] = _pair(
                SA, SB, SC, SR, SK, pairs[k, 0], pairs[k, 1], stop, W, v, p, q, tmp, keep, tkeep
            )


@njit(cache=True, boundscheck=False)
def min_distances(Q, idx, Cs, link_parent, C_link, node, start, end, K2, SA, SB, SC, SR, SK, pairs, out, arg):  # type: ignore[no-untyped-def]
    """``out (B,)``, ``arg (B,)``: the smallest pair distance at each configuration and its pair
    (``inf`` and -1 without pairs). Exact: a pair's GJK stops once it is proven farther than the
    smallest so far."""
    W, v, p, q, tmp, keep, tkeep = _scratch()
    M = np.empty((max(Q.shape[1], 1), 12))
    o = np.empty(16)
    for b in range(Q.shape[0]):
        place(Q[b], idx, Cs, link_parent, C_link, node, start, end, K2, M, o, SA, SB, SC)
        best = np.inf
        at = -1
        for k in range(pairs.shape[0]):
            d = _pair(SA, SB, SC, SR, SK, pairs[k, 0], pairs[k, 1], best, W, v, p, q, tmp, keep, tkeep)
            if d < best:
                best = d
                at = k
        out[b] = best
        arg[b] = at


@njit(cache=True, boundscheck=False)
def first_hits(Q, idx, Cs, link_parent, C_link, node, start, end, K2, SA, SB, SC, SR, SK, pairs, pad, hit):  # type: ignore[no-untyped-def]
    """``hit (B,)``: the first pair closer than ``pad`` (or touching) at each configuration, -1
    when none (the pairs beyond it are not evaluated)."""
    W, v, p, q, tmp, keep, tkeep = _scratch()
    M = np.empty((max(Q.shape[1], 1), 12))
    o = np.empty(16)
    for b in range(Q.shape[0]):
        place(Q[b], idx, Cs, link_parent, C_link, node, start, end, K2, M, o, SA, SB, SC)
        hit[b] = -1
        for k in range(pairs.shape[0]):
            d = _pair(SA, SB, SC, SR, SK, pairs[k, 0], pairs[k, 1], pad, W, v, p, q, tmp, keep, tkeep)
            if d <= 0.0 or d < pad:
                hit[b] = k
                break


@njit(cache=True, boundscheck=False)
def motion_check(  # type: ignore[no-untyped-def]
    QA, QB, idx, Cs, link_parent, C_link, node, start, end, K2, SA, SB, SC, SR, SK, pairs, lever, pad, keep,
    hit, where,
):  # fmt: skip
    """Certify the straight joint-space motions ``QA[b] -> QB[b]`` (``(B, n)`` each).

    ``hit[b]`` is -1 when the motion is free: every configuration the test evaluates (the end
    points, the bisection's midpoints) keeps every pair at least ``pad`` apart, and every
    configuration between them at least ``keep <= pad`` (the interval test in the module
    docstring with ``keep`` for ``pad``); else a pair found closer, at the motion
    parameter ``where[b]`` in [0, 1]. ``lever (P, n)``: each pair's displacement bound per unit
    of each joint's motion (m/rad or m/m). Returns the number of distance evaluations.
    """
    W, v, p, q, tmp, kp, tkeep = _scratch()
    n = QA.shape[1]
    P = pairs.shape[0]
    M = np.empty((max(n, 1), 12))
    o = np.empty(16)
    dq = np.empty(n)
    qm = np.empty(n)
    lam = np.empty(P)
    da = np.empty(P)
    s_t0 = np.empty(_STACK)
    s_t1 = np.empty(_STACK)
    s_d0 = np.empty(_STACK)
    s_d1 = np.empty(_STACK)
    K = node.shape[0]
    evals = 0
    moved = False
    for b in range(QA.shape[0]):
        hit[b] = -1
        where[b] = 0.0
        for j in range(n):
            dq[j] = QB[b, j] - QA[b, j]
        for k in range(P):
            s = 0.0
            for j in range(n):
                s += abs(dq[j]) * lever[k, j]
            lam[k] = s
        # the end points: a lower bound beyond lam + 2 keep (and pad) certifies the whole motion
        full = 2 * keep if 2 * keep > pad else pad
        place(QA[b], idx, Cs, link_parent, C_link, node, start, end, K2, M, o, SA, SB, SC)
        for k in range(P):
            da[k] = _pair(
                SA, SB, SC, SR, SK, pairs[k, 0], pairs[k, 1], lam[k] + full, W, v, p, q, tmp, kp, tkeep
            )
            evals += 1
            if da[k] <= 0.0 or da[k] < pad:
                hit[b] = k
                break
        if hit[b] >= 0:
            continue
        place(QB[b], idx, Cs, link_parent, C_link, node, start, end, K2, M, o, SA, SB, SC)
        for k in range(P):
            if da[k] >= lam[k] + full:
                continue  # certified by t = 0 alone (and then d(1) >= d(0) - lam >= pad)
            db = _pair(
                SA, SB, SC, SR, SK, pairs[k, 0], pairs[k, 1], lam[k] + full, W, v, p, q, tmp, kp, tkeep
            )
            evals += 1
            if db <= 0.0 or db < pad:
                hit[b] = k
                where[b] = 1.0
                break
            if da[k] + db >= lam[k] + 2 * keep:
                continue
            # bisect this pair's intervals, depth first
            s_t0[0], s_t1[0], s_d0[0], s_d1[0] = 0.0, 1.0, da[k], db
            top = 1
            moved = False
            while top > 0 and hit[b] < 0:
                top -= 1
                t0, t1, d0, d1 = s_t0[top], s_t1[top], s_d0[top], s_d1[top]
                sweep = lam[k] * (t1 - t0)
                if d0 + d1 >= sweep + 2 * keep or sweep < _MIN_SWEEP:
                    continue
                tm = 0.5 * (t0 + t1)
                for j in range(n):
                    qm[j] = QA[b, j] + tm * dq[j]
                # only this pair's robot shapes move to the midpoint (rows i mod K, and j if < K)
                moved_frames(qm, idx, Cs, M)
                _place_shape(M, link_parent, C_link, node, start, end, K2, o, SA, SB, SC, pairs[k, 0] % K)
                if pairs[k, 1] < K:
                    _place_shape(M, link_parent, C_link, node, start, end, K2, o, SA, SB, SC, pairs[k, 1])
                moved = True
                dm = _pair(
                    SA,
                    SB,
                    SC,
                    SR,
                    SK,
                    pairs[k, 0],
                    pairs[k, 1],
                    0.5 * sweep + pad,
                    W,
                    v,
                    p,
                    q,
                    tmp,
                    kp,
                    tkeep,
                )
                evals += 1
                if dm <= 0.0 or dm < pad:
                    hit[b] = k
                    where[b] = tm
                    break
                if top + 2 > _STACK:  # cannot happen: the sweep halves per level (see _MIN_SWEEP)
                    hit[b] = k
                    where[b] = tm
                    break
                s_t0[top], s_t1[top], s_d0[top], s_d1[top] = tm, t1, dm, d1
                top += 1
                s_t0[top], s_t1[top], s_d0[top], s_d1[top] = t0, tm, d0, dm
                top += 1
            if hit[b] >= 0:
                break
            if moved:  # restore the shapes at qb for the next pairs
                place(QB[b], idx, Cs, link_parent, C_link, node, start, end, K2, M, o, SA, SB, SC)
                moved = False
    return evals
