"""Brute-force enumeration of all ``M**N`` paths (tiny instances only)."""

from __future__ import annotations

import itertools

import numpy as np

from ._dp import _check_costs

MAX_PATHS = 2_000_000


def brute_force(C, k: int | None = None) -> list[tuple[float, tuple[int, ...]]]:
    """All feasible paths, cheapest first.

    Parameters
    ----------
    C : array_like, float64, shape (N-2, M, M, M)
        Triple costs; ``+inf`` forbids a triple.
    k : int, optional
        Keep only the first ``k`` (``>= 1``).

    Returns
    -------
    list of (float, tuple of int)
        Feasible ``(cost, path)`` sorted by ``(cost, path)`` (path compared
        lexicographically); cost is the left-to-right sum
        ``((0.0 + C[0, x_0, x_1, x_2]) + C[1, x_1, x_2, x_3]) + ...``.
        Empty if no path is feasible.

    Raises
    ------
    ValueError
        Bad shape or values, bad ``k``, or more than 2,000,000 paths.
    """
    C = _check_costs(C)
    if k is not None and (isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)) or k < 1):
        raise ValueError(f"k must be None or an int >= 1, got {k!r}")
    s, m = C.shape[0], C.shape[1]
    n = s + 2
    if m**n > MAX_PATHS:
        raise ValueError(f"brute force refuses M**N = {m}**{n} > {MAX_PATHS} paths")
    table = C.tolist()
    found = []
    for path in itertools.product(range(m), repeat=n):
        total = 0.0
        for i in range(s):
            total += table[i][path[i]][path[i + 1]][path[i + 2]]
            if total == float("inf"):
                break
        else:
            found.append((total, path))
    found.sort()
    return found if k is None else found[:k]
