"""The viewer's workspace cloud: the outer shell of the reachable voxels, coloured by manipulability.

:func:`workspace_cloud` runs :func:`modman.workspace.analyze` for every end effector with a bounded
number of samples (65,536 by default, about 0.3 s for the paper's arms) and keeps the centres of
the voxels on the workspace's **outer shell**: occupied voxels with a face neighbour in the empty
space connected to the outside. The workspace module's own boundary (any empty face neighbour)
also marks the inner voxels next to holes no sample fell into, which at these sample counts are
many and hide the shape; real enclosed voids are hidden behind the shell anyway. Each point is
coloured by the best manipulability reached in its voxel (viridis: dark blue is poor dexterity,
as at full stretch, yellow good; normalised to the 95th percentile).

:class:`CloudWorker` computes clouds on its own thread, so the viewer keeps redrawing meanwhile,
and remembers the last few (the demo switches between the same topologies again and again).
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from modman.kinematics import forward_kinematics
from modman.model import Model

__all__ = ["DEFAULT_SAMPLES", "DEFAULT_VOXEL", "Cloud", "CloudWorker", "outer_shell", "workspace_cloud"]

DEFAULT_SAMPLES = 1 << 16
"""Joint-space samples per end effector."""
DEFAULT_VOXEL = 0.08
"""Voxel edge, m."""
_log = logging.getLogger("modman.viz")
_CHUNK = 8192  # configurations per compiled call: other threads get the GIL between chunks
_VIRIDIS = np.array(
    [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=np.float64
)


@dataclass(frozen=True, eq=False)
class Cloud:
    """Points to draw.

    Attributes:
        points: ``(N, 3)`` world positions (voxel centres), float32.
        colors: ``(N, 3)`` sRGB colours, uint8.
        manipulability: ``(N,)`` the best manipulability reached in each voxel.
        voxel: Voxel edge, m.
    """

    points: NDArray[np.float32]
    colors: NDArray[np.uint8]
    manipulability: NDArray[np.float64]
    voxel: float


def _colormap(values: NDArray[np.float64]) -> NDArray[np.uint8]:
    """Viridis-like colours of values in [0, 1]."""
    x = np.clip(values, 0.0, 1.0) * (len(_VIRIDIS) - 1)
    k = np.minimum(x.astype(np.int64), len(_VIRIDIS) - 2)
    w = (x - k)[:, None]
    out: NDArray[np.uint8] = np.rint((1 - w) * _VIRIDIS[k] + w * _VIRIDIS[k + 1]).astype(np.uint8)
    return out


def outer_shell(index: NDArray[np.int64]) -> NDArray[np.bool_]:
    """``(V,)`` True for the voxels of ``index (V, d)`` that touch the outside by a face.

    The outside is the empty space connected to the border of the grid's bounding box (grown by
    one voxel); empty pockets enclosed by occupied voxels are not outside.
    """
    from scipy import ndimage

    if len(index) == 0:
        return np.zeros(0, dtype=bool)
    d = index.shape[1]
    cell = index - index.min(axis=0) + 1
    occupied = np.zeros(tuple(cell.max(axis=0) + 2), dtype=bool)
    occupied[tuple(cell.T)] = True
    labels, _ = ndimage.label(~occupied, structure=ndimage.generate_binary_structure(d, 1))
    outside = labels == labels[(0,) * d]
    touches = np.zeros(len(index), dtype=bool)
    for axis in range(d):
        for step in (-1, 1):
            moved = cell.copy()
            moved[:, axis] += step
            touches |= outside[tuple(moved.T)]
    return touches


def workspace_cloud(
    model: Model,
    *,
    samples: int = DEFAULT_SAMPLES,
    voxel: float = DEFAULT_VOXEL,
    shell: bool = True,
    seed: int = 0,
) -> Cloud:
    """The workspace cloud of every end effector of a model.

    Args:
        model: The robot.
        samples: Joint-space samples per end effector (bounded: the viewer stays responsive).
        voxel: Voxel edge, m.
        shell: Keep only the outer shell (:func:`outer_shell`); else every occupied voxel.
        seed: Seed of the samples.

    A model without joints gives its fixed end-effector positions.
    """
    from modman.workspace import analyze

    if model.dof == 0:
        p = forward_kinematics(model, model.zero(), backend="numpy")[:, :3, 3]
        m = np.zeros(len(p))
        return Cloud(p.astype(np.float32), _colormap(m), m, float(voxel))
    points, values = [], []
    for e in range(len(model.end_effectors)):
        grid = analyze(model, ee=e, samples=samples, voxel=voxel, seed=seed, chunk=_CHUNK).grid
        keep = outer_shell(np.asarray(grid.index)) if shell else np.ones(len(grid), dtype=bool)
        points.append(grid.centers()[keep])
        values.append(np.asarray(grid.manipulability_max)[keep])
    p, m = np.concatenate(points), np.concatenate(values)
    scale = float(np.percentile(m, 95)) if len(m) else 0.0
    colors = _colormap(m / scale if scale > 0 else np.zeros_like(m))
    return Cloud(np.ascontiguousarray(p, dtype=np.float32), colors, m, float(voxel))


class CloudWorker:
    """Computes :func:`workspace_cloud` on a thread of its own; the latest request wins.

    Args:
        on_done: Called on the worker thread with ``(model, cloud)`` when a cloud is ready.
        samples: Samples per end effector.
        voxel: Voxel edge, m.
        cache: Clouds remembered, by connection codes.
    """

    def __init__(
        self,
        on_done: Callable[[Model, Cloud], None],
        *,
        samples: int = DEFAULT_SAMPLES,
        voxel: float = DEFAULT_VOXEL,
        cache: int = 8,
    ) -> None:
        self._on_done = on_done
        self._samples = samples
        self._voxel = voxel
        self._cache: OrderedDict[str, Cloud] = OrderedDict()
        self._size = cache
        self._cond = threading.Condition()
        self._pending: Model | None = None
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="modman-viz-cloud", daemon=True)
        self._thread.start()

    def request(self, model: Model) -> None:
        """Compute the cloud of ``model`` (replacing a request not started yet)."""
        with self._cond:
            self._pending = model
            self._cond.notify()

    def close(self) -> None:
        """Stop the thread (after the cloud being computed, if any) and join it."""
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=10.0)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._stop:
                    self._cond.wait()
                if self._stop:
                    return
                model, self._pending = self._pending, None
            assert model is not None
            try:
                cloud = self._cache.get(model.codes)
                if cloud is None:
                    cloud = workspace_cloud(model, samples=self._samples, voxel=self._voxel)
                    self._cache[model.codes] = cloud
                    while len(self._cache) > self._size:
                        self._cache.popitem(last=False)
                self._cache.move_to_end(model.codes)
                self._on_done(model, cloud)
            except Exception as exc:  # a failed cloud must not stop the next one
                _log.warning("viewer: workspace cloud of %s failed: %r", model.codes, exc)
