"""Figures of a reconstruction: stick figures from the camera and from the side, and the
sagittal knee and hip angles over time.

Angles (degrees), in the torso's frame of each posture (``_knowledge.torso_frame``):
knee flexion is the signed angle from the thigh to the shank, positive when the shank turns
backwards (``flexion_deg(HP, KN, AK)``); hip flexion is the thigh's angle in the sagittal plane
from the torso's downward axis, positive forwards.
"""

from __future__ import annotations

import io

import numpy as np

from .._candidates.knowledge import flexion_deg, torso_frame
from .._model.body import JOINT_INDEX as J
from .._model.body import SEGMENTS


def _unit(v):
    return v / (np.linalg.norm(v, axis=-1, keepdims=True) + 1e-12)


def sagittal_angles(joints3d: np.ndarray) -> dict[str, np.ndarray]:
    """Knee and hip flexion (degrees) per frame: keys ``right_knee``, ``left_knee``,
    ``right_hip``, ``left_hip``, each ``float64[frames]``."""
    forward, up, _ = torso_frame(joints3d)
    out = {}
    for side, s in (("right", "R"), ("left", "L")):
        out[f"{side}_knee"] = flexion_deg(joints3d, f"{s}HP", f"{s}KN", f"{s}AK")
        thigh = joints3d[..., J[f"{s}KN"], :] - joints3d[..., J[f"{s}HP"], :]
        out[f"{side}_hip"] = np.degrees(np.arctan2(np.sum(thigh * forward, -1), -np.sum(thigh * up, -1)))
    return out


def side_axes(joints3d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal walking direction and up (unit, camera frame) of a sequence, for a side view.

    Up is the mean torso axis; the walking direction the pelvis' travel made orthogonal to it
    (the mean torso forward when the pelvis hardly moves).
    """
    forward, up, _ = torso_frame(joints3d)
    u = _unit(up.mean(0))
    travel = joints3d[-1, J["PEL"]] - joints3d[0, J["PEL"]]
    travel = travel - (travel @ u) * u
    f = travel if np.linalg.norm(travel) > 0.2 else forward.mean(0) - (forward.mean(0) @ u) * u
    return _unit(f), u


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
    fwd, up = side_axes(joints3d)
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
