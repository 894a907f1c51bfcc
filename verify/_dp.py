"""Exact Viterbi and list-Viterbi (k-best) search over biframe states.

State ``(b, c)`` at stage ``i`` is the pair ``(x_{i+1}, x_{i+2})``; the edge from
``(a, b)`` costs ``C[i, a, b, c]``. Values are accumulated forwards,
``V_i = V_{i-1} + C[i, ...]`` starting from ``0.0 + C[0, ...]``, which is exactly
the left-to-right path sum that :func:`brute_force` computes, so costs are
bit-identical to brute force for any float input.

Tie order: results are ordered by ``(cost, path)`` with ``path`` compared
lexicographically. Ties are broken by carrying, per stage, a dense lexicographic
rank of every kept prefix. This is exact whenever path sums are exact (e.g.
integer-valued costs); with general floats the cost is still the exact minimum
of the floating-point sums, but a tie created only by rounding may be broken
differently from brute force.
"""

from __future__ import annotations

import numpy as np


def _check_costs(C) -> np.ndarray:
    C = np.asarray(C, dtype=np.float64)
    if C.ndim != 4:
        raise ValueError(f"C must be 4-D of shape (N-2, M, M, M), got ndim={C.ndim}")
    s, m1, m2, m3 = C.shape
    if not (m1 == m2 == m3):
        raise ValueError(f"C's last three dims must be equal, got shape {C.shape}")
    if s < 1:
        raise ValueError("C must have N-2 >= 1 stages (N >= 3 frames)")
    if m1 < 1:
        raise ValueError("C must have M >= 1 candidates per frame")
    if np.isnan(C).any() or np.isneginf(C).any():
        raise ValueError("C must not contain NaN or -inf")
    return C


def _dense_rank(key: np.ndarray) -> np.ndarray:
    """Dense ranks (0, 1, ...) of integer ``key``, same shape."""
    return np.unique(key, return_inverse=True)[1].reshape(key.shape)


def _no_path(C) -> ValueError:
    return ValueError(f"no feasible path: every path through C of shape {C.shape} has infinite cost")


def dp_optimum(C) -> tuple[float, tuple[int, ...]]:
    """Cheapest path by Viterbi on biframe states.

    Parameters
    ----------
    C : array_like, float64, shape (N-2, M, M, M)
        Triple costs; ``+inf`` forbids a triple.

    Returns
    -------
    cost : float
        ``C[0, x_0, x_1, x_2] + C[1, x_1, x_2, x_3] + ...`` summed left to right.
    path : tuple of int, length N
        The lexicographically smallest path among those of minimum cost.

    Raises
    ------
    ValueError
        Bad shape or values, or no path has finite cost.

    Notes
    -----
    O(N M^3) time, O(N M^2) memory.
    """
    C = _check_costs(C)
    s, m = C.shape[0], C.shape[1]
    idx = np.arange(m)
    V = np.zeros((m, m))  # value of state (a, b) = (x_0, x_1)
    R = idx[:, None] * m + idx[None, :]  # lexicographic rank of the prefix (a, b)
    back = np.empty((s, m, m), dtype=np.int64)
    for i in range(s):
        cand = V[:, :, None] + C[i]  # (a, b, c)
        best = cand.min(axis=0)  # (b, c)
        rk = np.where(cand == best[None], R[:, :, None], np.iinfo(np.int64).max)
        a_star = rk.argmin(axis=0)  # (b, c): smallest prefix among the optimal a
        back[i] = a_star
        V = best
        R = _dense_rank(R[a_star, idx[:, None]] * m + idx[None, :])
    if not np.isfinite(V).any():
        raise _no_path(C)
    flat = np.lexsort((R.ravel(), V.ravel()))[0]
    b, c = divmod(int(flat), m)
    path = [b, c]
    for i in range(s - 1, -1, -1):
        a = int(back[i, b, c])
        path.insert(0, a)
        b, c = a, b
    return float(V.ravel()[flat]), tuple(path)


def k_best(C, k: int) -> list[tuple[float, tuple[int, ...]]]:
    """The ``k`` cheapest feasible paths by list Viterbi.

    Each biframe state keeps its ``k`` best prefixes (by cost, then
    lexicographically), with back-pointers to (predecessor candidate, rank).

    Parameters
    ----------
    C : array_like, float64, shape (N-2, M, M, M)
        Triple costs; ``+inf`` forbids a triple.
    k : int
        Number of paths wanted, ``>= 1``.

    Returns
    -------
    list of (float, tuple of int)
        Up to ``k`` pairs ``(cost, path)`` with finite cost, sorted by
        ``(cost, path)``; fewer if fewer feasible paths exist. Costs are summed
        left to right as in :func:`dp_optimum`.

    Raises
    ------
    ValueError
        Bad shape or values, bad ``k``, or no path has finite cost.

    Notes
    -----
    O(N M^3 k log(M k)) time, O(N M^2 k) memory.
    """
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)):
        raise ValueError(f"k must be an int >= 1, got {k!r}")
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be an int >= 1, got {k}")
    C = _check_costs(C)
    s, m = C.shape[0], C.shape[1]
    idx = np.arange(m)
    # V[a, b, r]: cost of the r-th best prefix ending in state (a, b); R its lex rank.
    V = np.full((m, m, k), np.inf)
    V[:, :, 0] = 0.0
    R = np.broadcast_to((idx[:, None] * m + idx[None, :])[:, :, None], (m, m, k)).copy()
    back_a = np.empty((s, m, m, k), dtype=np.int64)
    back_r = np.empty((s, m, m, k), dtype=np.int64)
    for i in range(s):
        cand = V[:, :, :, None] + C[i][:, :, None, :]  # (a, b, r, c)
        cand = cand.transpose(1, 3, 0, 2).reshape(m, m, m * k)  # (b, c, a*k + r)
        rkey = np.broadcast_to(R.transpose(1, 0, 2)[:, None, :, :], (m, m, m, k)).reshape(m, m, m * k)
        order = np.lexsort((rkey, cand), axis=-1)[:, :, :k]  # by cost, then prefix rank
        V = np.take_along_axis(cand, order, axis=-1)
        back_a[i], back_r[i] = np.divmod(order, k)
        prev = np.take_along_axis(rkey, order, axis=-1)
        R = _dense_rank(prev * m + idx[None, :, None])
    if not np.isfinite(V).any():
        raise _no_path(C)
    out = []
    for flat in np.lexsort((R.ravel(), V.ravel()))[:k]:
        cost = float(V.ravel()[flat])
        if not np.isfinite(cost):
            break
        b, rem = divmod(int(flat), m * k)
        c, r = divmod(rem, k)
        path = [b, c]
        for i in range(s - 1, -1, -1):
            a, r = int(back_a[i, b, c, r]), int(back_r[i, b, c, r])
            path.insert(0, a)
            b, c = a, b
        out.append((cost, tuple(path)))
    return out
