"""Joint angles in OpenSim's names and signs, over time and over the gait cycle, and suspected
left/right leg swaps (docs/design.md, "Gait analysis").

Frames (lab frame, per frame): the *pelvis* frame has Z along the hip line (RHP - LHP, to the
right), Y the trunk axis (NCK - PEL) made orthogonal to it, X = Y x Z forward: the 14 joints have
no pelvis landmarks of their own (no ASIS, PSIS), so its tilt is the trunk's sagittal lean over the
hips.  The *torso* frame is the same with the shoulder line (RSH - LSH) for Z.  The reference of
the pelvis angles is the heading frame (X the frame's walking direction, Y up, Z = X x Y).

- ``pelvis_tilt``, ``pelvis_list``, ``pelvis_rotation``: the pelvis frame relative to the heading
  frame as OpenSim's body-fixed Z-X-Y rotations (``R = Rz(tilt) Rx(list) Ry(rotation)``): tilt
  positive posterior (negative: leaning forwards), list positive with the right hip lower,
  rotation positive with the right hip ahead.
- ``hip_flexion_r/l``: the thigh (HP -> KN) in the pelvis frame, ``atan2(d.X, -d.Y)``, positive
  forwards (OpenSim's flexion about Z, whatever the adduction).
- ``knee_angle_r/l``: the shank's turn from the thigh about the pelvis' Z, positive flexion (the
  ankle behind the thigh's line; Rajagopal's and OpenCap's sign, gait2392's is the opposite).
- ``ankle_angle_r/l``: 90 degrees less the angle between the shank (AK -> KN) and the foot (heel ->
  toe), positive dorsiflexion; only with foot points (else absent, never invented).
- ``arm_flex_r/l``: the upper arm (SH -> EB) in the torso frame, ``atan2(h.X, -h.Y)``, positive
  forwards; ``elbow_flex_r/l``: the angle between the upper arm and the forearm, 0 straight.
"""

from __future__ import annotations

import numpy as np

from .._model.body import JOINT_INDEX as J
from .frame import FOOT_POINTS

#: Every angle's name, in the order of ``angles.mot``.
NAMES = ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "hip_flexion_r", "hip_flexion_l", "knee_angle_r",
         "knee_angle_l", "ankle_angle_r", "ankle_angle_l", "arm_flex_r", "arm_flex_l", "elbow_flex_r", "elbow_flex_l")
#: Points over a gait cycle (0, 1, ..., 100 %).
CYCLE_POINTS = 101
#: Leg joints whose exchange between frames reads as a swap.
SWAP_JOINTS = (("RKN", "LKN"), ("RAK", "LAK"))
#: A frame-to-frame motion this many times the median that an exchange of the legs explains.
SWAP_JUMP = 3.0
SWAP_RATIO = 0.5


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dot(a, b):
    return np.sum(a * b, -1)


def body_frame(x: np.ndarray, right_a: str, right_b: str) -> np.ndarray:
    """``[N, 3, 3]``, columns X (forward), Y (up), Z (right) of the frame with Z along ``right_b ->
    right_a`` and Y the trunk axis made orthogonal to it."""
    z = _unit(x[:, J[right_a]] - x[:, J[right_b]])
    y = x[:, J["NCK"]] - x[:, J["PEL"]]
    y = _unit(y - _dot(y, z)[:, None] * z)
    return np.stack([np.cross(y, z), y, z], -1)


def _sagittal(d: np.ndarray, frame: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(_dot(d, frame[..., 0]), -_dot(d, frame[..., 1])))


def ankle_angle(knee: np.ndarray, ankle: np.ndarray, heel: np.ndarray, toe: np.ndarray) -> np.ndarray:
    """``float64[N]`` degrees: 90 less the angle between the shank (ankle -> knee) and the foot (heel
    -> toe), positive dorsiflexion; points ``[N, 3]`` in any one frame."""
    return 90.0 - np.degrees(np.arccos(np.clip(_dot(_unit(knee - ankle), _unit(toe - heel)), -1, 1)))


def joint_angles(joints_lab: np.ndarray, heading_lab: np.ndarray, feet_lab: dict | None = None) -> dict[str, np.ndarray]:
    """``{name: float64[N]}`` (degrees) of ``NAMES`` from lab-frame joints ``[N, 14, 3]``, the
    per-frame walking direction ``[N, 3]`` and, where given, the lab-frame foot points; the
    ankle angles are left out without feet."""
    x = np.asarray(joints_lab, dtype=np.float64)
    P = body_frame(x, "RHP", "LHP")
    T = body_frame(x, "RSH", "LSH")
    hx = _unit(heading_lab * np.array([1.0, 0.0, 1.0]))
    hy = np.broadcast_to([0.0, 1.0, 0.0], hx.shape)
    ref = np.stack([hx, hy, np.cross(hx, hy)], -1)
    R = np.einsum("nji,njk->nik", ref, P)                      # pelvis in the heading frame
    out = {"pelvis_tilt": np.degrees(np.arctan2(-R[:, 0, 1], R[:, 1, 1])),
           "pelvis_list": np.degrees(np.arcsin(np.clip(R[:, 2, 1], -1, 1))),
           "pelvis_rotation": np.degrees(np.arctan2(-R[:, 2, 0], R[:, 2, 2]))}
    has_feet = feet_lab is not None and all(k in feet_lab for k in FOOT_POINTS)
    for s in "RL":
        thigh = x[:, J[f"{s}KN"]] - x[:, J[f"{s}HP"]]
        shank = x[:, J[f"{s}AK"]] - x[:, J[f"{s}KN"]]
        out[f"hip_flexion_{s.lower()}"] = _sagittal(thigh, P)
        u, w = _unit(thigh), _unit(shank)
        out[f"knee_angle_{s.lower()}"] = np.degrees(np.arctan2(-_dot(np.cross(u, w), P[..., 2]), _dot(u, w)))
        if has_feet:
            out[f"ankle_angle_{s.lower()}"] = ankle_angle(x[:, J[f"{s}KN"]], x[:, J[f"{s}AK"]], feet_lab[f"{s}HE"],
                                                          feet_lab[f"{s}TO"])
        upper = x[:, J[f"{s}EB"]] - x[:, J[f"{s}SH"]]
        fore = x[:, J[f"{s}WR"]] - x[:, J[f"{s}EB"]]
        out[f"arm_flex_{s.lower()}"] = _sagittal(upper, T)
        out[f"elbow_flex_{s.lower()}"] = np.degrees(np.arccos(np.clip(_dot(_unit(upper), _unit(fore)), -1, 1)))
    return {k: out[k] for k in NAMES if k in out}


def normalise_cycle(series: np.ndarray, start: float, end: float) -> np.ndarray:
    """``float64[CYCLE_POINTS]``: ``series [N]`` over one cycle from frame ``start`` to ``end``
    (fractional), linearly interpolated at 0, 1, ..., 100 % of it."""
    t = np.linspace(start, end, CYCLE_POINTS)
    return np.interp(t, np.arange(len(series), dtype=np.float64), series)


def leg_swaps(points: np.ndarray) -> np.ndarray:
    """``bool[N]``: frames whose legs look exchanged, left for right, in ``points [N, 14, D]``
    (pixels or metres; NaN where missing).

    Between consecutive frames with both knees and ankles, the legs look exchanged when the
    motion with the sides swapped (``SWAP_JOINTS``) is under ``SWAP_RATIO`` of the motion as
    labelled and the latter is over ``SWAP_JUMP`` times its median over the walk.  Each such
    jump toggles the labelling; the frames of the labelling that holds fewer of them are flagged."""
    x = np.asarray(points, dtype=np.float64)
    idx = [J[a] for a, _ in SWAP_JOINTS] + [J[b] for _, b in SWAP_JOINTS]
    sw = [J[b] for _, b in SWAP_JOINTS] + [J[a] for a, _ in SWAP_JOINTS]
    legs = x[:, idx]
    ok = np.flatnonzero(np.isfinite(legs).all((1, 2)))
    state = np.zeros(len(x), dtype=bool)
    if len(ok) < 3:
        return state
    prev, cur = legs[ok[:-1]], legs[ok[1:]]
    same = np.linalg.norm(cur - prev, axis=-1).sum(-1)
    swap = np.linalg.norm(x[ok[1:]][:, sw] - prev, axis=-1).sum(-1)
    jump = (swap < SWAP_RATIO * same) & (same > SWAP_JUMP * np.median(same))
    flip = np.zeros(len(x), dtype=bool)
    flip[ok[1:][jump]] = True
    labelling = np.cumsum(flip) % 2 == 1
    seen = np.zeros(len(x), dtype=bool)
    seen[ok] = True
    minority = labelling[seen].mean() < 0.5
    state[seen] = labelling[seen] == minority
    return state
