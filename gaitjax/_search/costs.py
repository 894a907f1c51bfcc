"""Batched angular-acceleration costs of candidate triples (paper III), in JAX.

For segment s and candidates a, b, c of frames i, i+1, i+2 the paper's cost is
``f_i(a, b, c) = sum_s |AB_s(b) x AB_s(c) - AB_s(a) x AB_s(b)| / dt^2``.  The kernels use
the equal form ``sum_s |AB_s(b) x (AB_s(a) + AB_s(c))|``: per stage, two tensors
``[17, 2, M, M]`` hold each a's and each c's segment vector projected on the plane normal to
``AB_s(b)`` (``stage_tensors``), and the triple cost is a fused sum-norm-sum of the two
(``triple_rows_plane``).  The pair tensors of the cross-product form (``pair_tensor``,
``triple_rows``) remain for the soft DP.  Layout: segments and components outermost, the
successor candidate innermost (contiguous for the vector units).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .. import _compiled
from .._model.body import segment_vectors


def to_kernel_layout(positions: Float[np.ndarray, "*N M 14 3"], dtype=None) -> Float[Array, "*N 17 3 M"]:
    """Candidate positions ``[frames, M, 14, 3]`` -> segment vectors ``[frames, 17, 3, M]``.

    Differences are taken in float64 before the cast, so float32 loses nothing to the
    camera distance.
    """
    ab = segment_vectors(np.asarray(positions, dtype=np.float64))
    return _compiled.on_device(np.moveaxis(ab, -3, -1), dtype)


def pair_tensor(ab_i: Float[Array, "17 3 A"], ab_j: Float[Array, "17 3 M"]) -> Float[Array, "17 3 A M"]:
    """``W[s, k, a, b] = (AB_s(a) x AB_s(b))_k``: ``[17, 3, M] x [17, 3, M] -> [17, 3, M, M]``."""
    x1, y1, z1 = ab_i[:, 0, :, None], ab_i[:, 1, :, None], ab_i[:, 2, :, None]
    x2, y2, z2 = ab_j[:, 0, None, :], ab_j[:, 1, None, :], ab_j[:, 2, None, :]
    return jnp.stack([y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2], axis=1)


def triple_rows(w0_rows: Float[Array, "17 3 A M"], w1: Float[Array, "17 3 M M"], dt,
                norm=jnp.sqrt) -> Float[Array, "A M M"]:
    """Costs ``F[a, b, c]`` for a block of rows a.

    w0_rows : [17, 3, A, M]   pair tensor W_i restricted to rows a
    w1 : [17, 3, M, M]         pair tensor W_{i+1}
    norm : the square root of a sum of squares (the soft DP passes one safe at 0)
    returns : [A, M, M]

    The 17 x 3 loop is unrolled at trace time so XLA fuses difference, norm and sum into
    one pass over ``[A, M, M]`` (30x faster on the CPU than a reduction over a
    materialised ``[17, 3, A, M, M]`` difference).
    """
    acc = None
    for s in range(w1.shape[0]):
        sq = None
        for k in range(3):
            d = w1[s, k][None, :, :] - w0_rows[s, k][:, :, None]
            sq = d * d if sq is None else sq + d * d
        acc = norm(sq) if acc is None else acc + norm(sq)
    return acc / (dt * dt)


def _cross3(a: Float[Array, "17 3 *rest"], b: Float[Array, "17 3 *rest"]) -> Float[Array, "17 3 *rest"]:
    """Cross product along axis 1 of ``[17, 3, ...]`` arrays."""
    return jnp.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                      a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def plane_basis(ab_mid: Float[Array, "17 3 M"]) -> Float[Array, "17 2 3 M"]:
    """``E [17, 2, 3, M]``: ``|u|`` times an orthonormal basis of the plane normal to each
    ``u = AB_s(b)``, so that ``|u x w| = |E[s, :, :, b] @ w|`` (zero for a zero ``u``)."""
    u = ab_mid                                                        # [17, 3, M]
    t = jax.nn.one_hot(jnp.argmin(jnp.abs(u), axis=1), 3, axis=1, dtype=u.dtype)  # least aligned axis
    c = _cross3(u, t)                                                  # normal to u
    n = jnp.sqrt(jnp.sum(c * c, axis=1, keepdims=True))
    ok = n > 0
    e1 = jnp.where(ok, c / jnp.where(ok, n, 1), 0)                     # unit, normal to u
    lu = jnp.sqrt(jnp.sum(u * u, axis=1, keepdims=True))
    return jnp.stack([e1 * lu, _cross3(u, e1)], axis=1)               # u x e1 has length |u|


def stage_tensors(ab_prev: Float[Array, "17 3 M"], ab_mid: Float[Array, "17 3 M"], ab_next: Float[Array, "17 3 M"]
                  ) -> tuple[Float[Array, "17 2 M M"], Float[Array, "17 2 M M"]]:
    """The two ``[17, 2, M, M]`` tensors of one stage's triple costs (kernel layout in).

    ``AB(b) x AB(c) - AB(a) x AB(b) = AB(b) x (AB(a) + AB(c))``, and the length of ``u x w`` is
    that of w's component normal to u times |u|: with ``E = plane_basis(AB(b))``,
    ``f(a, b, c) = sum_s |P[s, :, a, b] + Q[s, :, b, c]| / dt^2`` where ``P = E . AB(a)`` and
    ``Q = E . AB(c)``.  Two components per segment instead of three: 1.3x faster in the DP
    (``benchmarks``, "scale"), equal to the cross-product form to float rounding.
    """
    E = plane_basis(ab_mid)
    p = jnp.einsum("skjb,sja->skab", E, ab_prev)                       # [17, 2, M_a, M_b]
    q = jnp.einsum("skjb,sjc->skbc", E, ab_next)                       # [17, 2, M_b, M_c]
    return p, q


def triple_rows_plane(p_rows: Float[Array, "17 2 A M"], q: Float[Array, "17 2 M M"], dt) -> Float[Array, "A M M"]:
    """Costs ``F[a, b, c]`` for a block of rows a from ``stage_tensors``: p_rows [17, 2, A, M],
    q [17, 2, M, M] -> [A, M, M]; fused like ``triple_rows``."""
    acc = None
    for s in range(q.shape[0]):
        d0 = q[s, 0][None, :, :] + p_rows[s, 0][:, :, None]
        d1 = q[s, 1][None, :, :] + p_rows[s, 1][:, :, None]
        r = jnp.sqrt(d0 * d0 + d1 * d1)
        acc = r if acc is None else acc + r
    return acc / (dt * dt)


@jax.jit
def triple_costs(ab_i: Float[Array, "17 3 M"], ab_j: Float[Array, "17 3 M"], ab_k: Float[Array, "17 3 M"],
                 dt) -> Float[Array, "M M M"]:
    """All triple costs of three frames: segment vectors ``[17, 3, M]`` each -> ``[M, M, M]``."""
    p, q = stage_tensors(ab_i, ab_j, ab_k)
    return triple_rows_plane(p, q, dt)


class TripleRows:
    """Rows ``F_i[a, b, :]`` of the triple costs in float64 numpy, one at a time (the A*'s
    expansions): ``rows(i, a, b) -> float64[M]``.

    ``positions [N, M, 14, 3]`` (m) are turned once into segment vectors stored component-major,
    ``[N, 3, 17, M]`` (contiguous ``[17, M]`` planes: 2.7x faster than ``np.cross`` on
    ``[M, 17, 3]``).  A row is ``sum_s |AB_s(b) x AB_s(a) + AB_s(b) x AB_s(c)|``; its second term,
    ``Q(i, b) = AB(b) x AB(c)`` over the next frame's candidates c, depends on the middle frame's
    candidate only, so it is kept per ``(i, b)`` (up to ``cache_bytes``), and the first term is
    ``-Q(i - 1, a)[b]``, read from the node's parent row when that is kept.  An A* expands many
    nodes ``(i, a, b)`` per ``(i, b)``: at 2 px CMU 07_03 expands 90k nodes over 26 candidates a frame.
    """

    #: Memory for the kept ``Q(i, b)`` (bytes): 10 kB each at 26 candidates, 313 kB at 768.
    CACHE_BYTES = 128 * 2 ** 20

    def __init__(self, positions: np.ndarray, dt: float, counts: np.ndarray | None = None,
                 cache_bytes: int | None = None):
        ab = segment_vectors(np.asarray(positions, dtype=np.float64))      # [N, M, 17, 3]
        self.ab = np.ascontiguousarray(np.moveaxis(ab, 1, -1).swapaxes(1, 2))  # [N, 3, 17, M]
        self.dt2 = dt * dt
        m = self.ab.shape[-1]
        #: candidates a row is computed over, per frame (the rest of a row is +inf)
        self.counts = np.full(len(ab), m) if counts is None else np.minimum(np.asarray(counts), m)
        self._kept: dict = {}
        self._room = self.CACHE_BYTES if cache_bytes is None else cache_bytes

    def __call__(self, i: int, a: int, b: int) -> np.ndarray:
        """``F_i[a, b, :]``: float64[M] (frames i, i+1, i+2); +inf beyond ``counts[i + 2]``."""
        row = self.head(i, a, b)
        if len(row) == self.ab.shape[-1]:
            return row
        out = np.full(self.ab.shape[-1], np.inf)
        out[: len(row)] = row
        return out

    @staticmethod
    def _cross(u: np.ndarray, c: np.ndarray) -> np.ndarray:
        """``u [3, 17, 1] x c [3, 17, k]`` per segment: ``[3, 17, k]``."""
        out = np.empty(np.broadcast_shapes(u.shape, c.shape))
        np.subtract(u[1] * c[2], u[2] * c[1], out=out[0])
        np.subtract(u[2] * c[0], u[0] * c[2], out=out[1])
        np.subtract(u[0] * c[1], u[1] * c[0], out=out[2])
        return out

    def _q(self, i: int, b: int) -> np.ndarray:
        """``Q(i, b) = AB(b) x AB(c)``, b in frame i + 1, c over frame i + 2's first
        ``counts[i + 2]``: ``[3, 17, k]``, kept while there is room."""
        q = self._kept.get((i, b))
        if q is None:
            q = self._cross(self.ab[i + 1, :, :, b, None], self.ab[i + 2, :, :, : int(self.counts[i + 2])])
            if q.nbytes <= self._room:
                self._kept[i, b] = q
                self._room -= q.nbytes
        return q

    def head(self, i: int, a: int, b: int) -> np.ndarray:
        """``F_i[a, b, :counts[i + 2]]``: float64[counts[i + 2]], the row's candidates with a
        transition."""
        q = self._q(i, b)
        prev = self._kept.get((i - 1, a)) if i > 0 else None
        if prev is not None and b < prev.shape[-1]:
            p = prev[:, :, b, None]                                          # AB(a) x AB(b)
        else:
            p = self._cross(self.ab[i, :, :, a, None], self.ab[i + 1, :, :, b, None])
        d = q - p
        d *= d
        return np.sqrt(d[0] + d[1] + d[2]).sum(0) / self.dt2


def reachable(pair: np.ndarray) -> np.ndarray:
    """Candidates with an allowed transition in or out: bool[N, M] from ``pair [N-1, M, M]``."""
    fin = np.isfinite(pair)
    used = np.zeros((pair.shape[0] + 1, pair.shape[1]), bool)
    used[:-1] |= fin.any(2)
    used[1:] |= fin.any(1)
    return used


def reachable_counts(pair: np.ndarray, used: np.ndarray | None = None) -> np.ndarray:
    """Per frame, one past the last candidate with an allowed transition in or out:
    int[N] from ``pair [N-1, M, M]`` (candidates are packed first, padding after); ``used``:
    ``reachable(pair)``, when the caller has it."""
    used = reachable(pair) if used is None else used
    last = np.where(used.any(1), pair.shape[1] - np.argmax(used[:, ::-1], axis=1), 0)
    return last.astype(np.int64)


def path_cost_np(positions: np.ndarray, path, dt: float, unary: np.ndarray | None = None,
                 pair: np.ndarray | None = None) -> float:
    """Total cost (float64) of one path through ``positions [frames, M, 14, 3]``: the triple
    costs, the unary costs ``unary [frames, M]`` and the transitions' costs ``pair [frames-1, M, M]``
    (0 where free; +inf where forbidden makes the path's cost +inf)."""
    path = np.asarray(path)
    x = positions[np.arange(len(path)), path]             # [N, 14, 3]
    ab = segment_vectors(x)
    w = np.cross(ab[:-1], ab[1:])                          # [N-1, 17, 3]
    cost = float(np.linalg.norm(w[1:] - w[:-1], axis=-1).sum() / (dt * dt))
    if unary is not None:
        cost += float(unary[np.arange(len(path)), path].sum())
    if pair is not None:
        cost += float(np.asarray(pair, np.float64)[np.arange(len(path) - 1), path[:-1], path[1:]].sum())
    return cost
