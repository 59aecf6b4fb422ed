"""First guesses from a table of sampled configurations (the ``start="nearest"`` of ``solve``).

A fixed set of configurations is sampled uniformly within the joint limits once per model, with
the poses of every end effector; each target's first attempt starts from the sampled
configuration whose poses are nearest the targets. Nearby configurations converge in fewer steps
and mostly to a solution within the limits (on the paper's 6-DOF arm about twice fewer steps and
attempts than random starts).

Lookup is a hash of positions into cubic cells: the candidates are the table entries whose first
targeted end effector lies in the target's cell (about 8 per cell on average), ranked by
``sum |p - p_target|^2 + w * orientation term`` over the targets (``w`` m^2), the orientation
term being ``3 - trace(R^T R_target)`` for poses, ``2 (1 - a . a_target)`` for an axis, and nothing
for positions. A target in an empty cell starts at random.
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass

import numpy as np

from modman.ik.layout import CELL_BITS, SEED_WEIGHT
from modman.kinematics import forward_kinematics
from modman.model import Model
from modman.typing import Array, IntArray

__all__ = ["ORIENTATION_WEIGHT", "SeedTable", "cell_keys", "empty_table", "seed_table"]

TABLE_SIZE = 4096
PER_CELL = 8
ORIENTATION_WEIGHT = SEED_WEIGHT
"""m^2 per unit of the orientation term (about 0.3 m per radian)."""
_TABLE_SEED = 0x5EED
_BITS = CELL_BITS
_OFFSET = 1 << (_BITS - 1)


@dataclass(frozen=True, eq=False)
class SeedTable:
    """Sampled configurations and their end-effector poses, hashed by position cell.

    Attributes:
        q: ``(K, n)`` configurations within the limits.
        poses: ``(K, n_ee, 12)`` their end-effector poses, rows of the 3x4 ``[R | p]``.
        cell: Cell edge, m.
        keys: ``(n_ee, K)`` cell keys of each end effector's positions, sorted ascending.
        order: ``(n_ee, K)`` table rows in the order of ``keys``.
    """

    q: Array
    poses: Array
    cell: float
    keys: IntArray
    order: IntArray

    def packed(self) -> tuple[Array, Array, IntArray, IntArray, float]:
        """The five kernel arguments ``seed_q, seed_poses, seed_keys, seed_order, seed_cell``."""
        return self.q, self.poses, self.keys, self.order, self.cell


def cell_keys(p: Array, cell: float) -> IntArray:
    """Packed integer keys ``(...)`` of the cells of positions ``(..., 3)``."""
    i = np.clip(np.floor(p / cell), -_OFFSET + 1, _OFFSET - 1).astype(np.int64) + _OFFSET
    return (i[..., 0] << (2 * _BITS)) | (i[..., 1] << _BITS) | i[..., 2]  # type: ignore[no-any-return]


@functools.lru_cache(maxsize=64)
def empty_table(n: int, n_ee: int) -> SeedTable:
    """A table without entries for ``n`` joints and ``n_ee`` end effectors: every first attempt
    starts at random."""
    table = SeedTable(
        q=np.zeros((0, n)),
        poses=np.zeros((0, n_ee, 12)),
        cell=1.0,
        keys=np.zeros((n_ee, 0), dtype=np.int64),
        order=np.zeros((n_ee, 0), dtype=np.int64),
    )
    for a in (table.q, table.poses, table.keys, table.order):
        a.setflags(write=False)
    return table


def seed_table(model: Model) -> SeedTable:
    """The model's seed table (built on first use, then cached with the model)."""
    table = _TABLES.get(model)
    if table is None:
        table = _build(model)
        _TABLES[model] = table
    return table


_TABLES: weakref.WeakKeyDictionary[Model, SeedTable] = weakref.WeakKeyDictionary()


def _build(model: Model) -> SeedTable:
    rng = np.random.default_rng(_TABLE_SEED)
    q = rng.uniform(model.lower, model.upper, (TABLE_SIZE, model.dof))
    T = forward_kinematics(model, q)  # (K, n_ee, 4, 4)
    poses = np.ascontiguousarray(T[:, :, :3, :].reshape(TABLE_SIZE, -1, 12))
    p = T[:, 0, :3, 3]
    extent = p.max(axis=0) - p.min(axis=0)
    spread = extent[extent > 1e-6]
    # cells holding PER_CELL entries on average over the box the (first) end effector spans
    cell = float((np.prod(spread) * PER_CELL / TABLE_SIZE) ** (1.0 / len(spread))) if len(spread) else 1.0
    keys = cell_keys(T[:, :, :3, 3], cell).T  # (n_ee, K)
    order = np.argsort(keys, axis=1, kind="stable")
    table = SeedTable(
        q=q,
        poses=poses,
        cell=cell,
        keys=np.ascontiguousarray(np.take_along_axis(keys, order, axis=1)),
        order=np.ascontiguousarray(order.astype(np.int64)),
    )
    for a in (table.q, table.poses, table.keys, table.order):
        a.setflags(write=False)
    return table
