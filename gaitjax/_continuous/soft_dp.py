"""The soft relaxation of the biframe DP (docs/design.md, "The relaxation").

Replace every ``min`` of the exact DP (``_search/dp.py``) by the soft-min at temperature ``gamma``,
``softmin_gamma(x) = -gamma log sum exp(-x / gamma)``:

    V_0(a, b)     = u_0(a) + u_1(b) + P_0(a, b)
    V_{i+1}(b, c) = softmin_a [V_i(a, b) + f_i(a, b, c)] + P_{i+1}(b, c) + u_{i+2}(c)
    soft value    = softmin_{b, c} V_{N-2}(b, c)

``softmin <= min`` and ``min - softmin <= gamma log(#paths)``, so the soft value tends to the
exact optimum as ``gamma -> 0``; it is the free energy ``-gamma log Z`` of the Gibbs
distribution ``p(path) ~ exp(-cost(path) / gamma)`` over paths.  Each unary ``u_n(m)`` enters
every path once, so ``d soft / d u_n(m) = p(x_n = m)``: the per-frame marginal probabilities
of every candidate are the gradient of the soft value with respect to the unary costs.

Streaming is as in the exact DP: each stage's triple costs are computed inside the
``lax.scan`` that consumes them, a block of rows at a time, through the kernel's cross-product
form (``pair_tensor``'s entries, and ``_triple_rows_safe``: ``triple_rows`` with a safe norm).

Reverse mode is written by hand (``jax.custom_vjp`` on ``_last_values``, issue 15): the forward
pass saves each stage's ``L_i = logsumexp_a -(V_i + f_i) / gamma`` (``[N-2, M, M]``, the only
per-stage residual); the backward pass walks the stages in reverse, rebuilds ``V_i`` from
``L_{i-1}``, recomputes the soft-min weights ``p = exp(-(V_i + f_i) / gamma - L_i)`` a block of
rows at a time and accumulates the cotangents of ``V_i``, of the three frames' segment vectors,
of the transitions and unaries, ``dt`` and ``gamma`` (``_stage_bwd``).  JAX's own reverse mode
through checkpointed stages (``_soft_scan_autodiff``, kept as the reference) held 50-80
``N M^2`` floats: XLA kept pair-tensor-sized buffers of every stage for the backward pass,
17.4 GiB at N = 60, M = 1000 in float32.  The bound now is in ``soft_value``'s docstring.

Forbidden transitions are +inf here as in the exact DP: their Gibbs weight is exactly 0.  Every
log-sum-exp is ``_logsumexp_safe``, which is -inf with a zero derivative where all its terms
are -inf (no allowed predecessor), so gradients never meet ``inf - inf``.  A huge finite
stand-in (it was ``1e30``) is not safe under ``jit``: XLA may compute a log-sum-exp's
maximum and its sum of exponentials in two fusions that round ``-tot / gamma`` differently
(a divide by the constant gamma in one, a multiply by its reciprocal in the other); at
``1e30 / gamma`` one ulp is ~1e13, ``exp`` of it is +inf, and the soft value was -inf with
NaN gradients (issue 15; ``tests/test_relax.py``).  With only finite costs and -inf left,
``x - max(x)`` is exact to a few ulps of the costs.
Padded or masked candidates get the positions of a real candidate of their frame (never all
zero).  The triple costs' norms ``|W' - W|`` are exactly zero wherever a segment translates
without rotating (noise-free data: the trunk), where ``sqrt`` has no derivative; the stage
uses ``_triple_rows_safe``, ``triple_rows`` with a norm whose derivative is 0 there (and
``jnp.sqrt``'s elsewhere), so gradients stay finite in float32 and float64 alike.

Differentiable geometry: ``_model.geometry.tree_positions`` rebuilds the candidate postures in JAX from the
2-D points, the root, the segment lengths and the intrinsics for fixed label vectors
(``t = r.A -/+ sqrt(disc)`` for F / R, ``t = r.A`` for D), so ``soft_value_from_points`` has
gradients with respect to all of those.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float

from .._errors import InputError
from .._model.body import TREE_EDGES, segment_vectors
from .._model.camera import Intrinsics
from .._model.geometry import tree_positions
from .._search.costs import pair_tensor, triple_rows
from .._search.dp import block_size, pad_candidates, pad_to

def check_gamma(gamma) -> float:
    """``gamma`` as a positive finite float, else InputError."""
    try:
        g = float(gamma)
    except (TypeError, ValueError):
        raise InputError(f"soft-min temperature gamma must be a number, got {gamma!r}") from None
    if not np.isfinite(g) or g <= 0:
        raise InputError(f"soft-min temperature gamma must be a positive number, got {gamma}")
    return g


def _norm_safe(sq: Float[Array, "*shape"]) -> Float[Array, "*shape"]:
    """``sqrt(sq)`` for ``sq >= 0`` with a finite derivative everywhere.

    ``d sqrt(sq) / d sq`` is infinite at 0, and reverse mode multiplies it by ``d sq / d w = 2 w
    = 0``: NaN, which then reaches every input even from triples of zero Gibbs weight.  Below the
    smallest normal float (``sqrt`` of it is ~1e-19 in float32) the norm is taken as 0 with
    derivative 0 (the double ``where``: the ``sqrt`` never sees 0); elsewhere the value and
    derivative are exactly ``jnp.sqrt``'s, so ``|d norm / d w| <= 1`` throughout.
    """
    ok = sq > jnp.finfo(sq.dtype).tiny
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, sq, 1.0)), 0.0)


def _triple_rows_safe(w0_rows: Float[Array, "17 3 A M"], w1: Float[Array, "17 3 M M"], dt) -> Float[Array, "A M M"]:
    """``costs.triple_rows`` with the safe norm ``_norm_safe``: ``[17, 3, A, M] x [17, 3, M, M] -> [A, M, M]``."""
    return triple_rows(w0_rows, w1, dt, norm=_norm_safe)


def _logsumexp_safe(x: Float[Array, "*shape"], axis: int) -> Float[Array, "*rest"]:
    """``logsumexp`` over ``axis``; -inf, with a zero derivative, where every term is -inf.

    ``jax.nn.logsumexp`` of all -inf is -inf too, but its derivative there is
    ``exp(-inf - (-inf))``: NaN.  The double ``where`` gives those slices zeros to reduce
    instead, and discards the result.
    """
    ok = jnp.any(x > -jnp.inf, axis=axis)
    safe = jnp.where(jnp.expand_dims(ok, axis), x, jnp.zeros((), x.dtype))
    return jnp.where(ok, jax.nn.logsumexp(safe, axis=axis), -jnp.inf)


def _softmin(x, gamma, axis):
    return -gamma * _logsumexp_safe(-x / gamma, axis=axis)


def _block_lse(V: Float[Array, "M M"], ab_a: Float[Array, "17 3 M"], ab_b: Float[Array, "17 3 M"],
               w1: Float[Array, "17 3 M M"], start, dt, gamma, block: int) -> Float[Array, "M M"]:
    """``logsumexp`` over the rows ``a`` of one block of ``-(V(a, b) + f(a, b, c)) / gamma``.

    The block's rows of the pair tensor ``W_i`` are built here from ``ab_a``'s slice (exactly
    the entries of the full ``pair_tensor(ab_a, ab_b)``), so a stage holds one pair tensor."""
    w0 = _cross_pairs(lax.dynamic_slice_in_dim(ab_a, start, block, axis=2), ab_b)  # [17, 3, block, M]
    f = _triple_rows_safe(w0, w1, dt)                                              # [block, M_b, M_c]
    tot = lax.dynamic_slice_in_dim(V, start, block, axis=0)[:, :, None] + f
    return _lse_value(-tot / gamma)                                                 # [M_b, M_c]


def _lse_value(x: Float[Array, "A *rest"]) -> Float[Array, "*rest"]:
    """``logsumexp`` over axis 0 in two passes (max, then sum), -inf where every term is -inf.

    For the forward pass only (its derivative is ``_stage_bwd``'s): ``_logsumexp_safe``'s extra
    pass to find the all--inf slices made XLA keep all 17 segments' norms of a block, and was
    4x slower."""
    top = jnp.max(x, axis=0)
    ok = top > -jnp.inf
    top0 = jnp.where(ok, top, jnp.zeros((), x.dtype))
    return jnp.where(ok, top0 + jnp.log(jnp.sum(jnp.exp(x - top0[None]), axis=0)), -jnp.inf)


def _stage_lse(V: Float[Array, "M M"], ab_a: Float[Array, "17 3 M"], ab_b: Float[Array, "17 3 M"],
               ab_c: Float[Array, "17 3 M"], dt, gamma, block: int) -> Float[Array, "M M"]:
    """One soft stage before scaling: ``L(b, c) = logsumexp_a -(V(a, b) + f(a, b, c)) / gamma``,
    so that ``softmin_a [V + f] = -gamma L`` (-inf where no predecessor is allowed)."""
    nblk = V.shape[0] // block
    w1 = _cross_pairs(ab_b, ab_c)                                                   # [17, 3, M_b, M_c]

    def body(k, acc):
        return _logsumexp_safe(jnp.stack([acc, _block_lse(V, ab_a, ab_b, w1, k * block, dt, gamma, block)]), axis=0)

    first = _block_lse(V, ab_a, ab_b, w1, 0, dt, gamma, block)
    return lax.fori_loop(1, nblk, body, first) if nblk > 1 else first


def _forward(ab, pair, unary, dt, gamma, block: int, keep: bool):
    """The soft DP's stages: ``V_{N-2} [M, M]`` and, with ``keep``, every stage's ``L [N-2, M, M]``."""
    v0 = unary[0][:, None] + unary[1][None, :] + pair[0]

    def step(V, i):
        # Indexed rather than scanned over slices ``ab[:-2], pair[1:], ...``: XLA copied those.
        L = _stage_lse(V, *_frames(ab, i), dt, gamma, block)
        return -gamma * L + _successor(pair, unary, i + 1), (L if keep else None)

    return lax.scan(step, v0, jnp.arange(ab.shape[0] - 2))


def _frames(ab, i):
    """Segment vectors ``[17, 3, M]`` of frames i, i + 1, i + 2."""
    return [lax.dynamic_index_in_dim(ab, i + j, keepdims=False) for j in range(3)]


def _successor(pair, unary, i):
    """``pair[i] + unary[i + 1]`` over (b, c): what stage i - 1 adds to its soft-min."""
    return lax.dynamic_index_in_dim(pair, i, keepdims=False) + lax.dynamic_index_in_dim(unary, i + 1, keepdims=False)[None, :]


def _cross_pairs(x: Float[Array, "17 3 A"], y: Float[Array, "17 3 B"]) -> Float[Array, "17 3 A B"]:
    """``costs.pair_tensor``, entry for entry (the same products and differences), written as
    one broadcast expression over the component axis: ``W_k = x_{k+1} y_{k+2} - x_{k+2} y_{k+1}``
    (components mod 3).  XLA writes it in one pass; ``pair_tensor``'s stack of three components
    materialised them first and then copied them into the ``[17, 3, A, B]`` result."""
    x1, x2 = jnp.roll(x, -1, axis=1), jnp.roll(x, 1, axis=1)                      # x_{k+1}, x_{k+2}
    y1, y2 = jnp.roll(y, -1, axis=1), jnp.roll(y, 1, axis=1)
    return x1[..., :, None] * y2[..., None, :] - x2[..., :, None] * y1[..., None, :]


def _cross_pairs_pullback(x: Float[Array, "17 3 A"], y: Float[Array, "17 3 B"], dw: Float[Array, "17 3 A B"]
                          ) -> tuple[Float[Array, "17 3 A"], Float[Array, "17 3 B"]]:
    """The VJP of ``_cross_pairs(x, y)`` (a cross product per segment and pair) for ``dw``,
    written out per component and reduced one segment at a time (``jax.vjp`` materialised a
    dozen ``[17, A, B]`` slices and products of ``dw``; a loop iteration holds ``[3, A, B]``)."""

    def seg(s, acc):
        dx, dy = acc
        w0, w1, w2 = lax.dynamic_index_in_dim(dw, s, keepdims=False)             # [A, B] each
        x0, x1, x2 = (c[:, None] for c in lax.dynamic_index_in_dim(x, s, keepdims=False))
        y0, y1, y2 = (c[None, :] for c in lax.dynamic_index_in_dim(y, s, keepdims=False))
        gx = jnp.stack([jnp.sum(w2 * y1 - w1 * y2, axis=1), jnp.sum(w0 * y2 - w2 * y0, axis=1),
                        jnp.sum(w1 * y0 - w0 * y1, axis=1)])
        gy = jnp.stack([jnp.sum(w1 * x2 - w2 * x1, axis=0), jnp.sum(w2 * x0 - w0 * x2, axis=0),
                        jnp.sum(w0 * x1 - w1 * x0, axis=0)])
        return (lax.dynamic_update_index_in_dim(dx, gx, s, axis=0), lax.dynamic_update_index_in_dim(dy, gy, s, axis=0))

    return lax.fori_loop(0, dw.shape[0], seg, (jnp.zeros_like(x), jnp.zeros_like(y)))


def _triple_rows_pullback(w0_rows: Float[Array, "17 3 A M"], w1: Float[Array, "17 3 M M"], q: Float[Array, "A M M"],
                          dt, dw1: Float[Array, "17 3 M M"]):
    """The VJP of ``_triple_rows_safe`` at ``(w0_rows, w1)`` for the cotangent ``q``, one
    segment at a time: returns ``(d w0_rows, dw1 + d w1)``.

    ``d f / d w1[s, k, b, c] = (w1 - w0)[s, k] / |(w1 - w0)[s]| / dt^2`` (0 where the norm is
    ``_norm_safe``'s 0) and the negative of it for ``w0``.  ``jax.vjp`` of the unrolled 17 x 3
    loop kept every segment's norm and products alive at once (about 60 ``[A, M, M]``
    buffers); the loop over segments holds a few.
    """
    tiny = jnp.finfo(q.dtype).tiny
    scale = 1.0 / (dt * dt)

    def seg(s, carry):
        g0, g1 = carry
        a = lax.dynamic_index_in_dim(w0_rows, s, keepdims=False)                   # [3, A, M_b]
        b = lax.dynamic_index_in_dim(w1, s, keepdims=False)                        # [3, M_b, M_c]
        d = b[:, None, :, :] - a[:, :, :, None]                                    # [3, A, M_b, M_c]
        sq = jnp.sum(d * d, axis=0)
        live = sq > tiny
        r = jnp.where(live, q * scale / jnp.sqrt(jnp.where(live, sq, 1.0)), 0.0)
        t = r[None] * d
        g0 = lax.dynamic_update_index_in_dim(g0, -jnp.sum(t, axis=3), s, axis=0)
        g1 = lax.dynamic_update_index_in_dim(g1, lax.dynamic_index_in_dim(g1, s, keepdims=False)
                                             + jnp.sum(t, axis=1), s, axis=0)
        return g0, g1

    return lax.fori_loop(0, w1.shape[0], seg, (jnp.zeros_like(w0_rows), dw1))


def _stage_bwd(V, L, ab_a, ab_b, ab_c, dt, gamma, G, block: int):
    """Cotangents of one stage ``S = -gamma L(V, ab_a, ab_b, ab_c, dt, gamma)`` given ``G = dS``.

    ``dS(b, c) / d tot(a, b, c) = p(a, b, c) = exp(-tot / gamma - L)``, the soft-min weights
    (0 where ``tot = +inf``, and nothing where ``L = -inf``: no allowed predecessor).  They are
    recomputed a block of rows at a time from ``V`` and the saved ``L``; with ``Q = G p`` the
    block's cotangents are ``dV(a, b) = sum_c Q`` and ``Q`` pulled back through the block's
    triple costs (``_triple_rows_pullback``) to its rows of ``W_i``, then to ``ab_a``'s rows and
    ``ab_b``.  ``dW_{i+1}`` is summed over the blocks and pulled back to ``ab_b`` and ``ab_c`` at
    the end; ``d dt = -2 sum Q f / dt`` and ``dS / d gamma = (S - sum_a p tot) / gamma``.
    Working memory: ``W_{i+1}``, its cotangent (``[17, 3, M, M]`` each) and a few ``[block, M,
    M]`` temporaries.

    Returns ``(dV, d ab_a, d ab_b, d ab_c, d dt, d gamma)``.
    """
    nblk = V.shape[0] // block
    w1 = _cross_pairs(ab_b, ab_c)                                                   # [17, 3, M_b, M_c]
    ok = L > -jnp.inf
    L0 = jnp.where(ok, L, jnp.zeros((), L.dtype))
    G = jnp.where(ok, G, jnp.zeros((), G.dtype))
    zero = jnp.zeros((), V.dtype)

    def body(k, carry):
        dV, d_a, d_b, dw1, d_dt, d_tot = carry
        start = k * block
        a_rows = lax.dynamic_slice_in_dim(ab_a, start, block, axis=2)
        rows = _cross_pairs(a_rows, ab_b)                                          # [17, 3, block, M_b]
        f = _triple_rows_safe(rows, w1, dt)
        tot = lax.dynamic_slice_in_dim(V, start, block, axis=0)[:, :, None] + f
        p = jnp.where(ok[None], jnp.exp(-tot / gamma - L0[None]), zero)           # [block, M_b, M_c]
        q = G[None] * p
        g_rows, dw1 = _triple_rows_pullback(rows, w1, q, dt, dw1)
        g_a, g_b = _cross_pairs_pullback(a_rows, ab_b, g_rows)
        return (lax.dynamic_update_slice_in_dim(dV, jnp.sum(q, axis=2), start, axis=0),
                lax.dynamic_update_slice_in_dim(d_a, g_a, start, axis=2),
                d_b + g_b, dw1, d_dt - 2 * jnp.sum(q * f) / dt,
                d_tot + jnp.sum(jnp.where(p > 0, q * tot, zero)))

    init = (jnp.zeros_like(V), jnp.zeros_like(ab_a), jnp.zeros_like(ab_b), jnp.zeros_like(w1), zero, zero)
    dV, d_a, d_b, dw1, d_dt, d_tot = lax.fori_loop(0, nblk, body, init)
    g_b, d_c = _cross_pairs_pullback(ab_b, ab_c, dw1)
    S = -gamma * L0
    d_gamma = (jnp.sum(jnp.where(ok, G * S, zero)) - d_tot) / gamma
    return dV, d_a, d_b + g_b, d_c, d_dt, d_gamma


@functools.partial(jax.custom_vjp, nondiff_argnums=(5,))
def _last_values(ab: Float[Array, "N 17 3 M"], pair: Float[Array, "N-1 M M"], unary: Float[Array, "N M"], dt,
                 gamma, block: int) -> Float[Array, "M M"]:
    """``V_{N-2} [M, M]``, with a reverse mode that keeps one ``[M, M]`` array per stage."""
    return _forward(ab, pair, unary, dt, gamma, block, keep=False)[0]


def _last_values_fwd(ab, pair, unary, dt, gamma, block):
    v_last, Ls = _forward(ab, pair, unary, dt, gamma, block, keep=True)
    return v_last, (ab, pair, unary, dt, gamma, Ls)


def _last_values_bwd(block, res, g_last):
    """Stages in reverse: ``V_i`` is rebuilt from the saved ``L_{i-1}`` exactly as the forward
    pass built it; each stage's cotangents come from ``_stage_bwd``."""
    ab, pair, unary, dt, gamma, Ls = res
    n = ab.shape[0]
    v0 = unary[0][:, None] + unary[1][None, :] + pair[0]

    def step(gV, i):
        prev = lax.dynamic_index_in_dim(Ls, jnp.maximum(i - 1, 0), keepdims=False)
        V = jnp.where(i == 0, v0, -gamma * prev + _successor(pair, unary, i))
        L = lax.dynamic_index_in_dim(Ls, i, keepdims=False)
        dV, d_a, d_b, d_c, d_dt, d_gamma = _stage_bwd(V, L, *_frames(ab, i), dt, gamma, gV, block)
        # V_{i+1} = S_i + pair[i + 1] + unary[i + 2]: gV is also the cotangent of those.
        return dV, (d_a, d_b, d_c, gV, jnp.sum(gV, axis=0), d_dt, d_gamma)

    g0, (d_a, d_b, d_c, g_pair, g_unary, d_dt, d_gamma) = lax.scan(step, g_last, jnp.arange(n - 2), reverse=True)
    pad = [(0, 0)] * 3
    d_ab = (jnp.pad(d_a, [(0, 2)] + pad) + jnp.pad(d_b, [(1, 1)] + pad) + jnp.pad(d_c, [(2, 0)] + pad))
    g_pair = jnp.concatenate([g0[None], g_pair])
    g_unary = jnp.concatenate([jnp.sum(g0, axis=1)[None], jnp.sum(g0, axis=0)[None], g_unary])
    return d_ab, g_pair, g_unary, jnp.sum(d_dt), jnp.sum(d_gamma)


_last_values.defvjp(_last_values_fwd, _last_values_bwd)


@functools.partial(jax.jit, static_argnames=("block",))
def _soft_scan(ab: Float[Array, "N 17 3 M"], pair: Float[Array, "N-1 M M"], unary: Float[Array, "N M"], dt,
               gamma, block: int) -> Float[Array, ""]:
    """ab [N, 17, 3, M], pair [N-1, M, M] (0 / +inf), unary [N, M] -> soft value."""
    return _softmin(_last_values(ab, pair, unary, dt, gamma, block).reshape(-1), gamma, axis=0)


# ---- the plain-autodiff formulation this module used before issue 15 (reference for the tests
# and the benchmarks: same value and gradient, but XLA kept 50-80 N M^2 floats for reverse mode) ----

def _stage_autodiff(V, w0, w1, succ, dt, gamma, block: int):
    nblk = V.shape[0] // block

    @functools.partial(jax.checkpoint, prevent_cse=False)
    def part(k):
        start = k * block
        rows = lax.dynamic_slice_in_dim(w0, start, block, axis=2)
        f = _triple_rows_safe(rows, w1, dt)
        tot = lax.dynamic_slice_in_dim(V, start, block, axis=0)[:, :, None] + f
        return _logsumexp_safe(-tot / gamma, axis=0)

    def body(k, acc):
        return _logsumexp_safe(jnp.stack([acc, part(k)]), axis=0)

    acc = lax.fori_loop(1, nblk, body, part(0)) if nblk > 1 else part(0)
    return -gamma * acc + succ


@functools.partial(jax.jit, static_argnames=("block",))
def _soft_scan_autodiff(ab, pair, unary, dt, gamma, block: int):
    """``_soft_scan`` differentiated by JAX through checkpointed stages (the old path)."""
    v0 = unary[0][:, None] + unary[1][None, :] + pair[0]

    @jax.checkpoint
    def step(carry, xs):
        V, ab_prev2, ab_prev = carry
        ab_next, pair_next, unary_next = xs
        V = _stage_autodiff(V, pair_tensor(ab_prev2, ab_prev), pair_tensor(ab_prev, ab_next),
                            pair_next + unary_next[None, :], dt, gamma, block)
        return (V, ab_prev, ab_next), None

    (v_last, _, _), _ = lax.scan(step, (v0, ab[0], ab[1]), (ab[2:], pair[1:], unary[2:]))
    return _softmin(v_last.reshape(-1), gamma, axis=0)


def _fill_masked(x: Float[Array, "N M *rest"], mask: Bool[Array, "N M"]) -> Float[Array, "N M *rest"]:
    """Give masked candidates ``x [N, M, ...]`` the value of the first real candidate of their
    frame (keeps the kernel away from zero-length segments)."""
    first = jnp.argmax(mask, axis=1)                                     # [N]
    ref = jnp.take_along_axis(x, first.reshape((-1, 1) + (1,) * (x.ndim - 2)), axis=1)
    keep = mask.reshape(mask.shape + (1,) * (x.ndim - 2))
    return jnp.where(keep, x, ref)


def _kernel_inputs(positions, mask, pair, unary):
    """Pad M to the block size and switch to the kernel layout; masked candidates forbidden."""
    n, m = mask.shape
    block = block_size(m)
    mp = pad_to(m, block)
    mask = jnp.asarray(mask, bool)
    positions = _fill_masked(jnp.asarray(positions), mask)
    pair = jnp.asarray(pair)
    unary = jnp.asarray(unary)
    if mp != m:
        extra = mp - m
        positions = jnp.concatenate([positions, jnp.repeat(positions[:, :1], extra, axis=1)], axis=1)
        pair, unary = pad_candidates(mp, pair, unary, xp=jnp)
        mask = jnp.pad(mask, ((0, 0), (0, extra)))
    # Masked candidates are forbidden whatever ``pair`` says; so is anything not finite.
    allowed = mask[:-1, :, None] & mask[1:, None, :] & jnp.isfinite(pair)
    pair = jnp.where(allowed, pair, jnp.inf)
    ab = segment_vectors(positions)                                      # [N, M, 17, 3]
    ab = jnp.moveaxis(ab, 1, -1)                                         # [N, 17, 3, M]
    return ab, pair, unary, block


def soft_value(positions: Float[ArrayLike, "N M 14 3"], mask: Bool[ArrayLike, "N M"],
               pair: Float[ArrayLike, "N-1 M M"], unary: Float[ArrayLike, "N M"], dt, gamma) -> Float[Array, ""]:
    """The soft-min value of the biframe DP (differentiable in positions and unary).

    Parameters
    ----------
    positions : float[N, M, 14, 3]   candidate postures (m); masked entries may hold anything
    mask : bool[N, M]                real candidates
    pair : float[N-1, M, M]          0 for an allowed transition, +inf otherwise
    unary : float[N, M]              per-candidate penalties (finite where masked too)
    dt : float                       seconds between frames
    gamma : float > 0                temperature, in the cost's units

    Returns
    -------
    scalar: ``-gamma log sum_paths exp(-cost / gamma)``; +inf means no path.

    Memory (M padded to a multiple of the block, ``b = dp.block_size(M)`` rows a block, 1 from
    M = 363 up; floats of the compute type, XLA's temporary buffers, compile-time figures):

    - value: about ``(57 + 1.5 b) M^2``, whatever N (one stage's pair tensor
      ``W_{i+1} [17, 3, M, M]`` and a few ``[b, M, M]`` blocks);
    - gradient (reverse mode): at most ``(N + 160 + 8 b) M^2 + 153 N M``, measured about
      ``(N + 122 + 6 b) M^2 + 153 N M``: the saved ``L [N-2, M, M]``, one stage's ``W_{i+1}`` and
      its cotangent, a few blocks, and the segment vectors' cotangents of every stage.
      N = 60, M = 1000, float32: 0.69 GiB (215 MiB for the value alone).
      ``tests/test_relax.py`` checks the bound at N = 20, M = 120.
    """
    gamma = check_gamma(gamma)
    ab, pair, unary, block = _kernel_inputs(positions, mask, pair, unary)
    return _soft_scan(ab, pair, unary, jnp.asarray(dt, ab.dtype), jnp.asarray(gamma, ab.dtype), block=block)


@dataclasses.dataclass(frozen=True)
class SoftResult:
    """The relaxation's outputs.

    value : float                        soft value (cost units)
    gamma : float                        temperature used
    marginals : float64[N, M]            p(x_n = m); 0 on masked candidates; rows sum to 1
    label_probability : float64[N, 13, 3]  p(joint j of frame n has label F / R / D)
    expected_positions : float64[N, 14, 3] marginal-weighted mean posture (m)
    """

    value: float
    gamma: float
    marginals: np.ndarray
    label_probability: np.ndarray
    expected_positions: np.ndarray

    def chosen_label_probability(self, labels: np.ndarray) -> np.ndarray:
        """``p(label of the chosen path)``: labels int[N, 13] -> float[N, 13]."""
        lab = np.asarray(labels, dtype=np.int64)
        return np.take_along_axis(self.label_probability, lab[..., None], axis=-1)[..., 0]


def label_probabilities(marginals: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``[N, M]`` marginals and ``int[N, M, 13]`` labels (-1 masked) -> ``[N, 13, 3]``."""
    onehot = (np.asarray(labels)[..., None] == np.arange(3)).astype(np.float64)  # [N, M, 13, 3]
    return np.einsum("nm,nmjl->njl", np.asarray(marginals, np.float64), onehot)


def relax(candidates, pair: np.ndarray, dt: float, gamma: float) -> SoftResult:
    """Soft DP over a ``CandidateSet`` with transitions ``pair``: value and marginals.

    The marginals come from reverse-mode autodiff of the soft value w.r.t. the unary costs.

    Raises
    ------
    InputError
        ``gamma`` not a positive number, or no feasible path.
    """
    gamma = check_gamma(gamma)
    c = candidates
    unary = jnp.asarray(np.where(c.mask, c.unary, 0.0))
    fn = jax.value_and_grad(lambda u: soft_value(c.positions, c.mask, pair, u, dt, gamma))
    value, marg = fn(unary)
    value = float(value)
    if not np.isfinite(value):
        raise InputError("soft DP: no feasible path through the biframe graph")
    marg = np.where(c.mask, np.asarray(marg, np.float64), 0.0)
    return SoftResult(
        value=value, gamma=gamma, marginals=marg,
        label_probability=label_probabilities(marg, c.labels),
        expected_positions=np.einsum("nm,nmjk->njk", marg, c.positions),
    )


def soft_value_from_points(joints2d, neck, lengths, focal, camera, labels, mask, pair, unary, dt, gamma):
    """Soft value as a function of the 2-D points, root, segment lengths and focal length.

    Parameters
    ----------
    joints2d : float[N, 14, 2] px;  neck : float[N, 3] m;  lengths : float[17] m (the 13 tree
    edges enter the postures; the rigid four do not);  focal : float or float[2] (fx, fy) px;
    camera : Camera (its cx, cy);  labels int[N, M, 13], mask, pair, unary, dt, gamma as in
    ``soft_value``.

    Returns a JAX scalar; differentiate with ``jax.grad`` in any of the first four arguments.
    """
    focal = jnp.broadcast_to(jnp.asarray(focal), (2,))
    rays = Intrinsics(focal[0], focal[1], camera.cx, camera.cy).rays(jnp.asarray(joints2d), jnp)
    labels = jnp.asarray(labels)
    positions = tree_positions(rays, jnp.asarray(neck), jnp.asarray(lengths)[: len(TREE_EDGES)], labels)
    return soft_value(positions, mask, pair, unary, dt, gamma)
