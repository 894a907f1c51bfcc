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

``windowed_cost_to_go`` computes the same bound for a graph built a window at a time
(``windowed``): backwards over the windows, each starting from the tables of the node it shares
with the next one, then a beam forwards for the upper bound.  It never holds the whole graph.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .. import _memory, _progress
from .bounded_dp import GROUPS, MAX_STATES, group_costs, group_states
from .costs import reachable

assert MAX_STATES <= np.iinfo(np.uint8).max            # the maps are stored as uint8


@dataclasses.dataclass(frozen=True)
class CostToGo:
    """``h_i(b, c)`` of a graph of ``N`` frames, stored per group.

    tables : tuple of float64[N-1, U, U]   per group (those ``group_states`` could state),
                                           ``H_G[i][u, w]`` over the group states of frames i, i+1
    maps : tuple of uint8[N, M]            candidate -> group state, per group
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
        return CostToGo(tuple(t[s:e - 1] for t in self.tables), tuple(_fit(x[s:e], m) for x in self.maps),
                        _fit(self.chain[s:e - 1], m), self.lower, self.upper)

    def matrix(self, i: int, rows=None) -> np.ndarray:
        """``h_i(b, c)``: float64[M, M], or [len(rows), M] for the b in ``rows`` (numpy; the DP's
        stages build the same in JAX)."""
        return self.chain[i][None, :] + self.groups(i, rows)

    def groups(self, i: int, rows=None):
        """The groups' part of ``h_i(b, c)`` (``matrix`` without the chain): [M, M] or
        [len(rows), M], or 0.0 where no group could be stated."""
        out = 0.0
        for t, mp in zip(self.tables, self.maps):
            b = mp[i] if rows is None else mp[i][rows]
            out = out + t[i][b][:, mp[i + 1]]
        return out

    @property
    def nbytes(self) -> int:
        return sum(x.nbytes for x in (*self.tables, *self.maps, self.chain))


def _fit(x: np.ndarray, m: int) -> np.ndarray:
    """``x [..., M']`` cut, or padded with 0, to ``m`` in its last axis."""
    x = x[..., :m]
    return np.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, m - x.shape[-1])]) if x.shape[-1] < m else x


@jax.jit
def _group_to_go(states, state_ok, dt, last):
    """``H[i, u, w] = min_x f_G(u, w, x) + H[i + 1, w, x]`` for i = N-3 .. 0 from ``H[N-2] = last``:
    float[N-1, U, U].  Group states no valid candidate has cost 0 (they are never reached)."""
    def step(h_next, i):
        f = group_costs(states[i], states[i + 1], states[i + 2], dt)               # [u, w, x]
        h = jnp.min(jnp.where(state_ok[i + 2][None, None], f + h_next[None], jnp.inf), axis=2)
        h = jnp.where(jnp.isfinite(h), h, 0.0)
        return h, h

    _, hs = lax.scan(step, last, jnp.arange(states.shape[0] - 3, -1, -1))
    return jnp.concatenate([hs[::-1], last[None]], axis=0)


#: Group states are padded to a multiple of this, so that few table shapes are compiled.
_STATES_STEP = 16


def _carried(entry, index: np.ndarray, valid: np.ndarray, u: int) -> np.ndarray:
    """The next window's first table ``H [U', U']`` of one group over this window's states of the
    two frames the windows share: float64[u, u].  ``entry = (H, index' [2, M'], valid' [2, M'])``
    are the next window's; ``index, valid [2, M]`` this one's.  Candidates of one state here share
    their segment vectors, hence their state there, so a representative valid in both windows
    stands for each state; states with none get 0 (the bound of a node no path reaches)."""
    table, idx_next, ok_next = entry
    reps = []
    for t in range(2):
        k = min(index.shape[1], idx_next.shape[1])
        ok = valid[t, :k] & ok_next[t, :k]
        rep = np.full(u, -1)
        cand = np.flatnonzero(ok)
        rep[index[t, cand]] = cand
        reps.append(rep)
    have = (reps[0][:, None] >= 0) & (reps[1][None, :] >= 0)
    there = table[idx_next[0][np.maximum(reps[0], 0)][:, None], idx_next[1][np.maximum(reps[1], 0)][None, :]]
    return np.where(have, there, 0.0)


def _window_to_go(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, carry=None):
    """One window's bound, from the bound of its last node that the next window gives (``carry``;
    None for the last window): ``(CostToGo of the window, carry for the window before)``."""
    ab, unary = np.asarray(ab, np.float64), np.asarray(unary, np.float64)    # pair as given: the kernel's values
    w, m = unary.shape
    valid = reachable(pair)
    tables, maps, out_carry = [], [], {"groups": {}}
    if w >= 3:
        for k, g in enumerate(GROUPS):
            gs = group_states(ab, valid, g)
            if gs is None:                      # too many states: the group bounds by 0
                continue
            states, ok, index = gs
            u = -(-states.shape[1] // _STATES_STEP) * _STATES_STEP
            states = np.pad(states, ((0, 0), (0, u - states.shape[1]), (0, 0), (0, 0)))
            ok = np.pad(ok, ((0, 0), (0, u - ok.shape[1])))
            entry = None if carry is None else carry["groups"].get(k)
            last = np.zeros((u, u)) if entry is None else _carried(entry, index[-2:], valid[-2:], u)
            h = np.asarray(_group_to_go(jnp.asarray(states), jnp.asarray(ok), dt, jnp.asarray(last)), np.float64)
            tables.append(h)
            maps.append(index.astype(np.uint8))
            out_carry["groups"][k] = (h[0], index[:2], valid[:2])
    chain = np.zeros((max(w - 1, 0), m))
    if carry is not None and w >= 2:
        chain[-1] = _fit(carry["chain"], m)
    for i in range(w - 3, -1, -1):              # the node (i, i+1): its c at frame i+1 moves to x at i+2
        step = np.where(valid[i + 2][None, :], pair[i + 1] + unary[i + 2][None, :] + chain[i + 1][None, :], np.inf)
        chain[i] = np.min(step, axis=1)
    chain = np.where(np.isfinite(chain), chain, 0.0)
    out_carry["chain"] = chain[0] if w >= 2 else np.zeros(m)
    return CostToGo(tuple(tables), tuple(maps), chain), out_carry


def _first_values(pair: np.ndarray, unary: np.ndarray) -> np.ndarray:
    """``V_0(b, c)`` of the first node, +inf where a candidate has no move: float64[M, M]."""
    valid = reachable(pair)
    return np.where(valid[0][:, None] & valid[1][None, :], unary[0][:, None] + unary[1][None, :] + pair[0], np.inf)


def cost_to_go(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float) -> CostToGo:
    """The lower bound ``h`` of a graph in ``exact_dp``'s layout: ab float[N, 17, 3, M], pair
    float[N-1, M, M] (+inf where a move is not allowed), unary float[N, M]."""
    n = unary.shape[0]
    out, _ = _window_to_go(ab, pair, unary, dt)
    v0 = _first_values(pair, unary)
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
    _, _, v = _beam(ab, pair, unary, dt, togo, _beam_start(v0, togo, width), width)
    return float(np.min(v)) if v.size else np.inf


def _beam_start(v0: np.ndarray, togo: CostToGo, width: int):
    """The beam's first nodes ``(b, c, v)``: the ``width`` of least ``V_0 + h_0``."""
    flat = np.argsort(v0 + togo.matrix(0), axis=None)[:width]
    b, c = np.unravel_index(flat, v0.shape)
    v = v0[b, c]
    keep = np.isfinite(v)
    return b[keep], c[keep], v[keep]


def _beam(ab, pair, unary, dt, togo: CostToGo, start, width: int):
    """The beam over one graph from its first nodes ``start = (b, c, v)`` (candidates of frames
    0, 1 and their values) to its last: the nodes kept there, ``(b, c, v)``."""
    n, m = unary.shape
    b, c, v = start
    for i in range(n - 2):
        if v.size == 0:
            break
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
    return b, c, v


#: Bytes of the windows' bounds kept in memory; beyond them they wait in a temporary file.
HELD = 32 * 2**20


class WindowedCostToGo:
    """``CostToGo`` of a graph built a window at a time (``windowed_cost_to_go``): ``window(s, e,
    m)`` for each of its windows, and the ``lower`` and ``upper`` bounds on the optimum."""

    def __init__(self, parts: dict, lower: float, upper: float):
        self._parts, self.lower, self.upper = parts, lower, upper

    def window(self, s: int, e: int, m: int) -> CostToGo:
        part = self._parts[(s, e)]
        if not isinstance(part, CostToGo):                 # spilled: (tables, maps, chain) handles
            t, mp, ch = part
            part = CostToGo(tuple(x.load() for x in t), tuple(x.load() for x in mp), ch.load())
        return dataclasses.replace(part.window(0, e - s, m), lower=self.lower, upper=self.upper)


def windowed_cost_to_go(windows: list, build: Callable, dt: float, store: _memory.Spill, *,
                        width: int = BEAM, held: int | None = None, progress=None) -> WindowedCostToGo:
    """The bound of ``cost_to_go`` for the windows ``[(s, e), ...]`` (``windowed.spans``) of a graph
    that ``build(s, e)`` makes a window at a time (``windowed_dp``'s ``build``): backwards over the
    windows, then the beam forwards for the upper bound.  Each window is built twice (the last one
    pass hands the first window straight to the other), so ``build`` is best cached.  Bounds beyond
    ``held`` bytes (default ``HELD``) wait in ``store``.

    The windows share their first two frames with the previous window's last two, and each starts
    its backward DP from the tables the next one ends with at that node.  Candidates valid in one
    window may not be in the other (``costs.reachable`` sees a window's moves only), but a path's
    candidates are valid in both, so the bound holds: it may be looser than ``cost_to_go``'s."""
    tick = _progress.stage(progress, "cost to go", 2 * windows[-1][1])
    parts, carry, size, held = {}, None, 0, HELD if held is None else held
    for s, e in reversed(windows):
        ab, pair, unary, _ = build(s, e)
        part, carry = _window_to_go(ab, pair, unary, dt, carry)
        if size + part.nbytes <= held:
            parts[(s, e)] = part
            size += part.nbytes
        else:
            parts[(s, e)] = (tuple(store.put(x) for x in part.tables), tuple(store.put(x) for x in part.maps),
                             store.put(part.chain))
        if tick is not None:
            tick(e - s if e == windows[-1][1] else e - s - 2)
    out = WindowedCostToGo(parts, 0.0, np.inf)
    v0 = _first_values(pair, unary)                      # window 0's graph, the last built
    h0 = out.window(*windows[0], unary.shape[1])
    lower = float(np.min(v0 + h0.matrix(0)))
    out.lower = lower if np.isfinite(lower) else 0.0
    beam = _beam_start(v0, h0, width)
    for k, (s, e) in enumerate(windows):
        if k:
            ab, pair, unary, _ = build(s, e)
        beam = _beam(ab, pair, unary, dt, out.window(s, e, unary.shape[1]), beam, width)
        if tick is not None:
            tick(e - s if k == 0 else e - s - 2)
    if beam[2].size:
        out.upper = float(np.min(beam[2]))
    return out
