"""A series of pick-and-place trials: what ``modman pick-and-place`` runs.

Trial ``k`` of a run with seed ``S`` is seeded with ``SeedSequence([S, k])`` (its objects, sensor
noise and RANSAC), so a trial is reproducible alone. ``images_dir`` receives each trial's colour
image (``trial_001_rgb.png``) and depth (``trial_001_depth.npy``, metres, 0 = no data), and with
``plot`` a figure of the image, the detections and the grasp (``trial_001_plot.png``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modman import validate
from modman.errors import ConfigurationError, ModmanError
from modman.model import Model
from modman.pickplace.trial import Observer, PickPlaceOptions, TrialResult, check_gripper, run_trial
from modman.pickplace.world import DEFAULT_SCENE, Workcell
from modman.scene import Scene

__all__ = ["DEFAULT_CODES", "MAX_TRIALS", "PickPlaceReport", "run_trials", "trial_seed"]

DEFAULT_CODES = "00010-21114-00212-22214-00512-23112-00401"
"""The paper's 6-DOF right arm with the gripper (004) in place of the dummy end effector."""
MAX_TRIALS = 1000
"""The most trials of one run (OUR CHOICE: about an hour at 3 s a trial)."""


@dataclass(frozen=True, slots=True)
class PickPlaceReport:
    """The trials of a run.

    Attributes:
        trials: One :class:`TrialResult` each.
        wall_time_s: Wall time of the whole run (s).
    """

    trials: tuple[TrialResult, ...]
    wall_time_s: float

    @property
    def success_rate(self) -> float:
        """Share of successful trials."""
        return sum(t.success for t in self.trials) / len(self.trials) if self.trials else 0.0

    def to_json(self) -> dict[str, object]:
        """The JSON document of ``modman pick-and-place --json``: ``trials`` and ``success_rate``."""
        return {"trials": [t.to_json() for t in self.trials], "success_rate": self.success_rate}


def trial_seed(seed: int, k: int) -> int:
    """The seed of trial ``k`` (from 0) of a run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, k]).generate_state(1, dtype=np.uint32)[0])


def check_workcell(scene: Scene, options: PickPlaceOptions) -> tuple[Workcell, PickPlaceOptions]:
    """The checked workcell of ``scene`` and the options to use with it.

    The pick area is ``options``' when it lies on the table's top; otherwise it is moved to the
    centre of the table's top and shrunk to fit 5 cm inside its edges (OUR CHOICE: a scene file
    names no pick area), so a table out of the arm's reach gives trials that fail as out of reach.

    Raises:
        ConfigurationError: A missing table or tray, a table top smaller than 10 cm, or a tray
            below the table's top.
    """
    from dataclasses import replace

    cell = Workcell.of(scene)
    c = np.asarray(options.pick_center, dtype=np.float64)
    h = np.asarray(options.pick_half, dtype=np.float64)
    lo, hi = cell.table.lower[:2], cell.table.upper[:2]
    if cell.tray_floor < cell.table_height - 1e-9:
        raise ConfigurationError(f"{scene.source}: the tray's top is below the table's top")
    if np.all(c - h >= lo) and np.all(c + h <= hi):
        return cell, options
    room = 0.5 * (hi - lo) - 0.05
    if np.any(room <= 0.0):
        raise ConfigurationError(
            f"{scene.source}: the table's top is too small for objects (at least 10 x 10 cm)"
        )
    center = 0.5 * (lo + hi)
    half = np.minimum(h, room)
    return cell, replace(
        options,
        pick_center=(float(center[0]), float(center[1])),
        pick_half=(float(half[0]), float(half[1])),
    )


def run_trials(
    model: Model,
    *,
    trials: int = 1,
    seed: int = 0,
    scene: Scene | None = None,
    options: PickPlaceOptions | None = None,
    images_dir: str | os.PathLike[str] | None = None,
    plot: bool = False,
    progress: Callable[[int, TrialResult], None] | None = None,
    observer: Observer | None = None,
) -> PickPlaceReport:
    """Run ``trials`` pick-and-place trials (see :func:`~modman.pickplace.trial.run_trial`).

    Args:
        model: The arm with a gripper ending its first chain.
        trials: Number of trials, 1 to :data:`MAX_TRIALS`.
        seed: Seed of the run (an integer >= 0).
        scene: Table, tray and other fixtures (:data:`~modman.pickplace.world.DEFAULT_SCENE`).
        options: :class:`PickPlaceOptions`.
        images_dir: An existing directory for each trial's images, or None.
        plot: Also write a figure per trial into ``images_dir``.
        progress: Called after each trial with its index (from 0) and result.
        observer: Told each trial's world, image and motion (a viewer), or None.

    Raises:
        ConfigurationError: Bad arguments, a model without a gripper, a bad workcell, or an
            images directory that does not exist or cannot be written.
    """
    n = validate.integer(trials, "trials", low=1, high=MAX_TRIALS)
    seed = validate.integer(seed, "seed", low=0, high=2**63 - 1)
    opts = options if options is not None else PickPlaceOptions()
    if not isinstance(opts, PickPlaceOptions):
        raise ConfigurationError(f"options must be PickPlaceOptions, got {type(opts).__name__}")
    check_gripper(model)
    cell, opts = check_workcell(DEFAULT_SCENE if scene is None else scene, opts)
    out_dir: Path | None = None
    if images_dir is not None:
        out_dir = Path(images_dir)
        if not out_dir.is_dir():
            raise ConfigurationError(f"images directory {str(out_dir)!r} does not exist")
    elif plot:
        raise ConfigurationError("a plot per trial needs a directory for the images (--images DIR)")
    wall0 = time.perf_counter()
    results: list[TrialResult] = []
    for k in range(n):
        res = run_trial(model, workcell=cell, seed=trial_seed(seed, k), options=opts, observer=observer)
        if out_dir is not None:
            _save(out_dir, k, res, plot)
        results.append(res)
        if progress is not None:
            progress(k, res)
    return PickPlaceReport(trials=tuple(results), wall_time_s=time.perf_counter() - wall0)


def _save(out_dir: Path, k: int, res: TrialResult, plot: bool) -> None:
    stem = out_dir / f"trial_{k + 1:03d}"
    if res.image is None:
        return
    from PIL import Image

    try:
        Image.fromarray(np.asarray(res.image.rgb)).save(f"{stem}_rgb.png")
        np.save(f"{stem}_depth.npy", np.asarray(res.image.depth, dtype=np.float32))
        if plot:
            from modman.pickplace.plots import plot_trial

            plot_trial(res, f"{stem}_plot.png")
    except OSError as exc:
        raise ModmanError(f"--images: cannot write into {str(out_dir)!r}: {exc.strerror or exc}") from None
