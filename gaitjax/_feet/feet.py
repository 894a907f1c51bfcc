"""``reconstruct_feet``: the heel and big toe of each foot in 3-D, after the joints (docs/design.md,
"Feet").

The ankles are the reconstruction's, and the feet change no joint.  Per foot and run of frames
where its ankle, knee, heel and toe all exist: the postures (``postures``), the smoothest
sequence of them, then the rigid foot fitted to the pixels from it (``fit``, unless
``fit=False``).  Elsewhere its points are NaN, never made up.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .._errors import InputError
from .._gait.angles import body_frame
from .._gait.signal import runs
from .._model.body import FOOT_POINTS, JOINT_INDEX as J, BodyModel
from .._model.camera import Camera
from .fit import fit_foot
from .postures import (PRIOR_SHARE, accel_tol, ankle_outside, directions, estimate_lengths, foot_candidates, knowledge_cost, rays,
                       smoothest)


@dataclasses.dataclass(frozen=True)
class Feet:
    """The feet of a reconstruction.

    points : dict  ``FOOT_POINTS`` -> float64[N, 3], camera frame (m); NaN where not reconstructed
    chosen : dict  the same, the chosen postures' points before the fit
    lengths : dict  ``ankle_heel``, ``ankle_toe``, ``heel_toe`` (m)
    lengths_from : str  ``"given"`` or ``"estimated"``
    postures : int[N, 2]  the chosen posture per frame (index into ``postures.POSTURES``), right
                          then left foot; -1 where the foot is not reconstructed
    cost : float64[2]  each foot's posture cost (knowledge + smoothness), right then left
    fitted : bool  whether the rigid foot was fitted (``fit``), else ``points`` are ``chosen``
    outside : bool[N, 2]  frames whose right / left ankle angle lies beyond its range
                          (``postures.ankle_outside``)
    """

    points: dict
    chosen: dict
    lengths: dict
    lengths_from: str
    postures: np.ndarray
    cost: np.ndarray
    fitted: bool
    outside: np.ndarray

    @property
    def stacked(self) -> np.ndarray:
        """``float64[N, 4, 3]``: ``points`` in ``FOOT_POINTS`` order (``joints3d.npz``'s ``feet3d``)."""
        return np.stack([self.points[k] for k in FOOT_POINTS], 1)

    def as_dict(self) -> dict:
        """result.json's ``"feet"``."""
        return {"lengths_m": {k: round(v, 4) for k, v in self.lengths.items()}, "lengths_from": self.lengths_from,
                "frames": {k: int(np.isfinite(v).all(-1).sum()) for k, v in self.points.items()},
                "posture_cost": {s: float(c) for s, c in zip("RL", self.cost)}, "fitted": self.fitted,
                "ankle_outside_range_frames": {s: [int(i) for i in np.flatnonzero(self.outside[:, k])]
                                               for k, s in enumerate("RL")}}


def reconstruct_feet(joints3d: np.ndarray, feet2d: np.ndarray, camera: Camera, body: BodyModel, fps: float,
                     confidence: np.ndarray | None = None, lengths: dict | None = None, sigma_px: float = 2.0,
                     fit: bool = True) -> Feet:
    """The feet of a reconstruction.

    joints3d : float[N, 14, 3]   camera frame (m), NaN where not reconstructed
    feet2d : float[N, 4, 2]      undistorted pixels of ``FOOT_POINTS``, NaN where missing
    fps : float                  frames per second (the smoothness is per second squared)
    confidence : float[N, 4]     the detector's, in [0, 1] (default 1): the fit's weights
    lengths : dict               ``ankle_heel``, ``ankle_toe``, ``heel_toe`` (m), else estimated
    sigma_px : float             the pixel noise the fit weighs the reprojection by
    """
    joints3d = np.asarray(joints3d, dtype=np.float64)
    feet2d = np.asarray(feet2d, dtype=np.float64)
    n = joints3d.shape[0]
    if feet2d.shape != (n, len(FOOT_POINTS), 2):
        raise InputError(f"feet: expected foot pixels of shape ({n}, {len(FOOT_POINTS)}, 2), got {feet2d.shape}")
    conf = np.ones((n, len(FOOT_POINTS))) if confidence is None else np.asarray(confidence, dtype=np.float64)
    if not (np.isfinite(sigma_px) and sigma_px > 0):
        sigma_px = 2.0
    given = lengths is not None
    if given:
        bad = [k for k in PRIOR_SHARE if not (np.isfinite(lengths.get(k, np.nan)) and lengths.get(k, 0) > 0)]
        if bad:
            raise InputError(f"feet: length(s) {', '.join(bad)} missing or not positive")
        lengths = {k: float(lengths[k]) for k in PRIOR_SHARE}
    else:
        lengths = estimate_lengths(joints3d, feet2d, camera, body, sigma_px)
    tol = accel_tol(fps)
    whole = np.isfinite(joints3d).all((1, 2))
    frame = np.full((n, 3, 3), np.nan)
    if whole.any():
        frame[whole] = body_frame(joints3d[whole], "RHP", "LHP")
    points = {k: np.full((n, 3), np.nan) for k in FOOT_POINTS}
    chosen_pts = {k: np.full((n, 3), np.nan) for k in FOOT_POINTS}
    postures = np.full((n, 2), -1, dtype=np.int64)
    cost = np.zeros(2)
    for i, s in enumerate("RL"):
        ak, kn = joints3d[:, J[f"{s}AK"]], joints3d[:, J[f"{s}KN"]]
        px = feet2d[:, 2 * i: 2 * i + 2]
        ok = (np.isfinite(ak).all(-1) & np.isfinite(kn).all(-1) & np.isfinite(px).all((-1, -2))
              & np.isfinite(frame).all((-1, -2)))
        for a, b in runs(ok):
            cand = foot_candidates(ak[a:b], rays(px[a:b, 0], camera), rays(px[a:b, 1], camera), lengths)
            emit = knowledge_cost(cand, ak[a:b], kn[a:b], frame[a:b], lengths)
            path, c = smoothest(emit, directions(cand, ak[a:b]), tol)
            he, to = cand[np.arange(b - a), path, 0], cand[np.arange(b - a), path, 1]
            chosen_pts[f"{s}HE"][a:b], chosen_pts[f"{s}TO"][a:b] = he, to
            if fit:
                w = np.sqrt(np.clip(conf[a:b, 2 * i: 2 * i + 2], 0.0, 1.0))
                he, to = fit_foot(he, to, ak[a:b], kn[a:b], frame[a:b], px[a:b], w, camera, lengths, sigma_px, tol)
            points[f"{s}HE"][a:b], points[f"{s}TO"][a:b] = he, to
            postures[a:b, i] = path
            cost[i] += c
    return Feet(points, chosen_pts, lengths, "given" if given else "estimated", postures, cost, bool(fit),
                ankle_outside(joints3d, points))
