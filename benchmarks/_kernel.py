"""Benchmarks of the triple-cost kernel: against numpy, and its variants (``explore``)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

import gaitjax_verify as verify
from gaitjax import SEGMENTS, to_kernel_layout
from gaitjax._search import dp
from gaitjax._search.costs import pair_tensor, stage_tensors, triple_costs, triple_rows, triple_rows_plane

from ._util import DT, F32, random_positions, table, timeit, x64


def _numpy_cube(pos, dt):
    """``verify.numpy_triple_costs`` over row chunks so its temporaries stay under ~100 MB."""
    m = pos.shape[1]
    rows = max(1, 2 ** 23 // (m * m * 3 * len(SEGMENTS)))
    return np.concatenate([verify.numpy_triple_costs(pos[0, a:a + rows], pos[1], pos[2], SEGMENTS, dt)
                           for a in range(0, m, rows)])


def _dp_stage_rate(ab, block_rows, dtype, repeats):
    """Triples per second of the streamed DP (``dp.streamed_dp``) over ``ab [N, 17, 3, M]``."""
    n, m = ab.shape[0], ab.shape[-1]
    pair = np.zeros((n - 1, m, m))
    unary = np.zeros((n, m))
    mp = dp.pad_to(m, block_rows)
    if mp != m:
        ab, pair, unary = dp.pad_candidates(mp, pair, unary, ab)
    a, p, u = (jnp.asarray(x, dtype) for x in (ab, pair, unary))
    t = timeit(lambda: dp.streamed_dp(a, p, u, DT, block=block_rows), repeats=repeats)
    t["triples_per_s"] = (n - 2) * m ** 3 / t["wall_s"]
    t["triples_per_cpu_s"] = (n - 2) * m ** 3 / t["cpu_s"]
    return t


# ----------------------------------------------------------------------------- triple costing
def bench_kernel(quick: bool):
    rng = np.random.default_rng(0)
    reps = 3 if quick else 7
    rows, out = [], []
    for m in (32, 64, 128):
        pos = random_positions(rng, 3, m)
        ref = _numpy_cube(pos, DT)
        t_np = timeit(lambda: _numpy_cube(pos, DT), repeats=(2 if quick else 3) if m == 128 else reps,
                      warmup=0)
        ab32 = to_kernel_layout(pos, F32)
        got = np.asarray(triple_costs(ab32[0], ab32[1], ab32[2], DT), np.float64)
        err32 = float(np.max(np.abs(got - ref) / np.maximum(ref, 1e-30)))
        t32 = timeit(lambda: triple_costs(ab32[0], ab32[1], ab32[2], DT), repeats=reps)
        with x64():
            ab64 = to_kernel_layout(pos, jnp.float64)
            got64 = np.asarray(triple_costs(ab64[0], ab64[1], ab64[2], DT))
            err64 = float(np.max(np.abs(got64 - ref) / np.maximum(ref, 1e-30)))
            t64 = timeit(lambda: triple_costs(ab64[0], ab64[1], ab64[2], DT), repeats=reps)
        ab_seq = np.asarray(to_kernel_layout(random_positions(rng, 12, m), F32), np.float64)
        t_dp = _dp_stage_rate(ab_seq, dp.block_size(m), F32, reps)
        tri = m ** 3
        r = {"m": m, "numpy_triples_per_s": tri / t_np["wall_s"],
             "cube_f32_triples_per_s": tri / t32["wall_s"], "cube_f64_triples_per_s": tri / t64["wall_s"],
             "dp_stream_f32_triples_per_s": t_dp["triples_per_s"],
             "dp_stream_f32_triples_per_cpu_s": t_dp["triples_per_cpu_s"],
             "max_rel_err_f32": err32, "max_rel_err_f64": err64,
             "numpy": t_np, "cube_f32": t32, "cube_f64": t64, "dp_stream_f32": t_dp}
        r["ratio_cube_f32_vs_numpy"] = t_np["wall_s"] / t32["wall_s"]
        r["ratio_dp_stream_vs_numpy"] = r["dp_stream_f32_triples_per_s"] / r["numpy_triples_per_s"]
        out.append(r)
        rows.append([m, r["numpy_triples_per_s"], r["cube_f32_triples_per_s"], r["ratio_cube_f32_vs_numpy"],
                     r["cube_f64_triples_per_s"], r["dp_stream_f32_triples_per_s"],
                     r["dp_stream_f32_triples_per_cpu_s"], r["ratio_dp_stream_vs_numpy"], err32])
    md = table("Triple costing (triples/s, wall; median of repeats)",
               ["M", "numpy (verify)", "gaitjax cube f32", "x numpy", "gaitjax cube f64",
                "gaitjax in-DP f32", "in-DP f32 per CPU-s", "in-DP x numpy", "max rel err f32"], rows)
    return md, out


# ----------------------------------------------------------------------------- explore
def _rows_segments_inner(w0, w1, dt):
    """Segments innermost, one reduction: ``[A, M, 17*3]`` x ``[M, M, 17*3]``."""
    d = w1[None] - w0[:, :, None]                                 # [A, M, M, 17, 3]
    return jnp.sqrt(jnp.sum(d * d, axis=-1)).sum(-1) / (dt * dt)


def _rows_segments_outer_reduce(w0, w1, dt):
    """Segments outermost, a reduction over a materialised ``[17, 3, A, M, M]`` difference."""
    d = w1[:, :, None] - w0[:, :, :, :, None]
    return jnp.sqrt(jnp.sum(d * d, axis=1)).sum(0) / (dt * dt)


def _explore_layout(rng, reps, out, rows):
    """1. Layout, on one block of 16 rows (the materialised variants need [16, M, M, 17, 3])."""
    m, a_rows = (64, 16)
    pos = random_positions(rng, 3, m)
    ab = to_kernel_layout(pos, F32)
    w0 = pair_tensor(ab[0], ab[1])[:, :, :a_rows]                   # [17, 3, A, M]
    w1 = pair_tensor(ab[1], ab[2])                                  # [17, 3, M, M]
    w0i = jnp.transpose(w0, (2, 3, 0, 1))                           # [A, M, 17, 3]
    w1i = jnp.transpose(w1, (2, 3, 0, 1))                           # [M, M, 17, 3]
    fused = jax.jit(triple_rows)
    ref = np.asarray(fused(w0, w1, DT))
    p_rows, q = stage_tensors(ab[0], ab[1], ab[2])
    p_rows = p_rows[:, :, :a_rows]                                  # [17, 2, A, M]
    variants = {
        "segments outermost, unrolled + fused (cross form)": (fused, (w0, w1)),
        "plane projection, 2 components, unrolled + fused (gaitjax)": (jax.jit(triple_rows_plane), (p_rows, q)),
        "segments outermost, reduction over [17,3,A,M,M]": (jax.jit(_rows_segments_outer_reduce), (w0, w1)),
        "segments innermost, reduction over [A,M,M,17,3]": (jax.jit(_rows_segments_inner), (w0i, w1i)),
    }
    ref_rate = None
    for name, (fn, args) in variants.items():
        got = np.asarray(fn(*args, DT))
        assert np.allclose(got, ref, rtol=1e-4), name
        t = timeit(lambda: fn(*args, DT), repeats=reps)
        rate = a_rows * m * m / t["wall_s"]
        ref_rate = ref_rate or rate
        out[f"layout: {name}"] = {"m": m, "rows": a_rows, "triples_per_s": rate, **t}
        rows.append([f"layout (M={m}, {a_rows} rows): {name}", rate, rate / ref_rate])
    return ab


def _explore_lax_map(ab, reps, out, rows):
    """2. lax.map over row blocks vs one fused call, for the whole cube (M = 64)."""
    m = ab.shape[-1]

    def cube_map(ab_i, ab_j, ab_k, dt, rows_per):
        w0 = pair_tensor(ab_i, ab_j)
        w1 = pair_tensor(ab_j, ab_k)
        blocks = jnp.moveaxis(w0.reshape(17, 3, -1, rows_per, w0.shape[-1]), 2, 0)
        return lax.map(lambda r: triple_rows(r, w1, dt), blocks).reshape(-1, w0.shape[-1], w0.shape[-1])

    t_cube = timeit(lambda: triple_costs(ab[0], ab[1], ab[2], DT), repeats=reps)
    for rows_per in (1, 8):
        fn = jax.jit(functools.partial(cube_map, rows_per=rows_per))
        assert np.allclose(np.asarray(fn(ab[0], ab[1], ab[2], DT)),
                           np.asarray(triple_costs(ab[0], ab[1], ab[2], DT)), rtol=1e-5)
        t = timeit(lambda: fn(ab[0], ab[1], ab[2], DT), repeats=reps)
        out[f"cube lax.map rows={rows_per}"] = {"m": m, "triples_per_s": m ** 3 / t["wall_s"], **t}
        rows.append([f"cube M={m}: lax.map over blocks of {rows_per} rows vs one fused call",
                     m ** 3 / t["wall_s"], t_cube["wall_s"] / t["wall_s"]])


def _explore_blocks(rng, quick, reps, out, rows):
    """3. Block size of the streamed DP (M = 128, float32), and 4. float64 against float32."""
    m = 128
    ab_seq = np.asarray(to_kernel_layout(random_positions(rng, 6 if quick else 10, m), F32), np.float64)
    budgets = (2 ** 18,) if quick else (2 ** 14, 2 ** 16, 2 ** 18, 2 ** 20, 2_000_000)
    base = None
    for budget in budgets:
        b = dp.block_size(m, budget)
        t = _dp_stage_rate(ab_seq, b, F32, reps)
        base = base or t["triples_per_s"]
        out[f"dp block budget {budget}"] = {"block": b, **t}
        rows.append([f"DP stage M={m}: budget {budget} floats -> block {b} rows"
                     + (" (default)" if budget == dp.BLOCK_BUDGET else ""),
                     t["triples_per_s"], t["triples_per_s"] / base])
    with x64():
        t = _dp_stage_rate(ab_seq, dp.block_size(m), jnp.float64, reps)
    out["dp float64"] = t
    rows.append([f"DP stage M={m}: float64 (default block)", t["triples_per_s"],
                 t["triples_per_s"] / out[f"dp block budget {dp.BLOCK_BUDGET}"]["triples_per_s"]
                 if f"dp block budget {dp.BLOCK_BUDGET}" in out else None])


def _tile(w0, w1, op, reps_inner=16):
    """The kernel's arithmetic on a tile, repeated in a loop: the cost of the operations alone."""
    def one(i, acc):
        s_acc = None
        for s in range(17):
            sq = None
            for k in range(3):
                d = w1[s, k][None, :, :] - (w0[s, k] + i)[:, :, None]
                sq = d * d if sq is None else sq + d * d
            r = op(sq)
            s_acc = r if s_acc is None else s_acc + r
        return acc + s_acc
    return lax.fori_loop(0, reps_inner, one, jnp.zeros((w0.shape[2], w0.shape[3], w1.shape[3]), w0.dtype))


def _explore_bound(rng, reps, out, rows):
    """5. The arithmetic bound: an L1-resident tile (one b at a time, 26 KB of w1) and the same
    with the square root removed."""
    m = 128
    pos = random_positions(rng, 3, m)
    ab = to_kernel_layout(pos, F32)
    W0, W1 = pair_tensor(ab[0], ab[1]), pair_tensor(ab[1], ab[2])
    for name, (w0b, w1b), op in (
        ("L1-resident tile (all a, one b, all c)", (W0[:, :, :, :1], W1[:, :, :1]), jnp.sqrt),
        ("L1-resident tile, no square root", (W0[:, :, :, :1], W1[:, :, :1]), lambda x: x),
        ("L2/L3 streaming tile (16 a, all b, all c)", (W0[:, :, :16], W1), jnp.sqrt),
    ):
        fn = jax.jit(functools.partial(_tile, op=op))
        t = timeit(lambda: fn(w0b, w1b), repeats=reps)
        tri = 16 * w0b.shape[2] * w0b.shape[3] * w1b.shape[3]
        out[f"bound: {name}"] = {"triples_per_s": tri / t["wall_s"], "triples_per_cpu_s": tri / t["cpu_s"], **t}
        rows.append([f"M={m} {name}", tri / t["wall_s"], None])


def bench_explore(quick: bool):
    """Kernel variants against each other: layout, blocking, block size, float width, bound."""
    rng = np.random.default_rng(1)
    reps = 3 if quick else 5
    out, rows = {}, []
    ab = _explore_layout(rng, reps, out, rows)
    _explore_lax_map(ab, reps, out, rows)
    _explore_blocks(rng, quick, reps, out, rows)
    _explore_bound(rng, reps, out, rows)
    md = table("Kernel exploration (triples/s, wall; ratio to the row group's reference)",
               ["variant", "triples/s", "ratio"], rows)
    return md, out
