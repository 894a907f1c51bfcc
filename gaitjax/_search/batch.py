"""Exact optimum of a batch of sequences: one compiled streamed DP (``vmap`` or ``lax.map``).

Sequences of different lengths or candidate counts are padded to a common ``[B, N, 17, 3, M]``
(:func:`pad_batch`): padded candidates are forbidden transitions, and a sequence shorter than
``N`` frames carries its DP value unchanged through the padded stages (its ``length`` is an
array argument, not a shape), so a new batch with the same padded shape reuses the compiled
program whatever its values, lengths or frame interval.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float, Int

from .._errors import InputError, Result
from .costs import stage_tensors
from .dp import DPResult, backtrack, block_size, dp_stage, pad_to
from .failure import no_path_error


class Batch(eqx.Module):
    """A padded batch, a pytree (float arrays in the kernel's dtype, ``M`` a multiple of ``block``).

    ab : [B, N, 17, 3, M]    segment vectors (kernel layout), zero where padded
    pair : [B, N-1, M, M]    0 allowed / +inf forbidden (padded candidates forbidden)
    unary : [B, N, M]        unary penalties, 0 where padded
    dt : [B]                 frame interval (s) of each sequence
    length : int32[B]        real frames of each sequence (>= 3)
    m : int32[B]             real candidates per frame of each sequence (before padding)
    block : int              rows per block of the fused kernel (``block_size(M)``); static
    """

    ab: Float[Array, "B N 17 3 M"]
    pair: Float[Array, "B N-1 M M"]
    unary: Float[Array, "B N M"]
    dt: Float[Array, " B"]
    length: Int[Array, " B"]
    m: Int[Array, " B"]
    block: int = eqx.field(static=True)


def pad_batch(sequences, dt, frames: int | None = None, candidates: int | None = None,
              dtype=None) -> Batch:
    """Pad ``[(ab [N_i, 17, 3, M_i], pair [N_i-1, M_i, M_i], unary [N_i, M_i]), ...]``.

    ``dt`` is one float or one per sequence.  ``frames`` / ``candidates`` fix the padded
    ``N`` / ``M`` (at least the largest in the batch) so that batches of varying content share
    one compilation.
    """
    seqs = [tuple(np.asarray(x, dtype=np.float64) for x in s) for s in sequences]
    if not seqs:
        raise InputError("pad_batch: the batch is empty")
    for i, (ab, pair, unary) in enumerate(seqs):
        n, m = ab.shape[0], ab.shape[-1]
        if ab.ndim != 4 or ab.shape[1:3] != (17, 3):
            raise InputError(f"sequence {i}: ab must have shape [N, 17, 3, M], got {ab.shape}")
        if n < 3:
            raise InputError(f"sequence {i}: need at least 3 frames, got {n}")
        if pair.shape != (n - 1, m, m) or unary.shape != (n, m):
            raise InputError(f"sequence {i}: pair must be {(n - 1, m, m)} and unary {(n, m)}, "
                             f"got {pair.shape} and {unary.shape}")
    nmax = max(s[0].shape[0] for s in seqs)
    mmax = max(s[0].shape[-1] for s in seqs)
    n_pad = nmax if frames is None else int(frames)
    m_pad = mmax if candidates is None else int(candidates)
    if n_pad < nmax or m_pad < mmax:
        raise InputError(f"pad_batch: frames={frames} / candidates={candidates} is below the "
                         f"batch's largest sequence ({nmax} frames, {mmax} candidates)")
    block = block_size(m_pad)
    m_pad = pad_to(m_pad, block)
    b = len(seqs)
    ab_p = np.zeros((b, n_pad, 17, 3, m_pad))
    pair_p = np.full((b, n_pad - 1, m_pad, m_pad), np.inf)
    unary_p = np.zeros((b, n_pad, m_pad))
    for i, (ab, pair, unary) in enumerate(seqs):
        n, m = ab.shape[0], ab.shape[-1]
        ab_p[i, :n, :, :, :m] = ab
        pair_p[i, :n - 1, :m, :m] = pair
        unary_p[i, :n, :m] = unary
    dts = np.broadcast_to(np.asarray(dt, dtype=np.float64), (b,))
    if not np.all(np.isfinite(dts) & (dts > 0)):
        raise InputError(f"pad_batch: dt must be positive and finite, got {dt}")
    dtype = dtype or jnp.result_type(float)
    return Batch(
        ab=jnp.asarray(ab_p, dtype), pair=jnp.asarray(pair_p, dtype), unary=jnp.asarray(unary_p, dtype),
        dt=jnp.asarray(dts, dtype), length=jnp.asarray([s[0].shape[0] for s in seqs], jnp.int32),
        m=jnp.asarray([s[0].shape[-1] for s in seqs], jnp.int32), block=block,
    )


def _scan_one(ab, pair, unary, dt, length, block: int):
    """One sequence's streamed DP with ``length`` real frames: (V_last [M, M], back [N-2, M, M])."""
    m = ab.shape[-1]
    v0 = unary[0][:, None] + unary[1][None, :] + pair[0]
    ident = jnp.broadcast_to(jnp.arange(m, dtype=jnp.int32)[:, None], (m, m))

    def step(carry, xs):
        V, ab_prev, ab_mid = carry
        i, ab_next, pair_next, unary_next = xs
        w0, w1 = stage_tensors(ab_prev, ab_mid, ab_next)
        V_new, arg, _ = dp_stage(V, w0, w1, pair_next, unary_next, dt, block, False)
        live = i + 3 <= length                 # stage i reaches frame i + 2 < length
        return (jnp.where(live, V_new, V), ab_mid, ab_next), jnp.where(live, arg, ident)

    stages = jnp.arange(ab.shape[0] - 2)
    (v_last, _, _), back = lax.scan(step, (v0, ab[0], ab[1]), (stages, ab[2:], pair[1:], unary[2:]))
    return v_last, back


@functools.partial(jax.jit, static_argnames=("how",))
def batch_scan(batch: Batch, how: str = "map"):
    """The streamed DP of every sequence, one compiled program a padded shape (and ``block``,
    ``how``): ``(V_last [B, M, M], back int32[B, N-2, M, M])``."""
    one = functools.partial(_scan_one, block=batch.block)
    args = (batch.ab, batch.pair, batch.unary, batch.dt, batch.length)
    if how == "vmap":
        return jax.vmap(one)(*args)
    return lax.map(lambda x: one(*x), args)


class BatchDPResult(NamedTuple):
    """``costs, paths = batch_exact_dp(...)``.

    costs : float64[B]           the optimum per sequence in the kernel's dtype (+inf: none feasible)
    paths : list of int64[N_i]   candidate indices per real frame (-1 in every frame: none feasible)
    """

    costs: np.ndarray
    paths: list

    @property
    def results(self) -> list[Result]:
        """The ``Result`` of each sequence (``no_path`` only with ``throw=False``)."""
        return [DPResult(c, p).result for c, p in zip(self.costs.tolist(), self.paths)]


def batch_exact_dp(batch: Batch, how: str = "map", *, throw: bool = True) -> BatchDPResult:
    """Exact optimum of every sequence of a padded batch (see :func:`gaitjax.exact_dp`).

    One compiled program for the whole batch.  ``how="vmap"`` vectorises the streamed DP over
    the batch; ``how="map"`` (the default) runs the sequences one after another inside the
    same program (``lax.map``), which keeps each block's costs in the L2 cache and was
    measured 2-3x faster than ``vmap`` and 1.5-2x faster than a Python loop of
    :func:`gaitjax.exact_dp` on the 2-core CPU (``python -m benchmarks``, batch table).

    ``throw`` (as ``exact_dp``): with True (the default) a sequence with no feasible path raises
    ``NoPathError`` naming the sequence and its stage; with False its cost is +inf, its path -1
    in every frame and its entry of ``results`` ``Result.no_path``.

    Returns
    -------
    BatchDPResult ``(costs, paths)``
    """
    if how not in ("map", "vmap"):
        raise InputError(f"batch_exact_dp: how must be 'map' or 'vmap', got {how!r}")
    v_last, back = (np.asarray(x) for x in batch_scan(batch, how=how))
    costs, paths = [], []
    for s, (m, n) in enumerate(zip(np.asarray(batch.m).tolist(), np.asarray(batch.length).tolist())):
        cost, path = backtrack(v_last[s, :m, :m], back[s, : n - 2])
        if throw and not np.isfinite(cost):
            raise no_path_error(np.asarray(batch.pair[s, : n - 1, :m, :m]), f"sequence {s}")
        costs.append(cost)
        paths.append(path)
    return BatchDPResult(np.array(costs), paths)
