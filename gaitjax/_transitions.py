"""Allowed transitions between consecutive frames' candidates.

A transition set is a float array ``pair [N-1, M, M]``: 0 where candidate a of frame j may be
followed by candidate b of frame j+1, +inf otherwise (masked candidates are never allowed).
The biframe graph's nodes at stage j are the allowed pairs of frames (j, j+1).

``k_nearest`` is the paper's limit (IV-A): each candidate keeps the k successors with the
smallest summed angular displacement (ties by index); ``k=None`` allows every pair.
"""

from __future__ import annotations

import numpy as np

from ._candidate_set import CandidateSet
from ._costs import angular_displacement_np
from ._errors import InputError, NoPathError


def all_pairs(cands: CandidateSet) -> np.ndarray:
    m = cands.mask
    ok = m[:-1, :, None] & m[1:, None, :]
    return np.where(ok, 0.0, np.inf)


def k_nearest(cands: CandidateSet, k: int | None) -> np.ndarray:
    """The k-nearest transition set; see the module docstring."""
    if k is None:
        return check_reachable(all_pairs(cands), cands)
    if isinstance(k, bool) or int(k) != k or k < 1:
        raise InputError(f"k (transitions per candidate) must be an integer >= 1, got {k}")
    k = int(k)
    pair = np.full((cands.frames - 1, cands.size, cands.size), np.inf)
    for j in range(cands.frames - 1):
        mj, mk = cands.counts[j], cands.counts[j + 1]
        disp = angular_displacement_np(cands.positions[j, :mj], cands.positions[j + 1, :mk])
        kk = min(k, mk)
        nearest = np.argsort(disp, axis=1, kind="stable")[:, :kk]
        rows = np.repeat(np.arange(mj), kk)
        pair[j, rows, nearest.ravel()] = 0.0
    return check_reachable(pair, cands)


def check_reachable(pair: np.ndarray, cands: CandidateSet) -> np.ndarray:
    """Raise NoPathError if some frame cannot be reached from the first through allowed edges."""
    reach = cands.mask[0].copy()
    for j in range(pair.shape[0]):
        reach = np.any(reach[:, None] & np.isfinite(pair[j]), axis=0)
        if not reach.any():
            raise NoPathError(f"no allowed transition reaches frame {j + 1} from frame {j}: the transition rule leaves stage {j} with no edge")
    return pair
