"""The postures of a foot, their knowledge and the smoothest sequence of them (docs/design.md,
"Feet").

The paper's step, once more, on a smaller tree: each foot point lies on its ray at a known
distance from the ankle, so at one of two depths (``geometry.two_depths``).  A foot has four
postures per frame (heel near or far, toe near or far); the walking knowledge prunes them by
cost, and a search over the frames picks the smoothest sequence (least angular acceleration of
the foot), exactly, by dynamic programming over consecutive pairs of postures.

Per foot, per frame, the posture's *knowledge* cost (in units of each item's tolerance,
squared) is the sum of
- the heel-toe distance against the foot's length (``HEEL_TOE_TOL`` of it): the foot is rigid;
- the toe ahead of the heel: ``(TO - HE) . forward`` under ``AHEAD_MIN`` of the foot's length
  (per ``AHEAD_TOL``), with forward the pelvis frame's (``angles.body_frame``);
- the ankle angle (``angles``' definition, positive dorsiflexion) outside ``ANKLE_RANGE_DEG``
  (per ``ANKLE_TOL_DEG``);
- the foot in the leg's plane: the heel's and the toe's offsets from the ankle along the hip line
  (the pelvis frame's right), per ``LATERAL_TOL`` of their lengths.  Seen from the side, the
  other three items cannot tell a foot from its mirror image across the ankle's depth (toes
  turned towards the camera and away); this one can.
The *smoothness* cost of three consecutive postures is ``|u(t+1) - 2 u(t) + u(t-1)|^2`` summed
over the unit vectors ankle -> heel and ankle -> toe, per ``accel_tol(fps)`` squared: an angular
acceleration of ``ACCEL_TOL_RAD_S2`` (0.2 rad per frame squared at 30 fps; the foot swings at up
to about 10 degrees per frame squared there) costs 1.

Lengths (m): ankle-heel, ankle-toe and heel-toe, the same for both feet.  Given, or estimated:
each is the larger of its prior (``PRIOR_SHARE`` of thigh + shank) and the ``LENGTH_QUANTILE``
of what the image shows of it (a point's distance from the ankle across its ray, the heel-toe
pixels at the ankle's depth), which can only be shorter than the length (foreshortening).

"""

from __future__ import annotations

import numpy as np

from .._gait.angles import ankle_angle
from .._model.body import JOINT_INDEX as J, BodyModel
from .._model.camera import Camera
from .._model.geometry import two_depths

#: Each foot length over the leg (thigh + shank), measured on Pose2Sim's balancing trial: the
#: medians of its triangulated BODY_25B heel, big toe and ankle over 100 frames (ankle-heel
#: 0.071 and 0.072, ankle-toe 0.211 and 0.207, heel-toe 0.248 and 0.248, right and left).  One
#: person and one detector: a floor under the estimate, not a truth.
PRIOR_SHARE = {"ankle_heel": 0.071, "ankle_toe": 0.209, "heel_toe": 0.248}
#: The quantile, over frames, of a length's foreshortened image that estimates it.
LENGTH_QUANTILE = 0.75
HEEL_TOE_TOL = 0.15
AHEAD_MIN, AHEAD_TOL = 0.3, 0.2
ANKLE_RANGE_DEG, ANKLE_TOL_DEG = (-50.0, 35.0), 10.0
LATERAL_TOL = {"heel": 0.6, "toe": 0.3}
ACCEL_TOL_RAD_S2 = 180.0
#: Postures per foot: (heel root, toe root), 0 the near root, 1 the far.
POSTURES = ((0, 0), (0, 1), (1, 0), (1, 1))


def rays(pixels: np.ndarray, camera: Camera) -> np.ndarray:
    return camera.intrinsics().rays(np.asarray(pixels, dtype=np.float64))


def _across(ray: np.ndarray, point: np.ndarray) -> np.ndarray:
    """A point's distance from its ray's closest approach to ``point`` (the foreshortened length)."""
    ra = np.sum(ray * point, -1)
    return np.sqrt(np.maximum(np.sum(point * point, -1) - ra * ra, 0.0))


def leg_length(body: BodyModel) -> float:
    """Thigh + shank (m), the mean of the two sides: what ``PRIOR_SHARE`` is a share of."""
    return 0.5 * sum(body.length(f"{s}HP-{s}KN") + body.length(f"{s}KN-{s}AK") for s in "RL")


def estimate_lengths(joints3d: np.ndarray, feet2d: np.ndarray, camera: Camera, body: BodyModel,
                     sigma_px: float = 0.0) -> dict:
    """``{ankle_heel, ankle_toe, heel_toe}`` (m) for camera-frame joints ``[N, 14, 3]`` and the foot
    pixels ``[N, 4, 2]`` (``FOOT_POINTS`` order, undistorted, NaN missing): each the larger of its
    prior and the ``LENGTH_QUANTILE`` of its foreshortened image over both feet and all frames,
    the pixel noise's share taken out of each frame's square (``2 (sigma_px z / f)^2``: noise of
    ``sigma_px`` per axis lengthens a short image on average)."""
    leg = leg_length(body)
    seen = {k: [] for k in PRIOR_SHARE}
    for i, s in enumerate("RL"):
        ak = joints3d[:, J[f"{s}AK"]]
        he, to = rays(feet2d[:, 2 * i], camera), rays(feet2d[:, 2 * i + 1], camera)
        depth = np.sum(ak * 0.5 * (he + to), -1)                    # the foot's distance along its rays
        noise = 2.0 * (sigma_px * depth / camera.fx) ** 2
        seen["ankle_heel"].append(_across(he, ak) ** 2 - noise)
        seen["ankle_toe"].append(_across(to, ak) ** 2 - noise)
        seen["heel_toe"].append((np.linalg.norm(he - to, axis=-1) * depth) ** 2 - 2.0 * noise)
    out = {}
    for k, share in PRIOR_SHARE.items():
        x = np.concatenate(seen[k])
        x = x[np.isfinite(x)]
        out[k] = float(max(share * leg, np.sqrt(max(np.quantile(x, LENGTH_QUANTILE), 0.0)) if x.size else 0.0))
    return out


def foot_candidates(ak, he_ray, to_ray, lengths):
    """``[T, 4, 2, 3]``: the heel and toe of each posture (camera frame, m)."""
    hn, hf, _ = two_depths(he_ray, ak, lengths["ankle_heel"])
    tn, tf, _ = two_depths(to_ray, ak, lengths["ankle_toe"])
    th, tt = np.stack([hn, hf], -1), np.stack([tn, tf], -1)          # [T, 2]
    hi, ti = np.array([p[0] for p in POSTURES]), np.array([p[1] for p in POSTURES])
    heel = th[:, hi, None] * he_ray[:, None]
    toe = tt[:, ti, None] * to_ray[:, None]
    return np.stack([heel, toe], 2)


def knowledge_cost(cand: np.ndarray, ak: np.ndarray, kn: np.ndarray, frame: np.ndarray, lengths: dict) -> np.ndarray:
    """``[T, 4]``: the knowledge cost of each posture ``cand [T, 4, 2, 3]`` given the ankle and knee
    ``[T, 3]``, the pelvis frame ``[T, 3, 3]`` (columns forward, up, right) and the lengths (m)."""
    forward, right = frame[..., 0], frame[..., 2]
    heel_toe = lengths["heel_toe"]
    side = np.sum((cand - ak[:, None, None]) * right[:, None, None], -1)          # [T, 4, 2]
    lateral = ((side[..., 0] / (LATERAL_TOL["heel"] * lengths["ankle_heel"])) ** 2
               + (side[..., 1] / (LATERAL_TOL["toe"] * lengths["ankle_toe"])) ** 2)
    foot = cand[:, :, 1] - cand[:, :, 0]
    span = np.linalg.norm(foot, axis=-1)
    rigid = ((span - heel_toe) / (HEEL_TOE_TOL * heel_toe)) ** 2
    ahead = np.sum(foot * forward[:, None], -1) / heel_toe
    behind = (np.maximum(AHEAD_MIN - ahead, 0.0) / AHEAD_TOL) ** 2
    ankle = ankle_angle(kn[:, None], ak[:, None], cand[:, :, 0], cand[:, :, 1])
    lo, hi = ANKLE_RANGE_DEG
    out = ((np.maximum(lo - ankle, 0.0) + np.maximum(ankle - hi, 0.0)) / ANKLE_TOL_DEG) ** 2
    return rigid + behind + out + lateral


def ankle_outside(joints3d: np.ndarray, points: dict, margin_deg: float = 1.0) -> np.ndarray:
    """``bool[N, 2]``: frames whose right / left ankle angle (``joints3d [N, 14, 3]`` and the foot
    ``points``, ``FOOT_POINTS`` -> ``[N, 3]``) lies outside ``ANKLE_RANGE_DEG`` by more than
    ``margin_deg`` (the range is a soft term of the search and the fit, not a filter)."""
    lo, hi = ANKLE_RANGE_DEG
    out = []
    for s in "RL":
        with np.errstate(invalid="ignore"):
            a = ankle_angle(joints3d[:, J[f"{s}KN"]], joints3d[:, J[f"{s}AK"]], points[f"{s}HE"], points[f"{s}TO"])
        out.append((a < lo - margin_deg) | (a > hi + margin_deg))
    return np.stack(out, 1)


def directions(cand: np.ndarray, ak: np.ndarray) -> np.ndarray:
    d = cand - ak[:, None, None]
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)


def accel_tol(fps: float) -> float:
    """The smoothness tolerance per frame squared at ``fps`` (``ACCEL_TOL_RAD_S2 / fps^2``)."""
    return ACCEL_TOL_RAD_S2 / float(fps) ** 2


def smoothest(emit: np.ndarray, dirs: np.ndarray, tol: float) -> tuple[np.ndarray, float]:
    """The exact least-cost posture sequence of one run of frames: ``emit [T, S]`` per-frame costs,
    ``dirs [T, S, V, 3]`` each posture's unit vectors; the cost of a path is its emissions plus,
    for every three consecutive frames, ``sum_v |u(t+1) - 2 u(t) + u(t-1)|^2 / tol^2``.

    Dynamic programming over pairs of consecutive postures (``S^2`` states, ``S^3`` moves a
    frame).  Returns ``(int[T] postures, cost)``; ties go to the lowest index."""
    T, S = emit.shape
    if T == 1:
        k = int(np.argmin(emit[0]))
        return np.array([k]), float(emit[0, k])
    V = emit[0][:, None] + emit[1][None, :]                       # [a, b]: postures at t-1, t
    back = []
    for t in range(2, T):
        acc = dirs[t][None, None] - 2.0 * dirs[t - 1][None, :, None] + dirs[t - 2][:, None, None]
        move = np.sum(acc * acc, axis=(-1, -2)) / tol ** 2     # [a, b, c]
        total = V[:, :, None] + move
        arg = np.argmin(total, axis=0)                               # [b, c]: the best a
        V = np.take_along_axis(total, arg[None], 0)[0] + emit[t][None, :]
        back.append(arg)
    b, c = np.unravel_index(int(np.argmin(V)), V.shape)
    cost = float(V[b, c])
    path = [c, b]
    for arg in reversed(back):
        b, c = arg[b, c], b
        path.append(b)
    return np.array(path[::-1]), cost


