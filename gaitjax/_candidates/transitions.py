"""Allowed transitions between consecutive frames' candidates.

A transition set is a float array ``pair [N-1, M, M]``: 0 where candidate a of frame j may be
followed by candidate b of frame j+1, +inf otherwise (masked candidates are never allowed).
The biframe graph's nodes at stage j are the allowed pairs of frames (j, j+1).

``k_nearest`` is the paper's limit (IV-A): each candidate keeps the k successors with the
smallest summed angular displacement (ties by index); ``k=None`` allows every pair.

A transition may also carry a finite, non-negative cost, which every search adds to the triple
costs unchanged (the exact DP, the bounded DP, A* and the revised A* take ``pair`` as it is):
``stance_cost`` is the knowledge that one foot stays on the floor.
"""

from __future__ import annotations

import numpy as np

from .._errors import InputError, NoPathError
from .._model.body import JOINT_INDEX
from .._model.geometry import angular_displacement_np
from .candidate_set import CandidateSet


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


#: How the FR distances of the two frames of a transition decide whether a joint may switch.
FR_FRAMES = ("later", "earlier", "both", "either")


def fr_rule(cands: CandidateSet, threshold: float, frames: str = "either") -> np.ndarray:
    """The paper's FR-distance transition rule (V-A) as a transition set ``pair [N-1, M, M]``.

    Candidate a of frame j may be followed by b of frame j+1 when every labelled joint either
    keeps its F/R label, is D (degenerate) in one of the two frames (D is compatible with
    anything), or has a small FR distance (the two depth solutions are close, so the joint can
    cross from one to the other).  Which frame's FR distance counts (``frames``):

    - ``"either"`` (default): below ``threshold`` in frame j *or* in frame j+1.  A joint
      crosses from F to R when its segment passes through the plane normal to its ray, where
      the FR distance ``2 sqrt(disc)`` is zero; it grows like the square root of the distance
      from that tangency, so the frame just after (or before) the crossing may already be far
      from it.  Measured on the synthetic walker (front, 9 frames, 1 px noise): the true
      pelvis switches R -> F between frames 7 and 8 with FR distances 32 mm and 320 mm; any
      rule that requires both frames below the threshold cuts the true path there.
    - ``"both"``: below the threshold in both frames (stricter: fewer edges, but see above);
      ``"later"``: frame j+1 only (the literal reading of "the F/R label of the joint of the
      next frame can be of either type"); ``"earlier"``: frame j only.

    Parameters
    ----------
    threshold : float   FR distance (m), > 0
    frames : str        one of ``FR_FRAMES``

    Raises
    ------
    InputError     threshold not a positive finite number, or an unknown ``frames``.
    NoPathError    a stage has no allowed edge from the candidates reachable from frame 0;
                   the message names the frame and the joint that blocked it.
    """
    try:
        thr = float(threshold)
    except (TypeError, ValueError):
        raise InputError(f"FR threshold must be a positive number of metres, got {threshold!r}") from None
    if isinstance(threshold, bool) or not np.isfinite(thr) or thr <= 0:
        raise InputError(f"FR threshold must be a positive number of metres, got {threshold!r}")
    if frames not in FR_FRAMES:
        raise InputError(f"frames must be one of {', '.join(FR_FRAMES)}; got {frames!r}")
    n, m = cands.frames, cands.size
    labels, small = cands.labels, cands.fr_distance < thr                  # [N, M, 13]
    pair = np.full((n - 1, m, m), np.inf)
    reach = cands.mask[0].copy()
    for j in range(n - 1):
        la, lb = labels[j][:, None, :], labels[j + 1][None, :, :]
        sa, sb = small[j][:, None, :], small[j + 1][None, :, :]
        may_switch = {"both": sa & sb, "either": sa | sb, "earlier": sa, "later": sb}[frames]
        joint_ok = (la == lb) | (la == 2) | (lb == 2) | may_switch          # [M, M, 13]
        ok = joint_ok.all(-1) & cands.mask[j][:, None] & cands.mask[j + 1][None, :]
        pair[j] = np.where(ok, 0.0, np.inf)
        nxt = np.any(reach[:, None] & ok, axis=0)
        if not nxt.any():
            raise NoPathError(_blocked_message(j, joint_ok, reach, cands.mask[j + 1], thr, frames))
        reach = nxt
    return pair


def _blocked_message(j, joint_ok, reach, mask_next, thr, frames) -> str:
    """Name the joint that blocks stage j: the one whose rule alone forbids the most of the
    pairs that every other joint's rule allows."""
    from .._model.body import JOINTS, LABELLED_JOINTS

    live = reach[:, None] & mask_next[None, :]                              # [M, M]
    ok = joint_ok & live[..., None]
    scores = []
    for k in range(ok.shape[-1]):
        others = np.delete(ok, k, axis=-1).all(-1) & live
        scores.append((int(others.sum()), -int(ok[..., k].sum()), k))
    _, _, worst = max(scores)
    return (f"FR rule (threshold {1000 * thr:g} mm, frames={frames}) allows no transition from frame "
            f"{j} to frame {j + 1}: joint {JOINTS[LABELLED_JOINTS[worst]]} blocks it (its F/R label would "
            "have to switch where its FR distance is above the threshold); raise the threshold")


#: The ankles whose slower one is the stance foot.
_ANKLES = (JOINT_INDEX["RAK"], JOINT_INDEX["LAK"])


def stance_cost(cands: CandidateSet, weight: float) -> np.ndarray:
    """``weight x`` the distance (m) moved between frames j and j+1 by the ankle that moves less:
    ``[N-1, M, M]``, 0 where masked (``with_cost`` keeps the masked pairs forbidden).

    On level ground one foot is on the floor at any time, so the slower ankle of a true pair of
    postures moves little (CMU walks: 0.8-2 cm a frame at 30 fps, the capture's foot sliding),
    whereas a leg mirrored in depth in a front view swings its stance ankle at twice the walking
    speed (5-12 cm a frame).  The paper's angular acceleration cannot see it: it is blind to
    translation.  Noise-free CMU 07_03 from the front went from 18 to 4.9 mm (oracle 4.6) at
    ``weight = 1000`` (per metre).
    """
    return add_stance_cost(np.zeros((cands.frames - 1, cands.size, cands.size)), cands, weight)


def add_stance_cost(pair: np.ndarray, cands: CandidateSet, weight: float) -> np.ndarray:
    """``with_cost(pair, stance_cost(cands, weight))`` computed into ``pair`` itself, a frame at a
    time: the same numbers without the two other ``[N-1, M, M]`` arrays (a window of 32 frames
    at 416 candidates holds 43 MB in each).  The padding is left as it is (forbidden in a
    transition set).  Returns ``pair``."""
    ank = np.moveaxis(cands.positions[:, :, list(_ANKLES)], -1, 0)   # [3, N, M, 2]
    for j in range(cands.frames - 1):                 # the real candidates only, not the padding
        ma, mb = int(cands.counts[j]), int(cands.counts[j + 1])
        block = pair[j, :ma, :mb]                     # a view: forbidden (+inf) stays +inf
        block += _slower_ankle(ank[:, j, :ma, None], ank[:, j + 1, None, :mb], weight)
    return pair


def path_stance_cost(joints3d: np.ndarray, weight: float) -> np.ndarray:
    """``stance_cost`` of one path's consecutive postures ``joints3d [N, 14, 3]``: float64[N-1]."""
    ank = np.moveaxis(joints3d[:, list(_ANKLES)], -1, 0)            # [3, N, 2]
    return _slower_ankle(ank[:, :-1], ank[:, 1:], weight)


def _slower_ankle(before: np.ndarray, after: np.ndarray, weight: float) -> np.ndarray:
    """``weight x`` the distance moved by the slower ankle, from ankle positions ``[3, ..., 2]``
    (axis first, the two ankles last; broadcast): the squared distance one axis at a time, the
    smaller square, then one square root (sqrt is monotonic)."""
    sq = 0.0
    for a, b in zip(before, after):
        d = b - a
        sq = sq + d * d
    return weight * np.sqrt(np.minimum(sq[..., 0], sq[..., 1]))


def with_cost(pair: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """``pair`` (0 / +inf) with the finite ``cost [N-1, M, M]`` added where a transition is allowed."""
    out = pair + cost
    out[~np.isfinite(pair)] = np.inf
    return out
