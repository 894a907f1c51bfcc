"""From the interpretation tree to the padded candidate arrays the searches consume.

Frames are processed in chunks (the tree of one frame is 8192 x 14 x 3 doubles), each chunk
enumerated, pruned by the knowledge and compacted, so memory stays bounded for long sequences.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from jaxtyping import Float

from .._errors import NoCandidateError
from .._model.body import BodyModel
from .knowledge import Knowledge
from .tree import enumerate_tree


@dataclasses.dataclass(frozen=True)
class CandidateSet:
    """Surviving candidate postures, padded to ``M = max count``.

    Attributes
    ----------
    positions : float64[frames, M, 14, 3]   camera frame, metres (zeros where masked)
    labels : int8[frames, M, 13]             F=0, R=1, D=2 (-1 where masked)
    mask : bool[frames, M]
    unary : float64[frames, M]               summed knowledge penalties (0 where none)
    fr_distance : float64[frames, M, 13]     metres
    tree_index : int32[frames, M]            index of the label vector in the full tree
    counts : int[frames]
    report : dict name -> int[frames]        candidates each knowledge filter removed
    relaxed : dict name -> bool[frames]       frames where a filter was relaxed (see ``relax``)
    tree_counts : int[frames]                distinct postures of the unfiltered tree
    truth : dict or None                     evaluation against true postures, see ``build``
    """

    positions: np.ndarray
    labels: np.ndarray
    mask: np.ndarray
    unary: np.ndarray
    fr_distance: np.ndarray
    tree_index: np.ndarray
    counts: np.ndarray
    report: dict
    tree_counts: np.ndarray
    relaxed: dict
    truth: dict | None = None

    @property
    def frames(self) -> int:
        return self.positions.shape[0]

    @property
    def size(self) -> int:
        return self.positions.shape[1]


def _mean_error(pos, truth):
    """Mean joint error (m) of postures ``[..., C, 14, 3]`` against ``[..., 14, 3]``."""
    return np.linalg.norm(pos - truth[:, None], axis=-1).mean(-1)


def build_candidates(
    rays: Float[np.ndarray, "frames 14 3"],
    neck: Float[np.ndarray, "frames 3"],
    body: BodyModel,
    knowledge: tuple[Knowledge, ...],
    merge_below: float = 0.01,
    truth: Float[np.ndarray, "frames 14 3"] | None = None,
    chunk: int = 16,
    progress=None,
    forward: np.ndarray | None = None,
    relax: bool = False,
) -> CandidateSet:
    """Enumerate, prune and pad the candidates of every frame.

    Parameters
    ----------
    rays : float[frames, 14, 3]   unit rays; neck : float[frames, 3] root positions (m)
    truth : float[frames, 14, 3], optional
        True postures; adds ``truth`` with per frame: ``tree_best_error`` (m) and
        ``tree_best_survives`` (the best posture of the whole tree survived the knowledge),
        ``best`` (index of the best surviving candidate) and ``best_error`` (m).
    progress : callable(n_frames_done), optional
    forward : float[frames, 3] or float[3], optional
        Reference walking direction (unit, camera frame) for the knowledge that needs one.
    relax : bool
        Where a filter would remove every remaining posture of a frame, keep the ones that
        violate it least (within one tolerance) instead of raising; ``relaxed`` says where.

    Raises
    ------
    NoCandidateError
        If no candidate of some frame survives (and not ``relax``); names the frame and the filter that removed
        the last ones.
    """
    n = rays.shape[0]
    kept_idx, unaries = [], []
    report = {k.name: np.zeros(n, dtype=np.int64) for k in knowledge}
    relaxed = {k.name: np.zeros(n, dtype=bool) for k in knowledge if k.mode == "filter"}
    tree_counts = np.zeros(n, dtype=np.int64)
    per_frame = []
    truth_out = {"tree_best_error": np.zeros(n), "tree_best_survives": np.zeros(n, bool)} if truth is not None else None
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        tree = enumerate_tree(rays[start:stop], neck[start:stop], body.tree_lengths, merge_below)
        alive = tree.valid.copy()
        tree_counts[start:stop] = alive.sum(1)
        unary = np.zeros(alive.shape)
        ctx = {}
        if forward is not None:
            fwd = np.broadcast_to(forward, (n, 3))[start:stop]
            ctx["forward"] = fwd[:, None, :]
        for k in knowledge:
            v = k.violation(tree.positions, tree.residual, body, ctx)
            if k.mode == "filter":
                bad = alive & (v > 0)
                empty = np.flatnonzero(~(alive & ~bad).any(1))
                if empty.size and not relax:
                    f = start + int(empty[0])
                    raise NoCandidateError(
                        f"frame {f}: no candidate posture survives the knowledge filter '{k.name}' "
                        f"(tolerance {k.tolerance:g} {k.unit}); loosen it or check the input")
                for i in empty:
                    # Keep the least-violating postures of this frame (within one tolerance
                    # of the best), and say so in the report.
                    vi = np.where(alive[i], v[i], np.inf)
                    bad[i] = alive[i] & (vi > vi.min() + max(k.tolerance, 1e-12))
                    relaxed[k.name][start + i] = True
                report[k.name][start:stop] = bad.sum(1)
                alive &= ~bad
            else:
                unary += k.weight * v
        if truth is not None:
            err = _mean_error(tree.positions, truth[start:stop])
            err_valid = np.where(tree.valid, err, np.inf)
            best = err_valid.argmin(1)
            truth_out["tree_best_error"][start:stop] = err_valid[np.arange(stop - start), best]
            truth_out["tree_best_survives"][start:stop] = alive[np.arange(stop - start), best]
        for i in range(stop - start):
            idx = np.flatnonzero(alive[i])
            per_frame.append((tree.positions[i, idx], tree.labels[i, idx], tree.fr_distance[i, idx]))
            kept_idx.append(idx)
            unaries.append(unary[i, idx])
        if progress is not None:
            progress(stop - start)
    counts = np.array([len(i) for i in kept_idx])
    m = int(counts.max())
    positions = np.zeros((n, m, rays.shape[1], 3))
    labels = np.full((n, m, body.tree_lengths.size), -1, dtype=np.int8)
    fr = np.zeros((n, m, body.tree_lengths.size))
    mask = np.zeros((n, m), dtype=bool)
    unary_pad = np.zeros((n, m))
    tree_index = np.full((n, m), -1, dtype=np.int32)
    for f, ((p, lab, d), idx, u) in enumerate(zip(per_frame, kept_idx, unaries)):
        c = len(idx)
        positions[f, :c], labels[f, :c], fr[f, :c] = p, lab, d
        mask[f, :c], unary_pad[f, :c], tree_index[f, :c] = True, u, idx
    if truth is not None:
        err = np.where(mask, _mean_error(positions, truth), np.inf)
        truth_out["best"] = err.argmin(1)
        truth_out["best_error"] = err.min(1)
    return CandidateSet(positions, labels, mask, unary_pad, fr, tree_index, counts, report, tree_counts, relaxed, truth_out)
