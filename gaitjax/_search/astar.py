"""The paper's algorithm A* on the biframe graph (IV-A), with the paper's heuristic or a tighter one.

Node (i, a, b) is the biframe (x_i = a, x_{i+1} = b) at stage i = 0..N-2; the start node links
to every allowed stage-0 pair at cost u_0(a) + u_1(b).  ``g`` is the path cost so far and

    h(i, a, b) = min_c f'_i(a, b, c) + min_{c, d} f'_{i+1}(b, c, d) + sum_{k >= i+2} min f'_k

where ``f'_i(a, b, c) = f_i(a, b, c) + P_{i+1}(b, c) + u_{i+2}(c)`` is the edge cost including
the transition rule and the unary penalties.  h is admissible and monotone, so no node is
reopened; the first goal node (stage N-2) taken from the open list ends the search.
``heuristic="chain"`` replaces the last two terms by the row minima chained node to node
(``heuristic_tables``), which is also admissible and monotone: on CMU 07_03 at 2 px the paper's
h let the search expand 212k nodes.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools

import jax.numpy as jnp
import numpy as np

from .._errors import Result
from .costs import TripleRows, reachable_counts
from .failure import failed_path, no_path_error

#: Relative shrink of h when the row minima come from the float32 kernel while g is summed in
#: float64, so that h stays admissible under the kernel's rounding (``heuristic_slack``).
FLOAT32_SLACK = 1e-5


@dataclasses.dataclass(frozen=True)
class AStarResult:
    """Outcome of ``astar``.

    cost : float              the path's cost (+inf when no path is feasible)
    path : int64[N]           candidate index per frame (-1 in every frame when none is feasible)
    nodes_expanded : int      biframe nodes taken from the open list
    nodes_generated : int     entries pushed on the open list
    result : Result           ``successful``, or ``no_path`` (``throw=False`` only)
    """

    cost: float
    path: np.ndarray
    nodes_expanded: int
    nodes_generated: int
    result: Result = Result.successful


#: The heuristics ``heuristic_tables`` builds: the paper's, or its chained (tighter) form; and
#: ``togo_tables``'s, from the DP's cost to go.
HEURISTICS = ("paper", "chain", "togo")


def heuristic_tables(rowmin: np.ndarray, slack: float = 0.0, kind: str = "paper", counts=None):
    """``(rowmin, togo)`` from ``rowmin [S, M, M]`` (``S = N - 2``), so that
    ``h(i, a, b) = rowmin[i, a, b] + togo[i + 1, b]`` below the goal stage S (``togo [S + 1, M]``,
    ``togo[S] = 0``).

    kind "paper" (IV-A): ``togo[j, b] = min_c rowmin[j, b, c] + sum_{k > j} min rowmin[k]``.
    kind "chain": ``togo[j, b] = min_c (rowmin[j, b, c] + togo[j + 1, c])``, the paper's bound
    chained node to node instead of through each stage's global minimum: the exact cost-to-go
    of the graph whose edge (j, b, c) costs its row minimum, so still admissible and monotone,
    and never below the paper's.
    ``slack`` shrinks every bound by that relative amount, to keep h admissible when the
    minima were computed in float32 and g is accumulated in float64.  ``counts [N]``
    (``reachable_counts``): each frame's candidates with a transition, the only ones the chain
    is computed over and minimised over (no path passes the others, so h stays admissible and
    monotone; their ``togo`` is +inf and never read).
    """
    rowmin = rowmin * (1.0 - slack) if slack else np.asarray(rowmin)
    s, m = rowmin.shape[0], rowmin.shape[1]
    togo = np.zeros((s + 1, m))
    if kind == "paper":
        first = rowmin.min(axis=2)                  # [S, M]: min over (b, c) given a
        gmin = first.min(axis=1)                    # [S]
        finite_g = np.where(np.isfinite(gmin), gmin, 0.0)
        # tail[i] = sum_{k >= i} gmin[k]; tail has one extra zero at the end.
        tail = np.concatenate([np.cumsum(finite_g[::-1])[::-1], [0.0]])
        togo[:s] = first + tail[1:, None]
    elif kind == "chain":
        counts = np.full(s + 2, m) if counts is None else np.asarray(counts)
        for j in range(s - 1, -1, -1):
            kb, kc = int(counts[j]), int(counts[j + 1])
            togo[j, :kb] = np.min(rowmin[j, :kb, :kc] + togo[j + 1, :kc][None, :], axis=1) if kc else np.inf
            togo[j, kb:] = np.inf
    else:
        raise ValueError(f"kind must be one of {HEURISTICS[:2]}, got {kind!r}")
    return rowmin, togo


def togo_tables(togo, n: int, slack: float = 0.0):
    """``heuristic_tables``' layout from the DP's lower bound on the cost to go
    (``cost_to_go.CostToGo`` of the ``n`` frames): ``h(i, a, b) = rowmin[i, a, b] + togo[i + 1,
    b]`` with ``rowmin[i]`` its groups' sum and ``togo[i + 1]`` its chain, each shrunk by
    ``slack``.  It is admissible (a lower bound on the cost to go) and monotone: each group's
    table and the chain satisfy ``h_i(a, b) <= f'_i(a, b, c) + h_{i+1}(b, c)`` term by term, so
    their sum does too.  It needs no row minima, the A*'s cost with the paper's h."""
    keep = 1.0 - slack
    shape = (togo.chain.shape[1],) * 2
    rowmin = np.stack([np.broadcast_to(togo.groups(i), shape) * keep for i in range(n - 2)])
    tail = np.zeros((n - 1, togo.chain.shape[1]))
    tail[1:] = togo.chain[:n - 2] * keep
    return rowmin, tail


def heuristic_slack(float64_slack: float) -> float:
    """The relative shrink ``heuristic_tables`` needs here: ``FLOAT32_SLACK`` when the JAX
    kernels (and so ``stage_row_minima``) run in float32, JAX's default; ``float64_slack``
    when x64 is on (the pipeline's A* passes 0, its revised A* and the paper's experiments
    1e-9)."""
    return FLOAT32_SLACK if np.finfo(jnp.result_type(float)).eps > 1e-10 else float64_slack


def heuristic_row(tables, i: int, a: int) -> np.ndarray:
    """h(i, a, b) of the nodes (x_i = a, x_{i+1} = b) for every b: float64[M]; 0 at the goal.

    ``tables`` from ``heuristic_tables`` over the ``S = N - 2`` triple stages; stage ``S`` is the
    goal.  ``h(i, a, b) = rowmin[i, a, b] + togo[i + 1, b]``."""
    rowmin, togo = tables
    if i == rowmin.shape[0]:
        return np.zeros(rowmin.shape[1])
    return rowmin[i, a] + togo[i + 1]


def heuristic_stage(tables, i: int) -> np.ndarray:
    """h(i, a, b) of every node of stage i: float64[M, M] (``heuristic_row`` for every a)."""
    rowmin, togo = tables
    if i == rowmin.shape[0]:
        return np.zeros(rowmin.shape[1:])
    return rowmin[i] + togo[i + 1][None, :]


def heuristic(tables, n: int, i: int, a: int, b: int) -> float:
    """h(i, a, b) of node (x_i = a, x_{i+1} = b) in an ``n``-frame sequence; 0 at the goal
    (one entry of ``heuristic_row``)."""
    if i == n - 2:
        return 0.0
    return heuristic_row(tables, i, a)[b]


def astar(positions, pair, unary, dt, rowmin, slack: float = 0.0, *, throw: bool = True,
          heuristic: str = "paper", togo=None) -> AStarResult:
    """Run A*.

    Parameters
    ----------
    positions : float[N, M, 14, 3]  candidate postures (m)
    pair : float[N-1, M, M]         transitions: +inf forbidden, else the transition's cost (>= 0)
    unary : float[N, M]             unary penalties
    rowmin : float[N-2, M, M]       from ``stage_row_minima`` (same pair and unary)
    slack : float                   relative shrink of h (``heuristic_slack``)
    throw : bool                    no feasible path raises ``NoPathError`` (True, the default) or
                                    returns cost +inf, a path of -1 and ``Result.no_path`` (False)
    heuristic : str                 "paper" (IV-A) or "chain" (tighter; ``heuristic_tables``): the
                                    same optimum, fewer nodes expanded; or "togo": the DP's cost to
                                    go ``togo`` (``togo_tables``; ``rowmin`` is then unused)
    togo : cost_to_go.CostToGo      for ``heuristic="togo"``

    Raises
    ------
    NoPathError   with ``throw``, when no path is feasible; names the first stage without an edge.
    """
    n, m = positions.shape[:2]
    counts = reachable_counts(pair)
    triple_row = TripleRows(positions, dt, counts)
    if heuristic == "togo":
        if togo is None:
            raise ValueError('heuristic="togo" needs the cost to go (togo=)')
        tables = togo_tables(togo, n, slack) if n > 2 else (np.zeros((0, m, m)), np.zeros((max(n - 1, 1), m)))
    else:
        tables = heuristic_tables(rowmin, slack, heuristic, counts)
    # per stage i, the nodes (a, b) over frame i's and frame i+1's candidates with a transition
    shape = [(int(counts[i]), int(counts[i + 1])) for i in range(n - 1)]
    best_g = [np.full(sh, np.inf) for sh in shape]
    parent = [np.full(sh, -1, dtype=np.int64) for sh in shape]
    closed = [np.zeros(sh, dtype=bool) for sh in shape]
    # Heap entries (f, -stage, tie, stage, a, b, g): at equal f prefer the deeper node (it is
    # closer to a goal), then first-in first-out by the counter so the order is deterministic
    # and tuples never compare the arrays behind them.
    counter = itertools.count()
    heap = []
    start_a, start_b = np.nonzero(np.isfinite(pair[0]))
    g0 = unary[0, start_a] + unary[1, start_b] + pair[0, start_a, start_b]
    best_g[0][start_a, start_b] = g0
    f0 = g0 + (heuristic_stage(tables, 0)[start_a, start_b] if n > 2 else 0.0)
    for f, a, b, g in zip(f0.tolist(), start_a.tolist(), start_b.tolist(), g0.tolist()):
        heap.append((f, 0, next(counter), 0, a, b, g))
    heapq.heapify(heap)
    generated = len(heap)
    expanded = 0
    rowmin_t, togo = tables
    while heap:
        _, _, _, i, a, b, g = heapq.heappop(heap)
        if closed[i][a, b]:
            continue
        closed[i][a, b] = True
        expanded += 1
        if i == n - 2:
            path = [a, b]
            for k in range(i, 0, -1):
                a, b = int(parent[k][a, b]), a
                path.insert(0, a)
            return AStarResult(float(g), np.array(path, dtype=np.int64), expanded, generated)
        row = triple_row.head(i, a, b)                     # the next frame's candidates 0..k-1
        k = len(row)
        g2 = g + (row + pair[i + 1, b, :k] + unary[i + 2, :k])
        cs = np.flatnonzero((g2 < best_g[i + 1][b]) & ~closed[i + 1][b])
        if cs.size:
            g2 = g2[cs]
            best_g[i + 1][b, cs] = g2
            parent[i + 1][b, cs] = a
            f2 = g2 + (rowmin_t[i + 1, b, cs] + togo[i + 2, cs] if i + 1 < n - 2 else 0.0)
            for f, c, gc in zip(f2.tolist(), cs.tolist(), g2.tolist()):
                heapq.heappush(heap, (f, -(i + 1), next(counter), i + 1, b, c, gc))
            generated += cs.size
    if throw:
        raise no_path_error(pair)
    return AStarResult(np.inf, failed_path(n), expanded, generated, Result.no_path)
