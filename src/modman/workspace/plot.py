"""Workspace plots (matplotlib, imported on use): sections coloured by manipulability and the
reach-vs-height profile, in one PNG."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from modman.errors import ConfigurationError, ModmanError
from modman.workspace.result import Workspace

__all__ = ["plot"]

_PLANES = (
    (2, "z", "x", "y"),
    (1, "y", "x", "z"),
    (0, "x", "y", "z"),
)  # (fixed axis, name, horizontal, vertical)


def plot(workspace: Workspace, path: str | Path, *, dpi: int = 120) -> Path:
    """Save a figure of the workspace: three orthogonal sections through the base origin (the
    ``xy``, ``xz`` and ``yz`` voxel layers) coloured by each voxel's best manipulability, and the
    reach-vs-height profile. A planar workspace is drawn as its single plane.

    Returns:
        The path written.

    Raises:
        ConfigurationError: ``workspace`` is not a :class:`Workspace`, or ``dpi`` not a positive
            integer.
        ModmanError: The file cannot be written.
    """
    # checked before matplotlib is imported and a figure is built
    if not isinstance(workspace, Workspace):
        raise ConfigurationError(f"expected a Workspace (from analyze), got {type(workspace).__name__}")
    if isinstance(dpi, bool) or not isinstance(dpi, int | np.integer) or dpi < 1:
        raise ConfigurationError(f"dpi must be a positive integer, got {dpi!r}")
    if not isinstance(path, str | os.PathLike):
        raise ConfigurationError(f"path must be a file name, got {type(path).__name__}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = workspace.grid
    values = grid.manipulability_max
    fig, axs = plt.subplots(2, 2, figsize=(11, 9.5), constrained_layout=True)
    vmax = float(values.max()) if len(values) else 1.0
    image: Any = None
    base = grid.origin if grid.dimension == 3 else np.zeros(3)
    if grid.dimension == 3:
        for ax, (axis, name, h, v) in zip(axs.flat[:3], _PLANES, strict=True):
            img, extent = grid.section(axis, float(base[axis]), values)
            image = ax.imshow(img, origin="lower", extent=extent, cmap="viridis", vmin=0.0, vmax=vmax)
            ax.set(title=f"section {name} = {base[axis]:.2f} m", xlabel=f"{h} (m)", ylabel=f"{v} (m)")
            ax.set_aspect("equal")
    else:
        ax = axs.flat[0]
        centers = grid.centers()
        if grid.dimension == 2:
            uv = (centers - grid.origin) @ grid.basis.T
            image = ax.scatter(
                uv[:, 0], uv[:, 1], c=values, s=4, marker="s", cmap="viridis", vmin=0.0, vmax=vmax
            )
            ax.set(title="planar workspace (its own plane)", xlabel="u (m)", ylabel="v (m)")
            ax.set_aspect("equal")
        for extra in axs.flat[1:3]:
            extra.axis("off")
    if image is not None:
        fig.colorbar(
            image, ax=axs.flat[:3].tolist(), shrink=0.8, label=f"best manipulability ({workspace.axes} axes)"
        )
    prof = workspace.profile
    ax = axs.flat[3]
    ax.plot(prof.r_max, prof.height, label="farthest", color="tab:blue")
    ax.plot(prof.r_min, prof.height, label="nearest", color="tab:orange")
    ax.fill_betweenx(prof.height, prof.r_min, prof.r_max, color="tab:blue", alpha=0.15)
    ax.set(
        title="reach against height", xlabel="horizontal distance from the base axis (m)", ylabel="height (m)"
    )
    ax.legend(loc="best")
    size = f"{workspace.volume_m3:.3f} m^3" if grid.dimension == 3 else f"{workspace.area_m2:.3f} m^2"
    fig.suptitle(
        f"{workspace.codes} {workspace.ee}: {size}, reach {workspace.max_reach_m:.3f} m, "
        f"{workspace.samples:,} samples, {workspace.voxel_m * 100:g} cm voxels",
        fontsize=10,
    )
    out = Path(path)
    try:
        fig.savefig(out, dpi=dpi)
    except OSError as exc:
        raise ModmanError(f"cannot write the plot {str(out)!r}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return out
