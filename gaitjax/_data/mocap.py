"""Real motion capture seen by a virtual pinhole camera (docs/design.md, "Evaluation protocol").

Convention
----------
The capture's world (any up axis; BVH files are usually Y-up) is turned into the walker's
frame of ``_walker.py``: X along the walking direction, Y up, Z to the walker's right, the
ground at the capture's zero height.  The walking direction is the horizontal displacement of
the pelvis over the frames used (the mean facing of the torso when the subject hardly moves),
so ``front`` / ``front-right`` / ``side`` (``_walker.VIEWS``) mean the same as for the
synthetic walker.  The camera looks horizontally at the mid-sequence pelvis from ``distance``
metres, its centre ``height`` metres above the ground.

The head features are the head model attached rigidly to the frame of the BVH joint mapped to
NCK: a fixed rotation from the head frame (x forward, y up, z right) to that joint's local
frame, chosen so that on average over the frames the head faces the torso's forward direction.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._model.body import JOINT_INDEX as J
from .._model.body import SEGMENT_NAMES, BodyModel, HeadModel, segment_vectors
from .._model.camera import Camera
from .._model.frames import horizontal_torso_axes, world_to_walker
from .._model.geometry import unit
from .bvh import forward_kinematics, parse_bvh
from .bvh_joints import BvhJoints, _metres_per_unit
from .walker import SyntheticSequence, camera_pose, observe, parse_view


def _project_so3(M: np.ndarray) -> np.ndarray:
    """Nearest rotation to a 3x3 matrix (polar decomposition)."""
    U, _, Vt = np.linalg.svd(M)
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ S @ Vt


def head_attachment(joints: np.ndarray, neck_rotation: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Fixed rotation C ``[3, 3]``: head frame -> the NCK joint's local frame.

    Chosen as the rotation nearest to the mean over frames of ``R_neck^T B`` where
    ``B = [forward, up, right]`` (columns) is the torso's frame, so the head faces forward.
    """
    f, u, r = horizontal_torso_axes(joints, unit(np.asarray(up, dtype=np.float64)))
    B = np.stack([f, u, r], axis=-1)
    return _project_so3(np.einsum("fji,fjk->ik", neck_rotation, B))


def head_points_world(bvh: BvhJoints, head: HeadModel) -> np.ndarray:
    """Head feature points ``[F, P, 3]`` (world frame, m), rigid in the NCK joint's frame."""
    C = head_attachment(bvh.joints, bvh.neck_rotation, bvh.up_axis)
    R = bvh.neck_rotation @ C
    return bvh.joints[:, J["NCK"], None, :] + np.einsum("fij,pj->fpi", R, head.points)


#: Eye height over standing height (Drillis & Contini).
EYE_FRACTION = 0.936


def standing_height(path, units="cm", eye_suffix: str = "Eye_End") -> float:
    """A BVH subject's standing height (m): in the first frame (the rest pose of CMU files), the
    highest joint named ``*{eye_suffix}`` over the lowest joint, over ``EYE_FRACTION``.  What a
    user would give as ``--height``; the walk's own frames are not used (a walker's head sways
    and the toes dip, which put CMU 07_03 5 cm taller than 16_15 with the same skeleton)."""
    b = parse_bvh(path)
    eyes = [i for i, n in enumerate(b.names) if n.endswith(eye_suffix)]
    if not eyes:
        raise InputError(f"{path}: no joint named *{eye_suffix}, so no eye height for the standing height")
    P = forward_kinematics(b)[0][0] * _metres_per_unit(units)
    return float(P[eyes, 1].max() - P[:, 1].min()) / EYE_FRACTION


def measured_body(joints: np.ndarray) -> BodyModel:
    """Segment lengths measured from the capture: the mean over frames (the torso is not rigid)."""
    return BodyModel.from_positions(joints)


def segment_length_spread(joints: np.ndarray) -> dict[str, float]:
    """Max - min of each segment's length over the frames (m): how far from a stick figure."""
    L = np.linalg.norm(segment_vectors(joints), axis=-1)
    return {n: float(v) for n, v in zip(SEGMENT_NAMES, L.max(0) - L.min(0))}


@dataclasses.dataclass(frozen=True)
class MocapView:
    """Where the virtual camera stands: world -> camera rotation ``R`` and centre (capture world)."""

    R: np.ndarray
    centre: np.ndarray
    walking: np.ndarray


def mocap_sequence(
    bvh: BvhJoints,
    view: str | float = "front-right",
    distance: float = 5.0,
    height: float = 1.2,
    focal_px: float = 1000.0,
    noise_px: float = 0.0,
    seed: int = 0,
    head: HeadModel | None = None,
    image_size: tuple[int, int] = (1280, 720),
    pitch_deg: float | str = 0.0,
) -> tuple[SyntheticSequence, MocapView]:
    """The capture as one virtual camera sees it.

    Parameters
    ----------
    bvh : BvhJoints            the 14 joints (world frame, m) and the neck's rotation
    view : a name of ``VIEWS`` or an azimuth (degrees, 0 = straight ahead, 90 = right side)
    distance : float           metres from the mid-sequence pelvis to the camera (horizontally)
    height : float             camera centre above the ground (m)
    pitch_deg : float or "aim" the camera looks this far below the horizontal; "aim": at the
                               mid-sequence pelvis
    focal_px : float           focal length (px); the principal point is the image centre
    noise_px, seed             Gaussian pixel noise (std, px) on the 2-D points only
    head : HeadModel           default: ``HeadModel.default()``

    Returns
    -------
    (SyntheticSequence, MocapView): true joints and head points in the camera frame, their
    pixels, the camera, the measured body (mean segment lengths), the head model.

    Raises
    ------
    InputError  if a point falls behind the camera or an option is out of range.
    """
    for name, v in (("distance", distance), ("focal_px", focal_px)):
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"{name} must be a positive number, got {v}")
    if not np.isfinite(height):
        raise InputError(f"camera height must be a finite number of metres, got {height}")
    if not np.isfinite(noise_px) or noise_px < 0:
        raise InputError(f"noise_px must be a non-negative number, got {noise_px}")
    name, yaw = parse_view(view)
    head = head or HeadModel.default()
    joints_w = np.asarray(bvh.joints, dtype=np.float64)
    if joints_w.shape[0] < 3:
        raise InputError(f"need at least 3 frames, got {joints_w.shape[0]}")
    W = world_to_walker(joints_w, bvh.up_axis)
    jw = joints_w @ W.T                      # walker frame; ground at the capture's zero height
    hw = head_points_world(bvh, head) @ W.T
    mid = 0.5 * (jw[0, J["PEL"]] + jw[-1, J["PEL"]])
    Rc, centre_w = camera_pose(yaw, mid, distance, height, pitch_deg)
    camera = Camera(focal_px, focal_px, image_size[0] / 2.0, image_size[1] / 2.0)
    joints_c = (jw - centre_w) @ Rc.T
    head_c = (hw - centre_w) @ Rc.T
    j2, h2 = observe(camera, joints_c, head_c, noise_px, seed, "capture joint", "head point")
    if noise_px > 0:
        h2[:, 0] = j2[:, 0]          # one neck detection: the head's NCK is the body's
    feet_c = feet2d = None
    if bvh.feet is not None:         # their noise drawn after the joints' and head's
        feet_c = (bvh.feet @ W.T - centre_w) @ Rc.T
        feet2d = camera.project(feet_c, "capture foot point")
        if noise_px > 0:
            feet2d = feet2d + np.random.default_rng([seed, 4]).normal(0.0, noise_px, feet2d.shape)
    seq = SyntheticSequence(joints_c, head_c, j2, h2, camera, measured_body(joints_w), head,
                            float(bvh.fps), name, float(noise_px), feet_c, feet2d)
    R_world = Rc @ W
    return seq, MocapView(R_world, W.T @ centre_w, W[0])
