"""Body frames and joint angles: of one posture, of a whole path, of a capture's world.

Each frame has its own name because each answers a different question:

- ``torso_frame(pos)``: per posture, ``(forward, up, left)`` from the torso alone (camera
  frame): ``up = NCK - PEL``, ``left = LSH - RSH`` made orthogonal to up, ``forward = left x
  up``; for a person facing the camera, forward is -z.  The knowledge (walking rules 1-4 in
  single-frame form) and the sagittal angles are measured in it.
- ``path_walking_frame(joints3d, forward)``: one ``(forward, up, left)`` for a whole path: the
  mean torso up, and the walking direction (given, e.g. the head's facing, or the mean torso
  forward) made orthogonal to it.  Rules 3-5 are scored in it.
- ``travel_axes(joints3d)``: ``(forward, up)`` of a sequence from the pelvis' travel, for
  drawing it from the side.
- ``horizontal_torso_axes(joints, up)`` and ``world_to_walker(joints, up)``: the frames of a
  motion capture's world (any up axis), which ``mocap`` turns into the walker's frame.

Angles are in degrees.  A limb's *swing* is the signed angle of its upper segment (upper arm,
thigh) out of the torso's frontal plane, positive forwards; *flexion* at a joint is signed
about the torso's left axis, positive when the distal segment turns backwards (a knee).
"""

from __future__ import annotations

import numpy as np

from .body import JOINT_INDEX as J
from .geometry import unit


def torso_unit(v):
    """``unit(v, additive=True)``: the normalisation the torso frame and the knowledge's angles
    use (see ``geometry.unit``)."""
    return unit(v, additive=True)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` of vectors ``[..., 3]``, the same products and differences written out
    per component: the same bits, without ``np.cross``'s copies (2-3x faster on the tree's
    ``[F, 8192, 3]``)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.sum(a * b, -1)`` of vectors ``[..., 3]``: the same sum, in the same order."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def torso_frame(pos: np.ndarray):
    """Unit (forward, up, left) vectors ``[..., 3]`` of postures ``[..., 14, 3]``."""
    up = torso_unit(pos[..., J["NCK"], :] - pos[..., J["PEL"], :])
    left = pos[..., J["LSH"], :] - pos[..., J["RSH"], :]
    left = torso_unit(left - np.sum(left * up, -1, keepdims=True) * up)
    return _cross(left, up), up, left


def swing_deg(pos: np.ndarray, upper: str, lower: str, forward: np.ndarray | None = None) -> np.ndarray:
    """Signed forward swing (degrees) of segment upper->lower out of the frontal plane.
    ``forward``: ``torso_frame(pos)[0]``, if the caller has it."""
    if forward is None:
        forward, _, _ = torso_frame(pos)
    seg = torso_unit(pos[..., J[lower], :] - pos[..., J[upper], :])
    return np.degrees(np.arcsin(np.clip(_dot(seg, forward), -1.0, 1.0)))


def flexion_deg(pos: np.ndarray, a: str, b: str, c: str, left: np.ndarray | None = None) -> np.ndarray:
    """Signed flexion (degrees) at joint b of the chain a-b-c about the torso's left axis.

    Positive when segment b->c turns backwards relative to a->b (a knee's natural flexion),
    negative when it turns forwards (an elbow's natural flexion).  ``left``:
    ``torso_frame(pos)[2]``, if the caller has it.
    """
    if left is None:
        _, _, left = torso_frame(pos)
    u = torso_unit(pos[..., J[b], :] - pos[..., J[a], :])
    w = torso_unit(pos[..., J[c], :] - pos[..., J[b], :])
    return np.degrees(np.arctan2(_dot(_cross(u, w), left), _dot(u, w)))


def sagittal_angles(joints3d: np.ndarray) -> dict[str, np.ndarray]:
    """Knee and hip flexion (degrees) per frame in each posture's ``torso_frame``: keys
    ``right_knee``, ``left_knee``, ``right_hip``, ``left_hip``, each ``float64[frames]``.

    Knee flexion is ``flexion_deg(HP, KN, AK)``; hip flexion the thigh's angle in the sagittal
    plane from the torso's downward axis, positive forwards.
    """
    forward, up, _ = torso_frame(joints3d)
    out = {}
    for side, s in (("right", "R"), ("left", "L")):
        out[f"{side}_knee"] = flexion_deg(joints3d, f"{s}HP", f"{s}KN", f"{s}AK")
        thigh = joints3d[..., J[f"{s}KN"], :] - joints3d[..., J[f"{s}HP"], :]
        out[f"{side}_hip"] = np.degrees(np.arctan2(np.sum(thigh * forward, -1), -np.sum(thigh * up, -1)))
    return out


def path_walking_frame(joints3d: np.ndarray, forward: np.ndarray | None = None):
    """(forward, up, left) unit vectors [3] of a path ``joints3d [N, 14, 3]``."""
    up = unit(unit(joints3d[:, J["NCK"]] - joints3d[:, J["PEL"]]).mean(0))
    if forward is None:
        left = (joints3d[:, J["LSH"]] - joints3d[:, J["RSH"]]).mean(0)
        forward = np.cross(left, up)
    forward = np.asarray(forward, dtype=np.float64)
    forward = unit(forward - np.dot(forward, up) * up)
    return forward, up, np.cross(up, forward)


def travel_axes(joints3d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal walking direction and up (unit, camera frame) of a sequence, for a side view.

    Up is the mean torso axis; the walking direction the pelvis' travel made orthogonal to it
    (the mean torso forward when the pelvis moves 0.2 m or less).
    """
    forward, up, _ = torso_frame(joints3d)
    u = torso_unit(up.mean(0))
    travel = joints3d[-1, J["PEL"]] - joints3d[0, J["PEL"]]
    travel = travel - (travel @ u) * u
    f = travel if np.linalg.norm(travel) > 0.2 else forward.mean(0) - (forward.mean(0) @ u) * u
    return torso_unit(f), u


#: Pelvis displacement (m) below which ``world_to_walker`` takes the walking direction from
#: the torso instead.
MIN_TRAVEL_M = 0.2


def horizontal_torso_axes(joints: np.ndarray, up: np.ndarray):
    """Per-frame (forward, up, right) unit vectors ``[F, 3]`` of a captured body (world frame).

    Up is the world's; right is the shoulder line made horizontal; forward = up x right.
    """
    right = joints[:, J["RSH"]] - joints[:, J["LSH"]]
    right = unit(right - (right @ up)[:, None] * up)
    forward = np.cross(up, right)
    return forward, np.broadcast_to(up, right.shape), right


def world_to_walker(joints: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation ``[3, 3]`` from a capture's world to the walker frame (rows: X along the walking
    direction, Y up, Z to the walker's right).  The walking direction is the pelvis' horizontal
    travel, or the mean torso forward when it travels less than ``MIN_TRAVEL_M``."""
    up = unit(np.asarray(up, dtype=np.float64))
    travel = joints[-1, J["PEL"]] - joints[0, J["PEL"]]
    travel = travel - (travel @ up) * up
    if np.linalg.norm(travel) >= MIN_TRAVEL_M:
        fwd = unit(travel)
    else:
        fwd = horizontal_torso_axes(joints, up)[0].mean(0)
        fwd = unit(fwd - (fwd @ up) * up)
    return np.stack([fwd, up, np.cross(fwd, up)])
