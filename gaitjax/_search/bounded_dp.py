"""Exact DP that skips predecessors by a limb-wise lower bound (branch and bound in each stage).

The stage of ``dp`` is ``V'(b, c) = min_a V(a, b) + f(a, b, c)``.  Since
``f(a, b, c) = sum_s |AB_s(b) x (AB_s(a) + AB_s(c))|`` is a sum over segments, it splits over
groups of segments (the torso and the four distal limbs): each group's term depends only on the
group's segment vectors, which take a handful of distinct values per frame (``U <= 32``: a
group's state is fixed by the labels of its few joints).  So

    L(b, c) = sum_G min_{a' in states_G(i)} f_G(a', b_G, c_G)  <=  min_a f(a, b, c),

computed on ``U^3`` group states instead of ``M^3`` triples.  For each b the predecessors a are
visited in increasing ``V(a, b)``, a block at a time; once ``V(a, b) + L(b, c)`` exceeds the best
found for every c, no later a can win and the stage moves on.  Values and back-pointers are
those of ``dp.exact_dp`` (to float rounding; ties to the smallest index), but
real walks with hundreds of candidates per frame cost ``O(M^2 x visited)`` instead of ``O(M^3)``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float, Int

from .. import _compiled, _progress
from .._errors import Result
from .._model.body import JOINT_INDEX, SEGMENTS
from .costs import pair_tensor, reachable, triple_rows
from .dp import backtrack, finish, pad_candidates, pad_to

#: Segment groups of the bound: the rigid torso (9 segments: its state is fixed by the labels of
#: RSH, LSH, PEL, RHP, LHP) and the upper/lower segments of each limb.
GROUPS: tuple[tuple[int, ...], ...] = tuple(
    tuple(i for i, (a, b) in enumerate(SEGMENTS) if (a, b) in pairs)
    for pairs in (
        {(JOINT_INDEX[x], JOINT_INDEX[y]) for x, y in (
            ("NCK", "RSH"), ("NCK", "LSH"), ("NCK", "PEL"), ("PEL", "RHP"), ("PEL", "LHP"),
            ("RSH", "LSH"), ("RSH", "PEL"), ("LSH", "PEL"), ("RHP", "LHP"))},
        {(JOINT_INDEX["RSH"], JOINT_INDEX["REB"]), (JOINT_INDEX["REB"], JOINT_INDEX["RWR"])},
        {(JOINT_INDEX["LSH"], JOINT_INDEX["LEB"]), (JOINT_INDEX["LEB"], JOINT_INDEX["LWR"])},
        {(JOINT_INDEX["RHP"], JOINT_INDEX["RKN"]), (JOINT_INDEX["RKN"], JOINT_INDEX["RAK"])},
        {(JOINT_INDEX["LHP"], JOINT_INDEX["LKN"]), (JOINT_INDEX["LKN"], JOINT_INDEX["LAK"])},
    )
)
assert sorted(i for g in GROUPS for i in g) == list(range(len(SEGMENTS)))

#: A group with more distinct states than this in some frame drops out of the bound (it
#: contributes 0, which is still a lower bound): keeps the ``U^3`` tables small.
MAX_STATES = 96

#: Relative slack of the bound against float rounding (the kernel runs in float32).
_REL = 1e-5


@dataclasses.dataclass(frozen=True)
class BoundedDPStats:
    """How much of the triple cube the search evaluated.

    visited : int[N-2]   predecessor rows evaluated per stage, summed over b (full DP: M^2)
    full : int           M^2 (padded), the rows per stage of the full enumeration
    """

    visited: np.ndarray
    full: int

    @property
    def fraction(self) -> float:
        return float(self.visited.sum() / max(1, self.full * len(self.visited)))


class BoundedDPResult(NamedTuple):
    """``cost, path, stats = bounded_dp(...)``: ``exact_dp``'s ``(cost, path)`` (+inf and -1 in
    every frame when no path is feasible) and the ``BoundedDPStats``."""

    cost: float
    path: np.ndarray
    stats: BoundedDPStats

    @property
    def result(self) -> Result:
        """``Result.successful``, or ``Result.no_path`` (``throw=False`` only)."""
        return Result.successful if math.isfinite(self.cost) else Result.no_path


def group_states(ab: np.ndarray, valid: np.ndarray, group) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Distinct values of one group's segment vectors per frame.

    ab : float[N, 17, 3, M]; valid : bool[N, M].  Returns (states float[N, U, |G|, 3],
    state_ok bool[N, U], index int32[N, M]) with ``U`` the largest count over frames, or None
    when some frame has more than ``MAX_STATES``.  Invalid candidates map to a valid state (their
    bound does not matter) and are left out of the minimum.
    """
    n, _, _, m = ab.shape
    keys = np.moveaxis(ab[:, list(group)], -1, 1).reshape(n, m, -1)     # [N, M, |G| * 3]
    index = np.zeros((n, m), np.int32)
    frame, cand = np.nonzero(valid)                                      # by frame, then candidate
    rows = keys[frame, cand]                                             # [V, K]
    # One sort of every frame's rows, by frame, then lexicographically (np.unique's order per frame)
    order = np.lexsort(tuple(rows.T[::-1]) + (frame,))
    rows, fr = rows[order], frame[order]
    new = np.ones(len(rows), bool)
    new[1:] = (fr[1:] != fr[:-1]) | (rows[1:] != rows[:-1]).any(1)
    first = np.flatnonzero(new)                                          # each state's first row
    counts = np.bincount(fr[first], minlength=n)                         # states per frame
    if counts.max(initial=0) > MAX_STATES:
        return None
    # the states are numbered frame after frame: a row's state within its frame
    local = np.cumsum(new) - 1 - (np.cumsum(counts) - counts)[fr]
    index[fr, cand[order]] = local
    u = max(1, int(counts.max(initial=0)))
    states = np.zeros((n, u, len(group), 3))
    state_ok = np.zeros((n, u), bool)
    states.reshape(n, u, -1)[fr[first], local[first]] = rows[first]
    state_ok[fr[first], local[first]] = True
    return states, state_ok, index


def group_costs(s0: Float[Array, "U G 3"], s1: Float[Array, "U G 3"], s2: Float[Array, "U G 3"], dt):
    """``f[a, u, w] = sum_s |s1[u]_s x (s0[a]_s + s2[w]_s)| / dt^2`` over one group's states of
    three frames: [U, U, U].  The cross product is written out per component: ``jnp.cross`` on
    broadcast operands ran 3.5-8x slower on XLA's CPU backend (U = 32-96)."""
    summ = s0[:, None] + s2[None, :]                                       # [a, w, G, 3]
    mx, my, mz = (s1[None, :, None, :, k] for k in range(3))               # [1, u, 1, G]
    sx, sy, sz = (summ[:, None, :, :, k] for k in range(3))                # [a, 1, w, G]
    cx, cy, cz = my * sz - mz * sy, mz * sx - mx * sz, mx * sy - my * sx
    return jnp.sqrt(cx * cx + cy * cy + cz * cz).sum(-1) / (dt * dt)


@jax.jit
def _group_min_tables(states: Float[Array, "N U G 3"], state_ok: Array, dt) -> Float[Array, "N-2 U U"]:
    """``T[i, u, w] = min_{a ok} sum_s |S_{i+1}(u) x (S_i(a) + S_{i+2}(w))| / dt^2``: [N-2, U, U].

    One stage at a time (``lax.map``), so memory is ``O(U^3 |G|)``."""
    def one(i):
        f = group_costs(states[i], states[i + 1], states[i + 2], dt)      # [a, u, w]
        return jnp.min(jnp.where(state_ok[i][:, None, None], f, jnp.inf), axis=0)

    return lax.map(one, jnp.arange(states.shape[0] - 2))


def stage_bounds(ab: np.ndarray, valid: np.ndarray, dt: float) -> tuple[list, list]:
    """Per-group min tables ``[N-2, U, U]`` and candidate -> state maps ``[N, M]``."""
    tables, maps = [], []
    for g in GROUPS:
        gs = group_states(ab, valid, g)
        if gs is None:
            continue
        states, state_ok, index = gs
        t = np.asarray(_group_min_tables(_compiled.on_device(states), jnp.asarray(state_ok), dt), np.float64)
        tables.append(np.where(np.isfinite(t), t, 0.0))
        maps.append(index)
    return tables, maps


def bounds_matrix(tables, maps, stage: int) -> np.ndarray:
    """``L[b, c]`` of one stage (frames stage .. stage+2), in numpy: float64[M, M]."""
    out = 0.0
    for t, mp in zip(tables, maps):
        out = out + t[stage][mp[stage + 1]][:, mp[stage + 2]]
    return out


def _argsort_t(v) -> np.ndarray:
    """``argsort(v, axis=0).T``, stable, in numpy: int32[M, M], 3x faster than XLA's CPU sort.
    It sorts the rows of ``v.T`` made contiguous: the same order, 1.1-1.8x faster than sorting
    ``v``'s strided columns (M = 384-768)."""
    return np.argsort(np.ascontiguousarray(np.asarray(v).T), axis=-1, kind="stable").astype(np.int32)


def _stage(V: Float[Array, "M M"], order: Int[Array, "M M"], ab_prev: Float[Array, "17 3 M"],
           ab_mid: Float[Array, "17 3 M"], ab_next: Float[Array, "17 3 M"], bound: Float[Array, "M M"],
           pair_next: Float[Array, "M M"], unary_next: Float[Array, " M"], dt, block: int, prune=None):
    """``V [M_a, M_b]`` -> (V' [M_b, M_c], back-pointers, rows visited).

    ``order [b, rank]``: the predecessors a of each b in increasing ``V(a, b)`` (``_argsort_t``).
    ``prune = (h_out [M_b, M_c], ub)``: lower bounds on the costs to go of the targets ``(b, c)``
    (``cost_to_go``) and an upper bound on the optimum.  Targets whose value cannot get below
    ``ub - h_out`` are not searched, and those whose value does not are dropped: their V' is
    +inf (``V`` comes in pruned alike: ``_first``, or the stage before)."""
    m = V.shape[0]
    nblk = m // block
    alive = jnp.ones((m, m), bool)
    if prune is not None:
        h_out, ub = prune
        low = jnp.min(V, axis=0)                                            # [b]
        alive = low[:, None] + bound * (1 - _REL) + pair_next + unary_next[None, :] + h_out <= ub
    vsort = jnp.take_along_axis(V.T, order, axis=1)
    lb = bound * (1 - _REL)
    inf = jnp.asarray(jnp.inf, V.dtype)
    tol = jnp.asarray(1e-6, V.dtype)

    def per_b(b):
        ord_b, vs_b, lb_b, alive_b = order[b], vsort[b], lb[b], alive[b]
        u = lax.dynamic_slice_in_dim(ab_mid, b, 1, axis=2)                # AB(b): [17, 3, 1]

        def go_on(state):
            k, best, _ = state
            v = vs_b[jnp.minimum(k * block, m - 1)]
            return (k < nblk) & jnp.isfinite(v) & jnp.any(alive_b & (v + lb_b <= best + tol * jnp.abs(best)))

        def run(state):
            w1 = pair_tensor(u, ab_next)                                   # AB(b) x AB(c): [17, 3, 1, M]

            def body(state):
                k, best, arg = state
                rows = lax.dynamic_slice_in_dim(ord_b, k * block, block)
                vs = lax.dynamic_slice_in_dim(vs_b, k * block, block)
                w0 = pair_tensor(jnp.take(ab_prev, rows, axis=2), u)       # AB(a) x AB(b): [17, 3, block, 1]
                tot = vs[:, None] + triple_rows(w0, w1, dt)[:, 0]           # [block, M_c]
                low = jnp.min(tot, axis=0)
                first = jnp.min(jnp.where(tot == low[None], rows[:, None], m), axis=0)
                better = (low < best) | ((low == best) & (first < arg))
                return k + 1, jnp.where(better, low, best), jnp.where(better, first, arg)

            return lax.while_loop(go_on, body, state)

        start = (jnp.int32(0), jnp.full((m,), inf), jnp.zeros((m,), jnp.int32))
        # A row with nothing to visit (its predecessors or its targets all dropped) costs nothing.
        k, best, arg = lax.cond(go_on(start), run, lambda x: x, start)
        return best, arg, k

    best, arg, visited = lax.map(per_b, jnp.arange(m))
    out = jnp.where(alive, best + pair_next + unary_next[None, :], jnp.inf)
    if prune is not None:
        out = jnp.where(out + h_out > ub, jnp.inf, out)
    return out, arg, visited.sum() * block


def _stage_bound(tables, maps_mid, maps_next):
    """``L[b, c] = sum_G T_G[map_G(b), map_G(c)]`` of one stage: [M_b, M_c]."""
    out = None
    for t, mb, mc in zip(tables, maps_mid, maps_next):
        g = t[mb][:, mc]
        out = g if out is None else out + g
    return out


def _togo_matrix(togo: tuple, i):
    """``h_i(b, c) = sum_G H_G[i][map_G(b), map_G(c)] + chain[i](c)`` of the node over frames i,
    i+1, from ``togo = (tables, maps, chain)``: [M_b, M_c]."""
    ht, hm, hc = togo
    groups = _stage_bound(tuple(t[i] for t in ht), tuple(x[i] for x in hm), tuple(x[i + 1] for x in hm))
    return hc[i][None, :] if groups is None else hc[i][None, :] + groups


@functools.partial(jax.jit, static_argnames=("block",))
def _stage_at(i, V: Float[Array, "M M"], order: Int[Array, "M M"], ab: Float[Array, "N 17 3 M"],
              pair: Float[Array, "N-1 M M"], unary: Float[Array, "N M"], tables: tuple, maps: tuple, dt, block: int,
              togo: tuple | None = None, ub=None):
    """Stage ``i`` (frames i, i+1, i+2) of a graph: ``_stage`` with its bound from the group tables
    [N-2, U, U] and maps [N, M] (one per group), and its pruning from ``togo = (tables [N-1, U,
    U], maps [N, M], chain [N-1, M])`` (``cost_to_go.CostToGo``'s) below ``ub``.  One program
    for every stage of a window's shape."""
    m = ab.shape[-1]
    bound = (_stage_bound(tuple(t[i] for t in tables), tuple(x[i + 1] for x in maps), tuple(x[i + 2] for x in maps))
             if tables else jnp.zeros((m, m), V.dtype))
    prune = None
    if togo is not None:
        prune = (_togo_matrix(togo, i + 1), ub)
    return _stage(V, order, ab[i], ab[i + 1], ab[i + 2], bound, pair[i + 1], unary[i + 2], dt, block, prune)


@jax.jit
def _first(pair, unary, v0=None, togo: tuple | None = None, ub=None):
    """The values over the first node: ``v0``, or the first two frames' unaries and moves; with
    ``togo`` (as ``_stage_at``'s), +inf where value plus cost to go exceeds ``ub``."""
    v = unary[0][:, None] + unary[1][None, :] + pair[0] if v0 is None else v0
    if togo is not None:
        v = jnp.where(v + _togo_matrix(togo, 0) > ub, jnp.inf, v)
    return v


def _forward(ab, pair, unary, tables, maps, dt, block: int, v0=None, togo=None, ub=None):
    """The stages of a graph, one program call each, from Python: ``(V_last, back [N-2, M, M],
    rows visited [N-2])`` (numpy).  Between two stages numpy ranks each b's predecessors
    (``_argsort_t``).  No host callback runs inside a program: JAX 0.10 hands a callback its
    operands through an asynchronous copy, which on one core waited for the very thread that ran
    the callback (a deadlock, seen under ``taskset -c 0``), and a program with a callback is not
    written to the persistent compilation cache."""
    V = _first(pair, unary, v0, togo, ub)
    backs, visited = [], []
    for i in range(ab.shape[0] - 2):
        V, arg, vis = _stage_at(i, V, _argsort_t(V), ab, pair, unary, tables, maps, dt, block=block, togo=togo, ub=ub)
        backs.append(arg)
        visited.append(vis)
        _progress.tick(i)
    m = ab.shape[-1]
    back = np.stack([np.asarray(x) for x in backs]) if backs else np.zeros((0, m, m), np.int32)
    return np.asarray(V), back, np.asarray(jnp.stack(visited) if visited else np.zeros(0), np.int64)


def bounded_dp(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None,
               block: int = 16, *, throw: bool = True, progress=None) -> BoundedDPResult:
    """The exact optimum, as ``exact_dp`` (same arguments, cost and path), by branch and bound.

    block : predecessors evaluated at once (M is padded to a multiple of it)
    throw : as ``exact_dp``: no feasible path raises ``NoPathError`` (True, the default) or
            returns a cost of +inf and a path of -1 (False)
    progress : as ``exact_dp``'s: called with the stages done, as the scan runs

    Returns ``BoundedDPResult(cost, path, stats)``: ``exact_dp``'s ``(cost, path)`` and the
    ``BoundedDPStats`` of how much of the triple cube was evaluated.
    """
    v_last, back, visited, mp = bounded_forward(ab, pair, unary, dt, dtype, block, progress=progress)
    cost, path = finish(backtrack(v_last, back), pair, throw)
    return BoundedDPResult(cost, path, BoundedDPStats(np.asarray(visited, np.int64), mp * mp))


def bounded_forward(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None, block: int = 16, *,
                    v0=None, m_pad: int | None = None, progress=None, togo=None, ub: float = math.inf):
    """The bounded DP's forward pass: ``(V_last [M, M], back int32[N-2, M, M], rows visited
    int[N-2], padded M)``, as ``dp.forward`` (``v0``, ``m_pad`` and ``progress`` alike).

    ``togo`` (a ``cost_to_go.CostToGo`` of these frames) and ``ub``: drop the nodes whose value
    plus cost to go exceeds ``ub``.  Every path that costs at most ``ub`` keeps its values and
    back-pointers; the rest may come out +inf (``pruned_dp``)."""
    m = ab.shape[-1]
    valid = reachable(pair)
    tables, maps = stage_bounds(np.asarray(ab, np.float64), valid, dt)
    mp = pad_to(max(m, m_pad or m), block)
    dtype = dtype or jnp.result_type(float)
    if mp != m:
        ab, pair, unary = pad_candidates(mp, pair, unary, ab)
        maps = [np.pad(x, ((0, 0), (0, mp - m))) for x in maps]
        v0 = None if v0 is None else np.pad(v0, ((0, mp - m), (0, mp - m)), constant_values=np.inf)
    dev = _compiled.on_device
    hx = None
    if togo is not None and math.isfinite(ub):
        togo = togo.window(0, ab.shape[0], mp)
        hx = (tuple(dev(t, dtype) for t in togo.tables), tuple(dev(x, jnp.int32) for x in togo.maps),
              dev(togo.chain, dtype))
    with _progress.reporting(progress):
        v_last, back, visited = _forward(
            dev(ab, dtype), dev(pair, dtype), dev(unary, dtype),
            tuple(dev(t, dtype) for t in tables), tuple(dev(x, jnp.int32) for x in maps),
            dt, block, v0=None if v0 is None else dev(v0, dtype),
            togo=hx, ub=None if hx is None else dev(ub, dtype))
    return v_last[:m, :m], back[:, :m, :m], visited, mp
