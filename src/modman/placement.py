"""Placement: where a module sits once it is mounted, written once for the model and the search.

A module mounted with offset digit ``d`` on a parent port ``A`` (a frame in the world or in the
parent module) has its frame at ``W = A @ T_off(phi_d) @ M_pa^-1`` (eqs. 7-8), ``phi_d = (d - 1)
90 deg`` (our reading of the paper's offset digits 1..4, see README); a root module sits at ``A``
itself. :func:`mount` is that product, on the one offset table :data:`CONNECTIONS` (indexed by the
offset digit, row 0 the identity of a root). :func:`axis_frames` completes a joint axis to the
z-aligned frame the compiled kernels use. Both are compiled, so the kernels of the assembly search
call the same routine as :func:`modman.build_model`.

The search places the same catalog data many times, so each ``(module, branch)`` is prepared once
as a :class:`Piece` (its screws, limits, ratings, link masses, centres of mass and collision
capsules in its module frame) and every piece of a catalog is packed into padded arrays
(:func:`packed`) for the batch kernels: :func:`place_step` places one piece (the enumeration) and
:func:`place_batch` a padded batch of serial assemblies into padded joint trees (the evaluation).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modman import se3
from modman.catalog import Catalog, ModuleSpec, joint_rating
from modman.catalog.geometry import Cylinder
from modman.inertia import link_mass_properties
from modman.typing import Array, IntArray

__all__ = [
    "CONNECTIONS",
    "Bodies",
    "Gene",
    "Packed",
    "Piece",
    "axis_frames",
    "bodies_of",
    "gene_arrays",
    "matmul4",
    "module_frame",
    "mount",
    "packed",
    "pieces_of",
    "place_batch",
    "place_step",
    "rated_torques",
]

Gene = tuple[str, int, int]
"""One module of a serial assembly: ``(module ID, branch digit s, offset digit d)``."""


def _ro(a: object, dtype: type = np.float64) -> Any:
    out: NDArray[Any] = np.ascontiguousarray(a, dtype=dtype)
    out.setflags(write=False)
    return out


CONNECTIONS = _ro(np.stack([np.eye(4)] + [se3.connection((d - 1) * np.pi / 2.0) for d in (1, 2, 3, 4)]))
"""``(5, 4, 4)``: row ``d`` is ``T_off`` of offset digit ``d = 1..4``; row 0 (a root) the identity."""


@njit(cache=True, boundscheck=False)
def mount(attach: Array, conn: Array, d: int, X_in: Array, W: Array) -> None:  # pragma: no cover - compiled
    """``W = attach @ conn[d] @ X_in`` (eqs. 7-8), ``W = attach`` for a root (``d == 0``).

    ``conn`` is :data:`CONNECTIONS` (passed in: a compiled global would be frozen into the cache).
    """
    if d == 0:
        for i in range(4):  # element by element: a slice assignment pulls in numba's error-message code
            for j in range(4):  # (about 3 s more to compile in every cold process)
                W[i, j] = attach[i, j]
        return
    C = conn[d]
    for i in range(4):  # row by row: (attach @ C) @ X_in, without a temporary matrix
        t0 = attach[i, 0] * C[0, 0] + attach[i, 1] * C[1, 0] + attach[i, 2] * C[2, 0] + attach[i, 3] * C[3, 0]
        t1 = attach[i, 0] * C[0, 1] + attach[i, 1] * C[1, 1] + attach[i, 2] * C[2, 1] + attach[i, 3] * C[3, 1]
        t2 = attach[i, 0] * C[0, 2] + attach[i, 1] * C[1, 2] + attach[i, 2] * C[2, 2] + attach[i, 3] * C[3, 2]
        t3 = attach[i, 0] * C[0, 3] + attach[i, 1] * C[1, 3] + attach[i, 2] * C[2, 3] + attach[i, 3] * C[3, 3]
        for j in range(4):
            W[i, j] = t0 * X_in[0, j] + t1 * X_in[1, j] + t2 * X_in[2, j] + t3 * X_in[3, j]


def module_frame(attach: Array, d: int, X_in: Array) -> Array:
    """``(4, 4)`` frame of a module mounted with offset digit ``d`` on port frame ``attach`` whose
    own port frame is ``X_in^-1`` (see :func:`mount`)."""
    W = np.empty((4, 4))
    mount(np.ascontiguousarray(attach, dtype=np.float64), CONNECTIONS, int(d), np.ascontiguousarray(X_in), W)
    return W


@njit(cache=True, boundscheck=False)
def axis_frame(s: Array, F: Array) -> bool:  # pragma: no cover - compiled
    """Fill ``F (4, 4)``: z along screw ``s (6,)``'s axis, origin the axis point closest to the
    origin (a prismatic joint's: the origin); True if revolute. Then ``exp([s] t) = F Z(t) F^-1``.
    The rotation follows :func:`modman.so3.complete_z`'s rule, written out for the kernels."""
    wx, wy, wz, vx, vy, vz = s[0], s[1], s[2], s[3], s[4], s[5]
    rev = wx * wx + wy * wy + wz * wz > 1e-24
    zx, zy, zz = (wx, wy, wz) if rev else (vx, vy, vz)
    nz = np.sqrt(zx * zx + zy * zy + zz * zz)
    zx, zy, zz = zx / nz, zy / nz, zz / nz
    # x: the world x (or y, when z is close to x) made orthogonal to z
    ax, ay, az = (1.0, 0.0, 0.0) if abs(zx) < 0.9 else (0.0, 1.0, 0.0)
    d = ax * zx + ay * zy + az * zz
    xx, xy, xz = ax - d * zx, ay - d * zy, az - d * zz
    nx = np.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / nx, xy / nx, xz / nx
    F[0, 0], F[1, 0], F[2, 0] = xx, xy, xz
    F[0, 1], F[1, 1], F[2, 1] = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    F[0, 2], F[1, 2], F[2, 2] = zx, zy, zz
    if rev:
        F[0, 3], F[1, 3], F[2, 3] = wy * vz - wz * vy, wz * vx - wx * vz, wx * vy - wy * vx
    else:
        F[0, 3], F[1, 3], F[2, 3] = 0.0, 0.0, 0.0
    F[3, 0], F[3, 1], F[3, 2], F[3, 3] = 0.0, 0.0, 0.0, 1.0
    return rev


@njit(cache=True, boundscheck=False)
def _axis_frames(S: Array, out: Array) -> None:  # pragma: no cover - compiled
    for k in range(S.shape[0]):
        axis_frame(S[k], out[k])


def axis_frames(S: Array) -> Array:
    """Frames ``G (k, 4, 4)`` with z along each screw axis of unit screws ``S (k, 6)`` and origin on
    it (:func:`axis_frame`): ``exp([S] t) = G Z(t) G^-1`` with ``Z`` a rotation about (or a
    translation along) z."""
    S = np.array(S, dtype=np.float64, order="C").reshape(-1, 6)  # a writable copy: one specialisation
    out = np.empty((len(S), 4, 4))
    _axis_frames(S, out)
    return out


def rated_torques(spec: ModuleSpec, joints: Sequence[int]) -> Array:
    """Rated torque (N m; N if prismatic) of each of ``spec``'s joints, by the catalog's one rating
    rule (:func:`modman.catalog.joint_rating`: Table 2, else the effort limit, else ``inf``)."""
    return np.array([joint_rating(spec, j).rated_torque for j in joints], dtype=np.float64)


@dataclass(frozen=True, eq=False)
class Bodies:
    """Link elements as rigid bodies: a module's, in its module frame (every link frame at
    ``q = 0``, :func:`bodies_of`), or a model's, each in its link frame (``Model.bodies``).

    Attributes:
        mass: ``(L,)`` estimated mass of each link element (:func:`modman.inertia.link_mass_properties`),
            in ``spec.links`` order (a model: link order).
        com: ``(L, 3)`` their centres of mass.
        cap_link: ``(c,)`` the link element each collision capsule belongs to, in link order (a
            model: then the catalog's order).
        cap_a, cap_b: ``(c, 3)`` capsule end points (a catalog cylinder's ends; a sphere's centre
            twice).
        cap_r: ``(c,)`` radii.
        cap_sphere: ``(c,)`` True for a sphere.
    """

    mass: Array
    com: Array
    cap_link: IntArray
    cap_a: Array
    cap_b: Array
    cap_r: Array
    cap_sphere: NDArray[np.bool_]


def _bodies(spec: ModuleSpec) -> Bodies:
    props = link_mass_properties(spec)
    caps: list[tuple[int, tuple[float, ...], tuple[float, ...], float, bool]] = []
    for link, name in enumerate(spec.links):
        for shape in spec.geometry.get(name, ()):
            if isinstance(shape, Cylinder):
                caps.append((link, shape.start, shape.end, shape.radius, False))
            else:
                caps.append((link, shape.center_xyz, shape.center_xyz, shape.radius, True))
    return Bodies(
        mass=_ro([p.mass for p in props]),
        com=_ro(np.array([p.com for p in props]).reshape(-1, 3)),
        cap_link=_ro([c[0] for c in caps], np.int64),
        cap_a=_ro(np.array([c[1] for c in caps]).reshape(-1, 3)),
        cap_b=_ro(np.array([c[2] for c in caps]).reshape(-1, 3)),
        cap_r=_ro([c[3] for c in caps]),
        cap_sphere=_ro([c[4] for c in caps], np.bool_),
    )


@lru_cache(maxsize=64)
def bodies_of(catalog: Catalog) -> dict[str, Bodies]:
    """Every module's :class:`Bodies` (cached per catalog object): the one reading of the catalog's
    link masses and collision shapes for the model and the search."""
    return {mid: _bodies(spec) for mid, spec in catalog.items()}


@dataclass(frozen=True, eq=False)
class Piece:
    """A module used in one branch, in its module frame at zero configuration.

    Attributes:
        module_id: Catalog ID.
        branch: Branch digit ``s``.
        terminal: True for a chain-ending (single-port) module.
        X_in: ``(4, 4)`` inverse of the parent-port frame (identity for a base).
        T_out: ``(4, 4)`` child-port frame, or the tool frame of a terminal module.
        screws: ``(k, 6)`` signed branch screws in path order (model joint order).
        lower, upper: ``(k,)`` joint limits.
        rated: ``(k,)`` rated torques (:func:`rated_torques`).
        joint_names: ``(k,)`` the module's names of the branch joints.
        node_seg: ``(L,)`` branch joints crossed to reach each link element.
        node_mass: ``(L,)`` estimated link masses; ``node_com``: ``(L, 3)`` their centres of mass.
        cap_seg: ``(c,)``; ``cap_a``, ``cap_b``: ``(c, 3)`` capsule end points; ``cap_r``: ``(c,)``.
        points: ``(L + 2c, 3)`` ``node_com``, ``cap_a``, ``cap_b`` stacked (placed in one product).
    """

    module_id: str
    branch: int
    terminal: bool
    X_in: Array
    T_out: Array
    screws: Array
    lower: Array
    upper: Array
    rated: Array
    joint_names: tuple[str, ...]
    node_seg: IntArray
    node_mass: Array
    node_com: Array
    cap_seg: IntArray
    cap_a: Array
    cap_b: Array
    cap_r: Array
    points: Array

    @property
    def dof(self) -> int:
        """Number of joints on the branch."""
        return len(self.screws)


def _piece(spec: ModuleSpec, s: int, bodies: Bodies) -> Piece:
    b = spec.branch(s)
    root = 0 if b.parent_port is None else spec.port_link(b.parent_port)
    on_branch = dict(zip(b.joints, range(len(b.joints)), strict=True))
    seg: dict[int, int] = {}
    for link, from_link, j, _sign in spec.walk(root):
        seg[link] = 0 if from_link < 0 else seg[from_link] + (1 if j in on_branch else 0)
    order = [link for link, *_ in spec.walk(root)]
    # capsules in walk order, each link's in catalog order
    caps = np.array([c for link in order for c in np.flatnonzero(bodies.cap_link == link)], dtype=np.int64)
    js = [spec.joints[j] for j in b.joints]
    X_in = np.eye(4) if b.parent_port is None else spec.ports[b.parent_port].T_inv
    T_out = spec.ports[b.child_port].T if b.child_port is not None else spec.end_frame().T
    com = bodies.com[order].reshape(-1, 3)
    cap_a, cap_b = bodies.cap_a[caps].reshape(-1, 3), bodies.cap_b[caps].reshape(-1, 3)
    return Piece(
        module_id=spec.id,
        branch=s,
        terminal=b.child_port is None,
        X_in=_ro(X_in),
        T_out=_ro(T_out),
        screws=_ro(np.array([sign * j.screw for j, sign in zip(js, b.signs, strict=True)]).reshape(-1, 6)),
        lower=_ro(np.array([j.limits.lower for j in js])),
        upper=_ro(np.array([j.limits.upper for j in js])),
        rated=_ro(rated_torques(spec, b.joints)),
        joint_names=tuple(j.name for j in js),
        node_seg=_ro([seg[link] for link in order], np.int64),
        node_mass=_ro(bodies.mass[order]),
        node_com=_ro(com),
        cap_seg=_ro([seg[int(bodies.cap_link[c])] for c in caps], np.int64),
        cap_a=_ro(cap_a),
        cap_b=_ro(cap_b),
        cap_r=_ro(bodies.cap_r[caps]),
        points=_ro(np.concatenate([com, cap_a, cap_b])),
    )


@lru_cache(maxsize=64)
def pieces_of(catalog: Catalog) -> dict[tuple[str, int], Piece]:
    """Every ``(module ID, branch digit) -> Piece`` of a catalog (cached per catalog object)."""
    bodies = bodies_of(catalog)
    out = {}
    for mid, spec in catalog.items():
        for b in spec.branches:
            out[(mid, b.index)] = _piece(spec, b.index, bodies[mid])
    return out


@dataclass(frozen=True, eq=False)
class Packed:
    """Every piece of a catalog as padded read-only arrays, for the batch kernels.

    Piece ``p`` (``index[(module ID, branch)]``) has ``nj[p]`` joints, ``nn[p]`` link elements and
    ``nc[p]`` capsules; rows beyond those are padding (zeros, ``inf`` ratings). Shapes per piece.
    """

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
    points: Array  # (P, L + 2 Cp, 3): the first nn + 2 nc rows are the piece's points


@lru_cache(maxsize=16)
def packed(catalog: Catalog) -> Packed:
    """The packed pieces of a catalog (cached per catalog object)."""
    pieces = pieces_of(catalog)
    keys = sorted(pieces)
    P = len(keys)
    K = max(1, max(p.dof for p in pieces.values()))
    L = max(1, max(len(p.node_mass) for p in pieces.values()))
    Cp = max(1, max(len(p.cap_r) for p in pieces.values()))
    arrays: dict[str, NDArray[np.float64] | IntArray] = {
        "X_in": np.zeros((P, 4, 4)),
        "T_out": np.zeros((P, 4, 4)),
        "nj": np.zeros(P, dtype=np.int64),
        "screws": np.zeros((P, K, 6)),
        "lower": np.zeros((P, K)),
        "upper": np.zeros((P, K)),
        "stroke": np.zeros((P, K)),
        "rated": np.full((P, K), np.inf),
        "nn": np.zeros(P, dtype=np.int64),
        "node_seg": np.zeros((P, L), dtype=np.int64),
        "node_mass": np.zeros((P, L)),
        "node_com": np.zeros((P, L, 3)),
        "nc": np.zeros(P, dtype=np.int64),
        "cap_seg": np.zeros((P, Cp), dtype=np.int64),
        "cap_a": np.zeros((P, Cp, 3)),
        "cap_b": np.zeros((P, Cp, 3)),
        "cap_r": np.zeros((P, Cp)),
        "points": np.zeros((P, L + 2 * Cp, 3)),
    }
    a = arrays
    for i, key in enumerate(keys):
        p = pieces[key]
        k, n, c = p.dof, len(p.node_mass), len(p.cap_r)
        a["X_in"][i], a["T_out"][i], a["nj"][i], a["nn"][i], a["nc"][i] = p.X_in, p.T_out, k, n, c
        a["screws"][i, :k], a["lower"][i, :k], a["upper"][i, :k] = p.screws, p.lower, p.upper
        a["rated"][i, :k] = p.rated
        prismatic = np.abs(p.screws[:, :3]).sum(axis=1) == 0.0
        a["stroke"][i, :k] = np.where(prismatic, np.maximum(np.abs(p.lower), np.abs(p.upper)), 0.0)
        a["node_seg"][i, :n], a["node_mass"][i, :n] = p.node_seg, p.node_mass
        a["node_com"][i, :n] = p.node_com
        a["cap_seg"][i, :c], a["cap_a"][i, :c], a["cap_b"][i, :c], a["cap_r"][i, :c] = (
            p.cap_seg,
            p.cap_a,
            p.cap_b,
            p.cap_r,
        )
        a["points"][i, : n + 2 * c] = p.points
    for v in arrays.values():
        v.setflags(write=False)
    return Packed(index={k: i for i, k in enumerate(keys)}, **arrays)  # type: ignore[arg-type]


def gene_arrays(genes: Sequence[tuple[Gene, ...]], pk: Packed) -> tuple[IntArray, IntArray, IntArray]:
    """``piece (B, W)``, ``offset (B, W)`` and ``length (B,)`` of a batch of serial assemblies."""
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


@njit(cache=True, boundscheck=False)
def matmul4(A: Array, B: Array, out: Array) -> None:  # pragma: no cover - compiled
    """``out = A @ B`` for ``(4, 4)`` arrays, in compiled code."""
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += A[i, k] * B[k, j]
            out[i, j] = s


@njit(cache=True, boundscheck=False)
def _rigid_inverse(T: Array, out: Array) -> None:  # pragma: no cover - compiled
    for i in range(3):
        for j in range(3):
            out[i, j] = T[j, i]
        out[i, 3] = -(T[0, i] * T[0, 3] + T[1, i] * T[1, 3] + T[2, i] * T[2, 3])
        out[3, i] = 0.0
    out[3, 3] = 1.0


@njit(cache=True, boundscheck=False)
def place_piece(
    attach: Array,
    conn: Array,
    d: int,
    X_in: Array,
    T_out: Array,
    screws: Array,
    points: Array,
    W: Array,
    out: Array,
    world_screws: Array,
    world_points: Array,
) -> None:  # pragma: no cover - compiled
    """Place one piece on port frame ``attach`` with offset digit ``d``: its frame ``W``
    (:func:`mount`), its child port (or tool) frame ``out = W @ T_out``, its screws ``(k, 6)`` and
    points ``(m, 3)`` (centres of mass, capsule ends) moved into the world. Every placement of the
    search is this call."""
    mount(attach, conn, d, X_in, W)
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += W[i, k] * T_out[k, j]
            out[i, j] = s
    tx, ty, tz = W[0, 3], W[1, 3], W[2, 3]
    for j in range(screws.shape[0]):
        o = world_screws[j]
        for r in range(3):
            o[r] = W[r, 0] * screws[j, 0] + W[r, 1] * screws[j, 1] + W[r, 2] * screws[j, 2]
            o[3 + r] = W[r, 0] * screws[j, 3] + W[r, 1] * screws[j, 4] + W[r, 2] * screws[j, 5]
        # v += t x w
        o[3] += ty * o[2] - tz * o[1]
        o[4] += tz * o[0] - tx * o[2]
        o[5] += tx * o[1] - ty * o[0]
    for p in range(points.shape[0]):
        for r in range(3):
            world_points[p, r] = (
                W[r, 0] * points[p, 0] + W[r, 1] * points[p, 1] + W[r, 2] * points[p, 2] + W[r, 3]
            )


@njit(cache=True, boundscheck=False)
def place_step(
    attach: Array,
    conn: Array,
    d: int,
    X_in: Array,
    T_out: Array,
    screws: Array,
    points: Array,
    n_nodes: int,
    n_caps: int,
    W: Array,
    out: Array,
    world_screws: Array,
    world_points: Array,
    quantum: float,
    keys: IntArray,
    out_keys: IntArray,
) -> None:  # pragma: no cover - compiled; every enumeration test runs it
    """Place one piece (the enumeration's step): fill ``W`` (:func:`mount`; ``d == 0``: a base),
    ``out = W @ T_out``, the screws ``(k, 6)`` and points ``(L + 2c, 3)`` in the world, and the
    digest's numbers ``keys`` quantised on ``quantum`` (``rint(x / quantum)``): screws, mass
    centres, capsule midpoint sums ``a + b``, the six products of ``d = b - a`` (``d d^T``, upper
    triangle), then (``d != 0``) the port's z axis and origin; ``out_keys (3, 4)``: ``out[:3]``
    quantised the same way."""
    floats = np.empty(keys.shape[0])
    connected = d != 0
    place_piece(attach, conn, d, X_in, T_out, screws, points, W, out, world_screws, world_points)
    f = 0
    for j in range(screws.shape[0]):
        for r in range(6):
            floats[f] = world_screws[j, r]
            f += 1
    for p in range(n_nodes):
        for r in range(3):
            floats[f] = world_points[p, r]
            f += 1
    for c in range(n_caps):
        a = world_points[n_nodes + c]
        b = world_points[n_nodes + n_caps + c]
        for r in range(3):
            floats[f] = a[r] + b[r]
            f += 1
    for c in range(n_caps):
        a = world_points[n_nodes + c]
        b = world_points[n_nodes + n_caps + c]
        d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        floats[f], floats[f + 1], floats[f + 2] = d0 * d0, d0 * d1, d0 * d2
        floats[f + 3], floats[f + 4], floats[f + 5] = d1 * d1, d1 * d2, d2 * d2
        f += 6
    if connected:
        for r in range(3):
            floats[f] = attach[r, 2]
            floats[f + 1] = attach[r, 3]
            f += 2
    for i in range(keys.shape[0]):
        keys[i] = np.int64(np.rint(floats[i] / quantum))
    for i in range(3):
        for j in range(4):
            out_keys[i, j] = np.int64(np.rint(out[i, j] / quantum))


@njit(cache=True, boundscheck=False)
def place_batch(
    piece: IntArray,
    offset: IntArray,
    length: IntArray,
    base: Array,
    conn: Array,
    X_in: Array,
    T_out: Array,
    nj: IntArray,
    screws: Array,
    lower: Array,
    upper: Array,
    rated: Array,
    nn: IntArray,
    node_seg: IntArray,
    node_mass: Array,
    nc: IntArray,
    points: Array,
    cap_seg: IntArray,
    cap_r: Array,
    o_counts: IntArray,
    o_screws: Array,
    o_M: Array,
    o_limits: Array,
    o_node_seg: IntArray,
    o_node_mass: Array,
    o_node_com: Array,
    o_cap_seg: IntArray,
    o_cap_a: Array,
    o_cap_b: Array,
    o_cap_r: Array,
    o_conn_seg: IntArray,
    o_conn_node: IntArray,
    o_conn_T: Array,
    o_idx: IntArray,
    o_Cs: Array,
    o_seg_C: Array,
    o_joint: Array,
) -> None:  # pragma: no cover - compiled; the tests compare it with build_model
    """Place a padded batch of serial assemblies (``piece``, ``offset (B, W)``, ``length (B,)``
    from :func:`gene_arrays`, on ``base``) into padded arrays, entry ``b`` in its first rows:
    world screws, limits and ratings, link masses and placed centres of mass, placed capsules,
    the connectors' frames (``o_conn_T``, the port a module with ``d != 0`` mounts on), counts
    ``(joints, link elements, capsules, connectors, base elements, base capsules)``, and its
    joint tree packed as :class:`modman.model.JointTree` packs it for the kernels (``o_idx``
    ``[parent | prismatic | ee_parent]``, ``o_Cs`` ``[C | C_ee]`` with ``C_0 = F_0``,
    ``C_j = F_{j-1}^-1 F_j``, ``C_ee = F_{n-1}^-1 M``), ``o_seg_C`` (``F_{s-1}^-1``, the constant
    that turns a segment's moved frame into its motion from ``q = 0``) and ``o_joint`` (the IK's
    joint table: lower, upper, rest 0, revolute flag)."""
    Wm = np.empty((4, 4))
    attach = np.empty((4, 4))
    nxt = np.empty((4, 4))
    pts = np.empty((points.shape[1], 3))
    N = o_screws.shape[1]
    F = np.empty((N, 4, 4))
    Fi = np.empty((N, 4, 4))
    C = np.empty((4, 4))
    for b in range(piece.shape[0]):
        attach[:, :] = base
        dof = nodes = caps = conns = 0
        for m in range(length[b]):
            p = piece[b, m]
            d = offset[b, m]
            k, L, c = nj[p], nn[p], nc[p]
            place_piece(attach, conn, d, X_in[p], T_out[p], screws[p, :k], points[p, : L + 2 * c],
                        Wm, nxt, o_screws[b, dof : dof + k], pts[: L + 2 * c])  # fmt: skip
            if d != 0:
                o_conn_seg[b, conns] = dof
                o_conn_node[b, conns] = nodes
                o_conn_T[b, conns] = attach
                conns += 1
            for i in range(k):
                o_limits[b, 0, dof + i] = lower[p, i]
                o_limits[b, 1, dof + i] = upper[p, i]
                o_limits[b, 2, dof + i] = rated[p, i]
            for i in range(L):
                o_node_seg[b, nodes + i] = dof + node_seg[p, i]
                o_node_mass[b, nodes + i] = node_mass[p, i]
                o_node_com[b, nodes + i] = pts[i]
            for i in range(c):
                o_cap_seg[b, caps + i] = dof + cap_seg[p, i]
                o_cap_r[b, caps + i] = cap_r[p, i]
                o_cap_a[b, caps + i] = pts[L + i]
                o_cap_b[b, caps + i] = pts[L + c + i]
            if m == 0:
                o_counts[b, 4] = nn[p]
                o_counts[b, 5] = nc[p]
            dof += nj[p]
            nodes += nn[p]
            caps += nc[p]
            attach[:, :] = nxt
        o_M[b] = attach
        o_counts[b, 0], o_counts[b, 1], o_counts[b, 2], o_counts[b, 3] = dof, nodes, caps, conns
        # the packed joint tree: C_0 = F_0, C_j = F_{j-1}^-1 F_j, C_ee = F_{n-1}^-1 M
        n = dof
        for j in range(n):
            rev = axis_frame(o_screws[b, j], F[j])
            _rigid_inverse(F[j], Fi[j])
            o_idx[b, j] = j - 1
            o_idx[b, n + j] = 0 if rev else 1
            o_joint[b, j] = o_limits[b, 0, j]
            o_joint[b, n + j] = o_limits[b, 1, j]
            o_joint[b, 2 * n + j] = 0.0
            o_joint[b, 3 * n + j] = 1.0 if rev else 0.0
        o_idx[b, 2 * n] = n - 1
        for j in range(n + 1):
            if n == 0:
                C[:, :] = attach
            elif j == 0:
                C[:, :] = F[0]
            elif j < n:
                matmul4(Fi[j - 1], F[j], C)
            else:
                matmul4(Fi[n - 1], attach, C)
            for r in range(4):
                for c in range(4):
                    o_Cs[b, j, 4 * r + c] = C[r, c]
                    if j == 0:
                        o_seg_C[b, 0, 4 * r + c] = 1.0 if r == c else 0.0
                    else:
                        o_seg_C[b, j, 4 * r + c] = Fi[j - 1, r, c]
