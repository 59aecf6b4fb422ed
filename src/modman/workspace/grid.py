"""Voxel occupancy grids of sampled end-effector positions, with per-voxel dexterity.

A grid has ``d`` axes (3 for a spatial workspace, fewer for one that lies in a plane or on a
line): voxel ``i`` (integer coordinates ``(d,)``) is the cube ``origin + (i + [0, 1)) * voxel``
along the orthonormal ``basis`` rows. A 0-D grid (every position the same point, e.g. a tool on its
only joint's axis) has no axes: its one voxel holds every sample, with measure 0 and no boundary
(no face has a neighbour). :class:`VoxelAccumulator` collects samples chunk by chunk
with memory bounded by the number of occupied voxels, not of samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from modman.errors import ConfigurationError
from modman.typing import Array, IntArray
from modman.validate import is_finite_real, shown

__all__ = ["N_DIRECTIONS", "VoxelAccumulator", "VoxelGrid", "approach_cell"]

_BITS = 21  # per axis in a packed key: +-2^20 voxels (a kilometre at 1 mm)
_OFFSET = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1
N_BANDS, N_SECTORS = 8, 8
N_DIRECTIONS = N_BANDS * N_SECTORS
"""Approach directions are binned into 64 equal-area cells of the unit sphere."""


def approach_cell(a: Array) -> IntArray:
    """Equal-area cell ``(N,)`` in ``[0, 64)`` of unit directions ``(N, 3)``.

    Archimedes: bands of equal height in ``z`` have equal area, so 8 bands of ``z`` times 8
    sectors of azimuth give 64 cells of area ``4 pi / 64`` each.
    """
    band = np.clip(((a[:, 2] + 1.0) * (N_BANDS / 2.0)).astype(np.int64), 0, N_BANDS - 1)
    phi = np.arctan2(a[:, 1], a[:, 0])
    sector = np.clip(((phi + np.pi) * (N_SECTORS / (2.0 * np.pi))).astype(np.int64), 0, N_SECTORS - 1)
    # at a pole the azimuth is rounding noise: every sector meets there, take the first
    sector[a[:, 0] ** 2 + a[:, 1] ** 2 < 1e-20] = 0
    return band * N_SECTORS + sector  # type: ignore[no-any-return]


def _pack(index: IntArray) -> IntArray:
    key = np.zeros(len(index), dtype=np.int64)
    for c in range(index.shape[1]):
        key = (key << _BITS) | (index[:, c] + _OFFSET)
    return key


def _unpack(key: IntArray, d: int) -> IntArray:
    out = np.empty((len(key), d), dtype=np.int64)
    for c in range(d - 1, -1, -1):
        out[:, c] = (key & _MASK) - _OFFSET
        key = key >> _BITS
    return out


@dataclass(frozen=True, eq=False)
class VoxelGrid:
    """Occupied voxels and their statistics (immutable).

    Attributes:
        voxel: Edge length, m.
        origin: ``(3,)`` world point of voxel corner ``(0, ..., 0)``.
        basis: ``(d, 3)`` orthonormal grid axes in the world (the identity for ``d = 3``).
        index: ``(V, d)`` integer coordinates of the occupied voxels.
        count: ``(V,)`` samples per voxel.
        manipulability_max: ``(V,)`` best manipulability reached in each voxel.
        manipulability_mean: ``(V,)`` mean manipulability over its samples.
        condition_min: ``(V,)`` best (smallest) Jacobian condition number in each voxel.
        directions: ``(V,)`` bit set of the approach-direction cells reached
            (see :func:`approach_cell`).
    """

    voxel: float
    origin: Array
    basis: Array
    index: IntArray
    count: IntArray
    manipulability_max: Array
    manipulability_mean: Array
    condition_min: Array
    directions: NDArray[np.uint64]
    _keys: IntArray = field(repr=False)

    @property
    def dimension(self) -> int:
        """Number of grid axes ``d``."""
        return int(self.basis.shape[0])

    def __len__(self) -> int:
        return len(self.count)

    @property
    def measure(self) -> float:
        """Occupied volume (``d = 3``, m^3), area (``d = 2``, m^2) or length (``d = 1``, m); 0 for a
        point (``d = 0``)."""
        if self.dimension == 0:
            return 0.0  # voxel**0 would count the point's one voxel as a measure of 1
        return float(len(self) * self.voxel**self.dimension)

    def centers(self) -> Array:
        """``(V, 3)`` world positions of the voxel centres."""
        return self.origin + ((self.index + 0.5) * self.voxel) @ self.basis  # type: ignore[no-any-return]

    def orientation_share(self) -> Array:
        """``(V,)`` share of the 64 approach-direction cells reached in each voxel, in [0, 1]."""
        bits = self.directions
        ones = np.zeros(len(bits), dtype=np.int64)
        for b in range(N_DIRECTIONS):
            ones += ((bits >> np.uint64(b)) & np.uint64(1)).astype(np.int64)
        return ones / N_DIRECTIONS  # type: ignore[no-any-return]

    def boundary(self) -> NDArray[np.bool_]:
        """``(V,)`` True for occupied voxels with an empty face neighbour (the workspace boundary)."""
        inner = np.ones(len(self), dtype=bool)
        for c in range(self.dimension):
            for step in (-1, 1):
                moved = self.index.copy()
                moved[:, c] += step
                keys = _pack(moved)
                pos = np.searchsorted(self._keys, keys)
                hit = pos < len(self._keys)
                hit[hit] = self._keys[pos[hit]] == keys[hit]
                inner &= hit
        return ~inner

    def section(
        self, axis: int, value: float, values: Array
    ) -> tuple[Array, tuple[float, float, float, float]]:
        """A 2-D image of ``values (V,)`` over the voxel layer that contains world coordinate
        ``value`` along grid axis ``axis`` (3-D grids only).

        Returns:
            The image (rows: the second remaining axis, NaN where empty) and its extent
            ``(left, right, bottom, top)`` in world metres, for ``matplotlib.imshow``.

        Raises:
            ConfigurationError: The grid is not 3-D, or a bad axis, coordinate or ``values``.
        """
        if self.dimension != 3:
            raise ConfigurationError(f"sections are defined for 3-D grids, this one is {self.dimension}-D")
        if isinstance(axis, bool) or not isinstance(axis, int | np.integer) or not 0 <= axis < 3:
            raise ConfigurationError(f"section axis must be 0, 1 or 2, got {axis!r}")
        if not is_finite_real(value):
            raise ConfigurationError(f"section coordinate must be a finite number in metres, got {value!r}")
        try:
            values = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigurationError(f"section values must be numeric, got {shown(values, 80)}") from None
        if values.shape != (len(self),):
            raise ConfigurationError(f"section values must have shape ({len(self)},), got {values.shape}")
        layer = int(np.floor((value - self.origin[axis]) / self.voxel))
        keep = self.index[:, axis] == layer
        a, b = [c for c in range(3) if c != axis]
        ia, ib = self.index[keep, a], self.index[keep, b]
        if not keep.any():
            return np.full((1, 1), np.nan), (0.0, 1.0, 0.0, 1.0)
        lo_a, lo_b = int(self.index[:, a].min()), int(self.index[:, b].min())
        hi_a, hi_b = int(self.index[:, a].max()), int(self.index[:, b].max())
        image = np.full((hi_b - lo_b + 1, hi_a - lo_a + 1), np.nan)
        image[ib - lo_b, ia - lo_a] = values[keep]
        h = self.voxel
        extent = (
            float(self.origin[a] + lo_a * h),
            float(self.origin[a] + (hi_a + 1) * h),
            float(self.origin[b] + lo_b * h),
            float(self.origin[b] + (hi_b + 1) * h),
        )
        return image, extent


class VoxelAccumulator:
    """Collects samples into voxels, chunk by chunk.

    Each chunk is reduced to its occupied voxels at once; reduced chunks are merged into the
    running grid when they outnumber it, so memory stays of the order of the occupied voxels.
    """

    def __init__(self, voxel: float, origin: Array, basis: Array) -> None:
        self.voxel = float(voxel)
        self.origin = np.asarray(origin, dtype=np.float64)
        self.basis = np.asarray(basis, dtype=np.float64)
        self._grid: tuple[NDArray[Any], ...] | None = None
        self._pending: list[tuple[NDArray[Any], ...]] = []
        self._pending_len = 0

    def add(self, positions: Array, manipulability: Array, condition: Array, approach: Array) -> None:
        """Add samples: world positions ``(N, 3)``, dexterity ``(N,)`` each, approach axes ``(N, 3)``."""
        if len(positions) == 0:
            return
        local = (positions - self.origin) @ self.basis.T
        scaled = np.floor(local / self.voxel)
        # checked before the cast: an out-of-range float (or inf) wraps to a wrong integer. A
        # 0-D grid (every position one point) has no axes, so nothing can be out of range.
        if scaled.size and not bool(np.all(np.abs(scaled) < _OFFSET)):
            raise ConfigurationError(
                f"positions are more than {_OFFSET} voxels from the grid origin"
                f" (voxel {self.voxel:g} m is too small for this workspace)"
            )
        index = scaled.astype(np.int64)
        bits = np.left_shift(np.uint64(1), approach_cell(approach).astype(np.uint64))
        one = np.ones(len(positions), dtype=np.int64)
        chunk = _reduce(_pack(index), one, manipulability, manipulability, condition, bits)
        self._pending.append(chunk)
        self._pending_len += len(chunk[0])
        if self._grid is None or self._pending_len > len(self._grid[0]):
            self._merge()

    def _merge(self) -> None:
        parts = self._pending if self._grid is None else [self._grid, *self._pending]
        if parts:
            merged = [np.concatenate([p[c] for p in parts]) for c in range(6)]
            self._grid = _reduce(*merged)
        self._pending = []
        self._pending_len = 0

    def occupied(self) -> int:
        """Number of occupied voxels so far."""
        self._merge()
        return 0 if self._grid is None else len(self._grid[0])

    def grid(self) -> VoxelGrid:
        """The immutable grid of the samples so far."""
        self._merge()
        d = self.basis.shape[0]
        if self._grid is None:
            keys, count = np.zeros(0, np.int64), np.zeros(0, np.int64)
            mmax = msum = cmin = np.zeros(0)
            bits = np.zeros(0, np.uint64)
        else:
            keys, count, mmax, msum, cmin, bits = self._grid
        out = VoxelGrid(
            voxel=self.voxel,
            origin=self.origin.copy(),
            basis=self.basis.copy(),
            index=_unpack(keys, d),
            count=count.copy(),
            manipulability_max=mmax.copy(),
            manipulability_mean=msum / np.maximum(count, 1),
            condition_min=cmin.copy(),
            directions=bits.copy(),
            _keys=keys.copy(),
        )
        for name in ("origin", "basis", "index", "count", "manipulability_max", "manipulability_mean"):
            getattr(out, name).setflags(write=False)
        for name in ("condition_min", "directions", "_keys"):
            getattr(out, name).setflags(write=False)
        return out


def _reduce(*cols: NDArray[Any]) -> tuple[NDArray[Any], ...]:
    """Combine entries with equal keys.

    Columns: keys, counts (add), manipulability maxima (max), sums (add), condition minima (min),
    direction bits (or).
    """
    keys, count, mmax, msum, cmin, bits = cols
    order = np.argsort(keys, kind="stable")
    k = keys[order]
    starts = np.flatnonzero(np.concatenate([[True], k[1:] != k[:-1]]))
    return (
        k[starts],
        np.add.reduceat(count[order], starts),
        np.maximum.reduceat(mmax[order], starts),
        np.add.reduceat(msum[order], starts),
        np.minimum.reduceat(cmin[order], starts),
        np.bitwise_or.reduceat(bits[order], starts),
    )
