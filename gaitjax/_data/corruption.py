"""What real 2-D detectors do to keypoints besides Gaussian noise: missed points and outliers.

``corrupt`` is the evaluation's model (docs/design.md, "Evaluation protocol"): every point gets a
detector-like confidence ``U(0.6, 1)``; a share ``missing`` of the points is dropped (NaN pixels,
confidence 0) and a share ``outliers`` is thrown 20-60 px away in a random direction with a
lower confidence ``U(0.1, 0.5)``, as a detector that latched on to the wrong limb or background.
"""

from __future__ import annotations

import numpy as np

from .._errors import InputError

#: Confidence of a good point, of an outlier; the outliers' distance (px).
GOOD_CONFIDENCE, OUTLIER_CONFIDENCE, OUTLIER_PX = (0.6, 1.0), (0.1, 0.5), (20.0, 60.0)


def corrupt(points: np.ndarray, missing: float, outliers: float, seed: int):
    """``(points', confidence)`` of ``points [N, K, 2]`` (px) under the model above.

    missing, outliers : shares in [0, 1) of the points, drawn independently per point (an
    outlier is never also missing).  ``seed`` fixes the draw.
    """
    for name, v in (("missing", missing), ("outliers", outliers)):
        if not (np.isfinite(v) and 0 <= v < 1):
            raise InputError(f"{name}: a share in [0, 1) of the keypoints, got {v!r}")
    rng = np.random.default_rng(seed)
    pts = np.array(points, dtype=np.float64)
    shape = pts.shape[:2]
    conf = rng.uniform(*GOOD_CONFIDENCE, size=shape)
    u = rng.uniform(size=shape)
    drop = u < missing
    far = (u >= missing) & (u < missing + outliers)
    angle = rng.uniform(0, 2 * np.pi, size=shape)
    dist = rng.uniform(*OUTLIER_PX, size=shape)
    pts[far] += (dist[..., None] * np.stack([np.cos(angle), np.sin(angle)], -1))[far]
    conf[far] = rng.uniform(*OUTLIER_CONFIDENCE, size=shape)[far]
    pts[drop] = np.nan
    conf[drop] = 0.0
    return pts, conf
