"""The benchmark sections.  Each returns ``(markdown table, json-able dict)``."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

import gaitjax_verify as verify
from gaitjax import SEGMENTS, exact_dp, k_nearest, stage_row_minima, to_kernel_layout
from gaitjax._search import dp
from gaitjax._search.batch import batch_exact_dp, batch_scan, pad_batch
from gaitjax._search.costs import pair_tensor, stage_tensors, triple_costs, triple_rows, triple_rows_plane

from ._util import run_child, table, timeit, x64

DT = 1.0 / 30.0
F32 = jnp.float32


def _positions(rng, n, m):
    """Random candidate postures ``[n, m, 14, 3]`` about 3 m in front of the camera (m)."""
    return rng.normal(0.0, 0.3, (n, m, 14, 3)) + np.array([0.0, 0.0, 3.0])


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
        pos = _positions(rng, 3, m)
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
        ab_seq = np.asarray(to_kernel_layout(_positions(rng, 12, m), F32), np.float64)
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


def bench_explore(quick: bool):
    rng = np.random.default_rng(1)
    reps = 3 if quick else 5
    out = {}
    rows = []
    # 1. layout, on one block of 16 rows (the materialised variants need [16, M, M, 17, 3]).
    m, a_rows = (64, 16)
    pos = _positions(rng, 3, m)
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
    # 2. lax.map over row blocks vs one fused call, for the whole cube (M = 64).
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
    # 3. block size of the streamed DP (M = 128, float32), fori_loop running minimum.
    m = 128
    ab_seq = np.asarray(to_kernel_layout(_positions(rng, 6 if quick else 10, m), F32), np.float64)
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
    # 4. float64 vs float32 in the DP stage.
    with x64():
        t = _dp_stage_rate(ab_seq, dp.block_size(m), jnp.float64, reps)
    out["dp float64"] = t
    rows.append([f"DP stage M={m}: float64 (default block)", t["triples_per_s"],
                 t["triples_per_s"] / out[f"dp block budget {dp.BLOCK_BUDGET}"]["triples_per_s"]
                 if f"dp block budget {dp.BLOCK_BUDGET}" in out else None])
    # 5. the arithmetic bound: an L1-resident tile (one b at a time, 26 KB of w1) and the
    #    same with the square root removed.
    m = 128
    pos = _positions(rng, 3, m)
    ab = to_kernel_layout(pos, F32)
    W0, W1 = pair_tensor(ab[0], ab[1]), pair_tensor(ab[1], ab[2])

    def tile(w0, w1, op, reps_inner=16):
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

    for name, (w0b, w1b), op in (
        ("L1-resident tile (all a, one b, all c)", (W0[:, :, :, :1], W1[:, :, :1]), jnp.sqrt),
        ("L1-resident tile, no square root", (W0[:, :, :, :1], W1[:, :, :1]), lambda x: x),
        ("L2/L3 streaming tile (16 a, all b, all c)", (W0[:, :, :16], W1), jnp.sqrt),
    ):
        fn = jax.jit(functools.partial(tile, op=op))
        t = timeit(lambda: fn(w0b, w1b), repeats=reps)
        tri = 16 * w0b.shape[2] * w0b.shape[3] * w1b.shape[3]
        out[f"bound: {name}"] = {"triples_per_s": tri / t["wall_s"], "triples_per_cpu_s": tri / t["cpu_s"], **t}
        rows.append([f"M={m} {name}", tri / t["wall_s"], None])
    md = table("Kernel exploration (triples/s, wall; ratio to the row group's reference)",
               ["variant", "triples/s", "ratio"], rows)
    return md, out


# ----------------------------------------------------------------------------- exact optimum
def _random_instance(rng, n, m, forbid=0.3):
    pos = _positions(rng, n, m)
    allowed = rng.random((n - 1, m, m)) >= forbid
    allowed[:, 0, 0] = True                                         # keep one path feasible
    unary = rng.random((n, m)) * 5.0
    return pos, allowed, unary


def _networkx_optimum(C):
    """Dijkstra from a source to a sink on the biframe graph built from dense ``C``."""
    import networkx as nx

    t0 = time.perf_counter()
    s, m = C.shape[0], C.shape[1]
    G = nx.DiGraph()
    for a in range(m):
        for b in range(m):
            G.add_edge("S", (0, a, b), weight=0.0)
    for i in range(s):
        a, b, c = np.nonzero(np.isfinite(C[i]))
        w = C[i][a, b, c]
        G.add_weighted_edges_from(((i, int(x), int(y)), (i + 1, int(y), int(z)), float(v))
                                  for x, y, z, v in zip(a, b, c, w))
    for b in range(m):
        for c in range(m):
            if G.has_node((s, b, c)):
                G.add_edge((s, b, c), "T", weight=0.0)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    length, nodes = nx.single_source_dijkstra(G, "S", "T", weight="weight")
    t_search = time.perf_counter() - t0
    path = [nodes[1][1], nodes[1][2]] + [v[2] for v in nodes[2:-1]]
    return float(length), tuple(path), t_build, t_search, G.number_of_edges()


def bench_exact(quick: bool):
    rng = np.random.default_rng(2)
    out, rows = [], []
    for n, m in ((8, 10),) if quick else ((8, 10), (12, 20), (16, 32), (20, 40)):
        pos, allowed, unary = _random_instance(rng, n, m)
        pair = np.where(allowed, 0.0, np.inf)
        t0 = time.perf_counter()
        C = verify.dense_triple_costs(pos, np.ones((n, m), bool), SEGMENTS, DT, allowed, unary)
        t_dense = time.perf_counter() - t0
        t_vdp = timeit(lambda: verify.dp_optimum(C), repeats=3)
        v_cost, v_path = verify.dp_optimum(C)
        nx_cost, nx_path, nx_build, nx_search, edges = _networkx_optimum(C)
        with x64():
            ab64 = np.asarray(to_kernel_layout(pos, jnp.float64))
            g_cost, g_path = exact_dp(ab64, pair, unary, DT, dtype=jnp.float64)
            t_g64 = timeit(lambda: exact_dp(ab64, pair, unary, DT, dtype=jnp.float64), repeats=5)
        ab32 = np.asarray(to_kernel_layout(pos, F32), np.float64)
        g32_cost, g32_path = exact_dp(ab32, pair, unary, DT, dtype=F32)
        t_g32 = timeit(lambda: exact_dp(ab32, pair, unary, DT, dtype=F32), repeats=5)
        tol = 1e-9 * abs(v_cost)
        assert abs(g_cost - v_cost) <= tol and abs(nx_cost - v_cost) <= tol, (g_cost, v_cost, nx_cost)
        assert tuple(g_path) == tuple(v_path), (g_path, v_path)
        r = {"n": n, "m": m, "edges": edges, "cost_gaitjax_f64": g_cost, "cost_verify": v_cost,
             "cost_networkx": nx_cost, "cost_gaitjax_f32": g32_cost,
             "same_path_f64": tuple(g_path) == tuple(v_path) == tuple(nx_path),
             "same_path_f32": tuple(g32_path) == tuple(v_path),
             "networkx_build_s": nx_build, "networkx_search_s": nx_search,
             "verify_dense_s": t_dense, "verify_dp": t_vdp, "gaitjax_f64": t_g64, "gaitjax_f32": t_g32}
        r["ratio_vs_networkx_search_f64"] = nx_search / t_g64["wall_s"]
        r["ratio_vs_networkx_total_f64"] = (nx_build + nx_search) / t_g64["wall_s"]
        r["ratio_vs_verify_f64"] = (t_dense + t_vdp["wall_s"]) / t_g64["wall_s"]
        r["ratio_vs_networkx_search_f32"] = nx_search / t_g32["wall_s"]
        out.append(r)
        rows.append([f"N={n}, M={m}", edges, t_g64["wall_s"], t_g32["wall_s"], t_dense + t_vdp["wall_s"],
                     nx_search, nx_build + nx_search, r["ratio_vs_verify_f64"], r["ratio_vs_networkx_search_f64"],
                     r["ratio_vs_networkx_total_f64"], abs(g_cost - nx_cost) / abs(nx_cost), r["same_path_f32"]])
    md = table("Exact optimum: gaitjax DP vs verify's numpy DP vs networkx Dijkstra (s, warm)",
               ["instance", "graph edges", "gaitjax f64", "gaitjax f32", "verify (dense C + DP)",
                "networkx search", "networkx build+search", "x verify", "x networkx search",
                "x networkx total", "rel cost diff (f64)", "f32 same path"], rows)
    return md, out


# ----------------------------------------------------------------------------- A*
def bench_astar(quick: bool):
    from gaitjax import Observations, Settings, astar, interpret, synthetic_walk

    out, rows = [], []
    for frames in ((9,) if quick else (9, 18)):
        seq = synthetic_walk(frames=frames, noise_px=1.0, seed=0)
        obs = Observations(seq.joints2d, seq.head2d, seq.fps)
        interp = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp"))
        cands = interp.candidates
        dt = interp.dt
        ab = np.asarray(to_kernel_layout(cands.positions, F32), np.float64)
        for k in ((3,) if quick else (3, 5, 8)):
            pair = k_nearest(cands, k)
            t_dp = timeit(lambda: exact_dp(ab, pair, cands.unary, dt, dtype=F32), repeats=3)
            dp_cost, _ = exact_dp(ab, pair, cands.unary, dt, dtype=F32)

            def run_astar():
                rowmin = stage_row_minima(ab, pair, cands.unary, dt, dtype=F32)
                return astar(cands.positions, pair, cands.unary, dt, rowmin, slack=1e-5)

            t_rm = timeit(lambda: stage_row_minima(ab, pair, cands.unary, dt, dtype=F32), repeats=3)
            t_as = timeit(run_astar, repeats=3)
            res = run_astar()
            nodes = int(np.isfinite(pair).sum())
            r = {"frames": frames, "k": k, "candidates_median": float(np.median(cands.counts)),
                 "biframe_nodes": nodes, "nodes_expanded": res.nodes_expanded,
                 "nodes_generated": res.nodes_generated, "dp_cost": dp_cost, "astar_cost": res.cost,
                 "dp": t_dp, "astar_incl_rowmin": t_as, "rowmin": t_rm,
                 "ratio_astar_vs_dp": t_as["wall_s"] / t_dp["wall_s"]}
            out.append(r)
            rows.append([frames, k, int(np.median(cands.counts)), nodes, res.nodes_expanded, res.nodes_generated,
                         t_dp["wall_s"], t_as["wall_s"], t_rm["wall_s"], r["ratio_astar_vs_dp"],
                         abs(res.cost - dp_cost) / max(abs(dp_cost), 1e-30)])
    md = table("A* (paper IV-A) vs exact DP, synthetic front walk, 1 px noise (s, warm)",
               ["frames", "k", "cands/frame (median)", "biframe nodes", "A* expanded", "A* generated",
                "DP s", "A* s (incl. row minima)", "row minima s", "A* / DP time", "rel cost diff"], rows)
    return md, out


# ----------------------------------------------------------------------------- bounded
def _real_instance(view: str, frames: int):
    """Candidates of the CMU excerpt in tests/data (07_03, 30 fps), noise-free, ``--rules real``."""
    from gaitjax import Observations, Settings, default_knowledge, interpret, load_bvh_joints, mocap_sequence

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    bvh = load_bvh_joints(os.path.join(here, "tests", "data", "07_03_short.bvh"), "cmu-daz", units="cm",
                          fps=30.0, start_frame=10, frames=frames)
    seq, _ = mocap_sequence(bvh, view)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    settings = Settings(solver="dp", knowledge=default_knowledge(rules="real"), dp="bounded")
    return interpret(obs, seq.body, seq.camera, seq.head, settings)


def bench_bounded(quick: bool):
    """Branch-and-bound DP against the full enumeration on real candidate sets."""
    from gaitjax import Observations, Settings, bounded_dp, interpret, synthetic_walk

    cases = []
    seq = synthetic_walk(frames=10, view="front", noise_px=1.0, seed=0)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    cases.append(("synthetic front, 1 px, 10 frames",
                  interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp", dp="full"))))
    if not quick:
        cases.append(("CMU 07_03 front, 0 px, 8 frames", _real_instance("front", 8)))
        cases.append(("CMU 07_03 side, 0 px, 8 frames", _real_instance("side", 8)))
    out, rows = [], []
    for name, interp in cases:
        c = interp.candidates
        ab = np.asarray(to_kernel_layout(c.positions, F32), np.float64)
        args = (ab, interp.pair, c.unary, interp.dt)
        t0 = time.perf_counter()
        full_cost, full_path = exact_dp(*args, dtype=F32)
        t_full_cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        b_cost, b_path, stats = bounded_dp(*args, dtype=F32)
        t_b_cold = time.perf_counter() - t0
        assert np.array_equal(full_path, b_path), (name, full_cost, b_cost)
        reps = 3 if quick else 2
        t_full = timeit(lambda: exact_dp(*args, dtype=F32), repeats=reps, warmup=0)
        t_b = timeit(lambda: bounded_dp(*args, dtype=F32), repeats=reps, warmup=0)
        m = ab.shape[-1]
        r = {"case": name, "frames": len(full_path), "m_padded": m, "candidates_median": float(np.median(c.counts)),
             "full_cold_s": t_full_cold, "bounded_cold_s": t_b_cold, "full": t_full, "bounded": t_b,
             "cost_full": full_cost, "cost_bounded": b_cost, "visited_fraction": stats.fraction,
             "speedup_warm": t_full["wall_s"] / t_b["wall_s"], "speedup_cold": t_full_cold / t_b_cold}
        out.append(r)
        rows.append([name, m, int(np.median(c.counts)), t_full_cold, t_b_cold, t_full["wall_s"], t_b["wall_s"],
                     r["speedup_warm"], stats.fraction, abs(b_cost - full_cost) / abs(full_cost)])
    md = table("Branch-and-bound DP vs full enumeration (float32, all transitions; same path asserted)",
               ["instance", "M (max)", "cands/frame (median)", "full s (cold)", "bounded s (cold)",
                "full s (warm)", "bounded s (warm)", "x faster (warm)", "rows visited", "rel cost diff"], rows)
    return md, out


# ----------------------------------------------------------------------------- scale
def bench_scale(quick: bool, max_triples: float):
    grid = ([(100, 16), (100, 64), (1000, 16)] if quick else
            [(n, m) for n in (100, 1000, 10000) for m in (16, 64, 128)])
    out, rows = [], []
    for n, m in grid:
        triples = (n - 2) * m ** 3
        if triples > max_triples:
            out.append({"n": n, "m": m, "skipped": f"{triples:.2g} triples > {max_triples:.2g} (budget)"})
            rows.append([n, m, triples, "skipped (> budget)", None, None, None, None, None])
            continue
        r = run_child("benchmarks._scale_child", {"n": n, "m": m}, timeout=900)
        r.update(n=n, m=m, triples=triples)
        out.append(r)
        if "error" in r:
            rows.append([n, m, triples, r["error"], None, None, None, None, None])
        else:
            rows.append([n, m, triples, r["dp_wall_s"], r["triples_per_s"], r["dp_warm_s"],
                         r["warm_triples_per_s"], r["peak_rss_mb"], r["process_wall_s"]])
    md = table("Scale: exact DP, float32, all transitions allowed, one fresh process each",
               ["N", "M", "triples", "DP wall s (incl. compile)", "triples/s", "warm DP s", "warm triples/s",
                "peak RSS MiB", "process wall s"], rows)
    return md, out


# ----------------------------------------------------------------------------- batch
def bench_batch(quick: bool):
    rng = np.random.default_rng(3)
    b, n, m = (32, 16, 24) if quick else (32, 40, 48)
    seqs = []
    for _ in range(b):
        pos, allowed, unary = _random_instance(rng, n, m)
        seqs.append((np.asarray(to_kernel_layout(pos, F32), np.float64), np.where(allowed, 0.0, np.inf), unary))
    batch = pad_batch(seqs, DT, dtype=F32)
    costs, paths = batch_exact_dp(batch)
    loop = [exact_dp(*s, DT, dtype=F32) for s in seqs]
    same = all(p is not None and np.array_equal(p, q) for p, (_, q) in zip(paths, loop))
    cost_diff = float(np.max(np.abs(costs - np.array([c for c, _ in loop])) / np.abs(costs)))
    compiles0 = batch_scan._cache_size()
    seqs2 = [(s[0] * 1.1, s[1], s[2] * 0.5) for s in seqs]
    batch_exact_dp(pad_batch(seqs2, DT * 1.2, dtype=F32))
    recompiled = batch_scan._cache_size() - compiles0
    reps = 3 if quick else 5
    t_map = timeit(lambda: batch_exact_dp(batch), repeats=reps)
    batch_exact_dp(batch, how="vmap")
    t_vmap = timeit(lambda: batch_exact_dp(batch, how="vmap"), repeats=reps)
    t_map_pad = timeit(lambda: batch_exact_dp(pad_batch(seqs, DT, dtype=F32)), repeats=reps)
    t_loop = timeit(lambda: [exact_dp(*s, DT, dtype=F32) for s in seqs], repeats=reps)
    r = {"batch": b, "n": n, "m": m, "map": t_map, "vmap": t_vmap, "map_incl_padding": t_map_pad, "loop": t_loop,
         "ratio_loop_over_map": t_loop["wall_s"] / t_map["wall_s"],
         "ratio_loop_over_vmap": t_loop["wall_s"] / t_vmap["wall_s"],
         "ratio_loop_over_map_incl_padding": t_loop["wall_s"] / t_map_pad["wall_s"],
         "same_paths": same, "max_rel_cost_diff": cost_diff, "recompilations_on_new_values": recompiled}
    md = table("Batch: exact DP of 32 sequences in one program (lax.map / vmap) vs a Python loop of "
               "exact_dp (s, warm, float32)",
               ["B x N x M", "lax.map s", "vmap s", "lax.map incl. padding s", "loop s", "loop / lax.map",
                "loop / vmap", "same paths", "recompiles on new values"],
               [[f"{b} x {n} x {m}", t_map["wall_s"], t_vmap["wall_s"], t_map_pad["wall_s"], t_loop["wall_s"],
                 r["ratio_loop_over_map"], r["ratio_loop_over_vmap"], same, recompiled]])
    return md, r


# ----------------------------------------------------------------------------- refinement
def bench_refine(quick: bool):
    try:
        return _bench_refine(quick)
    except Exception as exc:  # the refinement is young: report, do not stop the suite
        md = table("Refinement", ["solver", "note"], [["-", f"TODO: benchmark failed: {exc!r}"[:200]]])
        return md, {"todo": repr(exc)}


def _bench_refine(quick: bool):
    """optimistix (gaitjax.refine) against scipy's least_squares on the very residuals refine
    builds (``refine_problem.problem_for``), with the CLI's settings: front-right walker at 1 px,
    2-D points free to move by their noise, float64 for both."""
    from jax.flatten_util import ravel_pytree

    from gaitjax import Observations, RefineSettings, Settings, interpret, refine, synthetic_walk
    from gaitjax._continuous import refine_problem
    import scipy.optimize

    frames = 12 if quick else 20       # scipy's dense trust region grows as unknowns^3
    seq = synthetic_walk(frames=frames, view="front-right", noise_px=1.0, seed=0)
    obs = Observations(seq.joints2d, seq.head2d, seq.fps)
    interp = interpret(obs, seq.body, seq.camera, seq.head, Settings(solver="dp"))
    x0, uv = interp.joints3d, obs.joints2d
    kw = dict(move_2d=True, pixel_noise=1.0)
    with x64():
        t0 = time.perf_counter()
        res = refine(x0, uv, seq.body, seq.camera, seq.fps, **kw)
        t_ox_cold = time.perf_counter() - t0
        t_ox = timeit(lambda: refine(x0, uv, seq.body, seq.camera, seq.fps, **kw), repeats=1, warmup=0)
        y0, problem = refine_problem.problem_for(np.asarray(x0, np.float64), np.asarray(uv, np.float64), seq.body,
                                                 seq.camera, seq.fps, RefineSettings(**kw))
        z0, unravel = ravel_pytree(y0)

        @jax.jit
        def resid(z):
            parts = refine_problem.residuals(unravel(z), problem)
            return jnp.concatenate([p.ravel() for p in jax.tree_util.tree_leaves(parts)])

        jac = jax.jit(jax.jacfwd(resid))
        f = lambda z: np.asarray(resid(jnp.asarray(z)))  # noqa: E731
        J = lambda z: np.asarray(jac(jnp.asarray(z)))  # noqa: E731
        z0 = np.asarray(z0)
        f(z0), J(z0)

        def run_scipy():
            return scipy.optimize.least_squares(f, z0, jac=J, method="trf", x_scale="jac",
                                                xtol=1e-8, ftol=1e-8, gtol=1e-8, max_nfev=500)

        sp = run_scipy()
        t_sp = timeit(run_scipy, repeats=1, warmup=0)
    obj_sp = float(np.sum(sp.fun ** 2))
    r = {"frames": frames, "unknowns": int(z0.size), "optimistix": t_ox, "optimistix_cold_s": t_ox_cold,
         "scipy": t_sp, "objective_before": res.objective_before, "objective_optimistix": res.objective_after,
         "objective_scipy": obj_sp, "optimistix_steps": res.iterations, "optimistix_converged": res.converged,
         "scipy_nfev": int(sp.nfev), "scipy_status": int(sp.status),
         "ratio_scipy_over_optimistix": t_sp["wall_s"] / t_ox["wall_s"]}
    md = table(f"Refinement: optimistix LM (matrix-free CG) vs scipy least_squares (trf, dense Jacobian by "
               f"jax), same residuals, front-right 1 px, 2-D points free, {frames} frames, "
               f"{int(z0.size)} unknowns (s, warm, float64)",
               ["solver", "time s", "objective after", "steps / evaluations"],
               [["start", None, res.objective_before, None],
                ["gaitjax.refine (optimistix)", t_ox["wall_s"], res.objective_after, res.iterations],
                ["scipy.optimize.least_squares", t_sp["wall_s"], obj_sp, int(sp.nfev)],
                ["scipy / optimistix time", r["ratio_scipy_over_optimistix"], None, None]])
    return md, r


# ----------------------------------------------------------------------------- CLI cache
def bench_cli_cache(quick: bool):
    exe = os.path.join(os.path.dirname(sys.executable), "gaitjax")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "gaitjax.cli"]
    frames = "9"
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, GAITJAX_CACHE_DIR=os.path.join(tmp, "cache"))
        env.pop("GAITJAX_NO_CACHE", None)
        for label in ("first (empty cache)", "second (warm cache)", "third (warm cache)"):
            t0 = time.perf_counter()
            subprocess.run(cmd + ["demo", "--quiet", "--frames", frames, "--out", os.path.join(tmp, "o")],
                           env=env, check=True, capture_output=True)
            times[label] = time.perf_counter() - t0
        env_off = dict(os.environ, GAITJAX_NO_CACHE="1")
        t0 = time.perf_counter()
        subprocess.run(cmd + ["demo", "--quiet", "--frames", frames, "--out", os.path.join(tmp, "o2")],
                       env=env_off, check=True, capture_output=True)
        times["cache disabled"] = time.perf_counter() - t0
    rows = [[k, v, times["first (empty cache)"] / v] for k, v in times.items()]
    md = table(f"CLI compilation cache: `gaitjax demo --quiet --frames {frames}` wall (s), fresh processes",
               ["run", "wall s", "first / this"], rows)
    return md, times
