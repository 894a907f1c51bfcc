"""Exact optimum on the biframe graph by dynamic programming (Viterbi), streamed in JAX.

State at stage i is the biframe node (x_i, x_{i+1}).  ``V_0(a, b) = u_0(a) + u_1(b) + P_0(a, b)``
and ``V_{i+1}(b, c) = min_a [V_i(a, b) + f_i(a, b, c)] + P_{i+1}(b, c) + u_{i+2}(c)``, where ``P``
is 0 for an allowed transition and +inf otherwise and ``u`` is the unary knowledge penalty.
Each stage's triple costs are computed inside the ``lax.scan`` that consumes them, a block of
rows a at a time, so peak memory is ``O(block M^2)`` whatever the sequence length; only the
back-pointers ``[N-2, M, M]`` (int32) are kept.  Ties go to the smallest predecessor index.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Float

from .. import _compiled, _progress
from .._errors import Result
from .costs import stage_tensors, triple_rows_plane
from .failure import failed_path, no_path_error

#: Elements (floats) of one block of the fused triple-cost computation.  A block's
#: ``[block, M, M]`` costs are written once and read once by the running minimum, so they
#: should stay in the core's L2 cache (1 MiB here): 2**18 float32 elements.  Measured at
#: M = 128 on the 2-core EPYC (``python -m benchmarks``, "blocks" table): ~2x the
#: throughput of a 2e6-element budget, whose 8 MB blocks spill to L3.
BLOCK_BUDGET = 262_144


def block_size(m: int, budget: int | None = None) -> int:
    """Rows per block for ``m`` candidates: within the memory budget, with little padding.

    At least two blocks whenever ``m > 1``: with a single block XLA turns the one-trip loop
    into straight-line code and fuses the cost computation into the running minimum's row
    loop, which was measured 10x slower (M = 32 and 64 on the 2-core EPYC).
    """
    m = int(m)
    budget = BLOCK_BUDGET if budget is None else int(budget)
    bmax = max(1, min(budget // max(1, m * m), -(-m // 2)))
    nblk = -(-m // bmax)
    return -(-m // nblk)


def pad_to(m: int, block: int) -> int:
    """``m`` rounded up to a multiple of ``block``."""
    return -(-m // block) * block


def pad_candidates(mp: int, pair, unary, ab=None, xp=np):
    """Pad the candidate axis to ``mp``: padded candidates are forbidden (+inf transitions),
    cost nothing (unary 0) and have zero segment vectors (``ab [N, 17, 3, M]``, optional).
    Returns ``(pair, unary)`` or ``(ab, pair, unary)``; ``xp`` is numpy or jax.numpy."""
    extra = mp - pair.shape[-1]
    pair = xp.pad(pair, ((0, 0), (0, extra), (0, extra)), constant_values=np.inf)
    unary = xp.pad(unary, ((0, 0), (0, extra)))
    if ab is None:
        return pair, unary
    return xp.concatenate([ab, xp.zeros(ab.shape[:-1] + (extra,))], axis=-1), pair, unary


def dp_stage(V: Float[Array, "M M"], w0: Float[Array, "17 2 M M"], w1: Float[Array, "17 2 M M"],
             pair_next: Float[Array, "M M"], unary_next: Float[Array, " M"], dt, block: int,
             with_rowmin: bool):
    """One DP stage: ``V [M, M]`` over (a, b) -> new V over (b, c), back-pointers, row minima.

    ``w0, w1`` are the stage's ``stage_tensors`` ``[17, 2, M, M]``; ``M`` a multiple of
    ``block``.  Returns ``(V' [M, M], back int32[M, M], rowmin [M, M] or [1, 1])``."""
    m = V.shape[0]
    inf = jnp.asarray(jnp.inf, V.dtype)
    succ = pair_next + unary_next[None, :]                        # [M_b, M_c]

    def body(k, carry):
        best, arg, rowmin = carry
        start = k * block
        rows = lax.dynamic_slice_in_dim(w0, start, block, axis=2)  # [17, 2, block, M]
        f = triple_rows_plane(rows, w1, dt)                         # [block, M_b, M_c]
        tot = lax.dynamic_slice_in_dim(V, start, block, axis=0)[:, :, None] + f

        # A running minimum over the block's rows is 3-7x faster on the CPU than XLA's
        # min/argmin reductions over the leading axis; strict < keeps the first index.
        def row(j, c2):
            bm, ba = c2
            better = tot[j] < bm
            return jnp.where(better, tot[j], bm), jnp.where(better, start + j, ba)

        best, arg = lax.fori_loop(0, block, row, (best, arg))
        if with_rowmin:
            rm = jnp.min(f + succ[None], axis=2)                   # [block, M_b]
            rowmin = lax.dynamic_update_slice_in_dim(rowmin, rm, start, axis=0)
        return best, arg, rowmin

    init = (jnp.full((m, m), inf), jnp.zeros((m, m), jnp.int32),
            jnp.full((m, m) if with_rowmin else (1, 1), inf))
    best, arg, rowmin = lax.fori_loop(0, m // block, body, init)
    return best + succ, arg, rowmin


@functools.partial(jax.jit, static_argnames=("block", "with_rowmin", "report"))
def streamed_dp(ab: Float[Array, "N 17 3 M"], pair: Float[Array, "N-1 M M"], unary: Float[Array, "N M"], dt,
                block: int, with_rowmin: bool = False, report: bool = False, v0: Float[Array, "M M"] | None = None):
    """The whole streamed DP (``M`` a multiple of ``block``; see ``prepare``): pair costs (+inf: forbidden)
    -> ``(V_last [M, M], back int32[N-2, M, M], rowmin [N-2, M, M] or [N-2, 1, 1])``.  ``report``:
    each stage done calls ``_progress.tick`` (a host callback; see ``_progress.reporting``).
    ``v0``: the first stage's values over frames (0, 1), carried in from a window before
    (``windowed``); by default ``u_0(a) + u_1(b) + P_0(a, b)``."""
    if v0 is None:
        v0 = unary[0][:, None] + unary[1][None, :] + pair[0]

    def step(carry, xs):
        V, ab_prev, ab_mid = carry
        i, ab_next, pair_next, unary_next = xs
        w0, w1 = stage_tensors(ab_prev, ab_mid, ab_next)
        V, arg, rowmin = dp_stage(V, w0, w1, pair_next, unary_next, dt, block, with_rowmin)
        if report:
            jax.debug.callback(_progress.tick, i, V[0, 0])    # after the stage: V is its result
        return (V, ab_mid, ab_next), (arg, rowmin)

    stages = jnp.arange(ab.shape[0] - 2)
    (v_last, _, _), (back, rowmin) = lax.scan(step, (v0, ab[0], ab[1]), (stages, ab[2:], pair[1:], unary[2:]))
    return v_last, back, rowmin


def prepare(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dtype=None):
    """Pad ``M`` to a multiple of the block size; padded candidates are forbidden."""
    m = ab.shape[-1]
    block = block_size(m)
    mp = pad_to(m, block)
    dtype = dtype or jnp.result_type(float)
    if mp != m:
        ab, pair, unary = pad_candidates(mp, pair, unary, ab)
    return _compiled.on_device(ab, dtype), _compiled.on_device(pair, dtype), _compiled.on_device(unary, dtype), block


class DPResult(NamedTuple):
    """The exact optimum: ``cost, path = exact_dp(...)``.

    cost : float      the optimum's value in the kernel's dtype; +inf when no path is feasible
    path : int64[N]   candidate index per frame; -1 in every frame when no path is feasible
    """

    cost: float
    path: np.ndarray

    @property
    def result(self) -> Result:
        """``Result.successful``, or ``Result.no_path`` (``throw=False`` only)."""
        return Result.successful if math.isfinite(self.cost) else Result.no_path


def exact_dp(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None, *,
             throw: bool = True, progress=None) -> DPResult:
    """The exact optimum.

    Parameters
    ----------
    ab : float[N, 17, 3, M]   segment vectors of every frame's candidates (kernel layout)
    pair : float[N-1, M, M]   the cost (>= 0, usually 0) of transition (x_j = a, x_{j+1} = b), +inf where forbidden
    unary : float[N, M]       per-candidate penalties (finite)
    dt : float                seconds between frames
    dtype : the kernel's float type; default jax's default float (float32 unless x64 is on)
    throw : bool              how to report that no path is feasible: raise ``NoPathError`` (True,
                              the default) or return ``DPResult(inf, [-1] * N)`` (False)
    progress : callable(n), optional   called with the number of stages (frames 2..N-1) done
                              since its last call, as the scan runs

    Returns
    -------
    DPResult ``(cost, path)``: the optimum's value in the kernel's dtype and ``int64[N]``
    candidate indices; ``.result`` says whether a path was found.

    Raises
    ------
    NoPathError   with ``throw``, when no path is feasible; names the first stage without an edge.
    """
    v_last, back = forward(ab, pair, unary, dt, dtype, progress=progress)
    return finish(backtrack(v_last, back), pair, throw)


def forward(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None, *, v0=None,
            m_pad: int | None = None, progress=None) -> tuple[np.ndarray, np.ndarray]:
    """The DP's forward pass: ``(V_last [M, M], back int32[N-2, M, M])`` at the inputs' ``M``.

    ``v0 [M, M]``: the first stage's values, carried in (``windowed``); ``m_pad``: pad the
    candidates to at least this many, so that windows of nearby ``M`` share one compiled program.
    ``progress``: as ``exact_dp``'s."""
    m = ab.shape[-1]
    if m_pad is not None and m_pad > m:
        ab, pair, unary = pad_candidates(m_pad, pair, unary, ab)
        v0 = None if v0 is None else np.pad(v0, ((0, m_pad - m), (0, m_pad - m)), constant_values=np.inf)
    mk = ab.shape[-1]
    ab_j, pair_j, unary_j, block = prepare(ab, pair, unary, dtype)
    if v0 is not None:
        v0 = jnp.asarray(np.pad(v0, ((0, ab_j.shape[-1] - mk),) * 2, constant_values=np.inf), ab_j.dtype)
    with _progress.reporting(progress):
        v_last, back, _ = streamed_dp(ab_j, pair_j, unary_j, dt, block=block, report=progress is not None, v0=v0)
        v_last, back = np.asarray(v_last), np.asarray(back)
    return v_last[:m, :m], back[:, :m, :m]


def finish(res: DPResult, pair, throw: bool, who: str = "") -> DPResult:
    """``res`` unless it found no path and ``throw``: then the ``NoPathError`` for ``pair``."""
    if throw and not res.result.ok:
        raise no_path_error(pair, who)
    return res


def backtrack(v_last: np.ndarray, back: np.ndarray) -> DPResult:
    """``DPResult(cost, path)`` from the last stage's values ``[M, M]`` and back-pointers
    ``[N-2, M, M]``; ``(inf, [-1] * N)`` when every value is infinite."""
    m = v_last.shape[0]
    n = back.shape[0] + 2
    flat = int(np.argmin(v_last))
    cost = float(v_last.flat[flat])
    if not np.isfinite(cost):
        return DPResult(np.inf, failed_path(n))
    b, c = divmod(flat, m)
    path = np.zeros(n, dtype=np.int64)
    path[-2:] = b, c
    for i in range(n - 3, -1, -1):
        a = int(back[i, b, c])
        path[i] = a
        b, c = a, b
    return DPResult(cost, path)


def stage_row_minima(ab: np.ndarray, pair: np.ndarray, unary: np.ndarray, dt: float, dtype=None) -> np.ndarray:
    """``rowmin[i, a, b] = min_c f_i(a, b, c) + P_{i+1}(b, c) + u_{i+2}(c)``: float[N-2, M, M].

    These give the A* heuristic of paper IV-A; computed in the same streamed scan.
    """
    m = ab.shape[-1]
    ab_j, pair_j, unary_j, block = prepare(ab, pair, unary, dtype)
    _, _, rowmin = streamed_dp(ab_j, pair_j, unary_j, dt, block=block, with_rowmin=True)
    return np.asarray(rowmin, dtype=np.float64)[:, :m, :m]
