"""The geometry the stages share: unit vectors, segment angles, the two depths on a ray, and the
postures of given label vectors, in numpy and (where JAX code needs them) JAX.

Convention
----------
Camera frame (x right, y down, z forward; metres).  Joints ``[..., 14, 3]`` in ``JOINTS``
order; segment vectors ``[..., 17, 3]`` are ``AB = B - A`` for the segments ``(A, B)`` of
``SEGMENTS`` (``segment_vectors`` in ``body``).  Labels per non-root joint: F = 0 (the near
root), R = 1 (the far root), D = 2 (degenerate: the ray's closest point to the parent).
Functions that take ``xp`` run on numpy arrays (``xp=numpy``, the default) or JAX arrays
(``xp=jax.numpy``) with the same formula.

Two depths
----------
A child on its unit ray ``r`` at distance ``L`` from its parent ``A`` sits at ``t r`` with
``|t r - A| = L``, i.e. ``t = r.A -/+ sqrt(disc)``, ``disc = (r.A)^2 - |A|^2 + L^2``
(``ray_terms``).  ``two_depths`` and ``positions_for_labels`` are the numpy forms the
interpretation tree is built with (D is the midpoint of the two roots, bit for bit what
``enumerate_tree`` produces); ``tree_positions`` is the differentiable JAX form of the same
walk (D is ``r.A``, and the square root is kept away from 0 so gradients stay finite).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, Int

from .body import D, ROOT, TREE_EDGES, segment_vectors
from .camera import Intrinsics

#: Vectors shorter than this (m) are not normalised (``unit`` divides by ``TINY`` instead).
TINY = 1e-12


def norm(v, xp=np):
    """Euclidean norm along the last axis, keeping it: ``[..., k] -> [..., 1]``."""
    return xp.sqrt(xp.sum(v * v, axis=-1, keepdims=True))


def unit(v, xp=np, *, additive: bool = False):
    """``v / |v|`` along the last axis; a vector shorter than ``TINY`` is divided by ``TINY`` (a
    zero vector stays zero).  For any vector of a body (mm and more) this is exactly ``v / |v|``.

    ``additive=True`` divides by ``|v| + TINY`` instead: the form the knowledge's angles and the
    torso frame have always used (``frames``).  It differs from ``v / |v|`` in the last bits,
    which moves the penalties and costs in their last digits, so it stays where results were
    measured with it; new code should not ask for it.
    """
    n = norm(v, xp)
    return v / (n + TINY) if additive else v / xp.maximum(n, TINY)


def angular_displacement_np(pos_j: np.ndarray, pos_k: np.ndarray) -> np.ndarray:
    """Summed angle (rad) between matching segments of two frames' candidates.

    ``[M, 14, 3] x [M, 14, 3] -> [M, M]``: ``sum_s angle(AB_s(a), AB_s(b))`` (paper IV-A).
    """
    u = unit(segment_vectors(pos_j))
    v = unit(segment_vectors(pos_k))
    cos = np.einsum("ask,bsk->abs", u, v)
    cross = np.linalg.norm(np.cross(u[:, None], v[None, :]), axis=-1)
    return np.arctan2(cross, cos).sum(-1)


# ----------------------------------------------------------------------------------------------
# Two depths per joint, and the postures of label vectors
# ----------------------------------------------------------------------------------------------

def ray_terms(ray, parent, length_sq, xp=np):
    """``(r.A, disc)`` of unit rays ``[..., 3]`` and parents ``[..., 3]`` for squared lengths
    ``L^2``: the child's depths are ``r.A -/+ sqrt(disc)`` (see the module docstring)."""
    ra = xp.sum(ray * parent, axis=-1)
    return ra, ra * ra - xp.sum(parent * parent, axis=-1) + length_sq


def two_depths(ray: np.ndarray, parent: np.ndarray, length):
    """The two depths along unit rays ``[..., 3]`` at distance ``length`` from ``parent``.

    Returns ``(t_near, t_far, disc)`` with ``t_near <= t_far`` where ``disc >= 0``; where
    ``disc < 0`` both equal ``r.A`` (the closest point of the ray to the parent).
    """
    ra, disc = ray_terms(ray, parent, np.asarray(length) ** 2)
    sq = np.sqrt(np.maximum(disc, 0.0))
    return ra - sq, ra + sq, disc


def _walk_tree(rays, neck, labels, depth) -> list:
    """Joint positions, parents first: ``depth(edge, ray, parent, label) -> t`` places each child
    at ``t * ray``.  ``rays [..., 14, 3]``, ``neck [..., 3]``, ``labels [..., 13]``."""
    pos = [None] * (len(TREE_EDGES) + 1)
    pos[ROOT] = neck
    for j, (parent, child) in enumerate(TREE_EDGES):
        r = rays[..., child, :]
        pos[child] = depth(j, r, pos[parent], labels[..., j])[..., None] * r
    return pos


def positions_for_labels(
    rays: Float[np.ndarray, "frames 14 3"],
    neck: Float[np.ndarray, "frames 3"],
    tree_lengths: Float[np.ndarray, "13"],
    labels: Int[np.ndarray, "frames 13"],
) -> Float[np.ndarray, "frames 14 3"]:
    """Positions ``[frames, 14, 3]`` of one label vector per frame ``labels: int[frames, 13]``.

    D takes the ray's closest point to the parent, F the near root, R the far root.
    """
    def depth(j, r, parent, lab):
        near, far, _ = two_depths(r, parent, tree_lengths[j])
        return np.where(lab == D, 0.5 * (near + far), np.where(lab == 1, far, near))

    return np.stack(_walk_tree(rays, neck, labels, depth), axis=-2)


def _safe_sqrt(x):
    tiny = jnp.asarray(1e-12, x.dtype)
    return jnp.sqrt(jnp.where(x > tiny, x, tiny))


def tree_positions(
    rays: Float[Array, "N 14 3"],
    neck: Float[Array, "N 3"],
    tree_lengths: Float[Array, "13"],
    labels: Int[Array, "N M 13"],
) -> Float[Array, "N M 14 3"]:
    """Candidate postures for fixed label vectors, in JAX (differentiable in rays, neck, lengths).

    Parameters
    ----------
    rays : float[N, 14, 3]          unit viewing rays of the joints
    neck : float[N, 3]              the root's position (m)
    tree_lengths : float[13]        lengths of ``TREE_EDGES`` (m)
    labels : int[N, M, 13]          F=0 (near root), R=1 (far root), D=2 (closest point r.A);
                                    -1 (masked) is treated as D

    Returns
    -------
    float[N, M, 14, 3].  Where a label asks for F or R but ``disc < 0`` (lengths too short for
    the rays) both roots collapse onto ``r.A`` (the D point), continuously.
    """
    n, m = labels.shape[:2]

    def depth(j, r, parent, lab):
        ra, disc = ray_terms(r, parent, tree_lengths[j] ** 2, jnp)
        root = _safe_sqrt(disc) * (disc > 0)
        sign = jnp.where(lab == 1, 1.0, jnp.where(lab == 0, -1.0, 0.0)).astype(ra.dtype)
        return ra + sign * root

    neck = jnp.broadcast_to(neck[:, None, :], (n, m, 3))
    return jnp.stack(_walk_tree(rays[:, None], neck, labels, depth), axis=2)


def labels_for_geometry(labels: np.ndarray) -> np.ndarray:
    """Labels with masked (-1) entries replaced by D, as ``tree_positions`` expects."""
    lab = np.asarray(labels).astype(np.int32)
    return np.where(lab < 0, D, lab)


def unit_rays(pixels, fx, fy, cx, cy):
    """Pixels ``[..., 2]`` -> unit rays ``[..., 3]`` in JAX, differentiable in all arguments
    (``Intrinsics.rays`` with ``jax.numpy``)."""
    return Intrinsics(fx, fy, cx, cy).rays(pixels, jnp)


# ----------------------------------------------------------------------------------------------
# Rotations
# ----------------------------------------------------------------------------------------------

def _sinc_sq(s2, xp):
    """sin(s)/s as a function of s**2, with a Taylor branch near 0 (finite gradients there)."""
    small = s2 < 1e-6
    s = xp.sqrt(xp.where(small, 1.0, s2))
    return xp.where(small, 1.0 - s2 / 6.0 + s2 * s2 / 120.0, xp.sin(s) / s)


def so3_exp(w, xp=jnp):
    """Rodrigues, rotation vectors ``[..., 3]`` (rad) -> ``[..., 3, 3]``, with ``xp`` jnp or np:
    ``Exp(w) = I + sinc(θ) [w]x + ½ sinc(θ/2)² [w]x²``, exact and differentiable at ``w = 0``."""
    theta2 = xp.sum(w * w, axis=-1)[..., None, None]
    a = _sinc_sq(theta2, xp)
    b = 0.5 * _sinc_sq(theta2 / 4.0, xp) ** 2
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    o = xp.zeros_like(x)
    k = xp.stack([xp.stack([o, -z, y], -1), xp.stack([z, o, -x], -1), xp.stack([-y, x, o], -1)], -2)
    return xp.broadcast_to(xp.eye(3, dtype=k.dtype), k.shape) + a * k + b * (k @ k)
