"""Self-calibration example: recover segment lengths given wrong, by descending the soft value.

The soft value of the biframe DP is differentiable in the segment lengths for fixed label
vectors (``soft_dp.soft_value_from_points``).  Alone it is a poor criterion for lengths: the
angular-acceleration cost scales with |AB|^2, so shorter segments are always "smoother", and
once a length is too short to reach its ray every root collapses onto the ray's closest point.
Two priors make the problem posed:

* **reach**: a segment cannot be shorter than the distance from its parent to the child's
  ray in any frame, ``L >= |A - (r.A) r|`` (for the chosen path).  Squared hinge, weight
  ``reach_weight`` per mm^2.  When the segment is seen parallel to the image plane in some
  frame this bound is tight (the classic scaled-orthographic length estimate), so it pins the
  length from below;
* **anthropometric**: log-normal around the given lengths with ``prior_sigma`` (relative, 10 %
  by default: the size of the error we want to fix), and left = right by construction (seven
  free scale factors: shoulder half-width, neck-pelvis, upper arm, forearm, half-hip, thigh,
  shank).

It cannot work when (a) no frame shows a segment near parallel to the image plane (a limb
pointing at the camera: the reach bound is slack and only the prior speaks), (b) the root is
unknown in scale (a head model as wrong as the lengths scales the whole scene), (c) the labels
are wrong (the discrete answer with wrong lengths chose flipped limbs), (d) noise: the bound
is a maximum over frames, biased upwards by the pixel noise.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .._model.body import SEGMENT_NAMES, TREE_EDGES, BodyModel
from .._model.geometry import labels_for_geometry, tree_positions
from .soft_dp import check_gamma, soft_value_from_points

#: Left/right-symmetric groups of the 13 tree edges (indices into ``TREE_EDGES``).
GROUPS = np.array([0, 0, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6])


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Result: ``body`` (calibrated BodyModel; rigid distances rebuilt from the tree),
    ``history`` (objective per step), ``scales`` (float[7] final group scale factors)."""

    body: BodyModel
    history: np.ndarray
    scales: np.ndarray


def _tree_lengths(theta, guess_tree):
    return guess_tree * jnp.exp(theta[GROUPS])


def calibrate_lengths(joints2d, neck, camera, candidates, pair, dt, guess: BodyModel, gamma: float,
                      path=None, prior_sigma: float = 0.1, reach_weight: float = 1.0,
                      steps: int = 60, learning_rate: float = 0.02) -> Calibration:
    """Gradient descent (Adam) on ``soft_value / |soft_value_0| + priors`` over 7 log-scales.

    Parameters
    ----------
    joints2d : float[N, 14, 2] px;  neck : float[N, 3] m;  camera : Camera
    candidates : CandidateSet (built with ``guess``), pair : float[N-1, M, M], dt : s
    guess : BodyModel  the wrong lengths (the prior's centre and the start)
    gamma : float > 0  soft-min temperature (cost units)
    path : int[N], optional  the discrete answer (for the reach prior); default the
        candidates' first entries' best by marginal is not needed: pass ``Interpretation.path``.
    """
    gamma = check_gamma(gamma)
    c = candidates
    labels = jnp.asarray(labels_for_geometry(c.labels))
    unary = jnp.asarray(np.where(c.mask, c.unary, 0.0))
    guess_tree = jnp.asarray(guess.tree_lengths)
    rays = camera.intrinsics().rays(jnp.asarray(joints2d), jnp)
    frames = np.arange(c.frames)
    path = np.zeros(c.frames, int) if path is None else np.asarray(path)
    path_labels = labels[frames, path][:, None, :]                       # [N, 1, 13]
    neck = jnp.asarray(neck)
    focal = jnp.asarray([camera.fx, camera.fy])
    v0 = abs(float(soft_value_from_points(joints2d, neck, guess.lengths, focal, camera, labels, c.mask, pair,
                                          unary, dt, gamma))) or 1.0

    def objective(theta):
        tree = _tree_lengths(theta, guess_tree)
        lengths = jnp.concatenate([tree, jnp.asarray(guess.lengths[len(TREE_EDGES):])])
        soft = soft_value_from_points(joints2d, neck, lengths, focal, camera, labels, c.mask, pair, unary,
                                      dt, gamma) / v0
        pos = tree_positions(rays, neck, tree, path_labels)[:, 0]        # [N, 14, 3]
        parents = np.array([p for p, _ in TREE_EDGES])
        children = np.array([ch for _, ch in TREE_EDGES])
        A = pos[:, parents]
        r = rays[:, children]
        off = A - jnp.sum(r * A, axis=-1, keepdims=True) * r
        dist = jnp.sqrt(jnp.sum(off * off, axis=-1))                     # [N, 13]
        reach = reach_weight * jnp.sum(jnp.maximum(dist - tree[None, :], 0.0) ** 2) * 1e6
        prior = 0.5 * jnp.sum((theta / prior_sigma) ** 2)
        return soft + reach + prior

    grad = jax.jit(jax.value_and_grad(objective))
    theta = jnp.zeros(7)
    m = jnp.zeros(7)
    v = jnp.zeros(7)
    history = []
    for k in range(1, steps + 1):
        val, g = grad(theta)
        history.append(float(val))
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        theta = theta - learning_rate * (m / (1 - 0.9 ** k)) / (jnp.sqrt(v / (1 - 0.999 ** k)) + 1e-12)
    tree = np.asarray(_tree_lengths(theta, guess_tree))
    body = BodyModel.from_tree_lengths(dict(zip(SEGMENT_NAMES[: len(TREE_EDGES)], tree)))
    return Calibration(body=body, history=np.array(history), scales=np.exp(np.asarray(theta)))


def length_errors_mm(body: BodyModel, truth: BodyModel) -> np.ndarray:
    """Tree-edge length errors ``body - truth`` in mm: float[13]."""
    return 1000.0 * (body.tree_lengths - truth.tree_lengths)


__all__ = ["Calibration", "calibrate_lengths", "length_errors_mm"]
