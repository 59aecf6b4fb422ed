"""A figure per trial: the camera's image with the detections and the grasp, and its depth."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from modman.pickplace.trial import TrialResult

__all__ = ["plot_trial", "project"]


def project(
    T_world_cam: NDArray[np.float64], K: NDArray[np.float64], points: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``(N, 2)`` pixels ``(x, y)`` of ``(N, 3)`` world points (pinhole; pixel edges at integers)."""
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    p = (points - t) @ R  # R^T (p - t), row-wise
    uv = p @ K.T
    out: NDArray[np.float64] = uv[:, :2] / uv[:, 2:3]
    return out


def _outline(
    kind: str, center: NDArray[np.float64], size: NDArray[np.float64], yaw: float
) -> NDArray[np.float64]:
    """The top face's outline in the world: a rectangle or a circle."""
    z = center[2] + 0.5 * size[2]
    if kind == "cylinder":
        a = np.linspace(0.0, 2.0 * math.pi, 33)
        r = 0.5 * size[0]
        return np.column_stack([center[0] + r * np.cos(a), center[1] + r * np.sin(a), np.full_like(a, z)])
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = 0.5 * size[0], 0.5 * size[1]
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy), (hx, hy)]
    return np.array([[center[0] + c * x - s * y, center[1] + s * x + c * y, z] for x, y in corners])


def plot_trial(result: TrialResult, path: str) -> None:
    """Write the figure of one trial: image with detections (green), the grasp's jaws (red), depth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img, scan = result.image, result.scan
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    if img is not None:
        axes[0].imshow(img.rgb)
        depth = np.where(img.depth > 0, img.depth, np.nan)
        shown = axes[1].imshow(depth, cmap="viridis")
        fig.colorbar(shown, ax=axes[1], label="depth (m)")
        K = img.intrinsics.K
        if scan is not None:
            for k, d in enumerate(scan.detections):
                uv = project(scan.T_world_cam, K, _outline(d.kind, d.center_world, d.size, d.yaw))
                axes[0].plot(uv[:, 0], uv[:, 1], color="lime", lw=1.5)
                axes[0].text(uv[0, 0], uv[0, 1], f"{k}: {d.kind}", color="lime", fontsize=8)
            g = result.grasp
            if g is not None:
                y = g.T_grasp[:3, 1]
                jaws = np.array([g.T_grasp[:3, 3] + s * 0.5 * g.opening * y for s in (-1.0, 1.0)])
                uv = project(scan.T_world_cam, K, jaws)
                axes[0].plot(uv[:, 0], uv[:, 1], "o-", color="red", lw=1.5, ms=5)
    axes[0].set_title("RGB, detections (green), grasp jaws (red)")
    axes[1].set_title("depth (no data: blank)")
    verdict = "success" if result.success else f"failed: {result.failure}"
    err = "" if result.detection_error_mm is None else f", detection error {result.detection_error_mm:.2f} mm"
    fig.suptitle(f"{verdict}{err}", fontsize=10)
    for ax in axes:
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
