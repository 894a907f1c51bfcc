"""A lower bound on every biframe node's cost to the end, for pruning the exact DP (forward-backward
bound; docs/design.md, "Pruning by the cost to go").

The cost of a path from the biframe node ``(b, c)`` over frames ``(i, i + 1)`` to the last frame is

    sum_{j >= i} f(x_j, x_{j+1}, x_{j+2}) + sum_{j >= i+1} pair(x_j, x_{j+1}) + sum_{j >= i+2} unary(x_j).

The triple cost ``f`` is a sum over the segment groups of ``bounded_dp.GROUPS``, and each group's
term depends only on its few distinct states a frame.  Letting each group, and the unary and
transition chain, take its own cheapest path gives a lower bound

    h_i(b, c) = sum_G H_G[i][map_G(b), map_G(c)] + chain[i][c]  <=  the true cost to go,

from ``U^3`` group states a stage and an ``M^2`` chain DP, both run backwards once.  A node whose
forward value ``V`` plus ``h`` exceeds an upper bound on the optimum is on no optimal path, so the
DP may drop it; every path that costs no more than the bound keeps all its nodes, so the optimum,
its path and its ties are the unpruned DP's.  On CMU 07_03 seen head-on (60 frames, up to 576
candidates) the bound at the start is 0.946 of the optimum, and the triples whose two biframes
both survive ``V + h <= optimum`` are 1/690 of all.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .bounded_dp import GROUPS, group_states
from .costs import reachable


@dataclasses.dataclass(frozen=True)
class CostToGo:
    """``h_i(b, c)`` of a graph of ``N`` frames, stored per group.

    tables : tuple of float64[N-1, U, U]   per group (those ``group_states`` could state),
                                           ``H_G[i][u, w]`` over the group states of frames i, i+1
    maps : tuple of int32[N, M]            candidate -> group state, per group
    chain : float64[N-1, M]                the unary and transition chain's cost to go from frame i+1
    lower : float                          a lower bound on the optimum: ``min V_0 + h_0``
    upper : float                          an upper bound: a real path's cost (``beam_upper``)
    """

    tables: tuple
    maps: tuple
    chain: np.ndarray
    lower: float = 0.0
    upper: float = np.inf

    def window(self, s: int, e: int, m: int) -> "CostToGo":
        """The bound of frames ``s .. e-1`` at ``m`` candidates a frame (cut, or padded with state 0
        and cost 0: padded candidates are never reached)."""
        def fit(x):
            x = x[..., :m]
            return np.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, m - x.shape[-1])]) if x.shape[-1] < m else x
        return CostToGo(tuple(t[s:e - 1] for t in self.tables), tuple(fit(x[s:e]) for x in self.maps),
                        fit(self.chain[s:e - 1]), self.lower, self.upper)

    def matrix(self, i: int, rows=None) -> np.ndarray:
        """``h_i(b, c)``: float64[M, M], or [len(rows), M] for the b in ``rows`` (numpy; the DP's
        scan builds the same in JAX)."""
        out = self.chain[i][None, :]
        for t, mp in zip(self.tables, self.maps):
            b = mp[i] if rows is None else mp[i][rows]
            out = out + t[i][b][:, mp[i + 1]]
        return out


@jax.jit
def _group_to_go(states, state_ok, dt):
    """``H[i, u, w] = min_x f_G(u, w, x) + H[i + 1, w, x]`` for i = N-3 .. 0, ``H[N-2] = 0``:
    float[N-1, U, U].  Group states no valid candidate has cost 0 (they are never reached)."""
    u = states.shape[1]

    def step(h_next, i):
        s0, s1, s2 = states[i], states[i + 1], states[i + 2]                       # [U, G, 3]
        summ = s0[:, None, None] + s2[None, None, :]                                # [u, 1, x, G, 3]
        mid = jnp.broadcast_to(s1[None, :, None], (u, u, u) + s1.shape[1:])
        f = jnp.sqrt(jnp.sum(jnp.cross(mid, summ) ** 2, axis=-1)).sum(-1) / (dt * dt)   # [u, w, x]
        h = jnp.min(jnp.where(state_ok[i + 2][None, None], f + h_next[None], jnp.inf), axis=2)
        h = jnp.where(jnp.isfinite(h), h, 0.0)
        return h, h

    last = jnp.zeros((u, u), states.dtype)
    _, hs = lax.scan(step, last, jnp.arange(states.shape[0] - 3, -1, -1))
    return jnp.concatenate([hs[::-1], last[None]], axis=0)


def cost_to_go(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float) -> CostToGo:
    """The lower bound ``h`` of a graph in ``exact_dp``'s layout: ab float[N, 17, 3, M], pair
    float[N-1, M, M] (+inf where a move is not allowed), unary float[N, M]."""
    ab, pair, unary = np.asarray(ab, np.float64), np.asarray(pair, np.float64), np.asarray(unary, np.float64)
    n, m = unary.shape
    valid = reachable(pair)
    tables, maps = [], []
    if n >= 3:
        for g in GROUPS:
            gs = group_states(ab, valid, g)
            if gs is None:                      # too many states: the group bounds by 0
                continue
            states, ok, index = gs
            tables.append(np.asarray(_group_to_go(jnp.asarray(states), jnp.asarray(ok), dt), np.float64))
            maps.append(index)
    chain = np.zeros((n - 1, m))
    for i in range(n - 3, -1, -1):              # the node (i, i+1): its c at frame i+1 moves to x at i+2
        step = np.where(valid[i + 2][None, :], pair[i + 1] + unary[i + 2][None, :] + chain[i + 1][None, :], np.inf)
        chain[i] = np.min(step, axis=1)
    chain = np.where(np.isfinite(chain), chain, 0.0)
    out = CostToGo(tuple(tables), tuple(maps), chain)
    v0 = np.where(valid[0][:, None] & valid[1][None, :], unary[0][:, None] + unary[1][None, :] + pair[0], np.inf)
    lower = float(np.min(v0 + out.matrix(0))) if n >= 2 else 0.0
    upper = beam_upper(ab, pair, unary, dt, out, v0) if n >= 3 else np.inf
    return dataclasses.replace(out, lower=lower if np.isfinite(lower) else 0.0, upper=upper)


#: Biframe nodes the beam keeps a stage (``beam_upper``).
BEAM = 16

#: Relative and absolute slack of the pruning threshold over the upper bound, against the
#: kernel's float32 rounding: a node is dropped only beyond ``upper * (1 + REL) + ABS``.
REL, ABS = 1e-4, 1e-3


def beam_upper(ab, pair, unary, dt, togo: CostToGo, v0, width: int = BEAM) -> float:
    """The cost of a real path (so an upper bound on the optimum; +inf if the beam finds none): a
    beam search that keeps, each stage, the ``width`` nodes of least value plus cost to go.
    Measured on CMU walks it lies within 1 % of the optimum."""
    n, m = unary.shape
    flat = np.argsort(v0 + togo.matrix(0), axis=None)[:width]
    b, c = np.unravel_index(flat, (m, m))
    v = v0[b, c]
    keep = np.isfinite(v)
    b, c, v = b[keep], c[keep], v[keep]
    for i in range(n - 2):
        if v.size == 0:
            return np.inf
        # f(a, b, x) for the beam's nodes (a, b) = (b, c) and every x of frame i + 2: [K, M]
        mid, s = ab[i + 1][:, :, c, None], ab[i][:, :, b, None] + ab[i + 2][:, :, None, :]   # [17, 3, K, 1], [17, 3, K, M]
        cr = (mid[:, 1] * s[:, 2] - mid[:, 2] * s[:, 1], mid[:, 2] * s[:, 0] - mid[:, 0] * s[:, 2],
              mid[:, 0] * s[:, 1] - mid[:, 1] * s[:, 0])
        f = np.sqrt(cr[0] ** 2 + cr[1] ** 2 + cr[2] ** 2).sum(0) / (dt * dt)
        tot = v[:, None] + f + pair[i + 1][c] + unary[i + 2][None, :]
        score = tot + togo.matrix(i + 1, c)
        score[~np.isfinite(tot)] = np.inf
        order = np.argsort(score, axis=None)
        k, x = np.unravel_index(order, score.shape)
        key = c[k] * m + x                                # the node (c, x); keep its best entry
        _, first = np.unique(key, return_index=True)
        pick = np.sort(first)[:width]
        k, x = k[pick], x[pick]
        ok = np.isfinite(score[k, x])
        b, c, v = c[k[ok]], x[ok], tot[k[ok], x[ok]]
    return float(np.min(v)) if v.size else np.inf
