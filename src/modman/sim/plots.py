"""Plots of a simulated run and of the repeatability experiment (matplotlib, imported lazily)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from modman.errors import ModmanError
from modman.sim.repeatability import PAPER_READINGS_MM, RepeatabilityResult
from modman.sim.runner import RunLog

__all__ = ["plot_repeatability", "plot_run"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str | Path) -> Path:
    p = Path(path)
    try:
        fig.savefig(p, dpi=110)
    except (OSError, ValueError) as exc:
        raise ModmanError(f"--plot: cannot write {str(p)!r}: {exc}") from None
    finally:
        _pyplot().close(fig)
    return p


def plot_run(log: RunLog, path: str | Path, *, title: str = "") -> Path:
    """Joint positions, velocities, tracking error and PWM of a run, one panel each."""
    plt = _pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    t = log.t - log.t[0]
    q = log.q if log.q is not None else log.q_meas
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, name in enumerate(log.joint_names):
        c = colors[k % len(colors)]
        axes[0].plot(t, q[:, k], color=c, label=name)
        axes[0].plot(t, log.q_ref[:, k], color=c, ls="--", lw=0.8)
        if log.qd is not None:
            axes[1].plot(t, log.qd[:, k], color=c)
        axes[1].plot(t, log.qd_ref[:, k], color=c, ls="--", lw=0.8)
        axes[2].plot(t, 1e3 * log.error[:, k], color=c)
        axes[3].plot(t, log.pwm[:, k], color=c)
    axes[0].set_ylabel("q (rad), -- ref")
    axes[1].set_ylabel("qd (rad/s)")
    axes[2].set_ylabel("tracking error (mrad)")
    axes[3].set_ylabel("PWM duty")
    axes[3].set_ylim(-1.05, 1.05)
    axes[3].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=4, loc="best")
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_repeatability(result: RepeatabilityResult, path: str | Path) -> Path:
    """Per-trial gauge readings of the simulation beside the paper's Table 3."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    n = len(result.readings_mm)
    trials = np.arange(1, n + 1)
    s, p = result.stats, result.paper
    ax.plot(trials, result.readings_mm, "o-", label=f"simulated (std {s.std:.4f} mm, RP {s.rp:.4f} mm)")
    paper = np.asarray(PAPER_READINGS_MM)
    ax.plot(
        np.arange(1, len(paper) + 1),
        paper,
        "s--",
        label=f"paper Table 3 (std {p.std:.4f} mm, RP {p.rp:.4f} mm)",
    )
    ax.set_xlabel("trial")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("dial gauge (mm)")
    ax.set_title(f"Repeatability, {result.codes}, seed {result.seed}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)
