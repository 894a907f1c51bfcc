"""The walker's own frame: which way is up and which way the person walks, from the sequence.

Knowledge in the walker's frame means the same thing from every camera angle (docs/design.md,
"Knowledge in the walker's frame").  Two estimates:

- ``up``: the direction every walking velocity is perpendicular to (level ground), completed by
  a hint where the velocities span only one direction (a straight walk): the smallest
  eigenvector of ``mean(v v^T) + mu (I - h h^T)`` over the unit velocities ``v`` of a track, with
  ``h`` the mean torso axis (after the refinement) or the head's up axis (before it).  The torso
  alone leans (0-5 degrees forwards on real walks); the velocity fixes that component.
- ``forward[n]``: the track's velocity over a window of ``2 half + 1`` frames around frame n (a
  linear fit; at the ends of the track the window keeps its length and shifts inwards, and
  ``turn_ends`` turns those frames on at the walk's turn rate), made horizontal; so curved and
  turning walks keep working.  The window spans 4/3 s
  (``HALF_WINDOW_S``), more than a stride of a normal walk (1.0-1.2 s): each step sways the pelvis
  and the neck sideways, and a fit over less than a stride follows the sway (+-8 degrees on CMU
  07_03, which a truncated window at the ends doubled), the heading the walker-frame knowledge
  then measures the girdles against.  Its sign along the travel line comes from the ``facing``
  hint (the head's facing, or the torso's forward).
"""

from __future__ import annotations

import numpy as np

from .._model.body import JOINT_INDEX as J
from .._model.geometry import unit

#: Weight of the up hint against the velocities (dimensionless; the velocity term is <= 1).
HINT_WEIGHT = 0.05
#: Half-width (s) of the window over which the walking direction is fitted (see the module
#: docstring).  Measured on the discrete stage, noise-free, camera at 1 m: CMU 07_03 head-on
#: 15.1 mm with the old 15-frame half-width truncated at the ends, 5.5 mm with 20 frames kept
#: whole; from behind 17.9 -> 9.5 mm, 16_15 head-on 14.3 -> 8.7 mm.
HALF_WINDOW_S = 2.0 / 3.0


#: Turn rates (deg/s) under this are taken for the steps' sway when the ends are turned on
#: (``turn_ends``); a 90-degree turn over a few strides is 30 deg/s.
TURN_DEAD_BAND = 10.0


def window_half(fps: float) -> int:
    """The window's half-width in frames at ``fps`` (``HALF_WINDOW_S``; 20 at 30 fps)."""
    return max(1, int(round(HALF_WINDOW_S * float(fps))))


#: Half-width (frames) at 30 fps, the default of the functions that take frames.
HALF_WINDOW = window_half(30.0)


def track_velocity(track: np.ndarray, half: int = HALF_WINDOW) -> np.ndarray:
    """Least-squares slope of ``track [N, 3]`` over a window of ``2 half + 1`` frames around each
    frame, shifted inwards at the ends (the whole track where it is shorter): ``[N, 3]`` (m/frame)."""
    track = np.asarray(track, dtype=np.float64)
    n = track.shape[0]
    w = min(2 * half + 1, n)
    if w < 2:
        return np.zeros_like(track)
    t = np.arange(w, dtype=np.float64) - 0.5 * (w - 1)
    windows = np.lib.stride_tricks.sliding_window_view(track, w, axis=0)     # [n - w + 1, 3, w]
    slopes = windows @ t / float(t @ t)                                      # [n - w + 1, 3]
    start = np.clip(np.arange(n) - half, 0, n - w)
    return slopes[start]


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
    fwd = unit(fwd)
    return up, fwd if slow.any() else turn_ends(fwd, up, half)


def turn_ends(fwd: np.ndarray, up: np.ndarray, half: int) -> np.ndarray:
    """``forward [N, 3]`` with the first and last ``half`` frames, whose shifted windows give them
    their neighbour's heading, turned on at the turn rate of the next ``2 half + 1`` frames (a
    least-squares line through their headings) less ``TURN_DEAD_BAND`` (deg/s): the headings of a
    straight walk still sway a few degrees with the steps, and a rate fitted to that sway, carried
    to the ends, put CMU 07_03 seen from behind at 12.7 mm against 9.5 mm with the ends held.
    ``half`` is taken for ``window_half(fps)``: the band per frame is read from it."""
    n = fwd.shape[0]
    inner = np.arange(half, n - half)
    if len(inner) < 2:
        return fwd
    e1 = unit(np.cross(up, fwd[half]))
    e2 = np.cross(e1, up)                                # forward at frame `half`, e1 to its left
    ang = np.unwrap(np.arctan2(fwd @ e1, fwd @ e2))
    band = np.radians(TURN_DEAD_BAND) * HALF_WINDOW_S / half   # rad per frame
    for ends, near in ((np.arange(half), inner[:2 * half + 1]), (np.arange(n - half, n), inner[-(2 * half + 1):])):
        rate = np.polyfit(near.astype(np.float64), ang[near], 1)[0]
        rate = np.sign(rate) * max(abs(rate) - band, 0.0)
        edge = near[0] if ends[0] == 0 else near[-1]
        ang[ends] = ang[edge] + rate * (ends - edge)
    return np.cos(ang)[:, None] * e2 + np.sin(ang)[:, None] * e1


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
