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
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float

from .bounded_dp import _REL, GROUPS, _group_min_tables, _stage_bound, group_states
from .costs import pair_tensor, triple_rows
from .dp import pad_candidates, pad_to, stage_row_minima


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
    increasing q, a block at a time, until ``q + bound(b, a)`` exceeds every a's best so far."""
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
def _scan(ab: Float[Array, "N 17 3 M"], pair: Float[Array, "N-1 M M"], unary: Float[Array, "N M"],
          tables: tuple, maps: tuple, dt, block: int):
    """-> (rowmin [N-2, M_a, M_b], rows visited per stage [N-2]); the stages are independent."""

    def one(xs):
        ab0, ab1, ab2, pair_next, unary_next, tabs, mid, prev = xs
        q = pair_next + unary_next[None, :]                                # [b, c]
        bound = _stage_bound(tabs, mid, prev) if tabs else jnp.zeros_like(q)   # [b, a]
        best, visited = _row_stage(q, ab0, ab1, ab2, bound, dt, block)
        return best.T, visited

    xs = (ab[:-2], ab[1:-1], ab[2:], pair[1:], unary[2:], tables,
          tuple(mp[1:-1] for mp in maps), tuple(mp[:-2] for mp in maps))
    return lax.map(one, xs)


def bounded_row_minima(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None,
                       block: int = 8) -> tuple[np.ndarray, float]:
    """``rowmin [N-2, M, M]`` as ``dp.stage_row_minima`` (same arguments), by branch and bound.

    Returns ``(rowmin float64[N-2, M, M], fraction of the (b, c) rows evaluated)``; +inf where
    b has no allowed successor.
    """
    n, _, _, m = ab.shape
    if n < 3:
        return np.zeros((0, m, m)), 0.0
    pair, unary = np.asarray(pair, np.float64), np.asarray(unary, np.float64)
    valid = np.zeros((n, m), bool)
    valid[:-1] |= np.isfinite(pair).any(2)
    valid[1:] |= np.isfinite(pair).any(1)
    tables, maps = _tables(np.asarray(ab, np.float64), valid, dt)
    mp = pad_to(m, block)
    if mp != m:
        ab, pair, unary = pad_candidates(mp, pair, unary, np.asarray(ab))
        maps = [np.pad(x, ((0, 0), (0, mp - m))) for x in maps]
    dtype = dtype or jnp.result_type(float)
    rowmin, visited = _scan(jnp.asarray(ab, dtype), jnp.asarray(pair, dtype), jnp.asarray(unary, dtype),
                            tuple(jnp.asarray(t, dtype) for t in tables), tuple(jnp.asarray(x, jnp.int32) for x in maps),
                            dt, block=block)
    fraction = float(np.asarray(visited, np.float64).sum() / (mp * mp * (n - 2)))
    return np.asarray(rowmin, np.float64)[:, :m, :m], fraction


def row_minima(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None,
               method: str = "bounded") -> np.ndarray:
    """The A* heuristic's row minima ``[N-2, M, M]``: ``"bounded"`` (``bounded_row_minima``) or
    ``"full"`` (every triple, ``dp.stage_row_minima``)."""
    if method == "full":
        return stage_row_minima(ab, pair, unary, dt, dtype)
    if method == "bounded":
        return bounded_row_minima(ab, pair, unary, dt, dtype)[0]
    raise ValueError(f"method must be 'bounded' or 'full', got {method!r}")
