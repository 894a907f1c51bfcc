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

from .. import _progress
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
    per_frame, index = [], np.zeros((n, m), np.int32)
    for t in range(n):
        keys = np.moveaxis(ab[t, list(group)], -1, 0).reshape(m, -1)     # [M, |G| * 3]
        ok = np.flatnonzero(valid[t])
        if ok.size == 0:
            per_frame.append(np.zeros((1, keys.shape[1])))
            continue
        uniq, inv = np.unique(keys[ok], axis=0, return_inverse=True)
        if len(uniq) > MAX_STATES:
            return None
        index[t, ok] = inv.reshape(-1)
        per_frame.append(uniq)
    u = max(len(s) for s in per_frame)
    states = np.zeros((n, u, len(group), 3))
    state_ok = np.zeros((n, u), bool)
    for t, s in enumerate(per_frame):
        states[t, : len(s)] = s.reshape(len(s), len(group), 3)
        state_ok[t, : len(s)] = valid[t].any()
    return states, state_ok, index


@jax.jit
def _group_min_tables(states: Float[Array, "N U G 3"], state_ok: Array, dt) -> Float[Array, "N-2 U U"]:
    """``T[i, u, w] = min_{a ok} sum_s |S_{i+1}(u) x (S_i(a) + S_{i+2}(w))| / dt^2``: [N-2, U, U].

    One stage at a time (``lax.map``), so memory is ``O(U^3 |G|)``."""
    def one(i):
        s0, s1, s2 = states[i], states[i + 1], states[i + 2]             # [U, G, 3]
        summ = s0[:, None, None] + s2[None, None, :]                       # [a, 1, w, G, 3]
        cr = jnp.cross(jnp.broadcast_to(s1[None, :, None], summ.shape[:1] + s1.shape[:1] + summ.shape[2:]), summ)
        f = jnp.sqrt(jnp.sum(cr * cr, axis=-1)).sum(-1) / (dt * dt)      # [a, u, w]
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
        t = np.asarray(_group_min_tables(jnp.asarray(states), jnp.asarray(state_ok), dt), np.float64)
        tables.append(np.where(np.isfinite(t), t, 0.0))
        maps.append(index)
    return tables, maps


def bounds_matrix(tables, maps, stage: int) -> np.ndarray:
    """``L[b, c]`` of one stage (frames stage .. stage+2), in numpy: float64[M, M]."""
    out = 0.0
    for t, mp in zip(tables, maps):
        out = out + t[stage][mp[stage + 1]][:, mp[stage + 2]]
    return out


def _stage(V: Float[Array, "M M"], ab_prev: Float[Array, "17 3 M"], ab_mid: Float[Array, "17 3 M"],
           ab_next: Float[Array, "17 3 M"], bound: Float[Array, "M M"], pair_next: Float[Array, "M M"],
           unary_next: Float[Array, " M"], dt, block: int):
    """``V [M_a, M_b]`` -> (V' [M_b, M_c], back-pointers, rows visited)."""
    m = V.shape[0]
    nblk = m // block
    order = jnp.argsort(V, axis=0, stable=True).astype(jnp.int32)         # [rank, b]
    vsort = jnp.take_along_axis(V, order, axis=0)
    lb = bound * (1 - _REL)
    inf = jnp.asarray(jnp.inf, V.dtype)
    tol = jnp.asarray(1e-6, V.dtype)

    def per_b(b):
        u = lax.dynamic_slice_in_dim(ab_mid, b, 1, axis=2)                # AB(b): [17, 3, 1]
        w1 = pair_tensor(u, ab_next)                                       # AB(b) x AB(c): [17, 3, 1, M]
        w0 = pair_tensor(ab_prev, u)                                       # AB(a) x AB(b): [17, 3, M, 1]
        ord_b, vs_b, lb_b = order[:, b], vsort[:, b], lb[b]

        def go_on(state):
            k, best, _ = state
            v = vs_b[jnp.minimum(k * block, m - 1)]
            return (k < nblk) & jnp.isfinite(v) & jnp.any(v + lb_b <= best + tol * jnp.abs(best))

        def body(state):
            k, best, arg = state
            rows = lax.dynamic_slice_in_dim(ord_b, k * block, block)
            vs = lax.dynamic_slice_in_dim(vs_b, k * block, block)
            tot = vs[:, None] + triple_rows(w0[:, :, rows], w1, dt)[:, 0]   # [block, M_c]
            low = jnp.min(tot, axis=0)
            first = jnp.min(jnp.where(tot == low[None], rows[:, None], m), axis=0)
            better = (low < best) | ((low == best) & (first < arg))
            return k + 1, jnp.where(better, low, best), jnp.where(better, first, arg)

        k, best, arg = lax.while_loop(go_on, body, (jnp.int32(0), jnp.full((m,), inf), jnp.zeros((m,), jnp.int32)))
        return best, arg, k

    best, arg, visited = lax.map(per_b, jnp.arange(m))
    return best + pair_next + unary_next[None, :], arg, visited.sum() * block


def _stage_bound(tables, maps_mid, maps_next):
    """``L[b, c] = sum_G T_G[map_G(b), map_G(c)]`` of one stage: [M_b, M_c]."""
    out = None
    for t, mb, mc in zip(tables, maps_mid, maps_next):
        g = t[mb][:, mc]
        out = g if out is None else out + g
    return out


@functools.partial(jax.jit, static_argnames=("block", "report"))
def _scan(ab: Float[Array, "N 17 3 M"], pair: Float[Array, "N-1 M M"], unary: Float[Array, "N M"],
          tables: tuple, maps: tuple, dt, block: int, report: bool = False,
          v0: Float[Array, "M M"] | None = None) -> tuple[Float[Array, "M M"], Int[Array, "N-2 M M"], Array]:
    """ab [N, 17, 3, M], pair [N-1, M, M], unary [N, M], group tables [N-2, U, U] and maps
    [N, M] (tuples, one per group) -> (V_last, back, rows visited per stage).  ``report`` and
    ``v0``: as ``dp.streamed_dp``'s."""
    if v0 is None:
        v0 = unary[0][:, None] + unary[1][None, :] + pair[0]
    m = ab.shape[-1]

    def step(carry, xs):
        V, ab_prev, ab_mid = carry
        i, ab_next, pair_next, unary_next, tabs, mid, nxt = xs
        bound = _stage_bound(tabs, mid, nxt) if tabs else jnp.zeros((m, m), V.dtype)
        V, arg, visited = _stage(V, ab_prev, ab_mid, ab_next, bound, pair_next, unary_next, dt, block)
        if report:
            jax.debug.callback(_progress.tick, i, V[0, 0])
        return (V, ab_mid, ab_next), (arg, visited)

    xs = (jnp.arange(ab.shape[0] - 2), ab[2:], pair[1:], unary[2:], tables, tuple(mp[1:-1] for mp in maps),
          tuple(mp[2:] for mp in maps))
    (v_last, _, _), (back, visited) = lax.scan(step, (v0, ab[0], ab[1]), xs)
    return v_last, back, visited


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
                    v0=None, m_pad: int | None = None, progress=None):
    """The bounded DP's forward pass: ``(V_last [M, M], back int32[N-2, M, M], rows visited
    int[N-2], padded M)``, as ``dp.forward`` (``v0``, ``m_pad`` and ``progress`` alike)."""
    m = ab.shape[-1]
    valid = reachable(pair)
    tables, maps = stage_bounds(np.asarray(ab, np.float64), valid, dt)
    mp = pad_to(max(m, m_pad or m), block)
    dtype = dtype or jnp.result_type(float)
    if mp != m:
        ab, pair, unary = pad_candidates(mp, pair, unary, ab)
        maps = [np.pad(x, ((0, 0), (0, mp - m))) for x in maps]
        v0 = None if v0 is None else np.pad(v0, ((0, mp - m), (0, mp - m)), constant_values=np.inf)
    with _progress.reporting(progress):
        v_last, back, visited = _scan(
            jnp.asarray(ab, dtype), jnp.asarray(pair, dtype), jnp.asarray(unary, dtype),
            tuple(jnp.asarray(t, dtype) for t in tables), tuple(jnp.asarray(x, jnp.int32) for x in maps),
            dt, block=block, report=progress is not None, v0=None if v0 is None else jnp.asarray(v0, dtype))
        v_last, back, visited = np.asarray(v_last), np.asarray(back), np.asarray(visited)
    return v_last[:m, :m], back[:, :m, :m], np.asarray(visited, np.int64), mp
