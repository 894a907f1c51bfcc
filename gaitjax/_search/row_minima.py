"""The row minima behind the A* heuristic (paper IV-A), by branch and bound.

``rowmin[i, a, b] = min_c f_i(a, b, c) + q_i(b, c)`` with ``q_i(b, c) = P_{i+1}(b, c) +
u_{i+2}(c)``.  Enumerated, that is every triple of every stage (``dp.stage_row_minima``): on a
real walk with a few hundred candidates a frame it took 6x the bounded DP's time, so the A*
cross-check cost 7x the DP before it expanded a node.

The triple cost is symmetric in its outer frames (``|AB(b) x (AB(a) + AB(c))|``), so a row
minimum is a stage of the DP run backwards in time: ``q_i(b, c)`` plays the value ``V(c, b)``
of the predecessor c, and the successor is a.  ``bounded_dp``'s stage then visits, for each
b, the c in increasing ``q_i(b, c)`` a block at a time, and stops once
``q_i(b, c) + L(b, a)`` exceeds every a's best so far, where

    L(b, a) = sum_G min_{c'} f_G(a_G, b_G, c'_G)  <=  min_c f_i(a, b, c)

is the same limb-wise bound on group states, with its minimum taken over the frame after
instead of the frame before.  The minima are those of the enumeration, to float rounding.

The stages are independent, so they run in groups of ``CHUNK`` stages of similar candidate
counts, each padded to its own (``QUANTUM``): a noisy walk keeps few candidates in most frames
and hundreds in a few, and one shape for all would pay the most everywhere.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float

from .bounded_dp import _REL, GROUPS, _group_min_tables, _stage_bound, group_states
from .costs import pair_tensor, reachable, reachable_counts, triple_rows
from .dp import pad_to, stage_row_minima


def _tables(ab: np.ndarray, valid: np.ndarray, dt: float) -> tuple[list, list]:
    """Per group ``T[i, u, w] = min_{c ok} f_G(S_i(w), S_{i+1}(u), S_{i+2}(c))``: [N-2, U, U]
    (b's state, a's state), and the candidate -> state maps ``[N, M]``: ``bounded_dp``'s tables
    with the minimum over the frame after (the frames reversed)."""
    tables, maps = [], []
    for g in GROUPS:
        gs = group_states(ab, valid, g)
        if gs is None:
            continue
        states, state_ok, index = gs
        t = np.asarray(_group_min_tables(jnp.asarray(states[::-1]), jnp.asarray(state_ok[::-1]), dt))[::-1]
        tables.append(np.where(np.isfinite(t), t, 0.0))
        maps.append(index)
    return tables, maps


def _row_stage(q, ab_a, ab_b, ab_c, bound, dt, block: int):
    """One stage's minima ``min_c f(a, b, c) + q(b, c)``: [M_b, M_a], and the (b, c) rows visited.

    q [M_b, M_c]; bound [M_b, M_a] bounds ``min_c f``.  For each b the c are taken in
    increasing q, a block at a time, until ``q + bound(b, a)`` exceeds every a's best so far.
    It is ``bounded_dp._stage`` with the roles of the outer frames swapped and without the
    back-pointers and their tie rule, which the minima do not need (07_03 front-right, blocks of
    8: 3.1 s against 4.1 s through ``_stage``, one run each)."""
    m = q.shape[0]
    nblk = m // block
    order = jnp.argsort(q, axis=1, stable=True).astype(jnp.int32)         # [b, rank]
    qsort = jnp.take_along_axis(q, order, axis=1)
    lb = bound * (1 - _REL)
    inf = jnp.asarray(jnp.inf, q.dtype)
    tol = jnp.asarray(1e-6, q.dtype)

    def per_b(b):
        u = lax.dynamic_slice_in_dim(ab_b, b, 1, axis=2)                   # AB(b): [17, 3, 1]
        w1 = pair_tensor(u, ab_a)                                          # AB(b) x AB(a): [17, 3, 1, M]
        w0 = pair_tensor(ab_c, u)                                          # AB(c) x AB(b): [17, 3, M, 1]
        ord_b, qs_b, q_b, lb_b = order[b], qsort[b], q[b], lb[b]

        def go_on(state):
            k, best = state
            j = jnp.minimum(k * block, m - 1)
            return (k < nblk) & jnp.isfinite(qs_b[j]) & jnp.any(qs_b[j] + lb_b <= best + tol * jnp.abs(best))

        def body(state):
            k, best = state
            rows = lax.dynamic_slice_in_dim(ord_b, k * block, block)
            tot = q_b[rows][:, None] + triple_rows(w0[:, :, rows], w1, dt)[:, 0]   # [block, M_a]
            return k + 1, jnp.minimum(best, jnp.min(tot, axis=0))

        k, best = lax.while_loop(go_on, body, (jnp.int32(0), jnp.full((m,), inf)))
        return best, k

    best, visited = lax.map(per_b, jnp.arange(m))
    return best, visited.sum() * block


@functools.partial(jax.jit, static_argnames=("block",))
def _stages(ab0: Float[Array, "S 17 3 M"], ab1: Float[Array, "S 17 3 M"], ab2: Float[Array, "S 17 3 M"],
            pair_next: Float[Array, "S M M"], unary_next: Float[Array, "S M"], tables: tuple, mid: tuple,
            prev: tuple, dt, block: int):
    """S independent stages (frames i, i+1, i+2 each) -> (rowmin [S, M_a, M_b], rows visited [S])."""

    def one(xs):
        a0, a1, a2, p, u, tabs, mb, ma = xs
        q = p + u[None, :]                                                 # [b, c]
        bound = _stage_bound(tabs, mb, ma) if tabs else jnp.zeros_like(q)  # [b, a]
        best, visited = _row_stage(q, a0, a1, a2, bound, dt, block)
        return best.T, visited

    return lax.map(one, (ab0, ab1, ab2, pair_next, unary_next, tables, mid, prev))


#: Stages are run in groups of this many (sorted by their frames' counts), padded to a multiple of
#: ``QUANTUM`` candidates: each (group, padded count) shape compiles once, and a stage pays for its own frames' candidates
#: rather than the sequence's most (at 2 px CMU 07_03 keeps 26 a frame, median, and 440 at most).
#: Where that would save less than half of the work, all stages run as one shape instead.
CHUNK, QUANTUM = 8, 64


def _take(x: np.ndarray, frames: np.ndarray, size: int) -> np.ndarray:
    """``x[frames]`` with its last (candidate) axis cut or zero-padded to ``size``."""
    y = x[frames][..., :size]
    extra = size - y.shape[-1]
    return y if extra == 0 else np.concatenate([y, np.zeros(y.shape[:-1] + (extra,), y.dtype)], -1)


def bounded_row_minima(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None,
                       block: int = 8) -> tuple[np.ndarray, float]:
    """``rowmin [N-2, M, M]`` as ``dp.stage_row_minima`` (same arguments), by branch and bound.

    Returns ``(rowmin float64[N-2, M, M], fraction of the (b, c) rows evaluated)``.  Exact on
    every biframe node that exists (both candidates with a transition, ``costs.reachable_counts``);
    +inf where b has no allowed successor and on candidates past their frame's count (no path
    passes there; the enumeration gives them finite values of zero segment vectors).
    """
    n, _, _, m = ab.shape
    if n < 3:
        return np.zeros((0, m, m)), 0.0
    pair, unary = np.asarray(pair, np.float64), np.asarray(unary, np.float64)
    ab64 = np.asarray(ab, np.float64)
    valid = reachable(pair)
    tables, maps = _tables(ab64, valid, dt)
    counts = reachable_counts(pair, valid)
    own = np.maximum(np.maximum(counts[:-2], counts[1:-1]), counts[2:])           # [N-2]
    full = pad_to(m, block)
    order = np.argsort(own, kind="stable")          # groups of CHUNK stages of similar counts
    groups = [(int(min(full, max(block, -(-own[st].max() // QUANTUM) * QUANTUM))), st)
              for st in (order[k:k + CHUNK] for k in range(0, n - 2, CHUNK))]
    chunk = CHUNK
    if sum(CHUNK * mp * mp for mp, _ in groups) > 0.5 * (n - 2) * full * full:
        groups, chunk = [(full, np.arange(n - 2))], n - 2     # little to gain: one shape
    dtype = dtype or jnp.result_type(float)
    out = np.full((n - 2, m, m), np.inf)
    visited = rows = 0.0
    for mp, stages in groups:
        for k in range(0, len(stages), chunk):
            st = stages[k:k + chunk]
            idx = np.concatenate([st, np.full(chunk - len(st), st[-1])])          # a whole group
            k_ab = min(m, mp)
            p = pair[idx + 1][:, :k_ab, :k_ab]
            if mp > k_ab:
                p = np.pad(p, ((0, 0), (0, mp - k_ab), (0, mp - k_ab)), constant_values=np.inf)
            best, vis = _stages(
                jnp.asarray(_take(ab64, idx, mp), dtype), jnp.asarray(_take(ab64, idx + 1, mp), dtype),
                jnp.asarray(_take(ab64, idx + 2, mp), dtype), jnp.asarray(p, dtype),
                jnp.asarray(_take(unary, idx + 2, mp), dtype), tuple(jnp.asarray(t[idx], dtype) for t in tables),
                tuple(jnp.asarray(_take(x, idx + 1, mp), jnp.int32) for x in maps),
                tuple(jnp.asarray(_take(x, idx, mp), jnp.int32) for x in maps), dt, block=block)
            best = np.asarray(best, np.float64)[: len(st), :k_ab, :k_ab]
            out[st, :k_ab, :k_ab] = best
            visited += float(np.asarray(vis, np.float64)[: len(st)].sum())
            rows += len(st) * mp * mp
    live = np.arange(m)
    out[(live[None, :] >= counts[:-2, None])[:, :, None] | (live[None, :] >= counts[1:-1, None])[:, None, :]] = np.inf
    return out, visited / max(rows, 1.0)


def row_minima(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None,
               method: str = "bounded") -> np.ndarray:
    """The A* heuristic's row minima ``[N-2, M, M]``: ``"bounded"`` (``bounded_row_minima``) or
    ``"full"`` (every triple, ``dp.stage_row_minima``)."""
    if method == "full":
        return stage_row_minima(ab, pair, unary, dt, dtype)
    if method == "bounded":
        return bounded_row_minima(ab, pair, unary, dt, dtype)[0]
    raise ValueError(f"method must be 'bounded' or 'full', got {method!r}")
