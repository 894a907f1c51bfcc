"""Single-frame analysis: the interpretation tree of postures (paper II-A).

Each non-root joint lies on its viewing ray at distance L from its parent A:
``|t r - A| = L`` gives ``t = r.A +/- sqrt((r.A)^2 - |A|^2 + L^2)``.  F is the nearer root, R the
farther, and the FR distance is ``2 sqrt(disc)``.  When ``disc < 0`` (noise, wrong lengths) or
the FR distance is below ``merge_below`` metres, the joint gets one degenerate candidate D at
``t = r.A`` (the ray's closest point to A, error <= merge_below / 2), and its length residual
``|t r - A| - L`` is kept as evidence.

The whole tree (2^13 = 8192 label vectors) is enumerated with arrays, breadth-first by tree
depth; a label vector whose R branch duplicates a D joint is marked invalid.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from jaxtyping import Float

from .._model.body import D, JOINTS, LABELLED_JOINTS, PARENT, ROOT, TREE_EDGES
from .._model.geometry import two_depths

N_LABELLED = len(LABELLED_JOINTS)
TREE_SIZE = 2 ** N_LABELLED

#: bits[c, j] = 1 if label vector c takes the R root at labelled joint j.
_BITS = ((np.arange(TREE_SIZE)[:, None] >> np.arange(N_LABELLED)[None, :]) & 1).astype(bool)


def _levels():
    """Labelled-joint positions grouped by tree depth: [(children, parents, label slots)]."""
    depth = {ROOT: 0}
    for parent, child in TREE_EDGES:
        depth[child] = depth[parent] + 1
    out = []
    for d in range(1, max(depth.values()) + 1):
        slots = [j for j, child in enumerate(LABELLED_JOINTS) if depth[child] == d]
        children = [LABELLED_JOINTS[j] for j in slots]
        out.append((np.array(children), np.array([PARENT[c] for c in children]), np.array(slots)))
    return out


_LEVELS = _levels()
# enumerate_tree relies on the slots being numbered level by level from 0
assert [int(s) for _, _, sl in _LEVELS for s in sl] == list(range(N_LABELLED))


@dataclasses.dataclass(frozen=True)
class Tree:
    """The full interpretation tree of a chunk of frames.

    Attributes
    ----------
    positions : float64[frames, 8192, 14, 3]  camera frame, metres
    labels : int8[frames, 8192, 13]            F=0, R=1, D=2 per labelled joint
    valid : bool[frames, 8192]                 False for duplicate branches and t <= 0
    fr_distance : float64[frames, 8192, 13]    metres (0 where disc < 0)
    residual : float64[frames, 8192, 13]       length residual of D joints (0 otherwise), m
    """

    positions: np.ndarray
    labels: np.ndarray
    valid: np.ndarray
    fr_distance: np.ndarray
    residual: np.ndarray


def enumerate_tree(
    rays: Float[np.ndarray, "frames 14 3"],
    neck: Float[np.ndarray, "frames 3"],
    tree_lengths: Float[np.ndarray, "13"],
    merge_below: float = 0.01,
) -> Tree:
    """Enumerate every posture of the interpretation tree.

    Parameters
    ----------
    rays : float[frames, 14, 3]   unit viewing rays of the joints (camera frame)
    neck : float[frames, 3]       the root's 3-D position (m)
    tree_lengths : float[13]      lengths of ``TREE_EDGES`` (m)
    merge_below : float           FR distance (m) below which the two roots merge into D
    """
    # The label slots are numbered level by level from the low bits (``_LEVELS``), so the
    # postures down to a level are the ``2^k`` prefixes ``c & (2^k - 1)`` of the tree index c:
    # each level's depths are solved once per distinct parent (8, 128, 2048 prefixes, then the
    # 8192 leaves) and the arrays grow by a gather, not recomputed on the whole tree.
    n = rays.shape[0]
    pos = np.zeros((n, 1, len(JOINTS), 3))
    pos[:, :, ROOT] = neck[:, None, :]
    labels = np.zeros((n, 1, N_LABELLED), dtype=np.int8)
    fr = np.zeros((n, 1, N_LABELLED))
    residual = np.zeros((n, 1, N_LABELLED))
    valid = np.ones((n, 1), dtype=bool)
    edge_length = {child: tree_lengths[i] for i, (_, child) in enumerate(TREE_EDGES)}
    k = 0
    for children, parents, slots in _LEVELS:
        A = pos[:, :, parents]                                    # [n, P, nj, 3] on the prefixes
        r = rays[:, None, children]                               # [n, 1, nj, 3]
        L = np.array([edge_length[c] for c in children])
        near, far, disc = two_depths(r, A, L)
        dist = 2.0 * np.sqrt(np.maximum(disc, 0.0))
        degenerate = (disc < 0) | (dist < merge_below)
        k_next = k + len(slots)
        prefix = np.arange(2 ** k_next) & (2 ** k - 1)            # [P'] -> its parent prefix
        bit = _BITS[: 2 ** k_next, slots]                         # [P', nj]
        near, far, dist, degenerate, A = (x[:, prefix] for x in (near, far, dist, degenerate, A))
        pos, labels, fr, residual, valid = (x[:, prefix] for x in (pos, labels, fr, residual, valid))
        t = np.where(degenerate, 0.5 * (near + far), np.where(bit, far, near))
        point = t[..., None] * r
        pos[:, :, children] = point
        labels[:, :, slots] = np.where(degenerate, D, bit).astype(np.int8)
        fr[:, :, slots] = dist
        residual[:, :, slots] = np.where(degenerate, np.linalg.norm(point - A, axis=-1) - L, 0.0)
        valid &= ~np.any(degenerate & bit, axis=-1) & np.all(t > 0, axis=-1)
        k = k_next
    return Tree(pos, labels, valid, fr, residual)
