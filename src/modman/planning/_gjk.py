"""Compiled (numba) GJK distance between solid cylinders, capsules, boxes and triangles.

Gilbert-Johnson-Keerthi on the Minkowski difference of two convex shapes given by their support
maps. A shape is a segment ``a-b`` with radius ``r`` and a kind: 0 a solid cylinder (flat ends),
1 a capsule (a sphere when ``a == b``); the general form (:func:`shape_distance3`) adds a third
point ``c`` and two kinds for obstacles: 2 an axis-aligned box with corners ``a`` (min) and ``b``
(max), 3 a triangle ``a b c`` (a thin plate); both grown by ``r`` (Minkowski sum with a ball,
``r = 0`` for the plain solid). The closest point of the simplex to the origin uses the
region tests of Ericson, Real-Time Collision Detection (5.1.2, 5.1.5, 5.1.6). Distances are exact to
``TOL**2`` (relative) when the shapes are apart, and 0 when they touch or overlap.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "BOX",
    "CAPSULE",
    "CYLINDER",
    "TOL",
    "TRIANGLE",
    "pair_distances",
    "pair_distances_parallel",
    "shape_distance",
    "shape_distance3",
]

TOL = 1e-4
_MAX_ITER = 64
CYLINDER, CAPSULE, BOX, TRIANGLE = 0, 1, 2, 3
"""The shape kinds."""


@njit(cache=True, inline="always")
def _support(a, b, r, kind, dx, dy, dz, out):  # type: ignore[no-untyped-def]
    """Farthest point of the shape in direction ``d`` into ``out (3,)``."""
    ux, uy, uz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    L2 = ux * ux + uy * uy + uz * uz
    du = dx * ux + dy * uy + dz * uz
    if du > 0.0:
        px, py, pz = b[0], b[1], b[2]
    else:
        px, py, pz = a[0], a[1], a[2]
    if kind == 0 and L2 > 0.0:  # cylinder: the rim in the direction of d across the axis
        k = du / L2
        ex, ey, ez = dx - k * ux, dy - k * uy, dz - k * uz
        # project twice: when d is nearly along the axis the first pass leaves rounding noise
        # along it, and a noisy rim direction would put the point off the cylinder
        k = (ex * ux + ey * uy + ez * uz) / L2
        ex, ey, ez = ex - k * ux, ey - k * uy, ez - k * uz
    else:  # capsule / sphere: the sphere around the end point
        ex, ey, ez = dx, dy, dz
    n = np.sqrt(ex * ex + ey * ey + ez * ez)
    # d along the axis: the face centre is a farthest point (and e is all rounding noise)
    if n > 1e-12 * np.sqrt(dx * dx + dy * dy + dz * dz):
        s = r / n
        px += s * ex
        py += s * ey
        pz += s * ez
    out[0], out[1], out[2] = px, py, pz


@njit(cache=True, inline="always")
def _support3(a, b, c, r, kind, dx, dy, dz, out):  # type: ignore[no-untyped-def]
    """:func:`_support` of any kind (``c`` is used by triangles only)."""
    if kind <= 1:
        _support(a, b, r, kind, dx, dy, dz, out)
        return
    if kind == 2:  # box: the corner on d's side, per axis
        px = b[0] if dx > 0.0 else a[0]
        py = b[1] if dy > 0.0 else a[1]
        pz = b[2] if dz > 0.0 else a[2]
    else:  # triangle: the vertex farthest along d
        sa = a[0] * dx + a[1] * dy + a[2] * dz
        sb = b[0] * dx + b[1] * dy + b[2] * dz
        sc = c[0] * dx + c[1] * dy + c[2] * dz
        if sa >= sb and sa >= sc:
            px, py, pz = a[0], a[1], a[2]
        elif sb >= sc:
            px, py, pz = b[0], b[1], b[2]
        else:
            px, py, pz = c[0], c[1], c[2]
    if r > 0.0:
        n = np.sqrt(dx * dx + dy * dy + dz * dz)
        if n > 0.0:
            px += r * dx / n
            py += r * dy / n
            pz += r * dz / n
    out[0], out[1], out[2] = px, py, pz


@njit(cache=True, inline="always")
def _bounding_sphere(a, b, c, r, kind, centre):  # type: ignore[no-untyped-def]
    """A sphere around the shape: its centre into ``centre (3,)``; returns its radius."""
    if kind == 3:
        for i in range(3):
            centre[i] = (a[i] + b[i] + c[i]) / 3.0
        far = 0.0
        for i in range(3):
            p = a if i == 0 else (b if i == 1 else c)
            dx, dy, dz = p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]
            far = max(far, dx * dx + dy * dy + dz * dz)
        return np.sqrt(far) + r
    # segment a-b (cylinder: sqrt((L/2)^2 + r^2) <= L/2 + r) or box diagonal a-b
    h = 0.0
    for i in range(3):
        centre[i] = 0.5 * (a[i] + b[i])
        d = 0.5 * (b[i] - a[i])
        h += d * d
    return np.sqrt(h) + r


@njit(cache=True)
def _segment_distance(a1, b1, a2, b2):  # type: ignore[no-untyped-def]
    """Distance between the segments ``a1-b1`` and ``a2-b2`` (Ericson 5.1.9, clamped)."""
    d1x, d1y, d1z = b1[0] - a1[0], b1[1] - a1[1], b1[2] - a1[2]
    d2x, d2y, d2z = b2[0] - a2[0], b2[1] - a2[1], b2[2] - a2[2]
    rx, ry, rz = a1[0] - a2[0], a1[1] - a2[1], a1[2] - a2[2]
    A = d1x * d1x + d1y * d1y + d1z * d1z
    E = d2x * d2x + d2y * d2y + d2z * d2z
    F = d2x * rx + d2y * ry + d2z * rz
    eps = 1e-18
    if eps >= A and eps >= E:
        s = t = 0.0
    elif eps >= A:
        s = 0.0
        t = min(max(F / E, 0.0), 1.0)
    else:
        C = d1x * rx + d1y * ry + d1z * rz
        if eps >= E:
            t = 0.0
            s = min(max(-C / A, 0.0), 1.0)
        else:
            B = d1x * d2x + d1y * d2y + d1z * d2z
            den = A * E - B * B
            s = min(max((B * F - C * E) / den, 0.0), 1.0) if den > eps * A * E else 0.0
            t = (B * s + F) / E
            if t < 0.0:
                t = 0.0
                s = min(max(-C / A, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((B - C) / A, 0.0), 1.0)
    x = rx + s * d1x - t * d2x
    y = ry + s * d1y - t * d2y
    z = rz + s * d1z - t * d2z
    return np.sqrt(x * x + y * y + z * z)


@njit(cache=True, inline="always")
def _dot(W, i, j):  # type: ignore[no-untyped-def]
    return W[i, 0] * W[j, 0] + W[i, 1] * W[j, 1] + W[i, 2] * W[j, 2]


@njit(cache=True, inline="always")
def _at_vertex(W, i, v, keep):  # type: ignore[no-untyped-def]
    """The closest point is vertex ``W[i]``: into v, marked in keep; returns its squared norm."""
    v[0], v[1], v[2] = W[i, 0], W[i, 1], W[i, 2]
    keep[i] = True
    return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]


@njit(cache=True, inline="always")
def _on_edge(W, i, j, t, v, keep):  # type: ignore[no-untyped-def]
    """The closest point is ``W[i] + t (W[j] - W[i])``: into v, both ends marked in keep; returns
    its squared norm."""
    for c in range(3):
        v[c] = W[i, c] + t * (W[j, c] - W[i, c])
    keep[i] = keep[j] = True
    return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]


@njit(cache=True, inline="always")
def _edge_dots(W, ia, ib, ic, i):  # type: ignore[no-untyped-def]
    """``(ab . (o - W[i]), ac . (o - W[i]))``: edges ``ab``, ``ac`` of triangle ``W[ia] W[ib] W[ic]``
    against the direction from vertex ``W[i]`` to the origin ``o`` (Ericson's ``d1`` .. ``d6``)."""
    ax, ay, az = W[ia, 0], W[ia, 1], W[ia, 2]
    abx, aby, abz = W[ib, 0] - ax, W[ib, 1] - ay, W[ib, 2] - az
    acx, acy, acz = W[ic, 0] - ax, W[ic, 1] - ay, W[ic, 2] - az
    px, py, pz = -W[i, 0], -W[i, 1], -W[i, 2]
    return abx * px + aby * py + abz * pz, acx * px + acy * py + acz * pz


@njit(cache=True)
def _closest_triangle(W, ia, ib, ic, v, keep):  # type: ignore[no-untyped-def]
    """Closest point to the origin of triangle W[ia] W[ib] W[ic]: into v; keep marks used vertices.

    Returns the squared distance.
    """
    ax, ay, az = W[ia, 0], W[ia, 1], W[ia, 2]
    abx, aby, abz = W[ib, 0] - ax, W[ib, 1] - ay, W[ib, 2] - az
    acx, acy, acz = W[ic, 0] - ax, W[ic, 1] - ay, W[ic, 2] - az
    d1, d2 = _edge_dots(W, ia, ib, ic, ia)
    keep[ia] = keep[ib] = keep[ic] = False
    if d1 <= 0.0 and d2 <= 0.0:
        return _at_vertex(W, ia, v, keep)
    d3, d4 = _edge_dots(W, ia, ib, ic, ib)
    if d3 >= 0.0 and d4 <= d3:
        return _at_vertex(W, ib, v, keep)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return _on_edge(W, ia, ib, d1 / (d1 - d3), v, keep)
    d5, d6 = _edge_dots(W, ia, ib, ic, ic)
    if d6 >= 0.0 and d5 <= d6:
        return _at_vertex(W, ic, v, keep)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return _on_edge(W, ia, ic, d2 / (d2 - d6), v, keep)
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        return _on_edge(W, ib, ic, (d4 - d3) / ((d4 - d3) + (d5 - d6)), v, keep)
    den = va + vb + vc
    if den <= 0.0:  # degenerate (collinear) triangle: fall back to its longest edge's vertices
        return _at_vertex(W, ia, v, keep)
    s = vb / den
    t = vc / den
    v[0], v[1], v[2] = ax + s * abx + t * acx, ay + s * aby + t * acy, az + s * abz + t * acz
    keep[ia] = keep[ib] = keep[ic] = True
    return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]


@njit(cache=True)
def _closest_simplex(W, n, v, keep, tmp, tkeep):  # type: ignore[no-untyped-def]
    """Closest point of conv(W[:n]) to the origin into v; keep marks the supporting vertices.

    Returns the squared distance, or -1 when the origin is inside the tetrahedron (n == 4).
    """
    for i in range(4):
        keep[i] = False
    if n == 1:
        v[0], v[1], v[2] = W[0, 0], W[0, 1], W[0, 2]
        keep[0] = True
        return _dot(W, 0, 0)
    if n == 2:
        ax, ay, az = W[0, 0], W[0, 1], W[0, 2]
        dx, dy, dz = W[1, 0] - ax, W[1, 1] - ay, W[1, 2] - az
        L2 = dx * dx + dy * dy + dz * dz
        t = 0.0 if L2 <= 0.0 else -(ax * dx + ay * dy + az * dz) / L2
        if t <= 0.0:
            keep[0] = True
            t = 0.0
        elif t >= 1.0:
            keep[1] = True
            t = 1.0
        else:
            keep[0] = keep[1] = True
        v[0], v[1], v[2] = ax + t * dx, ay + t * dy, az + t * dz
        return v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    if n == 3:
        return _closest_triangle(W, 0, 1, 2, v, keep)
    # tetrahedron: the origin inside, or the closest of the faces it is outside of
    faces = ((0, 1, 2, 3), (0, 1, 3, 2), (0, 2, 3, 1), (1, 2, 3, 0))
    best = -1.0
    outside_any = False
    # a flat tetrahedron (the new point in the plane of the triangle) has no inside: use all faces
    ex, ey, ez = W[1, 0] - W[0, 0], W[1, 1] - W[0, 1], W[1, 2] - W[0, 2]
    fx, fy, fz = W[2, 0] - W[0, 0], W[2, 1] - W[0, 1], W[2, 2] - W[0, 2]
    gx, gy, gz = W[3, 0] - W[0, 0], W[3, 1] - W[0, 1], W[3, 2] - W[0, 2]
    volume = abs(gx * (ey * fz - ez * fy) + gy * (ez * fx - ex * fz) + gz * (ex * fy - ey * fx))
    scale = max(ex * ex + ey * ey + ez * ez, fx * fx + fy * fy + fz * fz, gx * gx + gy * gy + gz * gz)
    flat = volume <= 1e-12 * scale**1.5
    for f in range(4):
        i, j, k, o = faces[f]
        # normal of face ijk, and whether the origin and vertex o are on opposite sides
        ex, ey, ez = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
        fx, fy, fz = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
        nx, ny, nz = ey * fz - ez * fy, ez * fx - ex * fz, ex * fy - ey * fx
        s_origin = -(nx * W[i, 0] + ny * W[i, 1] + nz * W[i, 2])
        s_other = nx * (W[o, 0] - W[i, 0]) + ny * (W[o, 1] - W[i, 1]) + nz * (W[o, 2] - W[i, 2])
        if flat or s_origin * s_other < 0.0:
            outside_any = True
            for q in range(4):
                tkeep[q] = False
            d2 = _closest_triangle(W, i, j, k, tmp, tkeep)
            if best < 0.0 or d2 < best:
                best = d2
                v[0], v[1], v[2] = tmp[0], tmp[1], tmp[2]
                for q in range(4):
                    keep[q] = tkeep[q]
    if not outside_any:
        return -1.0
    return best


@njit(cache=True)
def _distance(a1, b1, r1, k1, a2, b2, r2, k2, stop, W, v, p, q, tmp, keep, tkeep):  # type: ignore[no-untyped-def]
    """Distance between two segment shapes (kinds 0, 1): :func:`_distance3` without ``c``."""
    return _distance3(a1, b1, a1, r1, k1, a2, b2, a2, r2, k2, stop, W, v, p, q, tmp, keep, tkeep)


@njit(cache=True)
def _distance3(a1, b1, c1, r1, k1, a2, b2, c2, r2, k2, stop, W, v, p, q, tmp, keep, tkeep):  # type: ignore[no-untyped-def]
    """Distance between two shapes of any kind (0 when they touch or overlap), with caller's
    scratch arrays.

    Returns early with a lower bound of the distance once that bound exceeds ``stop`` (pass
    ``inf`` for the exact distance).
    """
    if k1 != 0 and k2 != 0 and (r1 > 0.0 or r2 > 0.0):
        # both are a polytope core (segment, box, triangle) grown by a ball: GJK on the cores,
        # which ends after a few steps (on the grown shapes, curved, it converges only linearly)
        d = _distance3(a1, b1, c1, 0.0, k1, a2, b2, c2, 0.0, k2, stop + r1 + r2, W, v, p, q, tmp, keep, tkeep)
        return max(d - r1 - r2, 0.0)
    if k1 <= 1 and k2 <= 1:
        # segment shapes: the capsules around them contain them, so the capsules' distance (closed
        # form) bounds theirs from below, and settles every pair farther apart than stop
        lower = _segment_distance(a1, b1, a2, b2) - r1 - r2
        if lower > stop:
            return lower
    # broad phase: spheres around the two shapes (p and q are scratch here)
    ra = _bounding_sphere(a1, b1, c1, r1, k1, p)
    rb = _bounding_sphere(a2, b2, c2, r2, k2, q)
    cx, cy, cz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
    bound = np.sqrt(cx * cx + cy * cy + cz * cz) - ra - rb
    if bound > stop:
        return bound
    # start from the difference of the centres
    v[0], v[1], v[2] = cx, cy, cz
    if v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0:
        v[0] = 1.0
    n = 0
    dist2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    for _ in range(_MAX_ITER):
        _support3(a1, b1, c1, r1, k1, -v[0], -v[1], -v[2], p)
        _support3(a2, b2, c2, r2, k2, v[0], v[1], v[2], q)
        wx, wy, wz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        vw = v[0] * wx + v[1] * wy + v[2] * wz
        if vv - vw <= TOL * TOL * vv:
            return np.sqrt(vv)  # no support point gets closer: converged
        if vw > 0.0 and vw > stop * np.sqrt(vv):
            return vw / np.sqrt(vv)  # the separating plane already proves the distance > stop
        W[n, 0], W[n, 1], W[n, 2] = wx, wy, wz
        n += 1
        dist2 = _closest_simplex(W, n, v, keep, tmp, tkeep)
        if dist2 < 0.0 or dist2 <= 1e-24:
            return 0.0
        m = 0
        for i in range(n):
            if keep[i]:
                W[m, 0], W[m, 1], W[m, 2] = W[i, 0], W[i, 1], W[i, 2]
                m += 1
        n = m
        if n == 4:
            return 0.0
    return np.sqrt(dist2)


@njit(cache=True)
def shape_distance(a1, b1, r1, k1, a2, b2, r2, k2):  # type: ignore[no-untyped-def]
    """Distance between two shapes ``(a, b, radius, kind)`` (0 when they touch or overlap)."""
    W, v, p, q, tmp, keep, tkeep = _scratch()
    return _distance(a1, b1, r1, k1, a2, b2, r2, k2, np.inf, W, v, p, q, tmp, keep, tkeep)


@njit(cache=True)
def shape_distance3(a1, b1, c1, r1, k1, a2, b2, c2, r2, k2):  # type: ignore[no-untyped-def]
    """Distance between two shapes ``(a, b, c, radius, kind)`` of any kind (0: touch or overlap)."""
    W, v, p, q, tmp, keep, tkeep = _scratch()
    return _distance3(a1, b1, c1, r1, k1, a2, b2, c2, r2, k2, np.inf, W, v, p, q, tmp, keep, tkeep)


@njit(cache=True, inline="always")
def _scratch():  # type: ignore[no-untyped-def]
    return (
        np.empty((4, 3)),
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.empty(3),
        np.zeros(4, dtype=np.bool_),
        np.zeros(4, dtype=np.bool_),
    )


@njit(cache=True)
def _pairs(A, B, radius, kind, pairs, stop, out, lo, hi):  # type: ignore[no-untyped-def]
    W, v, p, q, tmp, keep, tkeep = _scratch()
    P = pairs.shape[0]
    for t in range(lo, hi):
        b = t // P
        k = t - b * P
        i = pairs[k, 0]
        j = pairs[k, 1]
        out[b, k] = _distance(
            A[b, i],
            B[b, i],
            radius[i],
            kind[i],
            A[b, j],
            B[b, j],
            radius[j],
            kind[j],
            stop,
            W,
            v,
            p,
            q,
            tmp,
            keep,
            tkeep,
        )


@njit(cache=True)
def pair_distances(A, B, radius, kind, pairs, stop, out):  # type: ignore[no-untyped-def]
    """``out (N, P)``: distances of pairs ``pairs (P, 2)`` of shapes with end points ``A, B (N, K, 3)``.

    Where the distance exceeds ``stop`` the result may be a lower bound instead (``inf``: exact).
    """
    _pairs(A, B, radius, kind, pairs, stop, out, 0, A.shape[0] * pairs.shape[0])


@njit(cache=True, parallel=True)
def pair_distances_parallel(A, B, radius, kind, pairs, stop, out):  # type: ignore[no-untyped-def]
    """:func:`pair_distances` on all cores (for large batches)."""
    total = A.shape[0] * pairs.shape[0]
    chunks = 64
    for c in prange(chunks):
        _pairs(A, B, radius, kind, pairs, stop, out, c * total // chunks, (c + 1) * total // chunks)
