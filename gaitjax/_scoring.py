"""A reconstruction scored against a 3-D reference of the same frames (``gaitjax score``).

Both are ``[frames, 14, 3]`` in the same frame (metres; the camera's, for ``reconstruct``'s
joints).  The reconstruction's frame ``f`` is the reference's ``f + offset``; a frame is scored
where both have it and all 14 joints of both are finite (a reconstruction's NaN rows: frames
outside its segments; a reference's: a joint too few cameras saw).  The metrics are
``_metrics.field_metrics``' (absolute, root-relative, PA-MPJPE, the root's error, the gross
rate) over the scored frames, and per joint the mean absolute, root-relative and PA errors.

``score_feet`` scores a reconstruction's heels and big toes the same way, per point, in the
frames where both have the point and its foot's knee and ankle: the mean distance (absolute, and
relative to its own ankle) and each foot's ankle angle against the reference's.
"""

from __future__ import annotations

import numpy as np

from ._errors import InputError
from ._metrics import PELVIS, field_metrics, joint_errors, procrustes_align
from ._gait.angles import ankle_angle
from ._model.body import FOOT_POINTS, JOINT_INDEX, JOINTS


def _as_joints(x, what: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 3 or x.shape[1:] != (len(JOINTS), 3):
        raise InputError(f"{what}: expected [frames, {len(JOINTS)}, 3] joints, got shape {list(x.shape)}")
    return x


def score(joints3d, reference, offset: int = 0) -> dict:
    """The metrics of ``joints3d [N, 14, 3]`` against ``reference [M, 14, 3]`` (m in, mm out), as
    the module says: the ``field_metrics`` keys, ``per_joint_mm`` (joint -> ``mpjpe``, ``rootrel``,
    ``pa``), ``root_offset_mm`` (the mean of the pelvis' error vector: x, y, z), and ``frames``
    (counts: ``reconstruction``, ``reference``, ``scored``, ``unmatched`` (no reference frame at
    the offset), ``skipped_reconstruction`` and ``skipped_reference`` (NaN joints)) with the
    ``scored_frames`` (reconstruction frame numbers).  InputError when no frame can be scored."""
    x, t = _as_joints(joints3d, "reconstruction"), _as_joints(reference, "reference")
    n, m = len(x), len(t)
    f = np.arange(n)
    matched = (f + offset >= 0) & (f + offset < m)
    ref = np.full_like(x, np.nan)
    ref[matched] = t[f[matched] + offset]
    ok_x, ok_t = np.isfinite(x).all((1, 2)), np.isfinite(ref).all((1, 2))
    use = matched & ok_x & ok_t
    frames = {"reconstruction": n, "reference": m, "scored": int(use.sum()), "unmatched": int((~matched).sum()),
              "skipped_reconstruction": int((matched & ~ok_x).sum()),
              "skipped_reference": int((matched & ok_x & ~ok_t).sum())}
    if not use.any():
        raise InputError(f"no frame to score: {frames['reconstruction']} reconstructed frames, "
                         f"{frames['reference']} reference frames at offset {offset}, {frames['unmatched']} unmatched, "
                         f"{frames['skipped_reconstruction']} NaN in the reconstruction, "
                         f"{frames['skipped_reference']} NaN in the reference")
    xs, ts = x[use], ref[use]
    out = field_metrics(xs, ts)
    err = joint_errors(xs, ts)
    rel = joint_errors(xs - xs[:, PELVIS:PELVIS + 1], ts - ts[:, PELVIS:PELVIS + 1])
    pa = joint_errors(procrustes_align(xs, ts), ts)
    out["per_joint_mm"] = {j: {"mpjpe": float(1000 * err[:, k].mean()), "rootrel": float(1000 * rel[:, k].mean()),
                               "pa": float(1000 * pa[:, k].mean())} for k, j in enumerate(JOINTS)}
    out["root_offset_mm"] = [float(v) for v in 1000 * (xs[:, PELVIS] - ts[:, PELVIS]).mean(0)]
    out["frames"] = frames
    out["scored_frames"] = [int(v) for v in f[use]]
    return out


def score_feet(joints3d, feet3d, reference, reference_feet, offset: int = 0) -> dict:
    """The feet ``feet3d [N, 4, 3]`` (``FOOT_POINTS``) of ``joints3d [N, 14, 3]`` against
    ``reference_feet [M, 4, 3]`` of ``reference [M, 14, 3]`` (m in, mm and degrees out), matched
    at ``offset``: per point ``{"frames", "mm", "from_ankle_mm"}``, per foot ``ankle_rmse_deg``
    and its ``ankle_frames``, and ``mm``, the mean over the points scored."""
    x, t = _as_joints(joints3d, "reconstruction"), _as_joints(reference, "reference")
    f, tf = np.asarray(feet3d, dtype=np.float64), np.asarray(reference_feet, dtype=np.float64)
    n, m = len(x), len(t)
    idx = np.arange(n) + offset
    ok = (idx >= 0) & (idx < m)
    i, j = np.flatnonzero(ok), idx[ok]
    out: dict = {"points": {}, "ankle_rmse_deg": {}, "ankle_frames": {}}
    seen = lambda a: np.isfinite(a).all(-1)  # noqa: E731
    for k, name in enumerate(FOOT_POINTS):
        ak = JOINT_INDEX[name[0] + "AK"]
        use = seen(f[i, k]) & seen(tf[j, k]) & seen(x[i, ak]) & seen(t[j, ak])
        d = np.linalg.norm(f[i[use], k] - tf[j[use], k], axis=-1)
        r = np.linalg.norm((f[i[use], k] - x[i[use], ak]) - (tf[j[use], k] - t[j[use], ak]), axis=-1)
        out["points"][name] = {"frames": int(use.sum()), "mm": 1000.0 * float(d.mean()) if use.any() else None,
                               "from_ankle_mm": 1000.0 * float(r.mean()) if use.any() else None}
    for s, (he, to) in (("r", (0, 1)), ("l", (2, 3))):
        kn, ak = JOINT_INDEX[s.upper() + "KN"], JOINT_INDEX[s.upper() + "AK"]
        a = ankle_angle(x[i, kn], x[i, ak], f[i, he], f[i, to])
        b = ankle_angle(t[j, kn], t[j, ak], tf[j, he], tf[j, to])
        use = np.isfinite(a) & np.isfinite(b)
        out["ankle_frames"][s] = int(use.sum())
        out["ankle_rmse_deg"][s] = float(np.sqrt(np.mean((a[use] - b[use]) ** 2))) if use.any() else None
    mm = [v["mm"] for v in out["points"].values() if v["mm"] is not None]
    out["mm"] = float(np.mean(mm)) if mm else None
    return out
