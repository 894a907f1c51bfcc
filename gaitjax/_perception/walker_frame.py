"""The walker's own frame: which way is up and which way the person walks, from the sequence.

Knowledge in the walker's frame means the same thing from every camera angle (docs/design.md,
"Knowledge in the walker's frame").  Two estimates:

- ``up``: the direction every walking velocity is perpendicular to (level ground), completed by
  a hint where the velocities span only one direction (a straight walk): the smallest
  eigenvector of ``mean(v v^T) + mu (I - h h^T)`` over the unit velocities ``v`` of a track, with
  ``h`` the mean torso axis (after the refinement) or the head's up axis (before it).  The torso
  alone leans (0-5 degrees forwards on real walks); the velocity fixes that component.
- ``forward[n]``: the track's velocity over a window of ``2 half + 1`` frames (a linear fit), made
  horizontal; so curved and turning walks keep working.  Its sign along the travel line comes
  from the ``facing`` hint (the head's facing, or the torso's forward).
"""

from __future__ import annotations

import numpy as np

from .._model.body import JOINT_INDEX as J
from .._model.geometry import unit

#: Weight of the up hint against the velocities (dimensionless; the velocity term is <= 1).
HINT_WEIGHT = 0.05
#: Half-width (frames) of the window over which the walking direction is fitted.
HALF_WINDOW = 15


def track_velocity(track: np.ndarray, half: int = HALF_WINDOW) -> np.ndarray:
    """Least-squares slope of ``track [N, 3]`` over a window of +-half frames: ``[N, 3]`` (m/frame)."""
    n = track.shape[0]
    out = np.zeros_like(track)
    t = np.arange(n, dtype=np.float64)
    for lo in range(n):
        a, b = max(0, lo - half), min(n, lo + half + 1)
        tt = t[a:b] - t[a:b].mean()
        den = float(tt @ tt)
        out[lo] = (tt @ (track[a:b] - track[a:b].mean(0))) / den if den > 0 else 0.0
    return out


def estimate_up(velocity: np.ndarray, hint: np.ndarray, weight: float = HINT_WEIGHT) -> np.ndarray:
    """Unit up ``[3]``: perpendicular to the velocities, towards ``hint`` (see the module docstring)."""
    v = unit(velocity)
    h = unit(np.asarray(hint, dtype=np.float64))
    M = v.T @ v / max(len(v), 1) + weight * (np.eye(3) - np.outer(h, h))
    up = np.linalg.eigh(M)[1][:, 0]
    return up if up @ h >= 0 else -up


def walker_frame(track: np.ndarray, up_hint: np.ndarray, facing: np.ndarray,
                 up: np.ndarray | None = None, half: int = HALF_WINDOW):
    """``(up [3], forward [N, 3])`` from a root track ``[N, 3]`` (m, camera frame).

    ``up_hint [3]``: roughly up (the mean torso axis, or the head's up axis); ``facing [3]`` or
    ``[N, 3]``: roughly forward, for the sign of the travel direction; ``up``: given (e.g. from a
    known camera pitch or floor normal), not estimated.
    """
    vel = track_velocity(np.asarray(track, dtype=np.float64), half)
    up = estimate_up(vel, up_hint) if up is None else unit(np.asarray(up, dtype=np.float64))
    fwd = vel - (vel @ up)[:, None] * up
    facing = np.broadcast_to(np.asarray(facing, dtype=np.float64), fwd.shape)
    face = facing - (facing @ up)[:, None] * up
    slow = np.linalg.norm(fwd, axis=-1) < 1e-6          # standing still: face the facing direction
    fwd = np.where(slow[:, None], face, fwd)
    if np.sum(fwd * face) < 0:                           # one sign for the whole track
        fwd = -fwd
    return up, unit(fwd)


def frame_from_posture(joints3d: np.ndarray, up: np.ndarray | None = None, half: int = HALF_WINDOW):
    """The walker frame of a recovered sequence ``[N, 14, 3]``: the pelvis track, the mean torso
    axis as the up hint, the torso's forward (left x up) for the sign."""
    x = np.asarray(joints3d, dtype=np.float64)
    axis = unit(x[:, J["NCK"]] - x[:, J["PEL"]])
    left = x[:, J["LSH"]] - x[:, J["RSH"]]
    return walker_frame(x[:, J["PEL"]], axis.mean(0), np.cross(left, axis).mean(0), up, half)


def frame_from_head(neck: np.ndarray, R: np.ndarray, up: np.ndarray | None = None, half: int = HALF_WINDOW):
    """The walker frame before any posture is known: the head pose's neck track, the head's up
    axis as the hint, its facing for the sign.  ``R [N, 3, 3]``: head -> camera (x forward, y up)."""
    return walker_frame(neck, R[:, :, 1].mean(0), R[:, :, 0], up, half)
