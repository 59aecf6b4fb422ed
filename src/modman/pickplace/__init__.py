"""The paper's vision-based pick-and-place (section II-C) in simulation: ``modman.pickplace``.

Quick start::

    from modman.pickplace import run_trials

    report = run_trials("00010-21114-00212-22214-00512-23112-00401", trials=5, seed=0)
    report.success_rate, [t.failure for t in report.trials]

The world (:mod:`modman.pickplace.world`), one trial (:mod:`modman.pickplace.trial`) and a
series of them (:mod:`modman.pickplace.task`).
"""

from __future__ import annotations

import os

if not os.environ.get("DISPLAY"):  # before mujoco's first import (see modman.perception)
    os.environ.setdefault("MUJOCO_GL", "egl")

from modman.pickplace.trial import PickPlaceOptions, TrialResult, run_trial
from modman.pickplace.world import DEFAULT_SCENE, ObjectSpec, Workcell

__all__ = ["DEFAULT_SCENE", "ObjectSpec", "PickPlaceOptions", "TrialResult", "Workcell", "run_trial"]
