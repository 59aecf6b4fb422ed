"""Every serial assembly an inventory allows, with assemblies of identical kinematics counted once.

A serial assembly is a base, any sequence of the inventory's link and joint modules, each in any
of its branches (both mounting directions, or any port pair of a torso) and any of the four
offsets, and one end effector; at most ``max_modules`` modules in all.

Symmetry pruning is exact: two assemblies are merged only when their :class:`Skeleton` s are equal
(same world screws and tool frame at zero, hence the same map ``q -> T`` by the product of
exponentials; the same joint limits and ratings; the same masses, capsules and connector axes per
body; the same modules in the same order). Prefixes are merged the same way, together with the
port frame they end on, which makes every completion of them equal as well: a link tube turned by
90 degrees with the next module turned back, or mounted the other way round, is one assembly.
Offsets that a roll joint could absorb are *not* merged: they move that joint's range.

**Orderly enumeration.** Each distinct assembly is emitted once, by deciding locally that it is
the canonical (smallest-code) member of its class, with no global set of classes. Two assemblies
are one robot when every
module step adds the same placed data (:func:`modman.placement.place_step`'s quantised keys, and
the piece's constant data: ID, limits, ratings, masses, radii), which is what the enumeration's
step digests chain; prefixes are one state when, in addition, they end on the same port frame;
complete assemblies are one class when they end on the same tool frame (its position only, for
position-only goals).

**Canonical test (orderly generation).** A depth-first walk visits prefixes in code order. Along
the current prefix ``P = g_1 .. g_i`` it keeps the set ``A_i`` of *every* raw prefix with the
same step keys as ``P`` (module by module: ``A_i = {a + g' : a in A_{i-1}, g' a branch/offset of
P's i-th module, keys(g' placed on a's port) == keys(g_i placed on P's port)}``), each with its
port frame and whether it is smaller than ``P`` (decided at its first differing gene). Then

- ``P`` is extended only if no smaller member of ``A_i`` ends on ``P``'s port frame: otherwise that
  smaller prefix has exactly ``P``'s completions, each smaller, so no completion of ``P`` is
  canonical (and every minimal prefix of a state is an extension of a minimal prefix, so the walk
  visits exactly one prefix per state, as the breadth-first merge did);
- a complete ``P`` is emitted iff no smaller member of ``A_i`` ends on the same tool frame, with
  multiplicity the number of members that do (its class: all of them are raw assemblies).

The members' placements of one module are shared by its siblings (one table per depth and module),
and a step's keys are compared by two independent 64-bit hashes (128 bits, as the breadth-first
enumeration's 16-byte digests). The walk keeps its whole state in arrays, so it stops when its
output batch is full and resumes where it stopped (:class:`Walk`): enumerate and evaluate stream in
one worker, and a subtree (a prefix, :func:`prefixes`) is a unit of work that any worker can take.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modman.catalog import Catalog
from modman.design.errors import DesignError
from modman.design.skeleton import QUANTUM, build_steps, constant_bytes, signature
from modman.placement import CONNECTIONS, Gene, Packed, packed, pieces_of, place_step
from modman.typing import Array, IntArray
from modman.validate import frozen

__all__ = [
    "Candidate",
    "Enumeration",
    "Space",
    "Walk",
    "codes_of",
    "count_raw",
    "enumerate_assemblies",
    "enumerate_raw",
    "genes_of_choices",
    "moves",
    "prefixes",
    "space_of",
    "walk",
]

OFFSETS = (1, 2, 3, 4)


@dataclass(frozen=True, eq=False)
class Candidate:
    """A distinct assembly of the search.

    Attributes:
        genes: The representative's modules ``(ID, branch, offset)``, base first: the smallest
            code of its class of identical skeletons.
        multiplicity: How many raw assemblies (codes) it stands for.
        key: Its signature (empty when not computed).
    """

    genes: tuple[Gene, ...]
    multiplicity: int = 1
    key: bytes = b""

    @property
    def codes(self) -> str:
        """Connection codes of the representative."""
        return codes_of(self.genes)

    @property
    def modules(self) -> int:
        """Number of modules."""
        return len(self.genes)


def codes_of(genes: tuple[Gene, ...]) -> str:
    """Connection codes of a serial assembly given by its genes."""
    return "-".join(f"{m}{s}{d}" for m, s, d in genes)


@dataclass(frozen=True)
class Enumeration:
    """Result of :func:`enumerate_assemblies`.

    Attributes:
        candidates: Distinct assemblies, sorted by code.
        raw_count: Assemblies before pruning (the sum of multiplicities).
        complete: False when ``limit`` stopped the enumeration early.
    """

    candidates: tuple[Candidate, ...]
    raw_count: int
    complete: bool = True


def moves(catalog: Catalog, module_ids: tuple[str, ...]) -> dict[str, list[tuple[int, int]]]:
    """For each non-base module ID, its ``(branch, offset)`` choices."""
    out: dict[str, list[tuple[int, int]]] = {}
    for mid in module_ids:
        spec = catalog[mid]
        if spec.kind != "base":
            out[mid] = [(b.index, d) for b in spec.branches for d in OFFSETS]
    return out


def enumerate_assemblies(
    inventory: Mapping[str, int],
    catalog: Catalog,
    *,
    max_modules: int,
    T_world_base: NDArray[np.float64] | None = None,
    position_only: bool = False,
    limit: int | None = None,
    keys: bool = True,
) -> Enumeration:
    """All distinct serial assemblies of an inventory (see the module docstring), in code order.

    The compiled orderly walk (:func:`walk`) emits each class once, as its
    smallest code, with its multiplicity; no set of classes is kept. The search runs the same
    walk partitioned on its workers (:mod:`modman.design.partition`).

    Args:
        inventory: Module ID -> count owned.
        catalog: The catalog of the IDs.
        max_modules: Most modules in an assembly, base and end effector included.
        T_world_base: ``(4, 4)`` base pose (the skeletons are in world coordinates).
        position_only: Merge assemblies that differ only in the tool frame's orientation.
        limit: Stop (``complete=False``) once more than this many distinct assemblies are found.
        keys: Compute each candidate's :func:`~modman.design.skeleton.signature` (``key``; about
            30 us each).
    """
    base_pose = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=np.float64)
    space = space_of(
        inventory, catalog, max_modules=max_modules, T_world_base=base_pose, position_only=position_only
    )
    out: list[Candidate] = []
    raw = 0
    complete = True
    for ch, ln, mu in walk(space):
        for row, n, m in zip(ch, ln, mu, strict=True):
            genes = space.genes(row[:n])
            key = b""
            if keys:
                key = signature(build_steps(genes, catalog, base_pose), position_only=position_only)
            out.append(Candidate(genes, int(m), key))
            raw += int(m)
            if limit is not None and len(out) > limit:
                complete = False
                break
        if not complete:
            break
    return Enumeration(candidates=tuple(out), raw_count=raw, complete=complete)


def enumerate_raw(
    inventory: Mapping[str, int], catalog: Catalog, *, max_modules: int
) -> Iterator[tuple[Gene, ...]]:
    """Every serial assembly without any pruning, as gene tuples (the brute-force reference)."""
    ids = tuple(sorted(inventory))
    choice = moves(catalog, ids)

    def extend(prefix: tuple[Gene, ...], left: dict[str, int]) -> Iterator[tuple[Gene, ...]]:
        depth = len(prefix) + 1
        for mid in ids:
            if left[mid] == 0 or mid not in choice:
                continue
            terminal = catalog[mid].is_terminal
            if not terminal and depth == max_modules:
                continue
            left[mid] -= 1
            for s, d in choice[mid]:
                genes = (*prefix, (mid, s, d))
                if terminal:
                    yield genes
                else:
                    yield from extend(genes, left)
            left[mid] += 1

    for mid in ids:
        spec = catalog[mid]
        if spec.kind == "base":
            left = dict(inventory)
            left[mid] -= 1
            for b in spec.branches:
                yield from extend(((mid, b.index, 0),), left)


def count_raw(inventory: Mapping[str, int], catalog: Catalog, *, max_modules: int) -> int:
    """Number of serial assemblies before pruning, by counting (no enumeration)."""
    ids = tuple(sorted(inventory))
    choice = moves(catalog, ids)
    width = {mid: len(v) for mid, v in choice.items()}
    terminal = {mid: catalog[mid].is_terminal for mid in choice}

    @cache
    def completions(left: tuple[int, ...], room: int) -> int:
        # room: modules that may still be added, the end effector included
        if room < 1:
            return 0
        total = 0
        for k, mid in enumerate(ids):
            if left[k] == 0 or mid not in choice:
                continue
            if terminal[mid]:
                total += width[mid]
            elif room >= 2:
                rest = tuple(c - (i == k) for i, c in enumerate(left))
                total += width[mid] * completions(rest, room - 1)
        return total

    start = tuple(inventory[m] for m in ids)
    total = 0
    for k, mid in enumerate(ids):
        spec = catalog[mid]
        if spec.kind == "base":
            left = tuple(c - (i == k) for i, c in enumerate(start))
            total += len(spec.branches) * completions(left, max_modules - 1)
    return total


ALTERNATIVES = 64
"""First capacity of a class-member set per depth (OUR CHOICE); a walk that needs more restarts
with four times as many (:func:`walk`)."""


@dataclass(frozen=True, eq=False)
class Space:
    """An inventory's choices packed for the walk.

    The choices ``c`` are every ``(module, branch, offset)`` in code order (module IDs sorted,
    branches, offsets 1..4; a base's offset 0): module index ``ch_mod[c]``, packed piece
    ``ch_piece[c]`` (:func:`modman.placement.packed`), branch ``ch_branch[c]``, offset
    ``ch_off[c]``; a module's choices are ``mod_lo[k] <= c < mod_hi[k]``.
    """

    ids: tuple[str, ...]
    counts: IntArray  # (M,) owned, capped at max_modules
    is_base: NDArray[np.bool_]  # (M,)
    is_term: NDArray[np.bool_]  # (M,)
    mod_lo: IntArray
    mod_hi: IntArray
    ch_mod: IntArray
    ch_piece: IntArray
    ch_branch: IntArray
    ch_off: IntArray
    pconst: IntArray  # (P,) class of each packed piece's constant data
    max_modules: int
    base: Array  # (4, 4)
    position_only: bool
    pk: Packed

    @property
    def gene_table(self) -> tuple[Gene, ...]:
        """The gene of each choice."""
        table: tuple[Gene, ...] | None = self.__dict__.get("_genes")
        if table is None:
            table = tuple(
                (self.ids[int(m)], int(b), int(d))
                for m, b, d in zip(self.ch_mod, self.ch_branch, self.ch_off, strict=True)
            )
            object.__setattr__(self, "_genes", table)
        return table

    def genes(self, choices: IntArray) -> tuple[Gene, ...]:
        """The genes of a row of choice indices."""
        table = self.gene_table
        return tuple(table[c] for c in choices.tolist())

    def choice(self, gene: Gene) -> int:
        """The choice index of a gene."""
        k = self.ids.index(gene[0])
        for c in range(self.mod_lo[k], self.mod_hi[k]):
            if self.ch_branch[c] == gene[1] and self.ch_off[c] == gene[2]:
                return c
        raise DesignError(f"gene {gene!r} is not a choice of the inventory")


def space_of(
    inventory: Mapping[str, int],
    catalog: Catalog,
    *,
    max_modules: int,
    T_world_base: Array | None = None,
    position_only: bool = False,
) -> Space:
    """Pack an inventory's choices (see :class:`Space`)."""
    ids = tuple(sorted(inventory))
    pk = packed(catalog)
    pieces = pieces_of(catalog)
    consts: dict[bytes, int] = {}
    pconst = np.zeros(len(pk.index), dtype=np.int64)
    for key, p in pk.index.items():
        pconst[p] = consts.setdefault(constant_bytes(pieces[key]), len(consts))
    ch_mod: list[int] = []
    ch_piece: list[int] = []
    ch_branch: list[int] = []
    ch_off: list[int] = []
    lo: list[int] = []
    hi: list[int] = []
    for k, mid in enumerate(ids):
        spec = catalog[mid]
        lo.append(len(ch_mod))
        offsets = (0,) if spec.kind == "base" else (1, 2, 3, 4)
        for b in spec.branches:
            for d in offsets:
                ch_mod.append(k)
                ch_piece.append(pk.index[(mid, b.index)])
                ch_branch.append(b.index)
                ch_off.append(d)
        hi.append(len(ch_mod))
    base = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=np.float64)
    return Space(
        ids=ids,
        counts=frozen([min(int(inventory[m]), max_modules) for m in ids], np.int64),
        is_base=frozen([catalog[m].kind == "base" for m in ids], np.bool_),
        is_term=frozen([catalog[m].kind != "base" and catalog[m].is_terminal for m in ids], np.bool_),
        mod_lo=frozen(lo, np.int64),
        mod_hi=frozen(hi, np.int64),
        ch_mod=frozen(ch_mod, np.int64),
        ch_piece=frozen(ch_piece, np.int64),
        ch_branch=frozen(ch_branch, np.int64),
        ch_off=frozen(ch_off, np.int64),
        pconst=frozen(pconst, np.int64),
        max_modules=int(max_modules),
        base=frozen(base),
        position_only=bool(position_only),
        pk=pk,
    )


_M1 = np.uint64(0x9E3779B97F4A7C15)
_M2 = np.uint64(0xC2B2AE3D27D4EB4F)
_M3 = np.uint64(0x165667B19E3779F9)


@njit(cache=True, boundscheck=False)
def _mix(h: np.uint64) -> np.uint64:  # pragma: no cover - compiled
    """splitmix64's finaliser: every input bit reaches every output bit."""
    h = (h ^ (h >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return h ^ (h >> np.uint64(31))


@njit(cache=True, boundscheck=False)
def _hash(keys: IntArray, n: int, const: int, seed: np.uint64) -> np.uint64:  # pragma: no cover
    h = _mix(seed ^ np.uint64(const))
    for i in range(n):
        h = _mix(h ^ (np.uint64(keys[i]) * _M2 + _M3))
    return h


@njit(cache=True, boundscheck=False)
def _same_frame(A: Array, B: Array, quantum: float, position_only: bool) -> bool:  # pragma: no cover
    """Equal on the quantum grid: the ``3 x 4`` top rows (or only the origin)."""
    for i in range(3):
        for j in range(4):
            if position_only and j < 3:
                continue
            if np.rint(A[i, j] / quantum) != np.rint(B[i, j] / quantum):
                return False
    return True


@njit(cache=True, boundscheck=False)
def _frame_hash(A: Array, quantum: float) -> np.uint64:  # pragma: no cover - compiled
    """Hash of a frame's ``3 x 4`` top rows on the quantum grid."""
    h = _M3
    for i in range(3):
        for j in range(4):
            h = _mix(h ^ (np.uint64(np.int64(np.rint(A[i, j] / quantum))) * _M2 + _M1))
    return h


class _Inputs(NamedTuple):
    """What the walk reads: the space's packed choices and pieces (:class:`Space`,
    :func:`modman.placement.packed`), the offset table, and the subtree (``forced`` prefix,
    ``emit_prefix_at``, ``max_modules``)."""

    is_base: NDArray[np.bool_]
    is_term: NDArray[np.bool_]
    mod_lo: IntArray
    mod_hi: IntArray
    ch_mod: IntArray
    ch_piece: IntArray
    ch_off: IntArray
    pconst: IntArray
    conn: Array
    X_in: Array
    T_out: Array
    screws: Array
    points: Array
    nj: IntArray
    nn: IntArray
    nc: IntArray
    quantum: float
    max_modules: int
    position_only: bool
    emit_prefix_at: int
    forced: IntArray


class _State(NamedTuple):
    """The walk's whole state, resumed from and left for the next call: ``st`` (depth, done,
    placements), the depth-first cursor, the chosen prefix and the modules left, the class-member
    sets ``a_*`` per depth and the shared placement tables ``t_*`` per depth."""

    st: IntArray
    cursor: IntArray
    cend: IntArray
    chosen: IntArray
    remaining: IntArray
    a_n: IntArray
    a_out: Array
    a_cmp: IntArray
    a_w: IntArray
    a_fh: NDArray[np.uint64]
    t_mod: IntArray
    t_n: IntArray
    t_h1: NDArray[np.uint64]
    t_h2: NDArray[np.uint64]
    t_out: Array


class _Out(NamedTuple):
    """The rows a call writes: choice indices, lengths, multiplicities."""

    choice: IntArray
    length: IntArray
    mult: IntArray


@njit(cache=True, boundscheck=False)
def _walk(
    inp: _Inputs, state: _State, out: _Out
) -> int:  # pragma: no cover - compiled; the enumeration tests compare it with the brute force
    """Continue the walk (module docstring) until the output is full or the walk ends (``st[1]
    = 1``); returns the rows written. ``emit_prefix_at >= 0``: emit the canonical non-terminal
    prefixes of that depth instead of complete assemblies. ``forced``: the walk stays below this
    prefix. Raises when a class-member set outgrows ``a_out`` (the caller retries larger)."""
    # named locals (free in compiled code): the body reads as the equations it implements
    is_base, is_term, mod_lo, mod_hi = inp.is_base, inp.is_term, inp.mod_lo, inp.mod_hi
    ch_mod, ch_piece, ch_off, pconst, conn = inp.ch_mod, inp.ch_piece, inp.ch_off, inp.pconst, inp.conn
    X_in, T_out, screws, points = inp.X_in, inp.T_out, inp.screws, inp.points
    nj, nn, nc, quantum, max_modules = inp.nj, inp.nn, inp.nc, inp.quantum, inp.max_modules
    position_only, emit_prefix_at, forced = inp.position_only, inp.emit_prefix_at, inp.forced
    st, cursor, cend, chosen, remaining = state.st, state.cursor, state.cend, state.chosen, state.remaining
    a_n, a_out, a_cmp, a_w, a_fh = state.a_n, state.a_out, state.a_cmp, state.a_w, state.a_fh
    t_mod, t_n, t_h1, t_h2, t_out = state.t_mod, state.t_n, state.t_h1, state.t_h2, state.t_out
    o_choice, o_len, o_mult = out.choice, out.length, out.mult
    capA = a_out.shape[1]
    KL = 6 * screws.shape[1] + 6 * points.shape[1] + 6
    keys = np.empty(KL, dtype=np.int64)
    okeys = np.empty((3, 4), dtype=np.int64)
    W = np.empty((4, 4))
    ws = np.empty((screws.shape[1], 6))
    wp = np.empty((points.shape[1], 3))
    F = forced.shape[0]
    cap = o_choice.shape[0]
    written = 0
    d = st[0]
    while d >= 0:
        c = cursor[d]
        if c >= cend[d]:
            d -= 1
            if d >= 0:
                remaining[ch_mod[chosen[d]]] += 1
            continue
        cursor[d] = c + 1
        m = ch_mod[c]
        if remaining[m] == 0 or is_base[m] != (d == 0):
            continue
        term = is_term[m]
        if not term and d == max_modules - 1:
            continue  # no room left for an end effector
        if term and emit_prefix_at >= 0:
            continue
        lo, hi = mod_lo[m], mod_hi[m]
        nch = hi - lo
        if t_mod[d] != m:
            # place every choice of module m on every member of A_{d-1}: shared by the siblings
            n_alt = a_n[d]
            if n_alt * nch > t_h1.shape[1]:
                raise ValueError("class-member table full")
            for a in range(n_alt):
                attach = a_out[d, a]
                for j in range(nch):
                    cc = lo + j
                    p = ch_piece[cc]
                    dd = ch_off[cc]
                    k, L, cap_n = nj[p], nn[p], nc[p]
                    kl = 6 * k + 3 * L + 9 * cap_n + (6 if dd != 0 else 0)
                    e = a * nch + j
                    place_step(attach, conn, dd, X_in[p], T_out[p], screws[p, :k], points[p, : L + 2 * cap_n],
                               L, cap_n, W, t_out[d, e], ws[:k], wp[: L + 2 * cap_n], quantum, keys[:kl],
                               okeys)  # fmt: skip
                    t_h1[d, e] = _hash(keys, kl, pconst[p], _M1)
                    t_h2[d, e] = _hash(keys, kl, pconst[p], _M2)
            t_mod[d] = m
            t_n[d] = n_alt * nch
            st[2] += n_alt * nch
        # A_d: the entries whose step keys equal the current one's. Member 0 of A_{d-1} is P, so
        # entry (0, me) is P's own; the other members are merged by (port frame, smaller or
        # larger than P), weighted by the raw prefixes they stand for: members that end on one
        # frame have the same extensions, so the walk never places the same frame twice
        me = c - lo
        h1, h2 = t_h1[d, me], t_h2[d, me]
        a_out[d + 1, 0] = t_out[d, me]
        a_cmp[d + 1, 0] = 0
        a_w[d + 1, 0] = 1
        a_fh[d + 1, 0] = _frame_hash(t_out[d, me], quantum)
        n_new = 1
        for e in range(t_n[d]):
            if e == me or t_h1[d, e] != h1 or t_h2[d, e] != h2:
                continue
            a, j = e // nch, e % nch
            prev = a_cmp[d, a]
            cmp = prev if prev != 0 else (-1 if j < me else 1)
            fh = _frame_hash(t_out[d, e], quantum)
            found = -1
            for i in range(1, n_new):
                same = a_fh[d + 1, i] == fh and a_cmp[d + 1, i] == cmp
                if same and _same_frame(a_out[d + 1, i], t_out[d, e], quantum, False):
                    found = i
                    break
            if found >= 0:
                a_w[d + 1, found] += a_w[d, a]
                continue
            if n_new >= capA:
                raise ValueError("class-member set full")
            a_out[d + 1, n_new] = t_out[d, e]
            a_cmp[d + 1, n_new] = cmp
            a_w[d + 1, n_new] = a_w[d, a]
            a_fh[d + 1, n_new] = fh
            n_new += 1
        a_n[d + 1] = n_new
        mine = a_out[d + 1, 0]
        chosen[d] = c
        if term:
            canonical = True
            mult = 0
            for e in range(n_new):
                if _same_frame(a_out[d + 1, e], mine, quantum, position_only):
                    if a_cmp[d + 1, e] < 0:
                        canonical = False
                        break
                    mult += a_w[d + 1, e]
            if canonical:
                for i in range(d + 1):
                    o_choice[written, i] = chosen[i]
                o_len[written] = d + 1
                o_mult[written] = mult
                written += 1
                if written == cap:
                    st[0] = d
                    return written
            continue
        canonical = True
        for e in range(1, n_new):
            if a_cmp[d + 1, e] < 0 and _same_frame(a_out[d + 1, e], mine, quantum, False):
                canonical = False
                break
        if not canonical:
            continue
        if d == emit_prefix_at:
            for i in range(d + 1):
                o_choice[written, i] = chosen[i]
            o_len[written] = d + 1
            o_mult[written] = 1
            written += 1
            if written == cap:
                st[0] = d
                return written
            continue
        remaining[m] -= 1
        d += 1
        if d < F:
            cursor[d], cend[d] = forced[d], forced[d] + 1
        else:
            cursor[d], cend[d] = 0, ch_mod.shape[0]
        t_mod[d] = -1
    st[0] = d
    st[1] = 1
    return written


class Walk:
    """A resumable walk of one subtree: ``next_batch(n)`` returns up to ``n`` canonical rows
    ``(choices (k, max_modules), lengths (k,), multiplicities (k,))``, empty when done.

    Args:
        space: The packed inventory.
        prefix: Choice indices the walk stays below (empty: the whole space).
        max_modules: Overrides ``space.max_modules`` (the short assemblies of a partition).
        emit_prefix_at: Emit the canonical non-terminal prefixes of this many modules instead.
        alternatives: Capacity of each class-member set.
    """

    def __init__(
        self,
        space: Space,
        prefix: tuple[int, ...] = (),
        *,
        max_modules: int | None = None,
        emit_prefix_at: int = 0,
        alternatives: int = ALTERNATIVES,
    ) -> None:
        self.space = space
        self.max_modules = space.max_modules if max_modules is None else max_modules
        D = max(1, self.max_modules)
        nch = int((space.mod_hi - space.mod_lo).max(initial=1))
        self.emit_prefix_at = emit_prefix_at - 1 if emit_prefix_at > 0 else -1
        self.forced = np.asarray(prefix, dtype=np.int64)
        self.st = np.zeros(3, dtype=np.int64)
        self.cursor = np.zeros(D + 1, dtype=np.int64)
        self.cend = np.zeros(D + 1, dtype=np.int64)
        self.chosen = np.zeros(D + 1, dtype=np.int64)
        self.remaining = np.array(space.counts, dtype=np.int64)
        self.a_n = np.zeros(D + 2, dtype=np.int64)
        self.a_out = np.zeros((D + 2, alternatives, 4, 4))
        self.a_cmp = np.zeros((D + 2, alternatives), dtype=np.int64)
        self.a_w = np.zeros((D + 2, alternatives), dtype=np.int64)
        self.a_fh = np.zeros((D + 2, alternatives), dtype=np.uint64)
        self.t_mod = np.full(D + 1, -1, dtype=np.int64)
        self.t_n = np.zeros(D + 1, dtype=np.int64)
        self.t_h1 = np.zeros((D + 1, alternatives * nch), dtype=np.uint64)
        self.t_h2 = np.zeros((D + 1, alternatives * nch), dtype=np.uint64)
        self.t_out = np.zeros((D + 1, alternatives * nch, 4, 4))
        self.a_n[0] = 1
        self.a_w[0, 0] = 1
        self.a_out[0, 0] = space.base
        if len(self.forced):
            self.cursor[0], self.cend[0] = self.forced[0], self.forced[0] + 1
        else:
            self.cursor[0], self.cend[0] = 0, len(space.ch_mod)
        pk = space.pk
        self._inputs = _Inputs(
            space.is_base, space.is_term, space.mod_lo, space.mod_hi, space.ch_mod, space.ch_piece,
            space.ch_off, space.pconst, CONNECTIONS, pk.X_in, pk.T_out, pk.screws, pk.points, pk.nj,
            pk.nn, pk.nc, QUANTUM, self.max_modules, space.position_only, self.emit_prefix_at,
            self.forced,
        )  # fmt: skip
        self._state = _State(
            self.st, self.cursor, self.cend, self.chosen, self.remaining, self.a_n, self.a_out,
            self.a_cmp, self.a_w, self.a_fh, self.t_mod, self.t_n, self.t_h1, self.t_h2, self.t_out,
        )  # fmt: skip

    @property
    def done(self) -> bool:
        """True once the walk has ended."""
        return bool(self.st[1])

    def next_batch(self, n: int) -> tuple[IntArray, IntArray, IntArray]:
        """Up to ``n`` more rows (see the class docstring)."""
        D = max(1, self.max_modules)
        o_choice = np.zeros((n, D), dtype=np.int64)
        o_len = np.zeros(n, dtype=np.int64)
        o_mult = np.zeros(n, dtype=np.int64)
        if self.done:
            return o_choice[:0], o_len[:0], o_mult[:0]
        k = _walk(self._inputs, self._state, _Out(o_choice, o_len, o_mult))
        return o_choice[:k], o_len[:k], o_mult[:k]


def walk(
    space: Space,
    prefix: tuple[int, ...] = (),
    *,
    batch: int = 4096,
    max_modules: int | None = None,
) -> Iterator[tuple[IntArray, IntArray, IntArray]]:
    """Batches of the canonical assemblies below ``prefix`` (:class:`Walk`), growing the
    class-member capacity and starting again when it is too small (nothing is emitted twice: a
    restart skips the rows already returned)."""
    capacity = ALTERNATIVES
    given = 0
    while True:
        w = Walk(space, prefix, max_modules=max_modules, alternatives=capacity)
        seen = 0
        try:
            while not w.done:
                rows = w.next_batch(batch)
                k = len(rows[0])
                if seen + k > given:
                    skip = max(0, given - seen)
                    yield rows[0][skip:], rows[1][skip:], rows[2][skip:]
                    given = seen + k
                seen += k
            return
        except ValueError as exc:
            if "full" not in str(exc):
                raise
            capacity *= 4


def prefixes(space: Space, depth: int) -> list[tuple[int, ...]]:
    """The canonical non-terminal prefixes of ``depth`` modules (choice indices), in code order."""
    capacity = ALTERNATIVES
    while True:
        w = Walk(space, emit_prefix_at=depth, alternatives=capacity)
        out: list[tuple[int, ...]] = []
        try:
            while not w.done:
                ch, ln, _ = w.next_batch(4096)
                out.extend(tuple(int(x) for x in row[:n]) for row, n in zip(ch, ln, strict=True))
            return out
        except ValueError as exc:
            if "full" not in str(exc):
                raise
            capacity *= 4


def genes_of_choices(space: Space, choices: IntArray, lengths: IntArray) -> list[tuple[Gene, ...]]:
    """Gene tuples of walk rows."""
    return [space.genes(row[:n]) for row, n in zip(choices, lengths, strict=True)]
