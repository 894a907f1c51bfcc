"""Figures of a reconstruction: stick figures from the camera and from the side, and the
sagittal knee and hip angles over time (``_model.frames.sagittal_angles``: degrees, in the
torso's frame of each posture)."""

from __future__ import annotations

import io

import numpy as np

from .._model.body import SEGMENTS
from .._model.frames import sagittal_angles, travel_axes


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def _sticks(ax, xy: np.ndarray, every: int, color="tab:red"):
    """Stick figures of ``xy [frames, 14, 2]``, every ``every``-th frame, darker when later."""
    frames = range(0, xy.shape[0], every)
    for n, f in enumerate(frames):
        alpha = 0.35 + 0.65 * n / max(len(frames) - 1, 1)
        for a, b in SEGMENTS[:13]:
            ax.plot(xy[f, [a, b], 0], xy[f, [a, b], 1], color=color, lw=1.0, alpha=alpha)


def reconstruction_png(joints3d: np.ndarray, title: str, every: int | None = None) -> bytes:
    """Two panels: the recovered postures as the camera sees them (x right, y up on screen)
    and from the side (walking direction right, up up), as PNG bytes."""
    plt = _plt()
    n = joints3d.shape[0]
    every = every or max(1, n // 12)
    fwd, up = travel_axes(joints3d)
    cam_xy = np.stack([joints3d[..., 0], -joints3d[..., 1]], -1)
    side_xy = np.stack([joints3d @ fwd, joints3d @ up], -1)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    try:
        for ax, xy, name, xl, yl in ((axes[0], cam_xy, "from the camera", "x (m, right)", "-y (m, up)"),
                                     (axes[1], side_xy, "from the side", "walking direction (m)", "up (m)")):
            _sticks(ax, xy, every)
            ax.set_title(name)
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
        fig.suptitle(title)
        fig.tight_layout()
        return _png(fig)
    finally:
        plt.close(fig)


def angles_png(joints3d: np.ndarray, fps: float, title: str, truth: np.ndarray | None = None) -> bytes:
    """Sagittal knee and hip flexion over time (two panels), optionally with the truth."""
    plt = _plt()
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
        fig.tight_layout()
        return _png(fig)
    finally:
        plt.close(fig)
