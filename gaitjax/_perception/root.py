"""The root's depth made consistent with the rigid torso.

The head is small: with 1 px of noise at 5 m the head pose puts the neck ~9 cm off along its
viewing ray, which the whole tree inherits and the rigid-torso test then rejects.  The torso
(NCK, RSH, LSH, PEL, three rigid distances besides the tree's) pins that depth better.  Per
frame, the neck slides along its own ray by ``delta``; for each of the 8 F/R choices of RSH,
LSH and PEL the torso is rebuilt and scored by

    score(delta) = min_choice sum_rigid ((d - L) / sigma_rigid)^2 + (delta / sigma_root)^2

over a grid of offsets that contains 0, then a finer grid about the best.  On noise-free
data the score is 0 at delta = 0 and positive elsewhere, so the neck stays exactly put.
"""

from __future__ import annotations

import numpy as np

from .._model.body import BodyModel
from .._model.body import JOINT_INDEX as J
from .._model.geometry import two_depths

_CHOICES = ((np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1).astype(bool)   # [8, 3]


def _torso_score(neck, rays, body: BodyModel, sigma_rigid: float):
    """Best rigid-torso misfit over the 8 choices: neck [..., 3], rays dict -> [...]."""
    pts = {}
    for k, name in enumerate(("RSH", "LSH", "PEL")):
        near, far, disc = two_depths(rays[name], neck, body.length(f"NCK-{name}"))
        t = np.where(_CHOICES[:, k], far[..., None], near[..., None])            # [..., 8]
        pts[name] = t[..., None] * rays[name][..., None, :]                       # [..., 8, 3]
        # Where the ray misses the sphere, its closest point's shortfall counts as misfit.
        pts[name + "_miss"] = np.maximum(-disc, 0.0)[..., None]
    score = 0.0
    for a, b in (("RSH", "LSH"), ("RSH", "PEL"), ("LSH", "PEL")):
        d = np.linalg.norm(pts[a] - pts[b], axis=-1)
        score = score + ((d - body.length(f"{a}-{b}")) / sigma_rigid) ** 2
    for name in ("RSH", "LSH", "PEL"):
        score = score + pts[name + "_miss"] / sigma_rigid ** 2
    return score.min(-1)


def torso_consistent_root(
    neck: np.ndarray,
    joint_rays: np.ndarray,
    body: BodyModel,
    sigma_rigid: float = 0.01,
    sigma_root: float = 0.10,
    reach: float = 0.30,
) -> np.ndarray:
    """Slide each frame's neck along its ray to fit the rigid torso best.

    Parameters
    ----------
    neck : float[frames, 3]         the head pose's neck (m)
    joint_rays : float[frames, 14, 3]  unit rays of the joints
    sigma_rigid, sigma_root : float  scales (m) of the torso misfit and of the neck's shift
    reach : float                    largest shift searched (m)

    Returns
    -------
    float[frames, 3]: the neck on its ray at the best offset.
    """
    ray = neck / np.linalg.norm(neck, axis=-1, keepdims=True)
    rays = {name: joint_rays[:, None, J[name]] for name in ("RSH", "LSH", "PEL")}
    best = np.zeros(neck.shape[0])
    for half, step in ((reach, 0.005), (0.005, 0.0001)):
        offsets = best[:, None] + np.arange(-round(half / step), round(half / step) + 1) * step
        cand = neck[:, None, :] + offsets[..., None] * ray[:, None, :]               # [F, G, 3]
        score = _torso_score(cand, rays, body, sigma_rigid) + (offsets / sigma_root) ** 2
        best = offsets[np.arange(neck.shape[0]), score.argmin(1)]
    return neck + best[:, None] * ray
