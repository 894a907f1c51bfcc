"""Triple costs of the biframe graph: a loop oracle and a numpy broadcasting kernel.

For a segment ``s = (A, B)`` and a posture ``x`` (``(J, 3)`` joint positions, metres)
let ``AB_s(x) = x[B] - x[A]``. The angular-acceleration cost of postures
``(a, b, c)`` in three consecutive frames ``dt`` seconds apart is

    f(a, b, c) = sum_s |AB_s(b) x AB_s(c) - AB_s(a) x AB_s(b)| / dt**2

(``x`` the cross product), in m**2 / s**2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _check_segments(segments, n_joints: int) -> np.ndarray:
    seg = np.asarray(list(segments), dtype=np.int64).reshape(-1, 2)
    if seg.size and (seg.min() < 0 or seg.max() >= n_joints):
        raise ValueError(f"segment joint index out of range [0, {n_joints})")
    return seg


def _check_dt(dt) -> float:
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite number of seconds, got {dt}")
    return dt


def triple_cost_reference(pa, pb, pc, segments: Sequence[tuple[int, int]], dt: float) -> float:
    """Slow, plain-loop oracle of the cost of one posture triple.

    Parameters
    ----------
    pa, pb, pc : array_like, shape (J, 3)
        Joint positions (metres) in frames i, i+1, i+2.
    segments : sequence of (int, int)
        Joint-index pairs ``(A, B)``; the segment vector is ``x[B] - x[A]``.
    dt : float
        Frame interval, seconds.

    Returns
    -------
    float
        ``sum_s |w(pb, pc) - w(pa, pb)| / dt`` with ``w(x, y) = AB(x) x AB(y) / dt``.
    """
    dt = _check_dt(dt)
    frames = [np.asarray(p, dtype=np.float64) for p in (pa, pb, pc)]
    for p in frames:
        if p.ndim != 2 or p.shape[1] != 3 or p.shape != frames[0].shape:
            raise ValueError("pa, pb, pc must all have the same shape (J, 3)")

    def ab(x, s):
        A, B = s
        return [float(x[B, d]) - float(x[A, d]) for d in range(3)]

    def cross(u, v):
        return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]

    total = 0.0
    for s in segments:
        va, vb, vc = (ab(p, s) for p in frames)
        w1 = [e / dt for e in cross(va, vb)]
        w2 = [e / dt for e in cross(vb, vc)]
        total += math.sqrt(sum((w2[d] - w1[d]) ** 2 for d in range(3))) / dt
    return total


def numpy_triple_costs(pos_i, pos_j, pos_k, segments: Sequence[tuple[int, int]], dt: float) -> np.ndarray:
    """Costs of all candidate triples of one frame triple, by numpy broadcasting.

    Parameters
    ----------
    pos_i, pos_j, pos_k : array_like, shapes (Mi, J, 3), (Mj, J, 3), (Mk, J, 3)
        Candidate joint positions (metres) of frames i, i+1, i+2.
    segments : sequence of (int, int)
        Joint-index pairs ``(A, B)``.
    dt : float
        Frame interval, seconds.

    Returns
    -------
    ndarray, float64, shape (Mi, Mj, Mk)
        ``out[a, b, c] = f(pos_i[a], pos_j[b], pos_k[c])`` (m**2 / s**2).
    """
    dt = _check_dt(dt)
    ps = [np.asarray(p, dtype=np.float64) for p in (pos_i, pos_j, pos_k)]
    for p in ps:
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != ps[0].shape[1]:
            raise ValueError("pos_i, pos_j, pos_k must have shapes (M*, J, 3) with a common J")
    seg = _check_segments(segments, ps[0].shape[1])
    vi, vj, vk = (p[:, seg[:, 1]] - p[:, seg[:, 0]] for p in ps)  # (M*, S, 3)
    w1 = np.cross(vi[:, None], vj[None, :])  # (Mi, Mj, S, 3)
    w2 = np.cross(vj[:, None], vk[None, :])  # (Mj, Mk, S, 3)
    diff = w2[None, :, :] - w1[:, :, None]  # (Mi, Mj, Mk, S, 3)
    return np.sqrt((diff * diff).sum(axis=-1)).sum(axis=-1) / (dt * dt)


def dense_triple_costs(positions, mask, segments, dt, allowed=None, unary=None) -> np.ndarray:
    """Dense triple-cost array ``C`` of the biframe graph.

    Parameters
    ----------
    positions : array_like, shape (N, M, J, 3)
        Candidate joint positions, metres (padded candidates may hold anything).
    mask : array_like of bool, shape (N, M)
        False marks padding / removed candidates.
    segments : sequence of (int, int)
        Joint-index pairs ``(A, B)``.
    dt : float
        Frame interval, seconds.
    allowed : array_like of bool, shape (N-1, M, M), optional
        ``allowed[j, a, b]``: candidate ``a`` of frame ``j`` may precede ``b`` of frame ``j+1``.
    unary : array_like, shape (N, M), optional
        Per-candidate penalty added once per path position.

    Returns
    -------
    ndarray, float64, shape (N-2, M, M, M)
        ``C[i, a, b, c] = f_i(a, b, c) + u[i+2, c] + (u[0, a] + u[1, b] if i == 0)``,
        ``+inf`` where a candidate is masked or a pair is not allowed.
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 4 or pos.shape[3] != 3:
        raise ValueError(f"positions must have shape (N, M, J, 3), got {pos.shape}")
    n, m = pos.shape[:2]
    if n < 3:
        raise ValueError(f"need N >= 3 frames, got {n}")
    mask = np.asarray(mask)
    if mask.shape != (n, m) or mask.dtype != np.bool_:
        raise ValueError(f"mask must be a bool array of shape {(n, m)}")
    if allowed is None:
        allowed = np.ones((n - 1, m, m), dtype=bool)
    allowed = np.asarray(allowed)
    if allowed.shape != (n - 1, m, m) or allowed.dtype != np.bool_:
        raise ValueError(f"allowed must be a bool array of shape {(n - 1, m, m)}")
    u = np.zeros((n, m)) if unary is None else np.asarray(unary, dtype=np.float64)
    if u.shape != (n, m):
        raise ValueError(f"unary must have shape {(n, m)}, got {u.shape}")
    if np.isnan(u).any() or np.isneginf(u).any():
        raise ValueError("unary must not contain NaN or -inf")

    out = np.empty((n - 2, m, m, m))
    with np.errstate(invalid="ignore", over="ignore"):
        for i in range(n - 2):
            f = numpy_triple_costs(pos[i], pos[i + 1], pos[i + 2], segments, dt)
            f = f + u[i + 2][None, None, :]
            if i == 0:
                f = f + u[0][:, None, None] + u[1][None, :, None]
            ok = (
                mask[i][:, None, None]
                & mask[i + 1][None, :, None]
                & mask[i + 2][None, None, :]
                & allowed[i][:, :, None]
                & allowed[i + 1][None, :, :]
            )
            out[i] = np.where(ok, f, np.inf)
    if np.isnan(out).any():
        raise ValueError("non-finite positions of an unmasked candidate gave NaN costs")
    return out
