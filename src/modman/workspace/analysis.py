"""Monte-Carlo workspace analysis: sample joint space, voxelise, measure (:func:`analyze`).

Configurations are drawn uniformly within the joint limits and evaluated chunk by chunk (FK,
body Jacobian and dexterity in one compiled pass), so memory is bounded by the chunk and the
number of occupied voxels, whatever the sample count. The occupied volume is recorded after every
doubling of the samples, because voxel counting under-fills until every boundary voxel has been
hit: the last relative change (:attr:`Workspace.volume_change`) says how converged it is.

A workspace that lies in a plane (a planar arm) or on a line is measured in its own dimension:
the samples' principal axes decide it, and the grid then lies in that plane or line.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from modman.assembly import Assembly
from modman.errors import ConfigurationError
from modman.model import Model, as_model
from modman.typing import Array
from modman.validate import integer, number
from modman.workspace.grid import VoxelAccumulator
from modman.workspace.metrics import AXES, Axes, sample_metrics
from modman.workspace.result import ReachProfile, Workspace

__all__ = ["DEFAULT_SAMPLES", "DEFAULT_VOXEL", "MAX_SAMPLES", "MAX_VOXEL", "MIN_VOXEL", "analyze"]

DEFAULT_SAMPLES = 1 << 21
"""Samples of :func:`analyze` (2,097,152). With :data:`DEFAULT_VOXEL`, the last doubling changes the
volume of the paper's 6-DOF arm by 1.7% and of the 7-DOF arm by 1.8% (measured, see
docs/ik-workspace.md); 5 cm voxels would need four times the samples for the same."""
DEFAULT_VOXEL = 0.1
"""Voxel edge of :func:`analyze`, m."""
CHUNK = 65_536
_FLAT = 1e-9  # m: principal spreads below this are no dimension of the workspace
_MEDIAN_SAMPLES = 1 << 17  # dexterity medians over the first 131,072 samples (uniform draws)
MAX_SAMPLES = 100_000_000
"""Most samples of one :func:`analyze` call (our bound: about 5 minutes on this 2-core machine)."""
MAX_CHUNK = 1 << 20
"""Largest chunk (about 300 MB of per-sample arrays)."""
MIN_VOXEL = 1e-4
"""Smallest voxel edge, m (a 0.1 mm grid of a 2 m arm already has 10^13 cells)."""
MAX_VOXEL = 100.0
"""Largest voxel edge, m."""
_MAX_BAND = 1 << 20  # height bands from the base, as far as the grid reaches (its packed keys)


def analyze(
    model: Model | Assembly | str,
    *,
    ee: str | int | None = None,
    samples: int = DEFAULT_SAMPLES,
    voxel: float = DEFAULT_VOXEL,
    seed: int = 0,
    axes: Axes = "all",
    chunk: int = CHUNK,
    progress: bool = False,
    backend: str = "auto",
) -> Workspace:
    """Characterise the workspace of one end effector by Monte-Carlo sampling of joint space.

    Args:
        model: The robot: a :class:`Model`, or an :class:`Assembly` or connection codes to build
            one from (built-in catalog, base at the world origin).
        ee: End effector name or index (default: the first, ``ee0``).
        samples: Joint configurations to draw, uniform within the limits.
        voxel: Voxel edge, m.
        seed: Seed of the samples.
        axes: Jacobian rows for manipulability and condition number: ``all`` (6), ``translation``
            or ``rotation``.
        chunk: Configurations evaluated at once (bounds the memory).
        progress: Show a rich progress bar on stderr.
        backend: ``auto`` (compiled kernels when numba is installed), ``numba`` or ``numpy``.

    Returns:
        The :class:`Workspace`: volume, reach, bounding box, convergence, voxel grid with
        per-voxel dexterity, reach-vs-height profile.

    Raises:
        ConfigurationError: Not a model, a sample count, voxel size or chunk out of range, or a
            voxel too small for the workspace (more than 2^20 voxels from the grid origin).
        CodeError: Malformed connection codes.
        UnknownNameError: An unknown end effector, axes or backend.
    """
    start = time.perf_counter()
    model = as_model(model)
    e = model.ee_index(0 if ee is None else ee)
    # numpy scalars become Python numbers: float64 arithmetic and JSON-ready results throughout
    samples = integer(samples, "samples", low=1, high=MAX_SAMPLES)
    chunk = integer(chunk, "chunk", low=1, high=MAX_CHUNK)
    seed = integer(seed, "seed", low=0)
    voxel = number(voxel, "voxel (m)", low=MIN_VOXEL, high=MAX_VOXEL)
    if not isinstance(axes, str) or axes not in AXES:  # a list is unhashable: no lookup
        sample_metrics(model, np.zeros((0, model.dof)), axes=axes)  # raises the naming error
    rng = np.random.default_rng(seed)
    lower, upper = model.lower, model.upper
    checkpoints = _checkpoints(samples)
    base = model.T_world_base
    origin, up = base[:3, 3], base[:3, 2]

    acc: VoxelAccumulator | None = None
    dimension = 0
    convergence: list[tuple[int, float]] = []
    lo_xyz, hi_xyz = np.full(3, np.inf), np.full(3, -np.inf)
    reach = [np.inf, 0.0]
    profile = _Profile(float(voxel))
    medians: list[Array] = []
    done = 0
    with _progress(progress, samples) as advance:
        for n_chunk in _chunks(checkpoints, chunk):
            q = rng.uniform(lower, upper, size=(n_chunk, model.dof))
            out = sample_metrics(model, q, ee=e, axes=axes, backend=backend)
            p = out[:, 0:3]
            if acc is None:
                dimension, grid_origin, basis = _subspace(p, origin)
                acc = VoxelAccumulator(voxel, grid_origin, basis)
            acc.add(p, out[:, 6], out[:, 7], out[:, 3:6])
            lo_xyz = np.minimum(lo_xyz, p.min(axis=0))
            hi_xyz = np.maximum(hi_xyz, p.max(axis=0))
            dist = np.linalg.norm(p - origin, axis=1)
            reach = [min(reach[0], float(dist.min())), max(reach[1], float(dist.max()))]
            profile.add(p - origin, up)
            if done < _MEDIAN_SAMPLES:
                medians.append(out[: _MEDIAN_SAMPLES - done, 6:8])
            done += n_chunk
            advance(n_chunk)
            if done in checkpoints:
                measure = acc.occupied() * voxel**dimension if dimension else 0.0
                convergence.append((done, float(measure)))
    assert acc is not None
    grid = acc.grid()
    measure = grid.measure if dimension else 0.0
    dex = np.concatenate(medians)
    return Workspace(
        codes=model.codes,
        ee=model.end_effectors[e],
        samples=samples,
        seed=seed,
        voxel_m=float(voxel),
        dimension=dimension,
        volume_m3=measure if dimension == 3 else 0.0,
        area_m2=measure if dimension == 2 else 0.0,
        max_reach_m=reach[1],
        min_reach_m=reach[0],
        bbox=np.stack([lo_xyz, hi_xyz]),
        convergence=tuple(convergence),
        grid=grid,
        profile=profile.result(),
        manipulability_median=float(np.median(dex[:, 0])),
        condition_median=float(np.median(dex[:, 1])),
        axes=axes,
        elapsed_s=time.perf_counter() - start,
    )


def _checkpoints(samples: int) -> tuple[int, ...]:
    """Sample counts at which the volume is recorded: ``samples``, halved down to ~1000."""
    out = [samples]
    while out[-1] // 2 >= 1000 and len(out) < 16:
        out.append(out[-1] // 2)
    return tuple(sorted(out))


def _chunks(checkpoints: tuple[int, ...], chunk: int) -> Iterator[int]:
    """Chunk sizes, at most ``chunk`` each, that end exactly on every checkpoint."""
    done = 0
    for c in checkpoints:
        while done < c:
            n = min(chunk, c - done)
            yield n
            done += n


def _subspace(p: Array, base_origin: Array) -> tuple[int, Array, Array]:
    """Dimension, grid origin and grid axes of the space the positions ``(N, 3)`` span."""
    if len(p) > 1:
        centre = p.mean(axis=0)
        _, spread, axes = np.linalg.svd((p - centre) / math.sqrt(len(p)), full_matrices=False)
    else:
        centre, spread, axes = p[0], np.zeros(3), np.eye(3)
    dimension = int(np.sum(spread > _FLAT))
    if dimension == 3:
        return 3, base_origin.copy(), np.eye(3)
    return dimension, centre, axes[:dimension].copy()


class _Profile:
    """Nearest and farthest horizontal distance per height band (bands of ``width``)."""

    def __init__(self, width: float) -> None:
        self.width = width
        self.first = 0
        self.r_min = np.zeros(0)
        self.r_max = np.zeros(0)

    def add(self, p_base: Array, up: Array) -> None:
        h = p_base @ up
        r = np.linalg.norm(p_base - h[:, None] * up, axis=1)
        scaled = np.floor(h / self.width)
        # a workspace without the grid's spatial extent (a point, a line) skips the grid's range
        # check: a tiny voxel would wrap the integer cast here instead
        if not bool(np.all(np.abs(scaled) < _MAX_BAND)):
            raise ConfigurationError(
                f"positions are more than {_MAX_BAND} voxels above or below the base"
                f" (voxel {self.width:g} m is too small for this workspace)"
            )
        band = scaled.astype(np.int64)
        lo, hi = int(band.min()), int(band.max())
        if len(self.r_min) == 0:
            self.first = lo
            self.r_min, self.r_max = np.full(hi - lo + 1, np.inf), np.full(hi - lo + 1, -np.inf)
        last = self.first + len(self.r_min) - 1
        if lo < self.first or hi > last:
            new_first, new_last = min(lo, self.first), max(hi, last)
            grow_min = np.full(new_last - new_first + 1, np.inf)
            grow_max = np.full(new_last - new_first + 1, -np.inf)
            at = self.first - new_first
            grow_min[at : at + len(self.r_min)] = self.r_min
            grow_max[at : at + len(self.r_max)] = self.r_max
            self.first, self.r_min, self.r_max = new_first, grow_min, grow_max
        np.minimum.at(self.r_min, band - self.first, r)
        np.maximum.at(self.r_max, band - self.first, r)

    def result(self) -> ReachProfile:
        hit = np.isfinite(self.r_min)
        height = (np.arange(len(self.r_min), dtype=np.float64) + self.first + 0.5) * self.width
        return ReachProfile(height=height[hit], r_min=self.r_min[hit], r_max=self.r_max[hit])


@contextmanager
def _progress(show: bool, total: int) -> Iterator[Callable[[int], None]]:
    """A callable that advances a rich progress bar on stderr (a no-op when not shown)."""
    if not show:
        yield lambda n: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("workspace"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("samples", total=total)
        yield lambda n: bar.advance(task, n)
