"""The paper's revised algorithm A* (V-A): several solution paths, in order of cost.

The single-parent rule of :func:`gaitjax.astar` is dropped: every open-list entry carries the
*whole path* that reached its biframe node, so paths that meet at a node are kept apart.  g and
h are those of the paper's A* (IV-A), built from the same tables
(``astar.heuristic_tables`` and ``astar.heuristic_row``); h is admissible and monotone, so the keys
``f = g + h`` of the entries taken from the open list never decrease and goal entries (h = 0)
come out cheapest first.  The search stops after the best ``n`` paths, or at the first entry
whose ``f`` exceeds the optimum by more than ``delta``.

Deterministic tie order
-----------------------
Entries are keyed ``(f, g, path)``; ``path`` is the tuple of candidate indices so far, compared
lexicographically.  With non-negative edge costs every prefix of a path P of cost c has
``f <= c`` and ``g <= c``, and a proper prefix sorts before any longer tuple it is not greater
than, so all prefixes of P leave the open list before the goal entry ``(c, c, Q)`` of any Q
with ``(c, P) < (c, Q)``.  The paths are therefore returned in ``(cost, path)`` order, exactly
the order of :func:`gaitjax_verify.k_best` and :func:`gaitjax_verify.brute_force`, ties included, whenever
path sums are exact (e.g. integer costs).  Costs are summed left to right in float64 as there,
so they are bit-identical.  With general floats the *costs* are still exact, but a tie created
only by rounding (two different sums rounding to the same value, or ``fl(g + h)`` equal for
different g) may be broken differently; both orderings are then within one rounding of each
other.  In n-best mode a biframe node is expanded at most ``n`` times (its later prefixes
cannot reach the best n), which is the same pruning as the list Viterbi's k values per state.

Two entry points run the same search (:func:`_search`): :func:`revised_astar` on candidate
postures (costs computed row by row, as in the paper), and :func:`revised_astar_dense` on a
dense cost tensor ``C[N-2, M, M, M]`` in the layout of :mod:`gaitjax_verify`.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections.abc import Callable

import numpy as np

from .._errors import InputError, Result
from .._settings import check_limits
from .astar import heuristic_row, heuristic_stage, heuristic_tables
from .costs import TripleRows, reachable_counts
from .failure import no_path_error, no_path_error_dense

#: In delta mode (no ``n``), the most paths returned before refusing (the count can be
#: exponential in the number of frames).
MAX_PATHS = 100_000


@dataclasses.dataclass(frozen=True)
class RevisedAStarResult:
    """Paths in ``(cost, path)`` order.

    costs : float64[P]         path costs (same sum as the search's g)
    paths : int64[P, N]        candidate index per frame
    nodes_expanded : int       partial paths taken from the open list and expanded
    nodes_generated : int      entries pushed on the open list
    distinct_nodes : int       distinct biframe nodes expanded at least once
    result : Result            ``successful``; with ``throw=False`` also ``no_path`` (P = 0:
                               ``costs [0]``, ``paths [0, N]``) or ``max_paths_reached`` (delta
                               mode: the ``MAX_PATHS`` cheapest of more paths within delta)
    """

    costs: np.ndarray
    paths: np.ndarray
    nodes_expanded: int
    nodes_generated: int
    distinct_nodes: int
    result: Result = Result.successful

    def __len__(self) -> int:
        return len(self.costs)


def _search(row: Callable[[int, int, int], np.ndarray], g0: np.ndarray, rowmin: np.ndarray,
            n: int | None, delta: float | None, slack: float, throw: bool,
            no_path: Callable[[], Exception], heuristic: str = "paper") -> RevisedAStarResult:
    """The revised A* on a biframe graph given by callbacks.

    row(i, a, b) -> float64[M]: cost of the edge (i, a, b) -> (i+1, b, c) for every c (+inf
    where forbidden), for the S = N-2 triple stages i = 0..S-1; ``g0 [M, M]`` the start cost of
    node (0, a, b) (+inf where forbidden); ``rowmin [S, M, M]`` = ``min_c row(i, a, b)[c]``;
    ``no_path()`` the error to raise (with ``throw``) when there is no path.
    """
    s, m = rowmin.shape[0], rowmin.shape[1]
    tables = heuristic_tables(rowmin, slack, heuristic)  # h(i, b, c) = heuristic_row(tables, i, b)[c]

    times = np.zeros((s + 1, m, m), dtype=np.int64)   # expansions per node (n-best cap)
    heap = []
    a0, b0 = np.nonzero(np.isfinite(g0))
    gs = g0[a0, b0]
    fs = gs + (heuristic_stage(tables, 0)[a0, b0] if s > 0 else 0.0)
    for f, g, a, b in zip(fs.tolist(), gs.tolist(), a0.tolist(), b0.tolist()):
        if math.isfinite(f):
            heap.append((f, g, (a, b)))
    heapq.heapify(heap)
    generated = len(heap)
    expanded = 0
    costs, paths = [], []
    best, result = None, Result.successful
    while heap:
        f, g, path = heapq.heappop(heap)
        if best is not None and delta is not None and f > best + delta:
            break
        i = len(path) - 2
        if i == s:
            costs.append(g)
            paths.append(path)
            best = g if best is None else best
            if n is not None and len(costs) >= n:
                break
            if n is None and len(costs) > MAX_PATHS:
                if throw:
                    raise InputError(f"more than {MAX_PATHS} paths lie within delta = {delta:g} of the "
                                     "optimum; give a smaller delta or a number of paths n")
                del costs[MAX_PATHS:], paths[MAX_PATHS:]
                result = Result.max_paths_reached
                break
            continue
        a, b = path[-2], path[-1]
        if n is not None:
            if times[i, a, b] >= n:
                continue
        times[i, a, b] += 1
        expanded += 1
        g2 = g + row(i, a, b)
        f2 = g2 + heuristic_row(tables, i + 1, b)
        ok = np.isfinite(f2)
        if n is not None:
            ok &= times[i + 1, b] < n
        for c in np.flatnonzero(ok).tolist():
            heapq.heappush(heap, (float(f2[c]), float(g2[c]), path + (c,)))
        generated += int(ok.sum())
    if not costs:
        if throw:
            raise no_path()
        return RevisedAStarResult(np.zeros(0), np.zeros((0, s + 2), dtype=np.int64), expanded, generated,
                                  int(np.count_nonzero(times)), Result.no_path)
    return RevisedAStarResult(np.array(costs, dtype=np.float64), np.array(paths, dtype=np.int64),
                              expanded, generated, int(np.count_nonzero(times)), result)


def revised_astar(positions, pair, unary, dt, rowmin, n: int | None = None,
                  delta: float | None = None, slack: float = 0.0, *, throw: bool = True,
                  heuristic: str = "paper") -> RevisedAStarResult:
    """Revised A* on candidate postures (the form the pipeline uses).

    Parameters
    ----------
    positions : float[N, M, 14, 3]   candidate postures (m)
    pair : float[N-1, M, M]          transitions: +inf forbidden, else their cost (>= 0)
    unary : float[N, M]              unary penalties
    dt : float                       seconds between frames
    rowmin : float[N-2, M, M]        from :func:`gaitjax.stage_row_minima` (same pair, unary)
    n : int >= 1, optional           return the best n paths
    delta : float >= 0, optional     return every path within delta of the optimum
    slack : float                    relative shrink of h (1e-5 when rowmin is float32)
    throw : bool                     how a search that ends short is reported: raise (True, the
                                     default) or return with ``result`` set (False; see
                                     ``RevisedAStarResult``)
    heuristic : str                  "paper" or "chain", as :func:`gaitjax.astar`'s

    The path cost is ``u_0(a) + u_1(b) + sum_i [f_i + P_{i+1} + u_{i+2}]``, as in
    :func:`gaitjax.astar`.

    Raises
    ------
    InputError   bad n or delta, whatever ``throw``; with ``throw``, more than ``MAX_PATHS``
                 paths within delta.
    NoPathError  with ``throw``, when no path is feasible; names the first stage without an edge.
    """
    n, delta = check_limits(n, delta)
    positions = np.asarray(positions, dtype=np.float64)
    pair = np.asarray(pair, dtype=np.float64)
    unary = np.asarray(unary, dtype=np.float64)
    triple_row = TripleRows(positions, dt, reachable_counts(pair))

    def row(i, a, b):
        return triple_row(i, a, b) + pair[i + 1, b] + unary[i + 2]

    g0 = unary[0][:, None] + unary[1][None, :] + pair[0]
    return _search(row, g0, np.asarray(rowmin, dtype=np.float64), n, delta, slack, throw,
                   lambda: no_path_error(pair), heuristic)


def revised_astar_dense(C, n: int | None = None, delta: float | None = None, *,
                        throw: bool = True) -> RevisedAStarResult:
    """Revised A* on a dense cost tensor ``C [N-2, M, M, M]`` (the layout of :mod:`gaitjax_verify`).

    A path costs ``0.0 + C[0, x0, x1, x2] + C[1, x1, x2, x3] + ...`` (left to right); +inf
    forbids a triple.  Costs must be non-negative (the tie-order argument needs it).  ``throw``
    as in :func:`revised_astar`.
    """
    n, delta = check_limits(n, delta)
    C = np.asarray(C, dtype=np.float64)
    if C.ndim != 4 or C.shape[0] < 1 or not (C.shape[1] == C.shape[2] == C.shape[3]) or C.shape[1] < 1:
        raise InputError(f"C must have shape [N-2 >= 1, M, M, M], got {C.shape}")
    if np.isnan(C).any() or (C < 0).any():
        raise InputError("C must hold non-negative costs or +inf (no NaN, no negative values)")
    m = C.shape[1]
    return _search(lambda i, a, b: C[i, a, b], np.zeros((m, m)), C.min(axis=3), n, delta, 0.0, throw,
                   lambda: no_path_error_dense(C))
