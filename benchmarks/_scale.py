"""Benchmarks of long sequences (``scale``, one fresh process each) and of batches."""

from __future__ import annotations

import numpy as np

from gaitjax import exact_dp, to_kernel_layout
from gaitjax._search.batch import batch_exact_dp, batch_scan, pad_batch

from ._util import DT, F32, random_instance, run_child, table, timeit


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
        pos, allowed, unary = random_instance(rng, n, m)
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


