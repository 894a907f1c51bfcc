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
``lax.scan`` that consumes them, a block of rows at a time, through the same kernel pieces
(``pair_tensor``, and ``_triple_rows_safe``: ``triple_rows`` with a safe norm, below).
``jax.checkpoint`` on the stage and on the block keeps reverse-mode memory at O(frames x M^2) rather than O(frames x M^3).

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


def _stage(V: Float[Array, "M M"], w0: Float[Array, "17 3 M M"], w1: Float[Array, "17 3 M M"],
           succ: Float[Array, "M M"], dt, gamma, block: int) -> Float[Array, "M M"]:
    """One soft stage: ``V [M, M]`` over (a, b) -> soft-min over a of V + f, over (b, c)."""
    nblk = V.shape[0] // block

    # prevent_cse=False: inside the step's own checkpoint (nested rematerialisation) the
    # default CSE barrier gave NaN gradients on some instances (tests/test_relax.py).
    @functools.partial(jax.checkpoint, prevent_cse=False)
    def part(k):
        start = k * block
        rows = lax.dynamic_slice_in_dim(w0, start, block, axis=2)     # [17, 3, block, M]
        f = _triple_rows_safe(rows, w1, dt)                             # [block, M_b, M_c]
        tot = lax.dynamic_slice_in_dim(V, start, block, axis=0)[:, :, None] + f
        return _logsumexp_safe(-tot / gamma, axis=0)                    # [M_b, M_c]

    def body(k, acc):
        return _logsumexp_safe(jnp.stack([acc, part(k)]), axis=0)

    acc = lax.fori_loop(1, nblk, body, part(0)) if nblk > 1 else part(0)
    return -gamma * acc + succ


@functools.partial(jax.jit, static_argnames=("block",))
def _soft_scan(ab: Float[Array, "N 17 3 M"], pair: Float[Array, "N-1 M M"], unary: Float[Array, "N M"], dt,
               gamma, block: int) -> Float[Array, ""]:
    """ab [N, 17, 3, M], pair [N-1, M, M] (0 / +inf), unary [N, M] -> soft value."""
    v0 = unary[0][:, None] + unary[1][None, :] + pair[0]

    @jax.checkpoint
    def step(carry, xs):
        V, ab_prev2, ab_prev = carry
        ab_next, pair_next, unary_next = xs
        w_prev = pair_tensor(ab_prev2, ab_prev)
        w_next = pair_tensor(ab_prev, ab_next)
        V = _stage(V, w_prev, w_next, pair_next + unary_next[None, :], dt, gamma, block)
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
