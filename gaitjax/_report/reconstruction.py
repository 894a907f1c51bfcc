"""Figures of a reconstruction: stick figures from the camera and from the side, and the
sagittal knee and hip angles over time (``_model.frames.sagittal_angles``: degrees, in the
torso's frame of each posture)."""

from __future__ import annotations

import numpy as np

from .._model.frames import sagittal_angles, travel_axes
from .figures import margins, plot_sticks, png, pyplot


def reconstruction_png(joints3d: np.ndarray, title: str, every: int | None = None) -> bytes:
    """Two panels: the recovered postures as the camera sees them (x right, y up on screen)
    and from the side (walking direction right, up up), as PNG bytes.  Frames with NaN joints
    (not reconstructed) are left out."""
    plt = pyplot()
    joints3d = joints3d[np.isfinite(joints3d).all((1, 2))]
    n = joints3d.shape[0]
    every = every or max(1, n // 12)
    fwd, up = travel_axes(joints3d)
    cam_xy = np.stack([joints3d[..., 0], -joints3d[..., 1]], -1)
    side_xy = np.stack([joints3d @ fwd, joints3d @ up], -1)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    try:
        for ax, xy, name, xl, yl in ((axes[0], cam_xy, "from the camera", "x (m, right)", "-y (m, up)"),
                                     (axes[1], side_xy, "from the side", "walking direction (m)", "up (m)")):
            plot_sticks(ax, xy, "tab:red", lw=1.0, every=every, fade=True)
            ax.set_title(name)
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        fig.suptitle(title)
        margins(fig, wspace=0.3)
        return png(fig, 110)
    finally:
        plt.close(fig)


def angles_png(joints3d: np.ndarray, fps: float, title: str, truth: np.ndarray | None = None) -> bytes:
    """Sagittal knee and hip flexion over time (two panels), optionally with the truth; frames
    with NaN joints (not reconstructed) are gaps in the curves."""
    plt = pyplot()
    t = np.arange(joints3d.shape[0]) / fps
    ang = sagittal_angles(joints3d)
    ref = sagittal_angles(truth) if truth is not None else None
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    try:
        for ax, joint in zip(axes, ("knee", "hip")):
            for side, color in (("right", "tab:red"), ("left", "tab:blue")):
                key = f"{side}_{joint}"
                ax.plot(t, ang[key], color=color, label=f"{side}")
                if ref is not None:
                    ax.plot(t, ref[key], color=color, ls="--", lw=0.8, label=f"{side} (true)")
            ax.set_ylabel(f"{joint} flexion (deg)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, loc="upper right")
        axes[-1].set_xlabel("time (s)")
        fig.suptitle(title)
        margins(fig, hspace=0.12)
        return png(fig, 110)
    finally:
        plt.close(fig)
