"""Kinematic skeletons: what a serial assembly is at zero configuration, built module by module.

A serial assembly's forward kinematics is the product of exponentials
``T(q) = exp([S_1] q_1) ... exp([S_n] q_n) M`` (Modern Robotics, eq. 4.14), so its world screws
``S_j`` at ``q = 0`` and its end frame ``M`` determine the map ``q -> T`` completely. A
:class:`Skeleton` holds those, the joint limits and ratings, and every mass, capsule and connector
at ``q = 0`` tagged with the number of joints above it (its *segment*: the body it moves with).
Everything the evaluation computes (IK, manipulability, gravity torques, connector loads, keep-out
distances) is a function of a skeleton, so two assemblies with equal skeletons are the same robot
for the search; :func:`signature` quantises it into a hashable key.

Skeletons are built incrementally from :class:`Piece` s (one per module and branch, in the module
frame) with the connection transform of eqs. 7-8, so the enumeration can extend and deduplicate
prefixes without building models; the tests check them against :func:`modman.build_model`.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman import se3
from modman.catalog import Catalog, ModuleSpec
from modman.catalog.geometry import Cylinder
from modman.inertia import link_mass_properties

__all__ = ["Gene", "Piece", "Skeleton", "Step", "apply_piece", "pieces_of", "signature", "skeleton_of"]

Array = NDArray[np.float64]
Gene = tuple[str, int, int]
"""One module of a serial assembly: ``(module ID, branch digit s, offset digit d)``."""

QUANTUM = 1e-8
"""Grid (m, rad, kg) on which skeletons are compared: far above rounding, far below any real size."""

_CONNECTION = np.stack([se3.connection(k * np.pi / 2.0) for k in range(4)])  # offset digits 1..4


def _ro(a: Array) -> Array:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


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
        rated: ``(k,)`` rated torques (N m; N if prismatic), as :func:`modman.statics.torque_ratings`
            reads them: the module's ``actuator`` ``rated_torque`` (Table 2), else the joint's
            effort limit, else ``inf``.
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
    node_seg: NDArray[np.int64]
    node_mass: Array
    node_com: Array
    cap_seg: NDArray[np.int64]
    cap_a: Array
    cap_b: Array
    cap_r: Array
    points: Array

    @property
    def dof(self) -> int:
        """Number of joints on the branch."""
        return len(self.screws)


def _piece(spec: ModuleSpec, s: int) -> Piece:
    b = spec.branch(s)
    root = 0 if b.parent_port is None else spec.port_link(b.parent_port)
    on_branch = dict(zip(b.joints, range(len(b.joints)), strict=True))
    seg: dict[int, int] = {}
    for link, from_link, j, _sign in spec.walk(root):
        seg[link] = 0 if from_link < 0 else seg[from_link] + (1 if j in on_branch else 0)
    props = link_mass_properties(spec)
    order = [link for link, *_ in spec.walk(root)]
    caps: list[tuple[int, tuple[float, ...], tuple[float, ...], float]] = []
    for link in order:
        for shape in spec.geometry.get(spec.links[link], ()):
            if isinstance(shape, Cylinder):
                caps.append((seg[link], shape.start, shape.end, shape.radius))
            else:
                caps.append((seg[link], shape.center_xyz, shape.center_xyz, shape.radius))
    js = [spec.joints[j] for j in b.joints]
    X_in = np.eye(4) if b.parent_port is None else spec.ports[b.parent_port].T_inv
    actuator = spec.extra.get("actuator")
    rated_torque = actuator.get("rated_torque") if isinstance(actuator, Mapping) else None
    T_out = spec.ports[b.child_port].T if b.child_port is not None else spec.end_frame().T
    inf = float("inf")
    return Piece(
        module_id=spec.id,
        branch=s,
        terminal=b.child_port is None,
        X_in=_ro(X_in),
        T_out=_ro(T_out),
        screws=_ro(np.array([sign * j.screw for j, sign in zip(js, b.signs, strict=True)]).reshape(-1, 6)),
        lower=_ro(np.array([j.limits.lower for j in js])),
        upper=_ro(np.array([j.limits.upper for j in js])),
        rated=_ro(
            np.array(
                [
                    float(rated_torque)
                    if rated_torque is not None
                    else (inf if j.limits.effort is None else j.limits.effort)
                    for j in js
                ]
            )
        ),
        joint_names=tuple(j.name for j in js),
        node_seg=np.array([seg[link] for link in order], dtype=np.int64),
        node_mass=_ro(np.array([props[link].mass for link in order])),
        node_com=_ro(np.array([props[link].com for link in order]).reshape(-1, 3)),
        cap_seg=np.array([c[0] for c in caps], dtype=np.int64),
        cap_a=_ro(np.array([c[1] for c in caps]).reshape(-1, 3)),
        cap_b=_ro(np.array([c[2] for c in caps]).reshape(-1, 3)),
        cap_r=_ro(np.array([c[3] for c in caps])),
        points=_ro(
            np.concatenate(
                [
                    np.array([props[link].com for link in order]).reshape(-1, 3),
                    np.array([c[1] for c in caps]).reshape(-1, 3),
                    np.array([c[2] for c in caps]).reshape(-1, 3),
                ]
            )
        ),
    )


@lru_cache(maxsize=64)
def pieces_of(catalog: Catalog) -> dict[tuple[str, int], Piece]:
    """Every ``(module ID, branch digit) -> Piece`` of a catalog (cached per catalog object)."""
    return {(mid, b.index): _piece(spec, b.index) for mid, spec in catalog.items() for b in spec.branches}


@dataclass(frozen=True, eq=False)
class Step:
    """One module placed in the world: its piece's data transformed by its module frame ``W``.

    ``attach`` is the ``(4, 4)`` world frame of the parent's child port it hangs from (``None``
    for the base) and ``out`` the world frame of its own child port (or tool frame);
    ``out_keys`` is ``out[:3]`` quantised on :data:`QUANTUM` (the prefix and signature keys).
    """

    gene: Gene
    seg0: int
    W: Array
    attach: Array | None
    out: Array
    screws: Array
    node_com: Array
    cap_a: Array
    cap_b: Array
    digest: bytes
    out_keys: NDArray[np.int64]


def _q(a: Array) -> NDArray[np.int64]:
    out: NDArray[np.int64] = np.rint(np.asarray(a) / QUANTUM).astype(np.int64)
    return out


@lru_cache(maxsize=1024)
def _constant_bytes(piece: Piece) -> bytes:
    """What a piece adds to a digest that no placement changes: ID, limits, masses, radii."""
    parts = [piece.lower, piece.upper, piece.rated, piece.node_mass, piece.cap_r]
    return (
        piece.module_id.encode()
        + piece.node_seg.tobytes()
        + piece.cap_seg.tobytes()
        + _q(np.concatenate(parts)).tobytes()
    )


def apply_piece(
    piece: Piece, gene: Gene, attach: Array, seg0: int, prev_digest: bytes, *, digest: bool = True
) -> Step:
    """Place ``piece`` with offset digit ``gene[2]`` on the world port frame ``attach``.

    ``W = attach @ connection(phi) @ M_pa^-1`` (eqs. 7-8); ``attach`` is the base pose for a base
    (offset digit 0). The step's digest chains the previous one with everything the step adds, in
    world coordinates, quantised on :data:`QUANTUM` (skipped, empty, without ``digest``): the
    screws and mass centres; a capsule is the same solid whichever end comes first, so it enters
    by its midpoint and ``d d^T``; a connector is rated axially and radially, so its point and
    axis matter, not its x axis. The arithmetic is one compiled call
    (:func:`modman.design.placement.place_step`).
    """
    kernel = _PLACE or _place_kernel()
    connected = gene[2] != 0
    L, c, k = len(piece.node_mass), len(piece.cap_r), len(piece.screws)
    W, out = np.empty((4, 4)), np.empty((4, 4))
    screws, pts = np.empty((k, 6)), np.empty((L + 2 * c, 3))
    keys = np.empty(6 * k + 3 * L + 9 * c + (6 if connected else 0), dtype=np.int64)
    out_keys = np.empty((3, 4), dtype=np.int64)
    conn = _CONNECTION[gene[2] - 1] if connected else _EYE4
    kernel(attach, conn, piece.X_in, piece.T_out, piece.screws, piece.points, L, c, connected,
           W, out, screws, pts, QUANTUM, keys, out_keys)  # fmt: skip
    attach_port = attach if connected else None
    node_com, cap_a, cap_b = pts[:L], pts[L : L + c], pts[L + c :]
    if not digest:
        return Step(gene, seg0, W, attach_port, out, screws, node_com, cap_a, cap_b, b"", out_keys)
    h = hashlib.blake2b(prev_digest, digest_size=16)
    h.update(_constant_bytes(piece))
    h.update(seg0.to_bytes(2, "little"))
    h.update(keys.tobytes())
    return Step(gene, seg0, W, attach_port, out, screws, node_com, cap_a, cap_b, h.digest(), out_keys)


_EYE4 = np.eye(4)
_PLACE: Any = None


def _place_kernel() -> Any:
    global _PLACE
    from modman.design.placement import place_step

    _PLACE = place_step
    return _PLACE


def state_key(step: Step) -> bytes:
    """Key of a prefix: equal keys give identical sets of completions (same digest, same port)."""
    return step.digest + step.out_keys.tobytes()


def signature(steps: tuple[Step, ...], *, position_only: bool = False) -> bytes:
    """Hashable key of a complete assembly: equal keys mean identical skeletons.

    With ``position_only`` the tool frame's orientation is left out (a task of position-only
    goals cannot tell tool frames that differ only by a rotation about the tool point).
    """
    end = steps[-1].out_keys
    return steps[-1].digest + (end[:, 3] if position_only else end).tobytes()


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A serial assembly at zero configuration, in world coordinates.

    Attributes:
        genes: The modules, base first, as ``(ID, branch, offset)``.
        screws: ``(n, 6)`` world screws ``(w, v)`` at ``q = 0`` (model joint order).
        M: ``(4, 4)`` tool frame at ``q = 0``.
        lower, upper, rated: ``(n,)`` joint limits and rated torques (see :class:`Piece`).
        node_seg, node_mass, node_com: link elements: segment, mass ``(L,)``, centre ``(L, 3)``.
        cap_seg, cap_a, cap_b, cap_r: capsules of every link element, end points ``(c, 3)``.
        conn_seg, conn_T: connectors: segment ``(m,)`` and world frame ``(m, 4, 4)`` at ``q = 0``
            (z along the connector axis, parent side).
        conn_node: ``(m,)`` the first link element beyond each connector: it carries that one
            and every later one (and the payload).
        base_nodes: Number of leading link elements that belong to the base module.
        base_caps: Number of leading capsules that belong to the base module.
    """

    genes: tuple[Gene, ...]
    screws: Array
    M: Array
    lower: Array
    upper: Array
    rated: Array
    node_seg: NDArray[np.int64]
    node_mass: Array
    node_com: Array
    cap_seg: NDArray[np.int64]
    cap_a: Array
    cap_b: Array
    cap_r: Array
    conn_seg: NDArray[np.int64]
    conn_T: Array
    conn_node: NDArray[np.int64]
    base_nodes: int
    base_caps: int

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.screws)

    @property
    def mass(self) -> float:
        """Total mass of the modules (kg)."""
        return float(self.node_mass.sum())

    @property
    def codes(self) -> str:
        """Connection codes, e.g. ``00010-21114-00101``."""
        return "-".join(f"{m}{s}{d}" for m, s, d in self.genes)


def build_steps(
    genes: tuple[Gene, ...], catalog: Catalog, T_world_base: Array, *, digest: bool = True
) -> tuple[Step, ...]:
    """The steps of a serial assembly given by its genes (base first); ``digest=False`` skips
    the signature digests (an evaluation does not need them)."""
    pieces = pieces_of(catalog)
    steps: list[Step] = []
    attach: Array = T_world_base
    seg0, prev = 0, b""
    for gene in genes:
        piece = pieces[(gene[0], gene[1])]
        step = apply_piece(piece, gene, attach, seg0, prev, digest=digest)
        steps.append(step)
        attach, seg0, prev = step.out, seg0 + piece.dof, step.digest
    return tuple(steps)


def skeleton_of(steps: tuple[Step, ...], catalog: Catalog) -> Skeleton:
    """Gather the steps of a complete assembly into a :class:`Skeleton`."""
    pieces = pieces_of(catalog)
    ps = [pieces[(s.gene[0], s.gene[1])] for s in steps]

    def cat(arrs: list[Array], width: int | None = None) -> Array:
        if not arrs:
            return np.zeros((0,) if width is None else (0, width))
        return _ro(np.concatenate(arrs))

    first_node = np.cumsum([0] + [len(p.node_mass) for p in ps])
    conns = [(s.seg0, s.attach, first_node[i]) for i, s in enumerate(steps) if s.attach is not None]
    return Skeleton(
        genes=tuple(s.gene for s in steps),
        screws=cat([s.screws for s in steps], 6),
        M=_ro(steps[-1].out),
        lower=cat([p.lower for p in ps]),
        upper=cat([p.upper for p in ps]),
        rated=cat([p.rated for p in ps]),
        node_seg=np.concatenate([p.node_seg + s.seg0 for p, s in zip(ps, steps, strict=True)]),
        node_mass=cat([p.node_mass for p in ps]),
        node_com=cat([s.node_com for s in steps], 3),
        cap_seg=np.concatenate([p.cap_seg + s.seg0 for p, s in zip(ps, steps, strict=True)]),
        cap_a=cat([s.cap_a for s in steps], 3),
        cap_b=cat([s.cap_b for s in steps], 3),
        cap_r=cat([p.cap_r for p in ps]),
        conn_seg=np.array([c[0] for c in conns], dtype=np.int64),
        conn_T=_ro(np.array([c[1] for c in conns]).reshape(-1, 4, 4)),
        conn_node=np.array([c[2] for c in conns], dtype=np.int64),
        base_nodes=len(ps[0].node_mass),
        base_caps=len(ps[0].cap_r),
    )
