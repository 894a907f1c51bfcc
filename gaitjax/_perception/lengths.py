"""Segment lengths from the person's height and the sequence itself (``reconstruct --height``).

One camera cannot see metres, but it sees proportions: within one frame every segment is at
about the same depth, so the ratio of two projected lengths is the ratio of the true lengths
times their foreshortening.  The estimate:

1. per frame, each of the 13 tree segments' projected length in normalised image units
   ``|x_B - x_A|`` (pixels / focal length), from 3 px of estimated noise a running median over a
   few frames (``SMOOTHING``), divided by the torso's (NCK-PEL, upright when walking, so near
   parallel to the image plane), smoothed by a running median over ``TORSO_WINDOW`` frames;
2. the *reach bound*: a segment's projected length never exceeds its true length, and reaches
   it when the segment passes parallel to the image plane (a thigh or a shank at mid-stance, an
   arm hanging); a high percentile (``REACH_PERCENTILE``) of the ratio over all frames, not the
   maximum, so that pixel noise does not inflate it;
3. left/right symmetry: the two sides' bounds are averaged;
4. the anthropometric prior (``BodyModel.default``'s Drillis & Contini fractions) for what the
   bound cannot see: the hip half-width (horizontal, rarely parallel to the image); the shoulder
   half-width is the hips' times the median ratio of the projected shoulder and hip lines, which
   are foreshortened alike;
5. the scale from the height: thigh + shank take the prior's fraction of the height (0.491, hip
   joint to ankle joint).  The leg and not the torso: hip and ankle joints sit in the same place
   for every detector and rig, the torso's ends do not (the OpenPose neck, COCO's shoulder
   midpoint and a mocap rig's neck joint differ by 5 cm; on the CMU rig NCK-PEL is 0.324 of the
   height against the prior's 0.29, its thigh + shank 0.488 against 0.491).  Scaling by torso +
   thigh + shank made the absolute MPJPE of the CMU walks at 2 px 159, 190 and 314 mm, against
   80, 129 and 252 mm by the leg alone (the same person's rig in all three).

Returns a ``BodyModel`` (metres).  At least ``MIN_FRAMES`` frames with the torso and the segment
seen are needed; a segment seen less is taken from the prior.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._errors import InputError
from .._model.body import _TREE_FRACTIONS, JOINT_INDEX, SEGMENT_NAMES, BodyModel
from .._model.camera import Camera
from .tracks import track_sigma

REACH_PERCENTILE = 97.0
TORSO_WINDOW = 9
MIN_FRAMES = 10
#: Segments whose reach bound is used (the others, horizontal, come from the prior).
SEEN = ("RSH-REB", "LSH-LEB", "REB-RWR", "LEB-LWR", "RHP-RKN", "LHP-LKN", "RKN-RAK", "LKN-LAK")
PAIRS = (("RSH-REB", "LSH-LEB"), ("REB-RWR", "LEB-LWR"), ("RHP-RKN", "LHP-LKN"), ("RKN-RAK", "LKN-LAK"))
HEIGHT_RANGE = (0.5, 2.5)
#: ``(noise below this many px, running-median window)``: a high percentile of noisy lengths
#: overshoots (2 px on a 74 px thigh spreads it by 4 %), smoothing flattens the true peak.
#: Measured on the CMU walks (front-right, 63 frames, length RMS mean over the three, window
#: 1 / 3 / 5): 1 px 16.7 / 17.8 / 18.1 mm, 2 px 15.3 / 15.9 / 16.5, 3 px 15.6 / 14.8 / 15.1,
#: 4 px 17.9 / 14.7 / 15.0, 5 px 21.5 / 16.0 / 15.5, 8 px 35.9 / 24.8 / 23.2.
SMOOTHING = ((3.0, 1), (4.5, 3), (np.inf, 5))


def _running_median(x: np.ndarray, window: int) -> np.ndarray:
    """NaN-aware running median of ``x [N]`` over ``window`` frames (shorter at the ends)."""
    h = window // 2
    pad = np.concatenate([np.full(h, np.nan), x, np.full(h, np.nan)])
    win = np.lib.stride_tricks.sliding_window_view(pad, window)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(win, axis=-1)


def smoothing_window(pixel_sigma: float) -> int:
    """Frames of the running median each projected length gets before the reach bound, for
    2-D noise of ``pixel_sigma`` px (``SMOOTHING``)."""
    return next(w for upto, w in SMOOTHING if pixel_sigma < upto)


def projected_ratios(joints2d: np.ndarray, camera: Camera, window: int = 1) -> np.ndarray:
    """``float[N, 13]``: each tree segment's projected length (over ``window`` frames, a running
    median) over the smoothed torso's, per frame (NaN where a point is missing)."""
    uv = np.asarray(joints2d, dtype=np.float64)
    xy = (uv - [camera.cx, camera.cy]) / [camera.fx, camera.fy]
    names = SEGMENT_NAMES[:13]
    a = [JOINT_INDEX[n.split("-")[0]] for n in names]
    b = [JOINT_INDEX[n.split("-")[1]] for n in names]
    p = np.linalg.norm(xy[:, b] - xy[:, a], axis=-1)                    # [N, 13]
    if window > 1:
        p = np.stack([_running_median(p[:, k], window) for k in range(p.shape[1])], axis=1)
    torso = _running_median(p[:, names.index("NCK-PEL")], TORSO_WINDOW)
    return p / torso[:, None]


def estimate_lengths(joints2d: np.ndarray, camera: Camera, height: float,
                     pixel_sigma: float | None = None) -> BodyModel:
    """Segment lengths (m) of a person of ``height`` m from their 2-D joints ``[N, 14, 2]`` (px,
    undistorted, NaN where missing), as the module says.  ``pixel_sigma``: the points' noise
    (px), which sets the smoothing (``SMOOTHING``); default: estimated (``track_sigma``)."""
    if not np.isfinite(height) or not HEIGHT_RANGE[0] <= height <= HEIGHT_RANGE[1]:
        raise InputError(f"height {height:g} m: a person's height in metres, between {HEIGHT_RANGE[0]} and "
                         f"{HEIGHT_RANGE[1]}")
    names = list(SEGMENT_NAMES[:13])
    prior = np.array([_TREE_FRACTIONS[n] for n in names]) / _TREE_FRACTIONS["NCK-PEL"]
    if pixel_sigma is None:
        uv = np.asarray(joints2d, dtype=np.float64)
        pixel_sigma = track_sigma(uv, np.isfinite(uv).all(-1))
    ratios = projected_ratios(joints2d, camera, smoothing_window(pixel_sigma))
    q = prior.copy()
    for n in SEEN:
        r = ratios[:, names.index(n)]
        r = r[np.isfinite(r)]
        if r.size >= MIN_FRAMES:
            q[names.index(n)] = np.percentile(r, REACH_PERCENTILE)
    for left, right in PAIRS:
        i, j = names.index(left), names.index(right)
        q[i] = q[j] = 0.5 * (q[i] + q[j])
    # the shoulder line and the hip line are foreshortened alike: their projected ratio is their
    # true ratio; the hips' half-width is the prior's
    sh = ratios[:, names.index("NCK-RSH")] + ratios[:, names.index("NCK-LSH")]
    hp = ratios[:, names.index("PEL-RHP")] + ratios[:, names.index("PEL-LHP")]
    ok = np.isfinite(sh / hp) & (hp > 0)
    if ok.sum() >= MIN_FRAMES:
        q[names.index("NCK-RSH")] = q[names.index("NCK-LSH")] = prior[names.index("PEL-RHP")] * float(np.median(sh[ok] / hp[ok]))
    f = _TREE_FRACTIONS
    leg = 0.5 * (f["RHP-RKN"] + f["LHP-LKN"]) + 0.5 * (f["RKN-RAK"] + f["LKN-LAK"])
    qi = lambda n: q[names.index(n)]
    torso = height * leg / (0.5 * (qi("RHP-RKN") + qi("LHP-LKN")) + 0.5 * (qi("RKN-RAK") + qi("LKN-LAK")))
    return BodyModel.from_tree_lengths(dict(zip(names, (float(v) for v in q * torso))))
